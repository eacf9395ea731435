"""Step check of a comparison sweep: the same sweep at dt and at dt/2, point by point (docs/compare-step-check.md).

Usage::

    ailc sweep configs/compare/paper.yaml -o outputs/sweeps/compare-paper
    ailc sweep configs/compare/paper.yaml --set simulation.dt=1.25e-5 -o outputs/sweeps/compare-paper-dt2
    .venv/bin/python scripts/compare_step_check.py outputs/sweeps/compare-paper outputs/sweeps/compare-paper-dt2

Prints a Markdown table with, per point (matched by its variants, or by its
swept values in a sweep without axes) and per compared column of
``summary.csv`` (status, iterations completed, ``iterations_to`` and the
final iteration's B5 metrics per joint), the value at each step, their
relative change as ``ailc run --check-step`` computes it
(:func:`ailc_cli.metrics.relative_change`: ``|a - b| / max(|a|, |b|)``) and a
flag above the tolerance (default ``simulation.step_tolerance``'s 2 %).
A point that diverged at one step and not at the other is flagged by its
status and iterations, and its metrics are compared all the same (the
summary holds the last finished iteration's).
With ``--subset`` the finer sweep may hold only some of the coarse sweep's
points (a step check on the points a table leads with, when every point at
dt/2 costs too much: ``configs/compare/panda/step-check.yaml``, issue 23);
only those are compared, and the output says how many of how many.
Exit code 2, with a one-line message, when a folder is not a sweep or the
two sweeps do not have the same points (with ``--subset``: when the finer
sweep has a point the coarse one has not).
"""

from __future__ import annotations

import argparse
import csv
import math
import sys
from pathlib import Path
from typing import Any

from ailc_cli.errors import AilcUserError
from ailc_cli.metrics import relative_change
from ailc_cli.sweep import load_manifest

#: Summary columns compared, by prefix (the metrics per joint: ``<metric>_j1``, ...).
METRICS = ("sup_abs_e_settled", "l2_u", "sup_abs_u")
COUNTS = ("iterations_completed", "iterations_to")


def _read(sweep_dir: Path) -> tuple[dict[tuple[str, ...], dict[str, str]], list[str], float, list[str]]:
    """Rows of ``summary.csv`` by point name, the name's columns, the sweep's dt and the table's columns."""
    manifest = load_manifest(sweep_dir)
    path = sweep_dir / "summary.csv"
    if not path.is_file():
        raise AilcUserError(f"No summary.csv in '{sweep_dir}'. Fix: run or resume the sweep (ailc sweep --resume DIR).")
    with open(path, newline="", encoding="utf-8") as fh:
        reader = csv.DictReader(fh)
        rows = list(reader)
        columns = list(reader.fieldnames or [])
    axes = list((manifest.definition.get("axes") or {}).keys())
    name_cols = axes or [k for k in manifest.keys if k != "simulation.dt"]
    by_name = {tuple(r[c] for c in name_cols): r for r in rows}
    if len(by_name) != len(rows):
        raise AilcUserError(
            f"Two points of '{sweep_dir}' have the same name. Fix: compare sweeps with distinct points."
        )
    dt = float(manifest.base_config.get("simulation", {}).get("dt", math.nan))
    return by_name, name_cols, dt, columns


def _number(cell: str) -> float:
    try:
        return float(cell)
    except ValueError:
        return math.nan


def compare(
    coarse: Path, fine: Path, tolerance: float = 0.02, subset: bool = False
) -> tuple[list[list[Any]], list[str], float, float]:
    """The rows of the table: name parts, column, coarse value, fine value, relative change, flagged.

    With ``subset``, only the points of ``fine`` are compared, and ``fine`` may lack some of ``coarse``'s.

    Raises
    ------
    AilcUserError
        When a folder is not a sweep, or the sweeps' points differ.
    """
    a, names, dt_a, cols = _read(coarse)
    b, names_b, dt_b, _ = _read(fine)
    if names != names_b or not (set(b) <= set(a) if subset else set(a) == set(b)):
        raise AilcUserError(
            f"'{coarse}' and '{fine}' do not have the same points (named by {', '.join(names)} and "
            f"{', '.join(names_b)}). Fix: run the same sweep file twice, the second with --set simulation.dt=..."
            + ("" if subset else ", or pass --subset when the finer sweep holds only some of the points")
        )
    compared = list(COUNTS) + [c for m in METRICS for c in cols if c.startswith(f"{m}_j")]
    out: list[list[Any]] = []
    for key in (k for k in a if k in b):  # the coarse sweep's point order
        ra, rb = a[key], b[key]
        if ra["status"] != rb["status"]:
            out.append([*key, "status", ra["status"], rb["status"], math.inf, True])
        for c in compared:
            va, vb = _number(ra.get(c, "")), _number(rb.get(c, ""))
            if math.isnan(va) and math.isnan(vb):
                continue
            change = relative_change(va, vb) if math.isfinite(va) and math.isfinite(vb) else math.inf
            out.append([*key, c, va, vb, change, change > tolerance])
    return out, names, dt_a, dt_b


def _cell(x: Any) -> str:
    if isinstance(x, float):
        return "–" if math.isnan(x) else f"{x:.4g}"
    return str(x)


def markdown(rows: list[list[Any]], names: list[str], dt_a: float, dt_b: float) -> str:
    """The table as Markdown, flagged changes in bold."""
    head = [*names, "column", f"dt = {dt_a:g}", f"dt = {dt_b:g}", "relative change"]
    lines = ["| " + " | ".join(head) + " |", "|" + " --- |" * len(head)]
    for *key, col, va, vb, change, flagged in rows:
        shown = "differs" if col == "status" else ("inf" if math.isinf(change) else f"{100 * change:.2f}%")
        lines.append(
            "| " + " | ".join([*key, col, _cell(va), _cell(vb), shown + (" **flagged**" if flagged else "")]) + " |"
        )
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("coarse", type=Path, help="the sweep folder at the shipped dt")
    ap.add_argument("fine", type=Path, help="the same sweep at the finer dt")
    ap.add_argument("--tolerance", type=float, default=0.02, help="flag above this relative change (default 0.02)")
    ap.add_argument("--subset", action="store_true", help="the finer sweep holds only some points: compare those")
    args = ap.parse_args(argv)
    try:
        rows, names, dt_a, dt_b = compare(args.coarse, args.fine, args.tolerance, args.subset)
    except AilcUserError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    print(markdown(rows, names, dt_a, dt_b))
    flagged = sum(1 for r in rows if r[-1])
    print(f"\n{flagged} of {len(rows)} numbers change by more than {100 * args.tolerance:g} % at dt = {dt_b:g}.")
    if args.subset:
        points = {tuple(r[: len(names)]) for r in rows}
        total = len(_read(args.coarse)[0])
        print(f"Compared {len(points)} of the {total} points (--subset): the others were not run at dt = {dt_b:g}.")
    return 0


if __name__ == "__main__":
    sys.exit(main())
