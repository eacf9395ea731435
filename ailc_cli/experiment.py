"""One experiment end to end: config -> iterations -> results file.

The library entry points the CLI, sweeps and notebooks share::

    from ailc_cli import load_config, run_experiment
    cfg = load_config("configs/paper.yaml", ["simulation.iterations=3"])
    summary = run_experiment(cfg, "outputs/paper.h5", overwrite=True)
    summary.metrics["sup_abs_e_settled"]      # (J, n)

:func:`simulate_experiment` runs in memory (no file), for workers that hand results
to a coordinator; :func:`write_outcome` stores such a result. All three take
their trials through one function (``_take``: append each finished
iteration, stop at the diverged one) and end the file with one (``_close``),
so a stored outcome is the file a live run writes (tests/test_one_path.py).

Names across the library: ``run_*`` ends in a results file
(:func:`run_experiment`, :func:`~ailc_cli.convergence.run_study`,
:func:`~ailc_cli.sweep.run_sweep`); ``simulate_*`` computes in memory and
writes nothing; ``execute_*`` is a worker carrying out one task shipped to it
as plain data (:func:`~ailc_cli.sweep.tasks.execute_point`,
:func:`~ailc_cli.convergence.study.execute_level`). The trials of one run
are the iteration loop's (:mod:`ailc_cli.iterations`).
"""

from __future__ import annotations

import shutil
import time as _time
from collections.abc import Callable, Iterable
from contextlib import ExitStack
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from . import interrupts
from .config.cost import RunCost, run_cost
from .config.diagnostics import checked_hash, diagnosed_once
from .config.loader import config_hash
from .config.schema import ExperimentConfig
from .errors import AilcUserError
from .iterations import IterationResult, ProgressCallback, Setup, iterate, prepare
from .metrics import MetricValue, relative_change, stack_metrics
from .storage.bounds import available_memory, gib
from .storage.paths import one_file
from .storage.sink import ResultsSink
from .storage.writer import ResultsWriter, StepCheck

IterationCallback = Callable[[IterationResult], None]


@dataclass
class RunSummary:
    """What a run produced (the file holds everything; this is the gist).

    Attributes
    ----------
    status : str
        ``complete``, ``diverged``, ``interrupted`` or ``failed``.
    path : Path or None
        The results file, if one was written.
    iterations_completed : int
    metrics : dict of ndarray
        Per metric, stacked over finished iterations: (J, n) or (J,).
    wall_times : list of float
    message : str
    diverged_iteration, diverged_time : int or None, float or None
    step_check : StepCheck or None
    config_sha256 : str
    """

    status: str
    path: Path | None
    iterations_completed: int
    metrics: dict[str, np.ndarray]
    wall_times: list[float]
    message: str = ""
    diverged_iteration: int | None = None
    diverged_time: float | None = None
    step_check: StepCheck | None = None
    config_sha256: str = ""


@dataclass
class RunOutcome:
    """An in-memory run: its setup, finished iterations and final status.

    Holds every iteration's signals and profiles: about J times the memory
    ``ailc validate`` reports for a run. :func:`run_experiment` keeps only
    the metrics once an iteration is on disk.
    """

    cfg: ExperimentConfig
    setup: Setup
    iterations: list[IterationResult] = field(default_factory=list)
    status: str = "complete"
    message: str = ""
    diverged: IterationResult | None = None


def simulate_experiment(
    cfg: ExperimentConfig,
    *,
    dt: float | None = None,
    on_iteration: IterationCallback | None = None,
    progress: ProgressCallback | None = None,
    fuse: bool = True,
) -> RunOutcome:
    """Run every iteration in memory (all signals kept); stop at divergence.

    Parameters
    ----------
    cfg : ExperimentConfig
        From :func:`~ailc_cli.config.load_config` (validated, resolved).
    dt : float, optional
        Step override.
    on_iteration : callable, optional
        Called with each finished :class:`IterationResult`.
    progress : callable, optional
        ``progress(j, t)`` inside each trial (:func:`~ailc_cli.iterations.iterate`).
    fuse : bool
        Allow a controller's fused RK4 fast path (``False``: plain RK4 on f(t, x)).
    """
    setup = prepare(cfg, dt, fuse=fuse)
    out = RunOutcome(cfg, setup)
    taken = _take(iterate(cfg, setup=setup, progress=progress), keep=out.iterations, on_iteration=on_iteration)
    out.status, out.message, out.diverged = taken.status, taken.message, taken.diverged
    return out


