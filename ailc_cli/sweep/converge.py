"""``ailc sweep --converge``: the setting of the points' convergence studies, and the summary's study columns.

The sweep keeps its design (one results file per point, named by the point's
config hash, written by the worker that ran it). With ``--converge`` that
file is the point's study file (:func:`~ailc_cli.convergence.study.run_study`),
whose level files live in ``points/<id>.levels/``; a worker runs it with
:func:`~ailc_cli.sweep.tasks.execute_study_point`. The setting is recorded in
the manifest's ``definition.converge`` (``{levels, ratio}``), so that
``--resume DIR`` continues the same studies, and a directory is never mixed:
its points are all studies with one setting, or all plain runs.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

from ..convergence.levels import MAX_LEVELS
from ..convergence.store import load_convergence
from ..convergence.trust import final_row
from ..errors import AilcUserError, ResultsFileError
from ..metrics import METRICS


def converge_setting(converge: bool, levels: int | None, ratio: float | None) -> dict[str, Any] | None:
    """The manifest's record of ``--converge [--levels L] [--ratio r]`` (``None`` without ``--converge``)."""
    if not converge:
        if levels is not None or ratio is not None:
            raise AilcUserError(
                "--levels and --ratio only apply to a convergence study. Fix: add --converge, or drop them."
            )
        return None
    levels = 3 if levels is None else int(levels)
    ratio = 2.0 if ratio is None else float(ratio)
    if levels < 3 or levels > MAX_LEVELS:
        raise AilcUserError(
            f"--levels {levels}: a convergence study needs 3 to {MAX_LEVELS} levels. Fix: e.g. --levels 3."
        )
    if not (math.isfinite(ratio) and ratio > 1):
        raise AilcUserError(f"--ratio {ratio}: must exceed 1. Fix: e.g. --ratio 2.")
    return {"levels": levels, "ratio": ratio}


def settle_converge(manifest: Any, existing: Any, converge: dict[str, Any] | None, resuming: bool) -> None:
    """Record the study setting in ``manifest.definition`` or check it against the directory's.

    Resuming keeps the recorded setting. A new command must agree with a
    directory that already holds points of another setting.
    """
    recorded = (existing.definition.get("converge") if existing is not None else None) or None
    if resuming:
        manifest.definition["converge"] = recorded
        return
    has_points = existing is not None and (bool(existing.points) or getattr(existing, "stream", None) is not None)
    if has_points and recorded != converge:

        def say(c):
            return "plain runs" if not c else f"convergence studies ({c['levels']} levels, ratio {c['ratio']:g})"

        raise AilcUserError(
            f"This sweep directory holds {say(recorded)}, and the command asks for {say(converge)}; "
            "one directory never mixes them. Fix: write to another directory with -o, or repeat "
            "the directory's setting."
        )
    manifest.definition["converge"] = converge


def study_columns(path: Path) -> dict[str, Any]:
    """Summary columns of a point's study: per metric (and joint) the extrapolated value, GCI and verdict.

    At the last iteration every level finished; ``<metric>_ext_j1``, ``<metric>_gci_j1``,
    ``<metric>_verdict_j1`` (``<metric>_ext`` ... for a metric with one value per
    iteration). Empty for a file without a study.
    """
    try:
        conv = load_convergence(path)
    except ResultsFileError:
        return {}
    if conv is None:
        return {}
    out: dict[str, Any] = {}
    names = [k for k in METRICS if k in conv.metrics] + [k for k in conv.metrics if k not in METRICS]
    for name in names:
        m = conv.metrics[name]
        joints = [None] if m.finest.ndim == 1 else list(range(m.finest.shape[1]))
        for joint in joints:
            row = final_row(conv, name, joint)
            tail = "" if joint is None else f"_j{joint + 1}"
            out[f"{name}_ext{tail}"] = float(row["f_ext"]) if row else float("nan")
            out[f"{name}_gci{tail}"] = float(row["gci"]) if row else float("nan")
            out[f"{name}_verdict{tail}"] = row["verdict"] if row else "missing"
    return out
