"""Run a step-convergence study: the config at ``dt, dt/r, ..., dt/r^(L-1)``.

Library use::

    from ailc_cli import load_config
    from ailc_cli.convergence import run_study
    cfg = load_config("configs/paper.yaml")
    study = run_study(cfg, "outputs/paper-study.h5", levels=3, ratio=2, workers=2)
    study.analyses["sup_abs_e_settled"].finest.verdict_names()     # (J, n)

Each level is an ordinary run (:func:`~ailc_cli.experiment.run_experiment`)
of the config with ``simulation.dt`` replaced, written to its own results
file in ``<output stem>.levels/``; a level interrupted or killed is resumed
from its last finished iteration (bit-identical), a finished one is reused.
Levels run one after the other in this process, or in a pool of ``workers``
spawned processes (one level each, finest first), like the sweep's local pool.

When every level has finished (complete or diverged), the output file is
made from a copy of the finest level's file: its signals and metrics, the
study's own config in ``/config`` (so ``config_sha256`` is that of the
config the user gave; the root attribute ``dt`` stays the step of the stored
signals), and ``/convergence`` (:mod:`ailc_cli.convergence.store`). It is
written under a temporary name and moved into place, so the output either
does not exist or is whole.
"""

from __future__ import annotations

import concurrent.futures as cf
import multiprocessing as mp
import os
import shutil
import signal
import time
from collections.abc import Callable
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass, field
from pathlib import Path

import h5py
import numpy as np

from ..config.cost import study_cost
from ..config.loader import config_hash, config_to_yaml, load_config
from ..config.schema import ExperimentConfig
from ..durable import atomic_write
from ..errors import AilcUserError, OutputExistsError, ResultsFileError
from ..storage.paths import TEMPORARY_BYTES, check_name_length
from ..storage.reader import open_results
from .levels import Level, levels_dir, study_levels
from .pool import init_worker_signals, pinned_threads, run_interruptible
from .richardson import Analysis, analyse
from .store import StudyInfo, write_convergence

FINISHED = ("complete", "diverged")
INTERRUPT_GRACE_SECONDS = 15.0

LevelCallback = Callable[[Level, str], None]


@dataclass
class StudyResult:
    """What a study produced (the output file holds all of it).

    Attributes
    ----------
    path : Path
        The output file (the finest level's run plus ``/convergence``).
    levels : list of Level
    info : StudyInfo
        Steps, and how each level ended.
    analyses : dict of Analysis
        Per metric: values at each level, order, extrapolated value, GCI, verdicts.
    status : str
        The finest level's status (that of the stored signals).
    message : str
    wall_time : float
        Seconds for the whole study in this call (levels reused from an earlier call cost nothing).
    """

    path: Path
    levels: list[Level]
    info: StudyInfo
    analyses: dict[str, Analysis]
    status: str
    message: str = ""
    wall_time: float = 0.0
    reused: list[int] = field(default_factory=list)

    @property
    def complete(self) -> bool:
        return self.info.complete


# ---------------------------------------------------------------- level files
def _attr(v):
    return v.decode() if isinstance(v, bytes) else v


def level_state(level: Level) -> str:
    """``missing``, ``finished`` (complete or diverged), ``resumable`` (stopped early), ``corrupt`` or ``foreign``."""
    if not level.path.exists():
        return "missing"
    try:
        f = open_results(level.path)
    except ResultsFileError:
        return "corrupt"
    with f:
        if _attr(f.attrs.get("config_sha256", "")) != level.sha256:
            return "foreign"
        status = str(_attr(f.attrs.get("status", "")))
    return "finished" if status in FINISHED else "resumable"


@dataclass
class LevelTask:
    """A level as shipped to a worker process: plain data only."""

    index: int
    config: dict
    sha256: str
    path: str
    resume: bool
    #: check the level's memory and disk before it runs (``run_experiment``'s ``check_resources``)
    check_resources: bool = True


@dataclass
class LevelOutcome:
    """What a worker reports about its level."""

    index: int
    status: str
    message: str
    iterations: int
    wall_time: float


