"""What running some sweep points will cost: time from a short timed run, and disk (``ailc sweep --dry-run``)."""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

from ..config.diagnostics import diagnose
from ..config.loader import check_runnable
from ..config.schema import ExperimentConfig
from ..errors import ConfigError
from .plan import Point


@dataclass
class Estimate:
    """Expected cost of running some points.

    Attributes
    ----------
    seconds_serial : float
        Sum over points of the expected run time on one core.
    seconds_wall : float
        With ``workers`` points at a time (longest-first packing).
    bytes_max : int
        Upper bound of the results files before gzip compression.
    steps_per_second : dict
        Measured throughput per FNN rule count.
    """

    seconds_serial: float
    seconds_wall: float
    bytes_max: int
    steps_per_second: dict[int, float]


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


def estimate(points: list[Point], workers: int) -> Estimate:
    """Estimate time and disk for ``points``, timing one short run per FNN rule count."""
    rates: dict[int, float] = {}
    costs: list[float] = []
    total_bytes = 0
    for p in points:
        d = diagnose(p.cfg)
        rules = d.n_rules or 0
        if rules not in rates:
            rates[rules] = _throughput(p.cfg)
        costs.append(p.cfg.simulation.iterations * (d.n_steps or 0) / rates[rules])
        total_bytes += d.file_bytes_uncompressed or 0
    lanes = [0.0] * max(1, min(workers, len(points) or 1))
    for c in sorted(costs, reverse=True):
        i = lanes.index(min(lanes))
        lanes[i] += c
    return Estimate(sum(costs), max(lanes), total_bytes, rates)
