"""A results file's gist as plain JSON-ready data (``ailc run --json``).

Read from the file, not from the run's memory, so that a resumed run lists
every iteration of the file and a diverged or interrupted run says exactly
what the file holds. NaN and infinities become ``null`` (JSON has neither).
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from ..config.loader import config_hash
from ..metrics import METRIC_UNITS
from .provenance import ailc_version, git_commit
from .reader import open_run

if TYPE_CHECKING:
    from ..config.schema import ExperimentConfig

#: Version of the summary's layout; a key is only ever added.
SUMMARY_VERSION = 1


def _plain(value: Any) -> Any:
    """Numbers, strings, lists; NaN/inf as ``None``."""
    if isinstance(value, np.ndarray):
        return [_plain(v) for v in value.tolist()] if value.ndim else _plain(value.item())
    if isinstance(value, (list, tuple)):
        return [_plain(v) for v in value]
    if isinstance(value, np.generic):
        value = value.item()
    if isinstance(value, float) and not math.isfinite(value):
        return None
    if isinstance(value, (bool, int, float, str)) or value is None:
        return value
    return str(value)


def results_summary(path: str | Path) -> dict[str, Any]:
    """The status, provenance and per-iteration metrics of a results file.

    Returns
    -------
    dict
        ``summary_version``, ``status``, ``message``, ``path`` (absolute), ``name``,
        ``config_sha256``, ``git_commit``, ``ailc_version``,
        ``iterations_completed``, ``iterations_planned``, ``diverged``
        (``None`` or ``{"iteration", "diverged_at", "time"}``, 1-based iteration, s; ``time`` is
        ``diverged_at``, kept from the first version),
        ``metric_units``, ``iterations``: a list with, per finished
        iteration, ``{"iteration": K, "metrics": {name: value or per-joint list}}``
        (every metric the file holds, ``wall_time`` included), and
        ``step_check`` (``None`` or its tolerance and relative changes).

    Raises
    ------
    ailc_cli.errors.ResultsFileError
        The file is missing or not an ailc results file.
    """
    data = open_run(path)  # the metrics and attributes only: no signal is read (issue 20)
    a = data.attrs
    J = data.iterations
    diverged = None
    if data.status == "diverged":
        at = _plain(a.get("diverged_time"))
        # diverged_at as in the exports; time kept (the summary's keys are only ever added)
        diverged = {"iteration": _plain(a.get("diverged_iteration")), "diverged_at": at, "time": at}
    step = None
    if data.step_check is not None:
        step = {
            "tolerance": _plain(data.step_check["attrs"].get("tolerance")),
            "relative_change": {k: _plain(v) for k, v in data.step_check["relative_change"].items()},
            "flagged": sorted(k for k, v in data.step_check["flagged"].items() if v),
        }
    return {
        "summary_version": SUMMARY_VERSION,
        "status": data.status,
        "message": str(a.get("message", "")),
        "path": str(Path(path).resolve()),
        "name": str(a.get("name", "")),
        "config_sha256": str(a.get("config_sha256", "")),
        "git_commit": str(a.get("git_commit", "")),
        "ailc_version": str(a.get("ailc_version", "")),
        "iterations_completed": J,
        "iterations_planned": _plain(a.get("iterations_planned")),
        "diverged": diverged,
        "metric_units": {k: METRIC_UNITS.get(k, "") for k in data.metrics},
        "iterations": [
            {"iteration": j + 1, "metrics": {k: _plain(v[j]) for k, v in data.metrics.items()}} for j in range(J)
        ],
        "step_check": step,
    }


def unwritten_summary(cfg: ExperimentConfig, path: str | Path, status: str, message: str) -> dict[str, Any]:
    """The summary of a run that ended before it committed anything to ``path`` (the keys of :func:`results_summary`).

    ``ailc run --overwrite`` interrupted before its first iteration was
    committed leaves the previous file at ``path`` untouched: its summary
    would be another run's, so this one is made from the config instead.
    """
    return {
        "summary_version": SUMMARY_VERSION,
        "status": status,
        "message": message,
        "path": str(Path(path).resolve()),
        "name": cfg.name,
        "config_sha256": config_hash(cfg),
        "git_commit": git_commit(),
        "ailc_version": ailc_version(),
        "iterations_completed": 0,
        "iterations_planned": cfg.simulation.iterations,
        "diverged": None,
        "metric_units": {},
        "iterations": [],
        "step_check": None,
    }