def execute_level(task: LevelTask, on_iteration=None) -> LevelOutcome:
    """Run (or continue) one level and write its results file."""
    # deferred: the experiment loads numba and the engine, which only a process running a level needs
    # (not ailc report, which reads studies, nor ailc --version)
    from ..experiment import run_experiment

    cfg = load_config(data=task.config, check=False)
    if config_hash(cfg) != task.sha256:
        raise RuntimeError(
            f"level {task.index}: the worker resolves the config to another hash; "
            "run the study with the same ailc in every process"
        )
    start = time.perf_counter()
    resume = task.resume
    if resume:
        try:
            summary = run_experiment(
                cfg, task.path, resume=True, on_iteration=on_iteration, check_resources=task.check_resources
            )
        except AilcUserError:  # e.g. the file lacks its last profiles: start the level again
            resume = False
    if not resume:
        summary = run_experiment(
            cfg, task.path, overwrite=True, on_iteration=on_iteration, check_resources=task.check_resources
        )
    return LevelOutcome(
        task.index, summary.status, summary.message, summary.iterations_completed, time.perf_counter() - start
    )


def _pool_execute_level(task: LevelTask) -> LevelOutcome:
    return run_interruptible(execute_level, task)


def _task(level: Level, resume: bool, check_resources: bool = True) -> LevelTask:
    path = str(level.path.resolve())
    return LevelTask(level.index, level.cfg.model_dump(mode="json"), level.sha256, path, resume, check_resources)


def study_resource_problem(levels: list[Level], output: Path, workers: int = 1) -> str | None:
    """Whether a study's levels ask for more memory or disk than the machine has (issue 20), as a run is refused.

    The estimate is :func:`~ailc_cli.config.cost.study_cost`'s: the memory of the levels that run at once (the
    largest level's, or with ``workers`` the sum of that many largest), the disk of every level's file and the
    study's own (a copy of the finest level's); each level's step gives its own memory and file.
    """
    # deferred: the experiment loads numba and the engine; run_study needs them for its levels anyway
    from ..experiment import cost_problem

    cost = study_cost([level.cfg for level in levels], workers)
    fix = "use fewer --levels, a smaller --ratio or fewer --workers, raise simulation.record_dt or shorten simulation.T"
    return cost_problem(cost, output, f"The convergence study ({len(levels)} levels)", "Its results files", fix)


def _execute_in_pool(tasks: list[LevelTask], workers: int, on_level: Callable[[LevelOutcome], None]) -> None:
    """Run ``tasks`` in a pool of spawned processes (finest first: it takes longest)."""
    with pinned_threads():
        pool = cf.ProcessPoolExecutor(
            max_workers=workers, mp_context=mp.get_context("spawn"), initializer=init_worker_signals
        )
        futures = {pool.submit(_pool_execute_level, t): t for t in sorted(tasks, key=lambda t: -t.index)}
        try:
            for fut in cf.as_completed(futures):
                try:
                    outcome = fut.result()
                except BrokenProcessPool:
                    raise RuntimeError(
                        f"the process running level {futures[fut].index} died (killed, or out of "
                        "memory?); finished levels are kept: continue with --resume"
                    ) from None
                on_level(outcome)
        except BaseException as exc:
            if not isinstance(exc, KeyboardInterrupt):
                pool.shutdown(wait=True, cancel_futures=True)
                raise
            # Every worker gets a SIGINT from here at once (the coordinator alone may have been signalled; one
            # that also got the terminal's ignores the second, see .pool), and again every second while
            # levels still run (a first one may have been swallowed); then they have marked their files.
            for fut in futures:
                fut.cancel()  # levels not started yet stay missing
            deadline = time.monotonic() + INTERRUPT_GRACE_SECONDS
            running = {fut for fut in futures if not fut.done()}
            while running and time.monotonic() < deadline:
                for proc in list(getattr(pool, "_processes", {}).values()):  # no public handle on the workers
                    try:
                        os.kill(proc.pid, signal.SIGINT)
                    except (OSError, AttributeError, TypeError):
                        continue
                _, running = cf.wait(list(running), timeout=1.0)
            if running:  # a level that did not stop in time: its file stays 'running' (resume handles it)
                for proc in list(getattr(pool, "_processes", {}).values()):
                    proc.terminate()
            pool.shutdown(wait=True, cancel_futures=True)  # joined here, so nothing is left for exit
            raise
        pool.shutdown(wait=True)


