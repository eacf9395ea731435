"""What a worker does with one point, and the small record it sends back.

Two routes, one per kind of executor:

- :func:`execute_point` (local pool, or in process): the worker runs the point
  and writes its own results file with
  :func:`~ailc_cli.experiment.run_experiment`, one writer per file.
- :func:`execute_point_detached` (Dask): the worker runs the point into a
  results file in its own temporary folder and returns that file's bytes
  (compressed HDF5: exactly what the coordinator stores, never the
  in-memory iterations); the coordinator writes them with
  :func:`store_detached`, so no two processes write one file and workers
  need no shared disk.

With ``store: metrics`` (:attr:`PointTask.store`) either route runs the
point in memory and writes no results file: the worker returns the
per-iteration metrics in :attr:`PointResult.metrics` (the coordinator
keeps them in the sweep's state), so such a point costs its simulation and
a few milliseconds (issue 22, "Small points are cheap"), and an unfinished
one reruns from its first iteration.

A point of a ``--converge`` sweep is its convergence study instead
(:func:`execute_study_point`, local pool only): its levels run one after
the other in the worker, which writes the study's files.

A point whose file holds finished iterations of its config (a sweep that
was interrupted or killed) is continued from them (``resume``): the file
keeps those iterations and the run goes on bit-identically to an unbroken
one. When the file cannot be continued (it lacks the last iteration's
profiles, say) the point is run again from the start and the result says
so. An exception inside a point becomes a ``failed`` result, never a
lost sweep.
"""

from __future__ import annotations

import os
import socket
import tempfile
import time
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

from ..config.diagnostics import Checked, already_checked
from ..config.loader import config_hash, load_config
from ..config.plugins import provide
from ..config.schema import ExperimentConfig
from ..convergence.levels import study_levels
from ..convergence.study import level_state, run_study
from ..durable import atomic_write_bytes
from ..errors import AilcUserError
from ..metrics import METRICS
from ..storage.reader import load_results
from .summary_columns import final_values, headline_first_below, headline_of
from .summary_table import PointFile, read_point_file


@dataclass
class PointTask:
    """A point as shipped to a worker: plain data only.

    Attributes
    ----------
    id, sha256 : str
        Point id (hash prefix) and full config hash.
    config : dict
        The resolved config as JSON-compatible data.
    path : str
        Absolute path of the point's results file (on the coordinator).
    threshold : float or None
        Of ``first_iter_<headline>_below`` (the headline of the point's
        controller kind); ``None``: that headline's default.
    resume : bool
        The file at ``path`` holds finished iterations of this config: continue it.
    data : bytes or None
        Dask route with ``resume``: the unfinished file's bytes (the worker
        cannot read the coordinator's disk).
    converge : dict, optional
        ``{levels, ratio}`` of ``--converge``: the point is a convergence study
        (:func:`execute_study_point`).
    plugin_files : dict of str to bytes, optional
        Dask route: the bytes of the config's plugin files by the
        coordinator's path (a cluster worker may not have them; issue 21).
    store : str
        ``full`` (default): the point's results file at ``path``; ``metrics``:
        run in memory, write no file, return the metrics
        (:attr:`PointResult.metrics`; ``resume`` and ``data`` are ignored).
    checked : Checked, optional
        The coordinator's check of the config (its values and their
        diagnosis, :func:`~ailc_cli.sweep.plan.checked_of`): a worker of the
        same code runs the point inside
        :func:`~ailc_cli.config.diagnostics.already_checked`, so the run does
        not diagnose the config again; a worker of other code ignores it
        (issue 22).
    cfg : ExperimentConfig, optional
        In the coordinator's own process only (never shipped: pickling drops
        it): the validated config whose hash is ``sha256``, used instead of
        rebuilding it from ``config`` (:func:`task_config` still hashes it).
    """

    id: str
    sha256: str
    config: dict[str, Any]
    path: str
    threshold: float | None
    resume: bool = False
    data: bytes | None = None
    converge: dict[str, Any] | None = None
    plugin_files: dict[str, bytes] | None = None
    store: str = "full"
    checked: Checked | None = None
    cfg: ExperimentConfig | None = field(default=None, repr=False, compare=False)

    def __getstate__(self) -> dict[str, Any]:
        """What a pool or a cluster gets: every field but :attr:`cfg` (a worker rebuilds it and checks its hash)."""
        return {**self.__dict__, "cfg": None}


#: ``PointResult.metrics``: metric name -> one value per iteration (a list of per-joint values for a per-joint
#: metric), plain lists so that the coordinator can store them as they are.
StoredMetrics = dict[str, list[Any]]


