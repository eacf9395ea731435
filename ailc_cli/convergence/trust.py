"""What the tables mark: the metrics a file's convergence study or step check does not call converged.

Plain functions of a results file's data, shared by ``ailc run``'s table
and ``ailc report``'s (README "Trusting the numbers").
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from .store import ConvergenceData


@dataclass(frozen=True)
class Mark:
    """Why a metric is not to be trusted at the stored step.

    ``source`` is ``convergence`` or ``step_check``; ``reason`` one short
    sentence (the verdict counts, or the relative change at dt/2).
    """

    metric: str
    source: str
    reason: str


def _tally(counts: dict[str, int]) -> str:
    total = sum(counts.values())
    bad = ", ".join(f"{k} {v}" for k, v in sorted(counts.items(), key=lambda kv: -kv[1]) if k != "converged")
    return f"{bad} of {total} entries (iterations x joints)"


def marks(convergence: ConvergenceData | None, step_check: dict[str, Any] | None) -> dict[str, Mark]:
    """Per metric not ``converged`` somewhere in the study, or flagged by the step check.

    The study, when there is one, decides; otherwise the step check (it is
    the quicker, two-level test: a change above the tolerance when the step is halved).
    """
    out: dict[str, Mark] = {}
    if convergence is not None:
        for name, counts in convergence.not_converged().items():
            out[name] = Mark(name, "convergence", _tally(counts))
        return out
    if step_check:
        tol = float(step_check.get("attrs", {}).get("tolerance", np.nan))
        for name, flagged in step_check.get("flagged", {}).items():
            if flagged:
                change = step_check.get("relative_change", {}).get(name, np.nan)
                out[name] = Mark(name, "step_check", f"moved {change:.2g} (tolerance {tol:.2g}) at dt/2")
    return out


def final_row(convergence: ConvergenceData, name: str, joint: int | None) -> dict[str, Any] | None:
    """The study of ``name`` at the last iteration every level finished (``joint`` 0-based, or ``None``).

    Returns ``None`` when the study has no such metric or no iteration all levels finished.
    """
    m = convergence.metrics.get(name)
    if m is None:
        return None
    finite = np.all(np.isfinite(m.values.reshape(m.values.shape[0], m.values.shape[1], -1)), axis=(0, 2))
    rows = np.flatnonzero(finite)
    if not rows.size:
        return None
    j = int(rows[-1])

    def pick(a: np.ndarray) -> Any:
        a = a[j]
        return a[joint] if (joint is not None and np.ndim(a)) else (a if np.ndim(a) == 0 else a[0])

    return {
        "iteration": j + 1,
        "finest": float(pick(m.finest)),
        "p": float(pick(m.p)),
        "f_ext": float(pick(m.f_ext)),
        "gci": float(pick(m.gci)),
        "verdict": str(pick(m.verdict)),
        "orders": [float(pick(o)) for o in m.orders],
    }