def _diverged_message(it: IterationResult) -> str:
    return (
        f"diverged in iteration {it.j} near t = {it.diverged_at:.4g} s "
        "(non-finite state or |q| beyond simulation.divergence_bound)"
    )


@dataclass
class _Trials:
    """What :func:`_take` made of a run's trials: how it ended and what each finished iteration measured."""

    status: str = "complete"
    message: str = ""
    diverged: IterationResult | None = None
    metrics: list[dict[str, MetricValue]] = field(default_factory=list)
    wall_times: list[float] = field(default_factory=list)


def _take(
    trials: Iterable[IterationResult],
    *,
    writer: ResultsSink | None = None,
    keep: list[IterationResult] | None = None,
    on_iteration: IterationCallback | None = None,
) -> _Trials:
    """The one path from trials to a run's record: every route (live run, in-memory run, stored outcome) uses it.

    Each finished trial is appended to ``writer`` (committed before the
    next one runs, in a live run) and/or to ``keep``, then handed to
    ``on_iteration``; the first diverged trial ends the run (status
    ``diverged``, its message, the trial itself for ``/diverged``). Its
    signals are released as soon as they are stored, unless kept.
    """
    out = _Trials()
    for it in trials:
        if it.status == "diverged":
            out.status, out.message, out.diverged = "diverged", _diverged_message(it), it
            break
        out.metrics.append(it.metrics)
        out.wall_times.append(it.wall_time)
        if writer is not None:
            writer.append(it)  # a signal during the commit takes effect once the writer has counted it
        if keep is not None:
            keep.append(it)
        if on_iteration is not None:
            on_iteration(it)
        del it
    return out


def check_step(cfg: ExperimentConfig, metrics: dict[str, np.ndarray], *, dt_fine: float | None = None) -> StepCheck:
    """Re-run ``cfg`` at ``dt/2`` and compare every metric (spec 9).

    The relative change of a metric is the largest over iterations and
    joints of ``|a - b| / max(|a|, |b|)``; metrics that moved more than
    ``simulation.step_tolerance`` are :attr:`StepCheck.flagged`. If the
    fine run does not finish every iteration the coarse run finished, the
    check is inconclusive and every metric is flagged (relative change
    ``inf``): a run that diverges at half the step says nothing is trustworthy.
    Only the fine run's metrics are kept in memory.
    """
    dt = cfg.simulation.dt
    dt_fine = dt / 2 if dt_fine is None else dt_fine
    fine, status = [], "complete"
    for it in iterate(cfg, dt=dt_fine):
        if it.status == "diverged":
            status = "diverged"
            break
        fine.append(it.metrics)
    fine_metrics = stack_metrics(fine)
    check = StepCheck(
        dt=dt, dt_fine=dt_fine, tolerance=cfg.simulation.step_tolerance, status_fine=status, metrics_fine=fine_metrics
    )
    J = len(next(iter(metrics.values()))) if metrics else 0
    for name in metrics:
        if len(fine) < J or name not in fine_metrics:
            check.relative_change[name] = float("inf")
        elif J:
            check.relative_change[name] = relative_change(metrics[name][:J], fine_metrics[name][:J])
    return check


def _close(writer: ResultsSink, status: str, message: str, diverged: IterationResult | None, wall: float) -> None:
    """How a run ended, the same for a live run and a stored outcome: its diverged trial, status and numbers."""
    extra: dict[str, float] = {"wall_time_total": wall}
    if diverged is not None:
        writer.write_diverged(diverged)
        extra["diverged_iteration"] = diverged.j
        if diverged.diverged_at is not None:
            extra["diverged_time"] = diverged.diverged_at
    writer.finish(status, message, **extra)


