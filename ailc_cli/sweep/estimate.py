"""What running a sweep will cost: CPU time, disk and memory (``ailc sweep --dry-run``, the size check; issue 22).

The estimate is analytic, with no timed run (a large sweep's dry run must
take seconds): a point costs its integration steps (iterations x
``T / dt``) times a measured cost per step and joint,
:data:`STEP_SECONDS_PER_JOINT`, plus a measured overhead per point,
:data:`POINT_OVERHEAD_SECONDS`; its disk is the results file before
compression (:func:`~ailc_cli.config.diagnostics.diagnose`). A sweep too
large to diagnose every point is estimated from a sample of its points,
scaled to the count. :func:`_throughput` times a short run of a config, the
way the constants were measured (``benchmarks/bench_sweep_plan.py``). The cost per step and
:func:`duration` are :mod:`ailc_cli.config.cost`'s, which prices one run the same way (issue 20).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

from ..config.cost import STEP_SECONDS_PER_JOINT, duration, run_steps, step_seconds
from ..config.diagnostics import diagnose
from ..config.loader import check_runnable
from ..config.schema import ExperimentConfig
from ..errors import ConfigError
from .plan import Point

#: CPU seconds a point costs beyond its simulation (worker start-up amortised, config, file, summary): issue 22
#: measured 260 ms on this machine (200 points of T = 0.2 s, one iteration each).
POINT_OVERHEAD_SECONDS = 0.26
#: The same with ``store: metrics`` (no results file): about 15 ms measured by ``benchmarks/bench_sweep_points.py``
#: on this machine under load (issue 22's target: at most 10 ms on a quiet one).
METRICS_POINT_OVERHEAD_SECONDS = 0.015
#: Memory of a worker process beyond its run's signals: the interpreter, numpy, numba and the compiled engine.
WORKER_BASE_BYTES = 300 * 2**20
#: Memory the coordinator holds per point of the manifest (its entry, a dict of its values and status).
MANIFEST_ENTRY_BYTES = 4 * 2**10
#: Memory of the coordinator beyond the manifest (the interpreter, the config schema, h5py).
COORDINATOR_BASE_BYTES = 200 * 2**20


@dataclass
class Estimate:
    """Expected cost of running some points.

    Attributes
    ----------
    seconds_serial : float
        Sum over points of the expected CPU time on one core.
    seconds_wall : float
        With ``workers`` points at a time (longest-first packing; an even
        share when scaled from a sample).
    bytes_max : int
        Upper bound of the results files before gzip compression.
    points : int
        The points estimated.
    sampled : int
        The points the numbers come from (``points`` when every one was diagnosed).
    worker_bytes : int
        Peak memory of one worker (its run's signals and :data:`WORKER_BASE_BYTES`).
    coordinator_bytes : int
        Memory of the coordinator (:data:`COORDINATOR_BASE_BYTES` and the manifest's entries).
    """

    seconds_serial: float
    seconds_wall: float
    bytes_max: int
    points: int = 0
    sampled: int = 0
    worker_bytes: int = 0
    coordinator_bytes: int = 0
    overhead: float = POINT_OVERHEAD_SECONDS

    def describe(self, workers: int) -> str:
        """One sentence: CPU time, wall time with ``workers``, disk and memory, and what they rest on."""
        basis = (
            f"scaled from {self.sampled} of its points" if self.sampled < self.points else "from every point's steps"
        )
        return (
            f"estimated {duration(self.seconds_serial)} of CPU on one core, about {duration(self.seconds_wall)} "
            f"with {workers} workers ({basis}, at {STEP_SECONDS_PER_JOINT * 1e6:g} us a step and joint, plus "
            f"{self.overhead:g} s a point); results files <= {size(self.bytes_max)} before "
            f"compression; memory about {size(self.worker_bytes)} a worker and "
            f"{size(self.coordinator_bytes)} for the coordinator."
        )


def size(n_bytes: float) -> str:
    """``12.3 MiB``, ``4.5 GiB`` or ``6.7 TiB`` (MiB below 10 GiB: the dry run's unit before issue 22)."""
    for unit, scale in (("TiB", 2**40), ("GiB", 2**30)):
        if n_bytes >= 10 * scale:
            return f"{n_bytes / scale:,.1f} {unit}"
    return f"{n_bytes / 2**20:,.1f} MiB"


@dataclass
class PointCost:
    """What one point costs: CPU seconds, results-file bytes (before compression), peak memory of its run."""

    seconds: float
    file_bytes: int
    memory_bytes: int


def point_cost(cfg: ExperimentConfig, store: str | None = None) -> PointCost:
    """The analytic cost of one point of config ``cfg`` (the module docstring); ``store: metrics``: no file."""
    d = diagnose(cfg)
    seconds = step_seconds(cfg, run_steps(cfg, d)) + overhead_of(store)  # a run's time (config/cost.py), and more
    return PointCost(seconds, 0 if store == "metrics" else d.file_bytes_uncompressed or 0, d.memory_bytes or 0)


def overhead_of(store: str | None) -> float:
    """CPU seconds a point costs beyond its simulation, by what it keeps (``store``; ``None``: ``full``)."""
    return METRICS_POINT_OVERHEAD_SECONDS if store == "metrics" else POINT_OVERHEAD_SECONDS


def _throughput(cfg: ExperimentConfig) -> float:
    """Integration steps per second of ``cfg``'s structure, from a short timed run."""
    # deferred: the experiment loads numba and the engine; only --dry-run's estimate runs one
    from ..experiment import simulate_experiment

    sim = cfg.simulation
    short = cfg.model_copy(deep=True)
    short.simulation.iterations = 1
    # a whole number of record (and profile) intervals, or the loop would refuse the time base
    grid = sim.record_dt if sim.profile_dt is None else max(sim.record_dt, sim.profile_dt)
    short.simulation.T = min(sim.T, grid * math.ceil(max(20 * sim.record_dt, 2000 * sim.dt) / grid - 1e-9))
    short.simulation.t_settle = 0.0
    try:
        check_runnable(short)
    except ConfigError:  # the grids do not nest: time one full trial instead
        short.simulation.T, short.simulation.t_settle = sim.T, sim.t_settle
    simulate_experiment(short)  # loads or compiles the engine
    start = time.perf_counter()
    simulate_experiment(short)
    elapsed = max(time.perf_counter() - start, 1e-6)
    return round(short.simulation.T / short.simulation.dt) / elapsed


#: Points whose costs the estimate computes (evenly spaced among the given ones); the others are scaled from them.
ESTIMATE_SAMPLE = 50


def estimate(points: list[Point], workers: int, count: int | None = None, store: str | None = None) -> Estimate:
    """Estimate time, disk and memory of ``count`` points (default: ``points``) from the costs of ``points``.

    With ``count`` above ``len(points)``, ``points`` is a sample of the sweep
    and its mean cost is scaled to ``count``. Of more than
    :data:`ESTIMATE_SAMPLE` points, that many evenly spaced ones are costed
    (each costs a :func:`~ailc_cli.config.diagnostics.diagnose`).
    """
    count = len(points) if count is None else count
    if len(points) > ESTIMATE_SAMPLE:
        points = [points[round(i * (len(points) - 1) / (ESTIMATE_SAMPLE - 1))] for i in range(ESTIMATE_SAMPLE)]
    out = estimate_costs([point_cost(p.cfg, store) for p in points], workers, count)
    out.overhead = overhead_of(store)
    return out


def estimate_costs(costs: list[PointCost], workers: int, count: int) -> Estimate:
    """:class:`Estimate` of ``count`` points whose costs are ``costs`` (all of them, or a sample)."""
    worker_bytes = WORKER_BASE_BYTES + max((c.memory_bytes for c in costs), default=0)
    coordinator = COORDINATOR_BASE_BYTES + count * MANIFEST_ENTRY_BYTES
    if not costs:
        return Estimate(0.0, 0.0, 0, count, 0, worker_bytes, coordinator)
    lanes_n = max(1, min(workers, count or 1))
    if len(costs) >= count:
        lanes = [0.0] * lanes_n
        for c in sorted((c.seconds for c in costs), reverse=True):
            i = lanes.index(min(lanes))
            lanes[i] += c
        total = sum(c.seconds for c in costs)
        return Estimate(total, max(lanes), sum(c.file_bytes for c in costs), count, count, worker_bytes, coordinator)
    scale = count / len(costs)
    total = scale * sum(c.seconds for c in costs)
    disk = int(scale * sum(c.file_bytes for c in costs))
    return Estimate(total, total / lanes_n, disk, count, len(costs), worker_bytes, coordinator)
