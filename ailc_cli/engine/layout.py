"""Plain data the compiled loop runs on: the engine's layout, parameters and buffers.

:func:`build_engine` turns a validated config into the engine's part
(:data:`EngineParams`, :data:`EngineArrays`) and asks the controller kind to
lay out its part after it (:class:`~ailc_cli.controllers.base.Offsets`).
Nothing here runs per step.

State vector (spec 9: RK4 over the whole closed loop)::

    q (n) | q' (n) | int u dt (n) | [int u_cmd dt (n)] | the controller's states (from EP.ic)

Time-signal row::

    qd (n) | qd' (n) | qd'' (n) | d (n) | the controller's time signals

Record row (one per sample)::

    q (n) | q' (n) | e = qd - q (n) | u (n, interval average) | [q_m (n)] | [u_cmd (n)] | the controller's signals

``q_m``, the measured positions (B4), is recorded only when a measurement
scenario is on. With a torque limit (``plant.torque_limit``, issue 19) ``u``
is the applied torque, the law's clipped to ``[-limit, limit]``, and the
law's own, the commanded ``u_cmd``, is recorded too (its quadrature state
``int u_cmd dt`` then comes before the controller's states); without one
the two are the same and only ``u`` is recorded. The reference is :mod:`ailc_cli.scenarios.references`'s
generic form (``EA.ref_*``); what changes per trial (noise, disturbance,
payload) is written into the arrays by the iteration loop before each trial
(:mod:`ailc_cli.scenarios.trial`).
"""

from __future__ import annotations

from collections import namedtuple
from dataclasses import dataclass

import numpy as np

from ..controllers import controller_kind
from ..controllers.base import ControllerKind, ControllerSetup, Offsets, SignalInfo
from ..numerics import per_joint
from ..plants import plant_kind
from ..scenarios import trial
from ..scenarios.references import reference_arrays

#: float64 entries per 64-byte cache line.
LINE = 8
DISTURBANCE = {"none": 0, "sinusoid": 1, "step": 2, "iteration_varying": 1}  # iteration_varying: a sinusoid per trial

#: Scalars of the engine.
EngineParams = namedtuple(
    "EngineParams",
    [
        "n",
        "size",
        "iq",
        "iqd",
        "iIu",
        "ic",
        "dist_kind",
        "dist_t0",
        "ts_qd",
        "ts_qd_dot",
        "ts_qd_ddot",
        "ts_dist",
        "ts_size",
        "rec_size",
        "rec_qm",
        "carry_width",
        "dt",
        "record_every",
        "record_dt",
        "n_samples",
        "profile_every",
        "profile_dt",
        "n_profile",
        "q_bound",
        "measured",
        "quant_step",
        "noise_every",
        "noise_dt",
        "n_noise",
        "rk_end",
        "limited",
        "iIu_cmd",
        "rec_ucmd",
    ],
)

#: Arrays of the engine: ``joint_p`` (5, n), rows ``JP_*`` of :mod:`.stepper` (friction, disturbance);
#: the reference's generic form (:class:`~ailc_cli.scenarios.references.ReferenceArrays`); ``noise``
#: (n_noise, n), the trial's measurement noise (zero-order hold); ``model_p``, the plant model of a
#: ``model_torque`` controller (B3; one 0 otherwise); ``torque_limit`` (n,), N m, ``inf`` where there is none.
EngineArrays = namedtuple(
    "EngineArrays",
    ["joint_p", "ref_sines", "ref_offset", "ref_breaks", "ref_coefs", "noise", "model_p", "torque_limit"],
)

#: Buffers of the stepper, made once per run by :func:`make_scratch`; ``noise_now`` holds the noise sample in
#: force; ``u`` the applied torque, ``u_cmd`` the law's (written only with a torque limit).
Scratch = namedtuple(
    "Scratch",
    [
        "x",
        "dx",
        "ksum",
        "xs",
        "ts",
        "y",
        "u",
        "tq",
        "plant_work",
        "Iu_last",
        "noise_now",
        "a_cmd",
        "u_cmd",
        "Iucmd_last",
    ],
)

