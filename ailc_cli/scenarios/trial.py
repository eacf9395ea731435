"""What changes from one trial to the next (spec B4): noise, an iteration-varying disturbance, a payload.

Every draw of trial ``j`` comes from ``numpy.random.default_rng([seed, j,
stream])``, one stream per scenario (:data:`STREAM_NOISE`,
:data:`STREAM_DISTURBANCE`), so a run is reproducible from its config and
every trial is independent of the others and of the order trials run in (a
resumed run draws what the whole run would have drawn). Off, each function
returns what the engine used before the scenarios existed.
"""

from __future__ import annotations

import numpy as np

from ..numerics import per_joint
from ..registry import PLANTS

STREAM_NOISE = 1
STREAM_DISTURBANCE = 2


def trial_rng(seed: int, j: int, stream: int) -> np.random.Generator:
    """The generator of scenario ``stream`` in trial ``j`` (B4)."""
    return np.random.default_rng([int(seed) & 0xFFFFFFFF, int(j), int(stream)])


def payload_mass(cfg, j: int) -> float:
    """The payload (kg) at the tip in trial ``j`` of ``cfg.simulation.iterations`` (B4)."""
    pl = cfg.plant.payload
    if pl.mass == 0.0:
        return 0.0
    if pl.mode == "step":
        return float(pl.mass) if j >= pl.from_iteration else 0.0
    J = cfg.simulation.iterations
    return float(pl.mass) * (j - 1) / (J - 1) if J > 1 else 0.0


def plant_parameters(cfg, j: int) -> np.ndarray:
    """The plant's parameter vector ``p`` in trial ``j``: with the payload of that trial, if any."""
    kind = PLANTS.get(cfg.plant.kind)
    mass = payload_mass(cfg, j)
    if mass == 0.0:
        plant = cfg.plant
    elif kind.with_payload is None:  # the config's check refuses a payload on such a kind
        raise ValueError(f"plant kind {cfg.plant.kind!r} cannot carry a payload (plant.payload)")
    else:
        plant = kind.with_payload(cfg.plant, mass)
    return np.ascontiguousarray(kind.parameters(plant), dtype=float)


def noise_dt(cfg) -> float:
    """Seconds between two noise draws (``measurement.noise.dt``, default ``record_dt``)."""
    return float(cfg.measurement.noise.dt or cfg.simulation.record_dt)


def noise_samples(cfg) -> int:
    """Noise draws per trial: one at every multiple of :func:`noise_dt` in ``[0, T]``."""
    return int(np.floor(cfg.simulation.T / noise_dt(cfg) + 1e-9)) + 1


def noise_table(cfg, j: int) -> np.ndarray:
    """Trial ``j``'s measurement noise: row ``k`` holds on ``[k dt_n, (k + 1) dt_n)`` (zero-order hold).

    Shape (:func:`noise_samples`, n); zeros when ``sigma`` is 0.
    """
    n = cfg.n_joints
    sigma = per_joint(cfg.measurement.noise.sigma, n)
    N = noise_samples(cfg)
    if not np.any(sigma):
        return np.zeros((N, n))
    return trial_rng(cfg.seed, j, STREAM_NOISE).standard_normal((N, n)) * sigma


def quantization_step(cfg) -> float:
    """``2 pi / counts_per_rev`` (rad), or 0 when there is no quantization."""
    c = cfg.measurement.quantization.counts_per_rev
    return 0.0 if c is None else 2.0 * np.pi / c


def measure(q: np.ndarray, noise: np.ndarray, step: float) -> np.ndarray:
    """``q_m``: ``q`` plus the noise, then rounded to multiples of ``step`` (B4; numpy twin of the loop's)."""
    y = np.asarray(q, dtype=float) + noise
    return np.rint(y / step) * step if step > 0.0 else y


def disturbance(cfg, j: int) -> tuple[np.ndarray, np.ndarray]:
    """Amplitude and phase of the disturbance in trial ``j`` (per joint).

    ``iteration_varying`` draws ``amplitude (1 + spread u1)`` and
    ``phase + spread pi u2``, ``u ~ U(-1, 1)`` per joint; every other kind
    returns the configured values.
    """
    d = cfg.plant.disturbance
    n = cfg.n_joints
    amp, ph = per_joint(d.amplitude, n), per_joint(d.phase, n)
    if d.kind != "iteration_varying":
        return amp, ph
    u = trial_rng(cfg.seed, j, STREAM_DISTURBANCE).uniform(-1.0, 1.0, size=(2, n))
    return amp * (1.0 + d.spread * u[0]), ph + d.spread * np.pi * u[1]
