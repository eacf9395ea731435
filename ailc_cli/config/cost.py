"""What one run of a config costs before it starts: memory, disk and time (issue 20; the sweep's, issue 22).

Memory and disk are :func:`~ailc_cli.config.diagnostics.diagnose`'s (the
signals a run holds, the results file before compression). Time is analytic,
with no timed run: the run's integration steps (iterations x ``T / dt``)
times a measured cost per step and joint, :data:`STEP_SECONDS_PER_JOINT`.
The sweep's estimate (:mod:`ailc_cli.sweep.estimate`) prices its points with
the same constant and adds its per-point overhead; ``ailc run`` and
``ailc validate`` print a run's (:meth:`RunCost.describe`), and ``ailc run
--converge`` sums its levels' (:func:`study_cost`). Time is shown, never
refused: the machine's load, not the config, decides most of it.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

from .diagnostics import Diagnostics, diagnose
from .schema import ExperimentConfig

#: CPU seconds of one integration step per joint: the engine on this 2-core machine (issue 22's), measured with
#: :func:`ailc_cli.sweep.estimate._throughput` on the shipped configs (12.6 us a step for the paper's 2 joints,
#: 25 us for planar3's 3, 32 us for the Puma's 6, with other sessions sharing the cores). Less loaded, a run is
#: faster: issue 20 measured the paper at T = 1 s taking 0.14 s an iteration (40,000 steps) against 0.48 s
#: estimated, and T = 0.2 s 0.063 s against 0.096 s, so the estimate is an upper one, within a factor of about 4.
#: It leaves out the start-up (imports, and compiling the engine the first time).
STEP_SECONDS_PER_JOINT = 6.0e-6


def duration(seconds: float) -> str:
    """``12.3 s``, ``4.5 min``, ``6.7 h``, ``8.9 days`` or ``1.2 years``."""
    for unit, size in (("years", 365.25 * 86400), ("days", 86400), ("h", 3600), ("min", 60)):
        if seconds >= 2 * size:
            return f"{seconds / size:,.1f} {unit}"
    return f"{seconds:,.1f} s"


def mib(n_bytes: float) -> str:
    """Bytes as the estimates show them: ``12.3 MiB``, ``4.5 GiB`` from 10 GiB."""
    return f"{n_bytes / 2**30:,.1f} GiB" if n_bytes >= 10 * 2**30 else f"{n_bytes / 2**20:,.1f} MiB"


@dataclass(frozen=True)
class RunCost:
    """What a run asks for.

    Attributes
    ----------
    steps : int
        Integration steps: iterations x steps per iteration (summed over the runs of a study).
    seconds : float
        Expected CPU seconds of those steps on one core (``steps x joints x`` :data:`STEP_SECONDS_PER_JOINT`).
    memory_bytes : int or None
        Peak memory of the run's signals (a study: of the levels that run at once); ``None`` when unknown.
    file_bytes : int or None
        The results file(s) before compression, an upper bound (a study: its levels' files and its own).
    """

    steps: int
    seconds: float
    memory_bytes: int | None
    file_bytes: int | None

    def describe_time(self) -> str:
        """``about 6.7 s of CPU (1,000 steps at 6 us a step and joint, ...)``: the time and what it rests on."""
        return (
            f"about {duration(self.seconds)} of CPU ({self.steps:,} steps at {STEP_SECONDS_PER_JOINT * 1e6:g} us a "
            "step and joint, measured under load; an idle machine is up to about 4x faster)"
        )

    def describe(self) -> str:
        """``memory about 12.3 MiB, results <= 4.5 MiB before compression, time about 6.7 s of CPU (...)``."""
        memory = f"memory about {mib(self.memory_bytes)}" if self.memory_bytes is not None else "memory unknown"
        disk = f"results <= {mib(self.file_bytes)} before compression" if self.file_bytes is not None else ""
        return ", ".join(part for part in (memory, disk, f"time {self.describe_time()}") if part)


def run_steps(cfg: ExperimentConfig, d: Diagnostics | None = None) -> int:
    """Integration steps of a run of ``cfg``: iterations x ``round(T / dt)`` (``d``: its diagnostics, if made)."""
    d = diagnose(cfg) if d is None else d
    return cfg.simulation.iterations * (d.n_steps or round(cfg.simulation.T / cfg.simulation.dt))


def step_seconds(cfg: ExperimentConfig, steps: int) -> float:
    """Expected CPU seconds of ``steps`` integration steps of ``cfg``'s plant (its joint count)."""
    return steps * cfg.n_joints * STEP_SECONDS_PER_JOINT


def run_cost(cfg: ExperimentConfig, *, check_step: bool = False) -> RunCost:
    """The cost of ``ailc run`` of ``cfg``; ``check_step`` adds ``--check-step``'s run at ``dt/2`` (twice the
    steps, and its own signals in memory after the run's)."""
    d = diagnose(cfg)
    steps, memory = run_steps(cfg, d), d.memory_bytes
    if check_step:
        fine = cfg.model_copy(deep=True)
        fine.simulation.dt = cfg.simulation.dt / 2
        steps += run_steps(fine)
        finer = diagnose(fine).memory_bytes
        memory = max(memory, finer) if memory is not None and finer is not None else memory
    return RunCost(steps, step_seconds(cfg, steps), memory, d.file_bytes_uncompressed)


def study_cost(levels: Sequence[ExperimentConfig], workers: int = 1) -> RunCost:
    """The cost of a step-convergence study over ``levels`` (one config per level, each with its own ``dt``).

    Time is the sum of the levels' steps. Memory is the largest level's, or with ``workers`` levels at once the
    sum of the ``workers`` largest. Disk is the sum of the levels' files, each level keeping its own, plus the
    study's file, a copy of the finest level's (``convergence/study.py``).
    """
    costs = [run_cost(cfg) for cfg in levels]
    memories = [c.memory_bytes for c in costs]
    files = [c.file_bytes for c in costs]
    at_once = max(1, min(workers, len(costs)))
    return RunCost(
        sum(c.steps for c in costs),
        sum(c.seconds for c in costs),
        None if None in memories else sum(sorted((m for m in memories if m is not None), reverse=True)[:at_once]),
        None if None in files or not files else sum(f for f in files if f is not None) + (files[-1] or 0),
    )