#: The engine's own recorded signals, in column order.
ENGINE_SIGNALS = (
    ("q", "joint position q_ij(t)", "rad"),
    ("q_dot", "joint velocity q_ij'(t)", "rad/s"),
    ("e", "output tracking error e = qd - q (true positions)", "rad"),
    ("u", "torque u_ij, the average over [t_(k-1), t_k] (sample 0: u(0))", "N m"),
)

#: Recorded when a torque limit is set (issue 19): ``u`` is then the applied torque.
APPLIED_SIGNAL = ("u", "applied torque u_ij = clip(u_cmd, +-torque_limit), the average over [t_(k-1), t_k]", "N m")
COMMANDED_SIGNAL = (
    "u_cmd",
    "commanded torque u_cmd_ij (the law's, before the torque limit), the average over [t_(k-1), t_k]",
    "N m",
)

#: Recorded when a measurement scenario is on (B4).
MEASURED_SIGNAL = ("q_m", "measured position q_m = q + noise, quantized (what the controller sees)", "rad")

#: Alignment of every scratch buffer, bytes: one cache line, so that no vector load straddles two.
ALIGN = 8 * LINE


def aligned_zeros(shape, align: int = ALIGN) -> np.ndarray:
    """A C-contiguous float64 array of zeros whose data starts on an ``align``-byte boundary.

    numpy's allocator gives 16-byte alignment; the loop's 32-byte vector
    loads then straddle two cache lines every other time.
    """
    shape = (shape,) if np.isscalar(shape) else tuple(shape)
    size = int(np.prod(shape))
    raw = np.zeros(size + align // 8)
    skip = (-raw.ctypes.data % align) // 8
    return raw[skip : skip + size].reshape(shape)


@dataclass
class Engine:
    """Everything the stepper needs that is fixed for a run."""

    params: EngineParams
    arrays: EngineArrays
    controller: ControllerSetup
    signals: tuple[SignalInfo, ...]
    plant_work_size: int

    @property
    def record_width(self) -> int:
        return self.params.rec_size


def build_engine(cfg, dt: float | None = None, *, fuse: bool = True) -> Engine:
    """The engine's and the controller's plain data for ``cfg`` (optionally at another step).

    Parameters
    ----------
    cfg : ExperimentConfig
        Validated and resolved.
    dt : float, optional
        Override of ``cfg.simulation.dt`` (``--check-step``); the caller
        validates it (:func:`ailc_cli.iterations.prepare`).
    fuse : bool
        Let a controller with the fused extension take RK4 bookkeeping into its right-hand side.
    """
    n = cfg.n_joints
    sim, plant = cfg.simulation, cfg.plant
    dt = float(sim.dt if dt is None else dt)
    profile_dt = float(sim.profile_dt or sim.record_dt)
    ts_ctl = 4 * n
    measured = cfg.measurement.active
    limit = torque_limits(plant, n)
    limited = bool(np.isfinite(limit).any())
    rec_ucmd = (5 if measured else 4) * n if limited else -1
    rec_ctl = (4 + measured + limited) * n
    state_ctl = (4 if limited else 3) * n
    kind = controller_kind(cfg.controller.kind)
    ctl = kind.build(
        cfg,
        Offsets(state=state_ctl, time_signal=ts_ctl, record=rec_ctl, reference=0, q=0, q_dot=n),
        dt=dt,
        profile_dt=profile_dt,
        aligned=aligned_zeros,
        fuse=fuse,
    )
    _check_setup(kind, ctl)
    dist = plant.disturbance
    n_dt = trial.noise_dt(cfg)
    size = state_ctl + ctl.n_states
    params = EngineParams(
        n=n,
        size=size,
        iq=0,
        iqd=n,
        iIu=2 * n,
        ic=state_ctl,
        dist_kind=DISTURBANCE[dist.kind],
        dist_t0=float(dist.t0),
        ts_qd=0,
        ts_qd_dot=n,
        ts_qd_ddot=2 * n,
        ts_dist=3 * n,
        ts_size=ts_ctl + ctl.n_time_signals,
        rec_size=rec_ctl + ctl.record_width,
        rec_qm=4 * n if measured else -1,
        carry_width=ctl.carry_width,
        measured=measured,
        quant_step=trial.quantization_step(cfg),
        noise_every=max(int(round(n_dt / dt)), 1),
        noise_dt=n_dt,
        n_noise=trial.noise_samples(cfg),
        dt=dt,
        record_every=int(round(sim.record_dt / dt)),
        record_dt=float(sim.record_dt),
        n_samples=int(round(sim.T / sim.record_dt)) + 1,
        profile_every=int(round(profile_dt / dt)),
        profile_dt=profile_dt,
        n_profile=int(round(sim.T / profile_dt)) + 1,
        q_bound=float(sim.divergence_bound),
        rk_end=size if ctl.fused_from is None else int(ctl.fused_from),
        limited=limited,
        iIu_cmd=3 * n if limited else -1,
        rec_ucmd=rec_ucmd,
    )
    fr = plant.friction
    rows = [fr.viscous, fr.coulomb, dist.amplitude, dist.frequency, dist.phase]
    ref = reference_arrays(cfg.reference, n, sim.T)
    c = np.ascontiguousarray
    arrays = EngineArrays(
        joint_p=c(np.array([per_joint(r, n) for r in rows])),
        ref_sines=c(ref.sines),
        ref_offset=c(ref.offset),
        ref_breaks=c(ref.breaks),
        ref_coefs=c(ref.coefs),
        noise=np.zeros((params.n_noise if measured else 1, n)),
        model_p=c(kind.model_parameters(cfg)) if kind.model_parameters is not None else np.zeros(1),
        torque_limit=c(limit),
    )
    engine_signals: tuple[tuple[str, str, str], ...] = (
        *ENGINE_SIGNALS[:3],
        APPLIED_SIGNAL if limited else ENGINE_SIGNALS[3],
        *((MEASURED_SIGNAL,) if measured else ()),
        *((COMMANDED_SIGNAL,) if limited else ()),
    )
    signals = tuple(SignalInfo(name, n, desc, units) for name, desc, units in engine_signals) + ctl.signals
    return Engine(params, arrays, ctl, signals, int(plant_kind(plant.kind).work_size(plant)))


def torque_limits(plant, n: int) -> np.ndarray:
    """``plant.torque_limit`` as an (n,) float array, N m: ``inf`` for every joint when it is ``None`` (issue 19).

    Only numbers are read: a plant kind whose block takes a word (``from_urdf``)
    resolves it to numbers when its config is validated. Any joint with a
    finite limit turns the limit on (``EP.limited``: the engine clips and
    records ``u_cmd``); ``inf`` for every joint leaves the law's torque as it is.
    """
    value = getattr(plant, "torque_limit", None)
    if value is None:
        return np.full(n, np.inf)
    if isinstance(value, str):
        raise ValueError(
            f"plant.torque_limit is {value!r}: the plant kind {plant.kind!r} must resolve it to numbers first"
        )
    return per_joint(value, n)


def _check_setup(kind: ControllerKind, ctl: ControllerSetup) -> None:
    """What a kind's setup asks of its compiled functions is there (a kind's bug, said before anything compiles)."""
    fns, needs = kind.compiled, []
    if ctl.signals and fns.record is None:
        needs.append(f"record (it records {', '.join(s.name for s in ctl.signals)})")
    if ctl.carry and fns.record_carry is None:
        needs.append(f"record_carry (it carries {', '.join(c.name for c in ctl.carry)})")
    if ctl.n_time_signals and fns.time_signals is None:
        needs.append(f"time_signals (it asks for {ctl.n_time_signals} time signals)")
    if ctl.fused_from is not None and fns.fused_rhs is None:
        needs.append(f"fused_rhs (its setup fuses the states from {ctl.fused_from} on)")
    if needs:
        raise ValueError(f"controller kind {kind.name!r} defines no compiled {'; no '.join(needs)}")


def make_scratch(engine: Engine) -> Scratch:
    """Every buffer of the stepper, allocated once, in Python, cache-line aligned (rows of ``ts`` padded to lines)."""
    P = engine.params
    n, S = P.n, P.size
    ts_row = -(-P.ts_size // LINE) * LINE
    z = aligned_zeros
    return Scratch(
        x=z(S),
        dx=z(S),
        ksum=z(S),
        xs=z(S),
        ts=z((3, ts_row)),
        y=z(n),
        u=z(n),
        tq=z(n),
        plant_work=z(max(engine.plant_work_size, 1)),
        Iu_last=z(n),
        noise_now=z(n),
        a_cmd=z(n),
        u_cmd=z(n),
        Iucmd_last=z(n),
    )
