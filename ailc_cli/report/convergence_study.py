"""What ``ailc report`` shows of a run's step-convergence study: marks, footer rows, notes and GCI bands.

Pure functions of a results file (through :class:`~ailc_cli.report.context.RunView`);
the report's tables and figures call them, and nothing is recomputed. The
study itself is :mod:`ailc_cli.convergence`'s: this reads its ``/convergence``
group (:mod:`ailc_cli.convergence.store`) and its marks (:mod:`ailc_cli.convergence.trust`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path
from typing import Any

import numpy as np

from ..convergence.store import ConvergenceData, load_convergence
from ..convergence.trust import Mark, final_row, marks
from ..errors import ResultsFileError

#: Footer rows of the metrics table: label and the field of :func:`~ailc_cli.convergence.trust.final_row`.
FOOTER = (
    ("finest level", "finest"),
    ("extrapolated", "f_ext"),
    ("GCI", "gci"),
    ("order p", "p"),
    ("verdict", "verdict"),
)


@lru_cache(maxsize=16)
def _load(path: str, mtime: float) -> ConvergenceData | None:
    try:
        return load_convergence(path)
    except ResultsFileError:
        return None


def study_of(view: Any) -> ConvergenceData | None:
    """The ``/convergence`` of the view's file, or ``None``."""
    path = Path(view.data.path)
    try:
        mtime = path.stat().st_mtime
    except OSError:
        return None
    return _load(str(path), mtime)


def untrusted(view: Any) -> dict[str, Mark]:
    """Metrics the file's study (else its step check) does not call converged."""
    return marks(study_of(view), view.data.step_check)


def _fmt(value: Any, field: str) -> str:
    if field == "verdict":
        return str(value)
    v = float(value)
    if not math.isfinite(v):
        return "–"
    return f"{v:.2%}" if field == "gci" else (f"{v:.2f}" if field == "p" else f"{v:.2e}")


def footer_rows(view: Any, columns: list[tuple[str, int | None]]) -> list[list[str]]:
    """Rows under the per-iteration table: the study at the last iteration every level finished.

    ``columns`` names the table's metric columns as (metric, joint or None).
    """
    conv = study_of(view)
    if conv is None:
        return []
    rows = []
    finals = [final_row(conv, name, joint) for name, joint in columns]
    it = max((r["iteration"] for r in finals if r), default=None)
    if it is None:
        return []
    for label, field in FOOTER:
        cells = [f"{label} (iter {it})" if field == "finest" else label]
        for r in finals:
            if r is None:
                cells.append("")
            elif field == "gci" and r["verdict"] == "converged" and not math.isfinite(r["gci"]):
                cells.append("round-off")
            else:
                cells.append(_fmt(r[field], field))
        rows.append(cells)
    return rows


def notes(view: Any) -> list[str]:
    """Sentences under the metrics table explaining the study's rows and marks (empty without a study)."""
    conv = study_of(view)
    if conv is None:
        return []
    info = conv.info
    steps = ", ".join(f"{dt:g}" for dt in info.dt)
    text = [
        f"Convergence study at dt = {steps} s (ratio {info.ratio:g}); the rows above are the finest level. "
        "Under the table, per column: the extrapolated (Richardson) value, Roache's GCI of the finest level "
        "(the 95 % band is the finest value ± GCI), the observed order and the verdict."
    ]
    bad = conv.not_converged()
    if bad:
        text.append(
            "† not converged somewhere (GCI above the tolerance "
            f"{info.tolerance:g}, or oscillatory, "
            "divergent, not asymptotic): "
            + "; ".join(f"{k}: {m.reason}" for k, m in untrusted(view).items())
            + ". Report the extrapolated value with its band where the verdict is asymptotic; "
            "do not report a value at all where it is oscillatory, divergent or not asymptotic."
        )
    if not info.complete:
        text.append(
            "The study is incomplete: "
            + ", ".join(f"level {k} {s}" for k, s in enumerate(info.level_status) if s != "complete")
            + "."
        )
    return text


@dataclass
class Band:
    """What a figure draws of one metric and joint: the extrapolated value and its GCI band.

    Arrays over iterations (1-based ``j``); ``usable`` marks iterations whose
    verdict is ``converged`` or ``asymptotic`` (the others get no band).
    """

    j: np.ndarray
    finest: np.ndarray
    f_ext: np.ndarray
    low: np.ndarray
    high: np.ndarray
    usable: np.ndarray


def band(view: Any, metric: str, joint: int | None) -> Band | None:
    """The band of ``metric`` (joint 0-based, or None) over the view's iterations, or ``None`` without a study."""
    conv = study_of(view)
    if conv is None or metric not in conv.metrics:
        return None
    m = conv.metrics[metric]
    J = min(view.J, m.finest.shape[0])

    def col(a: np.ndarray) -> np.ndarray:
        a = np.asarray(a)[:J]
        return a[:, joint] if (joint is not None and a.ndim == 2) else a

    finest, f_ext, gci, verdict = col(m.finest), col(m.f_ext), col(m.gci), col(m.verdict)
    half = np.where(np.isfinite(gci), gci, 0.0) * np.abs(finest)
    usable = np.isin(verdict.astype(str), ("converged", "asymptotic")) & np.isfinite(f_ext)
    return Band(np.arange(1, J + 1), finest, f_ext, finest - half, finest + half, usable)