# ---------------------------------------------------------------- the study
def _level_metrics(level: Level) -> tuple[dict[str, np.ndarray], dict]:
    with open_results(level.path) as f:
        metrics = {k: d[...] for k, d in f["metrics"].items() if k != "wall_time"}
        attrs = {k: _attr(v) for k, v in f.attrs.items()}
    return metrics, attrs


def collect(
    levels: list[Level], ratio: float, tolerance: float, iterations: int
) -> tuple[StudyInfo, dict[str, Analysis]]:
    """Read every level's metrics and study them (missing iterations are NaN)."""
    per_level, attrs = zip(*(_level_metrics(lv) for lv in levels), strict=True)
    info = StudyInfo(
        ratio=ratio,
        tolerance=tolerance,
        dt=[lv.dt for lv in levels],
        level_status=[str(a.get("status", "")) for a in attrs],
        level_iterations=[int(a.get("iterations_completed", 0)) for a in attrs],
        level_config_sha256=[lv.sha256 for lv in levels],
        wall_time=[float(a.get("wall_time_total", np.nan)) for a in attrs],
    )
    analyses = {}
    for name in per_level[-1]:
        if not all(name in m for m in per_level):
            continue
        tail = per_level[-1][name].shape[1:]
        values = np.full((len(levels), iterations, *tail), np.nan)
        for k, m in enumerate(per_level):
            arr = m[name]
            if arr.shape[1:] == tail:
                values[k, : arr.shape[0]] = arr[:iterations]
        analyses[name] = analyse(values, ratio, tolerance)
    return info, analyses


def _assemble(
    cfg: ExperimentConfig,
    output: Path,
    levels: list[Level],
    info: StudyInfo,
    analyses: dict[str, Analysis],
    wall: float,
) -> None:
    """The output file, written durably: a copy of the finest level's, with the study's config and ``/convergence``."""

    def write(tmp: Path) -> None:
        shutil.copyfile(levels[-1].path, tmp)
        with h5py.File(tmp, "a") as f:
            del f["config"]
            f.create_dataset("config", data=config_to_yaml(cfg), dtype=h5py.string_dtype())
            f.attrs["config_sha256"] = config_hash(cfg)
            f.attrs["convergence_levels"] = len(levels)
            if not info.complete:
                late = [
                    f"level {k} (dt = {lv.dt:g} s) {s}"
                    for k, (lv, s) in enumerate(zip(levels, info.level_status, strict=True))
                    if s != "complete"
                ]
                msg = str(_attr(f.attrs.get("message", "")))
                f.attrs["message"] = (msg + "; " if msg else "") + "convergence study incomplete: " + ", ".join(late)
            write_convergence(f, info, analyses)
            f["convergence"].attrs["wall_time_study"] = wall

    atomic_write(output, write)


def prepare_outputs(output: Path, levels: list[Level], *, overwrite: bool, resume: bool) -> list[str]:
    """Check the output and the level files against the mode; return each level's state.

    Raises
    ------
    AilcUserError
        An existing study without ``--overwrite`` or ``--resume``; nothing to resume;
        a level file of another config; a complete study asked to resume.
    """
    check_name_length(output, "-o", TEMPORARY_BYTES)  # before any level runs: the study ends as .NAME.<pid>.tmp
    folder = levels_dir(output)
    existing = [lv.path for lv in levels if lv.path.exists()]
    if resume and overwrite:
        raise AilcUserError("--resume continues a study and --overwrite replaces it. Fix: pass one of them.")
    if overwrite:
        output.unlink(missing_ok=True)
        for p in existing:
            p.unlink()
        return ["missing"] * len(levels)
    if not resume:
        if output.exists() or existing:
            what = f"'{output}'" if output.exists() else f"level files in '{folder}'"
            raise OutputExistsError(
                f"A convergence study is already on disk ({what}) and is never overwritten silently. "
                "Fix: add --resume to continue it, --overwrite to start again, or choose another -o."
            )
        output.parent.mkdir(parents=True, exist_ok=True)
        return ["missing"] * len(levels)
    if output.exists():
        raise AilcUserError(
            f"Cannot resume the study '{output}': it is already complete (the file exists only once "
            "every level has finished). Fix: nothing to do, or --overwrite to run it again."
        )
    if not existing:
        raise AilcUserError(
            f"--resume: there is no study to continue in '{folder}'. "
            "Fix: name the study's output file with -o, or start it without --resume."
        )
    states = [level_state(lv) for lv in levels]
    foreign = [lv for lv, s in zip(levels, states, strict=True) if s == "foreign"]
    if foreign:
        raise AilcUserError(
            f"Cannot resume the study: '{foreign[0].path}' was written by a different config, step "
            "or ratio (its config_sha256 differs). Fix: resume with the same config, --levels and "
            "--ratio, or --overwrite to start again."
        )
    return states


