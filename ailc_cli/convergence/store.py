"""The ``/convergence`` group of a results file: write it, read it back.

Layout (README "Results file")::

    /convergence            attributes: levels L, ratio, tolerance, dt (L,) steps coarsest first,
                            level_status (L,), level_iterations (L,), level_config_sha256 (L,),
                            study_status (complete | incomplete), verdict_names, round_off,
                            safety_factor, order_range, wall_time (L,) seconds per level
    /convergence/<metric>/values    (L, J, n) or (L, J)   the metric at each level
    /convergence/<metric>/{e21, e32, R, p, f_ext, gci}   (J, n) or (J,), of the three finest levels
    /convergence/<metric>/verdict   (J, n) or (J,) int8 index into verdict_names
    /convergence/<metric>/orders    (L - 2, J, n) or (L - 2, J): p of each consecutive triple

A group is written under a temporary name and then moved into place, so a
file never holds half a ``/convergence``.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import h5py
import numpy as np

from ..errors import ResultsFileError
from ..storage.reader import open_results
from .richardson import ORDER_RANGE, ROUND_OFF, SAFETY_FACTOR, VERDICTS, Analysis

GROUP = "convergence"
QUANTITIES = ("e21", "e32", "R", "p", "f_ext", "gci")


@dataclass
class StudyInfo:
    """What a study was: its levels and how each ended (attributes of ``/convergence``)."""

    ratio: float
    tolerance: float
    dt: list[float]
    level_status: list[str]
    level_iterations: list[int]
    level_config_sha256: list[str]
    wall_time: list[float] = field(default_factory=list)

    @property
    def levels(self) -> int:
        return len(self.dt)

    @property
    def complete(self) -> bool:
        return all(s == "complete" for s in self.level_status)


@dataclass
class MetricStudy:
    """One metric's study as stored: arrays of the file, verdicts as strings."""

    values: np.ndarray
    e21: np.ndarray
    e32: np.ndarray
    R: np.ndarray
    p: np.ndarray
    f_ext: np.ndarray
    gci: np.ndarray
    verdict: np.ndarray
    orders: np.ndarray

    @property
    def finest(self) -> np.ndarray:
        """The finest level's values, (J, n) or (J,)."""
        return self.values[-1]


@dataclass
class ConvergenceData:
    """``/convergence`` read back (see the module docstring)."""

    info: StudyInfo
    metrics: dict[str, MetricStudy]

    def not_converged(self) -> dict[str, dict[str, int]]:
        """Per metric whose verdict is not ``converged`` somewhere: how many entries have each verdict."""
        out: dict[str, dict[str, int]] = {}
        for name, m in self.metrics.items():
            names, counts = np.unique(m.verdict.astype(str), return_counts=True)
            tally = {str(k): int(c) for k, c in zip(names, counts, strict=True)}
            if set(tally) - {"converged"}:
                out[name] = tally
        return out


def write_convergence(f: h5py.File, info: StudyInfo, analyses: dict[str, Analysis]) -> None:
    """Write (or replace) ``/convergence`` in an open, writable file."""
    tmp = GROUP + ".partial"
    if tmp in f:
        del f[tmp]
    g = f.create_group(tmp)
    g.attrs.update(
        {
            "levels": info.levels,
            "ratio": float(info.ratio),
            "tolerance": float(info.tolerance),
            "dt": np.asarray(info.dt, dtype=float),
            "level_status": list(info.level_status),
            "level_iterations": np.asarray(info.level_iterations, dtype=np.int64),
            "level_config_sha256": list(info.level_config_sha256),
            "wall_time": np.asarray(info.wall_time or [np.nan] * info.levels, dtype=float),
            "study_status": "complete" if info.complete else "incomplete",
            "verdict_names": list(VERDICTS),
            "round_off": ROUND_OFF,
            "safety_factor": SAFETY_FACTOR,
            "order_range": np.asarray(ORDER_RANGE, dtype=float),
        }
    )
    for name, a in analyses.items():
        m = g.create_group(name)
        m.create_dataset("values", data=a.values)
        for q in QUANTITIES:
            m.create_dataset(q, data=getattr(a.finest, q))
        d = m.create_dataset("verdict", data=a.finest.verdict.astype(np.int8))
        d.attrs["names"] = list(VERDICTS)
        m.create_dataset("orders", data=a.orders)
    if GROUP in f:
        del f[GROUP]
    f.move(tmp, GROUP)
    f.flush()


def _text(v: Any) -> str:
    return v.decode() if isinstance(v, bytes) else str(v)


def read_convergence(f: h5py.File) -> ConvergenceData | None:
    """``/convergence`` of an open file, or ``None`` when it has none."""
    if GROUP not in f:
        return None
    g = f[GROUP]
    a = g.attrs
    info = StudyInfo(
        ratio=float(a["ratio"]),
        tolerance=float(a["tolerance"]),
        dt=[float(x) for x in a["dt"]],
        level_status=[_text(s) for s in a["level_status"]],
        level_iterations=[int(x) for x in a["level_iterations"]],
        level_config_sha256=[_text(s) for s in a["level_config_sha256"]],
        wall_time=[float(x) for x in a.get("wall_time", [])],
    )
    names = np.asarray([_text(s) for s in a["verdict_names"]], dtype=object)
    metrics = {}
    for name, m in g.items():
        metrics[name] = MetricStudy(
            values=m["values"][...],
            **{q: m[q][...] for q in QUANTITIES},
            verdict=names[m["verdict"][...].astype(int)],
            orders=m["orders"][...],
        )
    return ConvergenceData(info, metrics)


def load_convergence(path: str | Path) -> ConvergenceData | None:
    """Read ``/convergence`` of a results file (``None`` if it has none); checks the file first.

    Raises
    ------
    ResultsFileError
        A missing, foreign or corrupted file (as :func:`~ailc_cli.storage.reader.open_results`).
    """
    with open_results(path) as f:
        try:
            return read_convergence(f)
        except (KeyError, OSError, TypeError, ValueError) as exc:
            raise ResultsFileError(
                f"Cannot read results file '{path}': its /convergence group is damaged ({exc}). "
                "Fix: re-run the study with ailc run CONFIG --converge --overwrite."
            ) from None