@dataclass
class PointResult:
    """What the coordinator learns about a finished point.

    ``resumed_from`` is the first iteration this run computed when it
    continued a file (0 for a run from the start; one past the last
    iteration when an earlier attempt had finished the file, so that this
    run computed nothing). ``first_below`` is of
    ``headline``, the headline metric of the point's controller kind.
    ``metrics`` is set by a point of ``store: metrics`` only (it has no
    file): every metric of :data:`~ailc_cli.metrics.METRICS` the run has,
    one value per finished iteration (a list per joint for a per-joint
    metric), the numbers its file would have held.
    """

    id: str
    status: str
    message: str = ""
    iterations_completed: int = 0
    final: dict[str, float] = field(default_factory=dict)
    first_below: int = -1
    wall_time: float = 0.0
    worker: str = ""
    resumed_from: int = 0
    headline: str = ""
    metrics: StoredMetrics | None = None

    @property
    def ok(self) -> bool:
        return self.status == "complete"


def _worker_name() -> str:
    return f"{socket.gethostname()}:{os.getpid()}"


def task_config(task: PointTask) -> ExperimentConfig:
    """Rebuild the task's config and check it hashes as the coordinator's did.

    In the coordinator's own process (:attr:`PointTask.cfg`, a
    :class:`~ailc_cli.sweep.executors.serial.SerialExecutor`) the config it
    validated is taken as it is (the same code made it), and hashed again:
    a table or URDF file edited since the point was planned changes its
    hash, and the point is refused as before (issue 22).

    Raises
    ------
    RuntimeError
        When the worker's ailc resolves the config differently (another
        version on a cluster worker, say).
    """
    cfg = task.cfg if task.cfg is not None else load_config(data=task.config, check=False)
    got = config_hash(cfg)
    if got != task.sha256:
        raise RuntimeError(
            f"the worker's ailc resolves this point to config hash {got[:16]}, not {task.id}; "
            "install the same ailc version on the coordinator and every worker"
        )
    return cfg


def _checked(task: PointTask) -> Checked | None:
    """The coordinator's check of the task's config, with the hash :func:`task_config` has just verified."""
    return replace(task.checked, sha256=task.sha256) if task.checked is not None else None


def _failed(task: PointTask, exc: BaseException, start: float) -> PointResult:
    return PointResult(
        task.id, "failed", f"{type(exc).__name__}: {exc}", wall_time=time.perf_counter() - start, worker=_worker_name()
    )


def _run_file(task: PointTask, path: Path, start: float) -> PointResult:
    """Run (or continue) the point into ``path`` and summarise the file it leaves."""
    # deferred: the experiment loads numba and the engine, which only a worker running a point needs
    # (not ailc --version, ailc report DIR or a dry run, which import the sweep)
    from ..experiment import run_experiment

    cfg = task_config(task)
    resumed_from, note = 0, ""
    if task.resume:
        found = read_point_file(path, task.sha256)
        before = found.iterations_completed
        if found.finished:
            # an earlier attempt finished the point and its worker was lost before it answered (a killed Dask
            # worker): the file holds it all, so nothing is recomputed (resumed_from: past the last iteration)
            return _finished_result(task, found, cfg.controller.kind, start)
        try:
            with already_checked(_checked(task)):
                summary = run_experiment(cfg, path, resume=True)
            resumed_from = before + 1
        except AilcUserError as exc:  # the file cannot be continued: run the point again from the start
            note = f"rerun from the start: {exc}"
            with already_checked(_checked(task)):
                summary = run_experiment(cfg, path, overwrite=True)
    else:
        with already_checked(_checked(task)):  # the coordinator's diagnosis, if made by this code (issue 22)
            summary = run_experiment(cfg, path, overwrite=path.exists())
    metrics = {k: v for k, v in summary.metrics.items() if k in METRICS}
    its = summary.iterations_completed
    if resumed_from:  # every iteration in the file, also those of an earlier session (the summary has the new ones)
        pf = read_point_file(path, task.sha256)
        if pf.usable:
            metrics, its = pf.metrics, pf.iterations_completed
    message = summary.message if not note else (f"{summary.message}; {note}" if summary.message else note)
    headline = headline_of(cfg.controller.kind)
    return PointResult(
        task.id,
        summary.status,
        message,
        its,
        final_values(metrics) if its else {},
        headline_first_below(metrics, headline, task.threshold),
        time.perf_counter() - start,
        _worker_name(),
        resumed_from,
        headline,
    )


def stored_metrics(metrics: dict[str, Any]) -> StoredMetrics:
    """The metrics of :data:`~ailc_cli.metrics.METRICS` as plain lists (what a results file keeps of them)."""
    known = set(METRICS)  # once: each membership test of the registry's table refreshes it
    return {k: np.asarray(v, dtype=float).tolist() for k, v in metrics.items() if k in known}