def run_study(
    cfg: ExperimentConfig,
    output: str | Path,
    *,
    levels: int = 3,
    ratio: float = 2.0,
    workers: int = 1,
    overwrite: bool = False,
    resume: bool = False,
    on_iteration: Callable[[Level, object], None] | None = None,
    on_level: LevelCallback | None = None,
    states: list[str] | None = None,
    check_resources: bool = True,
) -> StudyResult:
    """Run the study of ``cfg`` (validated, resolved) at ``levels`` steps ``dt / ratio^k``.

    Parameters
    ----------
    cfg : ExperimentConfig
    output : str or Path
        The study's results file (levels in ``<stem>.levels/``).
    levels, ratio : int, float
        At least 3 levels; the step shrinks by ``ratio`` from one to the next.
    workers : int
        1 runs the levels one after the other in this process; more run them in
        a pool of that many processes (at most one per level).
    overwrite, resume : bool
        Replace an existing study, or continue one level by level.
    on_iteration : callable, optional
        ``(level, IterationResult)`` after each iteration (serial runs only).
    on_level : callable, optional
        ``(level, status)`` when a level has finished (or was found finished).
    states : list of str, optional
        Level states from :func:`prepare_outputs` (the sweep's points: continue whatever is on disk).
    check_resources : bool
        Refuse, before anything runs, a study whose estimated memory or files exceed the memory available or
        the free disk (:func:`study_resource_problem`), and check each level as a run is checked. ``False``
        for a user who knows better (``--no-resource-check``).

    Returns
    -------
    StudyResult
        A ``KeyboardInterrupt`` propagates after every running level's file was marked ``interrupted``.
    """
    output = Path(output)
    lv = study_levels(cfg, output, levels, ratio)
    if check_resources:
        problem = study_resource_problem(lv, output, workers)
        if problem:
            raise AilcUserError(problem)
    if states is None:
        states = prepare_outputs(output, lv, overwrite=overwrite, resume=resume)
    levels_dir(output).mkdir(parents=True, exist_ok=True)
    start = time.perf_counter()
    todo = [level for level, s in zip(lv, states, strict=True) if s != "finished"]
    reused = [level.index for level, s in zip(lv, states, strict=True) if s == "finished"]
    for k in reused:
        if on_level is not None:
            on_level(lv[k], "reused")
    tasks = [_task(level, states[level.index] == "resumable", check_resources) for level in todo]
    if workers > 1 and len(tasks) > 1:
        _execute_in_pool(
            tasks, min(workers, len(tasks)), lambda o: on_level(lv[o.index], o.status) if on_level is not None else None
        )
    else:
        for t in tasks:
            level = lv[t.index]
            cb = (lambda it, level=level: on_iteration(level, it)) if on_iteration is not None else None
            outcome = execute_level(t, on_iteration=cb)
            if on_level is not None:
                on_level(level, outcome.status)
    info, analyses = collect(lv, ratio, cfg.simulation.step_tolerance, cfg.simulation.iterations)
    wall = time.perf_counter() - start
    _assemble(cfg, output, lv, info, analyses, wall)
    return StudyResult(output, lv, info, analyses, info.level_status[-1], wall_time=wall, reused=reused)