def write_outcome(outcome: RunOutcome, path: str | Path, *, overwrite: bool = False) -> Path:
    """Store an in-memory :class:`RunOutcome` as a results file (same layout as a live run).

    The file is written beside ``path`` and renamed into place once whole
    (one commit), so ``path`` holds either the old file or the complete new one.
    """
    trials = [*outcome.iterations, *([outcome.diverged] if outcome.diverged is not None else [])]
    with ResultsWriter(path, outcome.cfg, outcome.setup, overwrite=overwrite, mirror=False) as w:
        taken = _take(trials, writer=w)
        status, message = (
            (taken.status, taken.message) if taken.diverged is not None else (outcome.status, outcome.message)
        )
        _close(w, status, message, taken.diverged, float(sum(taken.wall_times)))
    return Path(path)


def resource_problem(cfg: ExperimentConfig, output: Path | None, *, check_step: bool = False) -> str | None:
    """Whether the run's estimated memory or results file exceeds what the machine has (issue 20).

    The estimates are :func:`~ailc_cli.config.cost.run_cost`'s, from
    :func:`~ailc_cli.config.diagnostics.diagnose` (``ailc validate`` and ``ailc run`` print them): the memory
    the run holds, and the results file before compression (an upper bound: gzip makes it smaller); with
    ``check_step`` the ``--check-step`` run at ``dt/2`` too. They are compared with the memory available
    (``MemAvailable``) and the free space where ``output`` goes. The time is estimated, and never refused.

    Returns
    -------
    str or None
        One paragraph naming the estimate, what is available and the fix; ``None`` when it fits or is unknown.
    """
    return cost_problem(run_cost(cfg, check_step=check_step), output, "The run", "The results file")


def cost_problem(
    cost: RunCost,
    output: Path | None,
    what: str,
    files: str,
    fix: str = "raise simulation.record_dt, shorten simulation.T or lower simulation.iterations",
) -> str | None:
    """One paragraph when ``cost``'s memory exceeds ``MemAvailable`` or its files the free disk under ``output``.

    ``what`` names the work (``"The run"``), ``files`` what it writes (``"The results file"``), ``fix`` the
    config's remedy; the override (``--no-resource-check``) is named in every refusal (issue 20).
    """
    override = "or pass --no-resource-check (check_resources=False) if the estimate is wrong for this machine"
    free = available_memory()
    if cost.memory_bytes is not None and free is not None and cost.memory_bytes > free:
        return (
            f"{what} needs about {gib(cost.memory_bytes)} of memory, and this machine has {gib(free)} available. "
            f"Fix: {fix}, {override}."
        )
    if output is not None and cost.file_bytes is not None:
        try:
            folder = next((p for p in (output.parent, *output.parent.parents) if p.exists()), None)
            room = shutil.disk_usage(folder).free if folder is not None else None
        except OSError:  # a path the system cannot look up (too long): the writer refuses it, naming why
            folder = room = None
        if folder is not None and room is not None:
            if cost.file_bytes > room:
                return (
                    f"{files} may take up to {gib(cost.file_bytes)} before compression, and "
                    f"'{folder}' has {gib(room)} free. Fix: free space there or write elsewhere with -o, {fix}, "
                    f"{override}."
                )
    return None