def _run_metrics(task: PointTask, start: float) -> PointResult:
    """Run the point in memory (``store: metrics``): no file; the result carries the per-iteration metrics.

    Always from the first iteration: there is no file to continue.
    """
    # deferred: the experiment loads numba and the engine, which only a worker running a point needs
    from ..experiment import run_experiment

    cfg = task_config(task)
    with already_checked(_checked(task)):  # the coordinator's diagnosis, if made by this code (issue 22)
        summary = run_experiment(cfg, None)
    known = set(METRICS)
    metrics = {k: v for k, v in summary.metrics.items() if k in known}
    its = summary.iterations_completed
    headline = headline_of(cfg.controller.kind)
    return PointResult(
        task.id,
        summary.status,
        summary.message,
        its,
        final_values(metrics) if its else {},
        headline_first_below(metrics, headline, task.threshold),
        time.perf_counter() - start,
        _worker_name(),
        0,
        headline,
        stored_metrics(metrics),
    )


def _finished_result(task: PointTask, pf: PointFile, kind: str, start: float) -> PointResult:
    """The result of a point whose file an earlier attempt finished: read from the file, nothing run."""
    headline = headline_of(kind)
    its = pf.iterations_completed
    return PointResult(
        task.id,
        pf.status,
        pf.message,
        its,
        final_values(pf.metrics) if its else {},
        headline_first_below(pf.metrics, headline, task.threshold),
        time.perf_counter() - start,
        _worker_name(),
        its + 1,
        headline,
    )


def execute_point(task: PointTask) -> PointResult:
    """Run a point and write its results file (local pool route).

    A ``KeyboardInterrupt`` propagates after the file was marked
    ``interrupted``; any other exception becomes a ``failed`` result.
    """
    if task.converge:
        return execute_study_point(task)
    start = time.perf_counter()
    try:
        if task.store == "metrics":
            return _run_metrics(task, start)
        return _run_file(task, Path(task.path), start)
    except Exception as exc:  # a point that raises must not stop the sweep
        return _failed(task, exc, start)


def execute_study_point(task: PointTask) -> PointResult:
    """Run one point's convergence study (``--converge``, local pool route): its levels one after the other here."""
    start = time.perf_counter()
    setting = task.converge or {}
    try:
        cfg = task_config(task)
        out = Path(task.path)
        lv = study_levels(cfg, out, setting["levels"], setting["ratio"])
        out.unlink(missing_ok=True)  # only a finished study makes it, and finished points are not rerun
        states = [("missing" if s in ("foreign", "corrupt") else s) for s in (level_state(x) for x in lv)]
        study = run_study(cfg, out, levels=len(lv), ratio=setting["ratio"], states=states)
        metrics = {k: v for k, v in load_results(out).metrics.items() if k != "wall_time"}
    except Exception as exc:  # a point that raises must not stop the sweep
        return _failed(task, exc, start)
    msg = "" if study.complete else "convergence study incomplete: levels " + ", ".join(study.info.level_status)
    its = int(next(iter(metrics.values())).shape[0]) if metrics else 0
    headline = headline_of(cfg.controller.kind)
    return PointResult(
        task.id,
        study.status,
        msg,
        its,
        final_values(metrics) if its else {},
        headline_first_below(metrics, headline, task.threshold),
        time.perf_counter() - start,
        _worker_name(),
        headline=headline,
    )


@dataclass
class DetachedPoint:
    """A Dask worker's answer: the result and the bytes of the file to store (``None`` if none was made)."""

    result: PointResult
    data: bytes | None


def execute_point_detached(task: PointTask) -> DetachedPoint:
    """Run a point into a private temporary file and return its bytes (Dask route).

    With ``store: metrics`` the point runs in memory and the answer carries
    its metrics (:attr:`PointResult.metrics`) and no bytes.
    """
    start = time.perf_counter()
    provide(task.plugin_files)  # the plugin files as the coordinator read them, wherever this worker runs
    if task.store == "metrics":
        try:
            return DetachedPoint(_run_metrics(task, start), None)
        except Exception as exc:  # a point that raises must not stop the sweep
            return DetachedPoint(_failed(task, exc, start), None)
    with tempfile.TemporaryDirectory(prefix="ailc-point-") as tmp:
        path = Path(tmp) / f"{task.id}.h5"
        local = PointTask(
            task.id,
            task.sha256,
            task.config,
            str(path),
            task.threshold,
            resume=task.resume and task.data is not None,
            checked=task.checked,
        )
        if local.resume and task.data is not None:  # resume is only asked with the data
            path.write_bytes(task.data)
        try:
            result = _run_file(local, path, start)
        except Exception as exc:  # a point that raises must not stop the sweep
            result = _failed(task, exc, start)
        data = path.read_bytes() if path.exists() else None
    return DetachedPoint(result, data)


def store_detached(task: PointTask, answer: DetachedPoint) -> PointResult:
    """Coordinator side of the Dask route: write the returned file durably, pass the result on."""
    if answer.data is not None:
        atomic_write_bytes(Path(task.path), answer.data)
    return answer.result
