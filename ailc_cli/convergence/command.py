"""``ailc run --converge``'s CLI glue, and the marked run table: the CLI's side of the study (formatting only).

:func:`converge_command` is called by :func:`ailc_cli.cli.run`; :func:`print_marked_table`
prints a results file's iterations with the columns that are not converged marked,
after any run whose file has a convergence study or a step check.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from pathlib import Path

import numpy as np
import typer
from rich import box
from rich.console import Console, JustifyMethod
from rich.table import Table

from ..config.cost import study_cost
from ..config.schema import ExperimentConfig
from ..errors import AilcUserError
from ..metrics import METRICS, run_columns
from ..storage.reader import open_run
from .levels import levels_dir, study_levels
from .pool import default_workers
from .store import ConvergenceData, load_convergence
from .study import run_study
from .trust import Mark, final_row, marks

MARK = " *"


def _g(x: float) -> str:
    return "nan" if not math.isfinite(x) else f"{x:.3e}"


def _short(x: float) -> str:
    return "-" if not math.isfinite(x) else f"{x:.3g}"


def study_table(conv: ConvergenceData) -> Table:
    """Per metric and joint, at the last iteration every level finished: verdict, orders, values, GCI."""
    info = conv.info
    steps = ", ".join(f"{dt:g}" for dt in info.dt)
    last = max((final_row(conv, name, None) or {"iteration": 0})["iteration"] for name in conv.metrics)
    table = Table(
        title=f"Convergence study, dt = {steps} s (ratio {info.ratio:g}), iteration {last}: "
        f"converged means GCI < {info.tolerance:g}",
        box=box.SIMPLE_HEAD,
        pad_edge=False,
    )
    columns: tuple[tuple[str, JustifyMethod], ...] = (
        ("metric", "left"),
        ("j", "right"),
        ("verdict", "left"),
        ("p of each triple", "right"),
        ("finest", "right"),
        ("f_ext", "right"),
        ("GCI", "right"),
    )
    for col, just in columns:
        table.add_column(col, justify=just, no_wrap=True)
    for name in METRICS:
        m = conv.metrics.get(name)
        if m is None:
            continue
        joints = [None] if m.finest.ndim == 1 else list(range(m.finest.shape[1]))
        for joint in joints:
            row = final_row(conv, name, joint)
            j = "" if joint is None else str(joint + 1)
            if row is None:
                table.add_row(name, j, "[red]missing[/]", "", "", "", "")
                continue
            verdict = row["verdict"]
            style = "green" if verdict == "converged" else ("yellow" if verdict == "asymptotic" else "red")
            orders = " ".join("-" if not math.isfinite(p) else f"{p:.2f}" for p in row["orders"])
            gci = row["gci"]
            table.add_row(
                name,
                j,
                f"[{style}]{verdict}[/]",
                orders,
                _short(row["finest"]),
                _short(row["f_ext"]),
                "round-off"
                if not math.isfinite(gci) and verdict == "converged"
                else ("-" if not math.isfinite(gci) else f"{gci:.2g}"),
            )
    return table


def _line(cells: list[str], widths: list[int]) -> str:
    return "  ".join(c.rjust(w) for c, w in zip(cells, widths, strict=True))


def marked_lines(metrics: dict[str, np.ndarray], wall: np.ndarray, found: dict[str, Mark]) -> list[str]:
    """The run table (iteration rows) with the headers of untrusted columns marked ``*``."""
    columns = run_columns(metrics)
    headers = ["iter"] + [h + (MARK if metric in found else "") for h, metric, _ in columns] + ["wall s"]
    widths = [max(5, len(headers[0]))] + [max(11, len(h)) for h in headers[1:-1]] + [7]
    J = len(wall)
    lines = [_line(headers, widths)]
    for j in range(J):
        cells = [str(j + 1)]
        for _, metric, reduce in columns:
            arr = np.asarray(metrics[metric][j]) if metric in metrics else np.array(np.nan)
            cells.append(_g(float(reduce(arr))))
        cells.append(f"{float(wall[j]):.2f}")
        lines.append(_line(cells, widths))
    return lines


def print_marked_table(console: Console, path: Path) -> dict[str, Mark]:
    """Print ``path``'s iterations with the columns its study or step check does not call converged marked.

    Prints nothing (and returns ``{}``) when the file has neither.
    """
    data = open_run(path)  # the metrics and the step check only: no signal is read (issue 20)
    conv = load_convergence(path)
    if conv is None and data.step_check is None:
        return {}
    found = marks(conv, data.step_check)
    shown = [metric for _, metric, _ in run_columns(data.metrics) if metric in found]
    what = "convergence study" if conv is not None else "step check (--check-step)"
    console.print(
        f"[bold]Iterations at dt = {float(data.attrs.get('dt', float('nan'))):g} s[/], columns marked "
        f"'*' are not converged according to the file's {what}:"
    )
    for line in marked_lines(data.metrics, data.metrics.get("wall_time", np.zeros(data.iterations)), found):
        console.print(line, markup=False, highlight=False)
    for metric in shown:
        console.print(f"  * {metric}: {found[metric].reason}", markup=False, highlight=False)
    others = [k for k in found if k not in shown]
    if others:
        console.print(
            f"  also not converged (not in this table; see ailc report): {', '.join(others)}",
            markup=False,
            highlight=False,
        )
    if not found:
        console.print("  every metric is converged.", markup=False)
    return found


def converge_command(
    cfg: ExperimentConfig,
    path: Path,
    *,
    levels: int | None,
    ratio: float | None,
    workers: int | None,
    overwrite: bool,
    resume: bool,
    console: Console,
    err_console: Console,
    print_row: Callable[[object], None],
    header: str,
    check_resources: bool = True,
) -> None:
    """``ailc run CONFIG --converge``: run the study, print its table and the marked run table.

    Raises ``typer.Exit(1)`` when a level did not complete; a ``KeyboardInterrupt``
    propagates (exit 130) after a hint on how to resume.
    """
    levels = 3 if levels is None else levels
    ratio = 2.0 if ratio is None else ratio
    workers = min(levels, default_workers()) if workers is None else workers
    lv = study_levels(cfg, path, levels, ratio)  # refuses bad --levels/--ratio before anything runs
    steps = ", ".join(f"{level.dt:g}" for level in lv)
    runs = 1 + sum(ratio**k for k in range(1, levels))
    mode = f"{workers} worker processes" if workers > 1 else "one after the other"
    console.print(
        f"[bold]{cfg.name}[/]: convergence study, {cfg.simulation.iterations} iterations of "
        f"T = {cfg.simulation.T:g} s at dt = {steps} s (ratio {ratio:g}; about {runs:g} times one run), "
        f"levels {mode} -> {path} (level files in {levels_dir(path)}/)"
    )
    cost = study_cost([level.cfg for level in lv], workers)
    console.print(f"  estimate: {cost.describe()}", markup=False, soft_wrap=True)

    current = {"level": None}

    def on_iteration(level, it) -> None:
        if current["level"] != level.index:
            current["level"] = level.index
            console.print(f"[bold]level {level.index}[/] dt = {level.dt:g} s")
            console.print(header, markup=False)
        print_row(it)

    def on_level(level, status) -> None:
        word = {"reused": "finished earlier, reused"}.get(status, status)
        console.print(f"level {level.index} (dt = {level.dt:g} s): {word}")

    try:
        study = run_study(
            cfg,
            path,
            levels=levels,
            ratio=ratio,
            workers=workers,
            overwrite=overwrite,
            resume=resume,
            on_iteration=on_iteration if workers <= 1 else None,
            on_level=on_level,
            check_resources=check_resources,
        )
    except KeyboardInterrupt:
        err_console.print(
            f"[yellow]study interrupted[/]: finished levels and iterations are kept in "
            f"{levels_dir(path)}/. Continue with the same command plus --resume.",
            soft_wrap=True,
        )
        raise
    conv = load_convergence(path)
    if conv is None:  # run_study writes the study into the file it returns from
        raise RuntimeError(f"'{path}' holds no convergence study after the study ran")
    # a console at least 110 columns wide: the table's cells are never cut (long lines rather than lost digits)
    Console(highlight=False, width=max(console.width, 110)).print(study_table(conv))
    print_marked_table(console, path)
    console.print(
        f"study: {'complete' if study.complete else 'incomplete'} in {study.wall_time:.1f} s "
        f"(levels {', '.join(study.info.level_status)}); results: {path}"
    )
    if not study.complete:
        raise typer.Exit(code=1)


def check_converge_options(
    converge: bool, check_step: bool, levels: int | None, ratio: float | None, workers: int | None
) -> None:
    """Refuse option combinations ``ailc run`` cannot honour (exit code 2)."""
    if not converge:
        given = [
            name for name, v in (("--levels", levels), ("--ratio", ratio), ("--workers", workers)) if v is not None
        ]
        if given:
            raise AilcUserError(
                f"{', '.join(given)} only apply to a convergence study. Fix: add --converge, or drop them."
            )
        return
    if check_step:
        raise AilcUserError(
            "--check-step and --converge: the study already compares every step with the next "
            "(--check-step is the quick two-level check). Fix: pass one of them."
        )
    if workers is not None and workers < 1:
        raise AilcUserError(f"--workers {workers}: need at least 1. Fix: e.g. --workers 2.")