def run_experiment(
    cfg: ExperimentConfig,
    output: str | Path | None = None,
    *,
    check_step_too: bool = False,
    overwrite: bool = False,
    resume: bool = False,
    force: bool = False,
    on_iteration: IterationCallback | None = None,
    progress: ProgressCallback | None = None,
    sink: ResultsSink | None = None,
    check_resources: bool = True,
) -> RunSummary:
    """Run ``cfg``, writing the results file iteration by iteration.

    Parameters
    ----------
    cfg : ExperimentConfig
    output : str or Path, optional
        Results file; ``None`` keeps only the summary's metrics (or hands
        every trial to ``sink``).
    check_step_too : bool
        Also run at ``dt/2`` and store the comparison (``--check-step``).
    overwrite : bool
        Replace an existing file instead of refusing.
    resume : bool
        Continue the unfinished run in ``output`` (same config) from its last
        finished iteration; the result is bit-identical to an unbroken run.
        The summary's metrics then cover the new iterations only (the file
        holds all of them).
    force : bool
        With ``resume``: continue although the stored iterations were
        computed by another ailc version or git commit (recorded in the file).
    on_iteration : callable, optional
        Called with every finished iteration (the CLI's live table).
    progress : callable, optional
        ``progress(j, t)`` inside each trial (the CLI's progress bar).
    sink : ResultsSink, optional
        Instead of ``output``: any object with the members of
        :class:`~ailc_cli.storage.sink.ResultsSink` takes the run, in the order
        that protocol states (the results file's writer is one).
    check_resources : bool
        Refuse, before anything runs, a run whose estimated memory or results file exceeds the memory
        available or the free disk (:func:`resource_problem`). ``False`` for a user who knows better.

    Returns
    -------
    RunSummary
        A ``KeyboardInterrupt`` still propagates, after the file (or the
        sink's ``__exit__``) was told, with every finished iteration in it.

    Raises
    ------
    AilcUserError
        ``sink`` together with ``output`` or ``resume``, ``resume`` without ``output``, or (with
        ``check_resources``) a run that does not fit the machine's memory or disk.
    OutputPathError
        ``output`` names a folder (it ends with a path separator, or exists as one), is empty or blank, or
        cannot be written.
    """
    if sink is not None and (output is not None or resume):
        raise AilcUserError(
            "run_experiment: 'sink' takes the place of 'output', and 'resume' continues the results "
            "file named by 'output'. Fix: pass output=PATH (with resume=True to continue it) or "
            "sink=YOUR_SINK, not both."
        )
    if resume and output is None:
        raise AilcUserError(
            "run_experiment: 'resume' continues the results file named by 'output', and none was "
            "given. Fix: pass output=PATH of the unfinished run."
        )
    if output is not None:  # "" is refused (it names no file), not taken for "no file"
        output = one_file(output, "output", "a run writes one results file", f"{cfg.name}.h5")
    with diagnosed_once():  # the resource estimate and the loop's checks share one diagnosis (issue 22)
        if check_resources:
            problem = resource_problem(cfg, output, check_step=check_step_too)
            if problem:
                raise AilcUserError(problem)
        setup = prepare(cfg)
    # a sweep point's hash, as its worker just checked it (already_checked), else the config's (issue 22)
    summary = RunSummary("complete", output or None, 0, {}, [], config_sha256=checked_hash(cfg) or config_hash(cfg))
    start = _time.perf_counter()
    resume_from = None
    reopened: ResultsWriter | None = None
    writer: ResultsSink | None = sink
    # leaving the block by an exception marks the file interrupted or failed
    with ExitStack() as stack:
        # making (or reopening) the file and entering its block hold signals back together: a Ctrl-C while the
        # file is made is raised inside the block, which marks the file interrupted (it stayed 'running')
        with interrupts.deferred():
            if resume and output:
                reopened, resume_from = ResultsWriter.reopen(output, cfg, setup, force=force)
                writer = reopened
            elif output:
                writer = ResultsWriter(output, cfg, setup, overwrite=overwrite)
            if writer is not None:
                stack.enter_context(writer)
        # only metrics are kept: an iteration's signals are on disk once written
        taken = _take(
            iterate(cfg, setup=setup, resume=resume_from, progress=progress), writer=writer, on_iteration=on_iteration
        )
        diverged = taken.diverged
        summary.status, summary.message, summary.wall_times = taken.status, taken.message, taken.wall_times
        if diverged is not None:
            summary.diverged_iteration, summary.diverged_time = diverged.j, diverged.diverged_at
        summary.metrics = stack_metrics(taken.metrics)
        summary.iterations_completed = writer.count if writer is not None else len(taken.metrics)
        if check_step_too and summary.iterations_completed:
            # compare every finished iteration, also those of an earlier session when resuming
            compared = reopened.stored_metrics() if reopened is not None else summary.metrics
            try:
                summary.step_check = check_step(cfg, compared)
            except KeyboardInterrupt:
                if writer is not None:
                    writer.finish(
                        "interrupted",
                        f"interrupted during the --check-step run at dt/2; the "
                        f"{summary.iterations_completed} iterations at dt are complete and stored",
                    )
                raise
            if writer is not None:
                writer.write_step_check(summary.step_check)
        if writer is not None:
            _close(writer, summary.status, summary.message, diverged, _time.perf_counter() - start)
    return summary
