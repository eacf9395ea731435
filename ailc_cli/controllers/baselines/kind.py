"""The baseline kinds behind the controller contract: ``pd`` (B1), ``pd_ilc`` and ``p_ilc`` (B2).

Their registry entries (:data:`PD`, :data:`PD_ILC`, :data:`P_ILC`) load
without numba; the compiled law is :mod:`.kernel`'s, imported on first use.
:func:`build` lays out what :mod:`.kernel` reads; the iteration domain of
B2 is here: the first trial reads ``uff_1 = 0`` (the contract's default
initial carry, zeros), and :func:`hand_over`
turns trial ``j``'s carry (``uff_j, e_m,j, ed_j`` on the profile grid) into
``uff_(j+1)`` (:func:`.learning.update`). The design checks of
:func:`check` (missing gains off the paper's arm, per-joint lengths, the
dirty derivative against the step, the Q filter against the profile grid,
the criterion ``rho``) are what ``ailc validate`` shows for these kinds.
"""

from __future__ import annotations

from collections import namedtuple
from collections.abc import Callable
from typing import Any

import numpy as np

from ...config.diagnostics import (
    RK4_ACCURACY_WARN,
    RK4_REAL_STABILITY,
    Diagnostics,
    check_per_joint,
    max_stable_step,
    rk4_stable,
    round_down,
)
from ...config.schema import ExperimentConfig, Simulation
from ...errors import ConfigIssue
from ...metrics import MetricInfo
from ...numerics import per_joint
from ...plants import build as robot
from ...schedule import reference_at
from ..base import CarryInfo, ControllerKind, ControllerSetup, Offsets, SignalInfo
from .config import (
    PAPER_DEFAULTS,
    PdConfig,
    PdIlcConfig,
    PIlcConfig,
    block,
    describe_arm,
    gain_fields,
    learning_block,
    missing_gains,
    resolve,
    tau_d,
)
from .criterion import Criterion, convergence_criterion, frequency_grid
from .learning import Q_GAIN_TOLERANCE, Q_POLE_MARGIN, q_coefficients, q_defects, q_sound, update

#: Scalars and absolute offsets (one numba specialisation for the three kinds).
Params = namedtuple(
    "Params",
    ["n", "iw", "iqd_plant", "ts_qd", "ts_qd_dot", "ts_uff", "rec", "inv_tau_d", "measured", "learn", "inv_profile_dt"],
)
#: Per-joint gains.
Arrays = namedtuple("Arrays", ["Kp", "Kd"])
#: The current stage's ``e_m``, ``ed`` and ``uff`` (read by :func:`.kernel.record` and :func:`.kernel.record_carry`).
Work = namedtuple("Work", ["em", "ed", "uff"])

LEARNING_METRICS = (
    MetricInfo("sup_abs_uff", "sup_t |uff_ij(t)|, the learned feedforward the trial applied, N m"),
    MetricInfo("l2_uff", "sqrt(int_0^T uff_ij^2 dt) of the learned feedforward, N m s^0.5"),
)


def learns(ctl: PdConfig) -> bool:
    """Whether the block is a learning kind (``pd_ilc``, ``p_ilc``)."""
    return isinstance(ctl, PdIlcConfig)


def q_cutoff(ctl: PdIlcConfig) -> float | None:
    """``q_cutoff`` in Hz, or ``None`` for Q = identity."""
    return None if ctl.q_cutoff == "none" else float(ctl.q_cutoff)


def build(
    cfg: ExperimentConfig,
    base: Offsets,
    *,
    dt: float,
    profile_dt: float,
    aligned: Callable[..., np.ndarray] = np.zeros,
    fuse: bool = True,
) -> ControllerSetup:
    """The law of B1/B2 for ``cfg`` (validated and resolved) as plain data (contract: :mod:`..base`)."""
    cfg = resolve(cfg)
    ctl, n = block(cfg), cfg.n_joints
    measured = ctl.velocity == "measured"
    learn = learns(ctl)
    params = Params(
        n=n,
        iw=base.state,
        iqd_plant=base.q_dot,
        ts_qd=base.reference,
        ts_qd_dot=base.reference + n,
        ts_uff=base.time_signal,
        rec=base.record,
        inv_tau_d=0.0 if measured else 1.0 / tau_d(ctl),
        measured=measured,
        learn=learn,
        inv_profile_dt=1.0 / profile_dt,
    )
    arrays = Arrays(Kp=per_joint(ctl.Kp, n), Kd=per_joint(ctl.Kd, n))
    work = Work(em=aligned(n), ed=aligned(n), uff=aligned(n))
    signals: tuple[SignalInfo, ...] = (SignalInfo("ed", n, "velocity error as the controller knows it (B1)", "rad/s"),)
    carry: tuple[CarryInfo, ...] = ()
    extra: dict[str, Any] = {"profile_dt": profile_dt}
    if isinstance(ctl, PdIlcConfig):  # = learns(ctl), written out so that the type narrows
        signals += (SignalInfo("uff", n, "learned feedforward uff_j(t) the trial applied (B2)", "N m"),)
        carry = (
            CarryInfo("uff", (n,), "learned feedforward uff_j on the profile grid (B2)"),
            CarryInfo("e_m", (n,), "measured error e_m,j on the profile grid, read by the update (B2)"),
            CarryInfo("ed", (n,), "velocity error ed_j on the profile grid, read by the update (B2)"),
        )
        extra.update(
            Lp=per_joint(ctl.Lp, n),
            Ld=per_joint(ctl.Ld, n),
            lead=int(ctl.lead),
            ba=q_coefficients(ctl.q_order, q_cutoff(ctl), profile_dt),
        )
    return ControllerSetup(
        params=params,
        arrays=arrays,
        work=work,
        n_states=0 if measured else n,
        n_time_signals=n if learn else 0,
        signals=signals,
        carry=carry,
        reads_carry=learn,
        extra=extra,
    )


def initial_state(
    setup: ControllerSetup, j: int, x0: np.ndarray, y0: np.ndarray, e0: np.ndarray, carry_prev: np.ndarray
) -> None:
    """``w(0) = e_m(0)``: the dirty derivative starts without a kick (B1); nothing for measured velocity."""
    P = setup.params
    if not P.measured:
        x0[P.iw : P.iw + P.n] = e0


def hand_over(setup: ControllerSetup, carry_profile: np.ndarray) -> np.ndarray:
    """``uff_(j+1) = Q[uff_j + Lp e_m,j(shifted) + Ld ed_j(shifted)]`` on the profile grid (B2)."""
    if not setup.params.learn:  # pd carries nothing: the iteration loop hands over its empty carry as is
        return carry_profile
    n, x = setup.params.n, setup.extra
    rows = np.asarray(carry_profile, dtype=float)
    out = np.zeros_like(rows)
    out[:, :n] = update(rows[:, :n], rows[:, n : 2 * n], rows[:, 2 * n : 3 * n], x["Lp"], x["Ld"], x["lead"], x["ba"])
    return out


def metrics(
    setup: ControllerSetup,
    time: np.ndarray,
    signals: dict[str, np.ndarray],
    carry_T: dict[str, np.ndarray],
    x_final: np.ndarray,
    sim: Simulation,
) -> dict[str, np.ndarray]:
    """``sup_abs_uff`` and ``l2_uff`` of the learning kinds (``uff`` sampled on the record grid); none for ``pd``."""
    if not setup.params.learn:
        return {}
    uff = signals["uff"]
    return {"sup_abs_uff": np.max(np.abs(uff), axis=0), "l2_uff": np.sqrt(np.trapezoid(uff**2, time, axis=0))}


def uses_true_state(cfg: ExperimentConfig) -> bool:
    """``velocity: measured`` reads the true ``q'``: that config is an oracle (B1)."""
    return block(cfg).velocity == "measured"


def _check_step(cfg: ExperimentConfig, errors: list[ConfigIssue], warnings: list[ConfigIssue]) -> None:
    ctl, dt = block(cfg), cfg.simulation.dt
    if ctl.velocity != "dirty_derivative":
        return
    r = dt / tau_d(ctl)
    if r > RK4_REAL_STABILITY:
        errors.append(
            ConfigIssue(
                "simulation.dt",
                f"{dt:g} s is {r:.3g} times tau_d = {tau_d(ctl):g} s; RK4 is "
                f"unstable on the dirty derivative above {RK4_REAL_STABILITY}.",
                f"use dt <= {RK4_ACCURACY_WARN * tau_d(ctl):g} s, or raise controller.tau_d.",
            )
        )
    elif r > RK4_ACCURACY_WARN:
        warnings.append(
            ConfigIssue(
                "simulation.dt",
                f"{dt:g} s is {r:.3g} times tau_d = {tau_d(ctl):g} s: stable, "
                "but the dirty derivative is resolved poorly.",
                f"use dt <= {RK4_ACCURACY_WARN * tau_d(ctl):g} s.",
            )
        )


def _check_q(cfg: ExperimentConfig, errors: list[ConfigIssue]) -> None:
    ctl, sim = learning_block(cfg), cfg.simulation
    profile_dt = float(sim.profile_dt or sim.record_dt)
    n_profile = int(round(sim.T / profile_dt)) + 1
    fc = q_cutoff(ctl)
    if fc is not None and fc >= 0.5 / profile_dt:
        errors.append(
            ConfigIssue(
                "controller.q_cutoff",
                f"{fc:g} Hz is not below the Nyquist frequency "
                f"{0.5 / profile_dt:g} Hz of the profile grid (profile_dt = {profile_dt:g} s).",
                "lower q_cutoff, use none (Q = identity), or refine simulation.profile_dt.",
            )
        )
    elif fc is not None and n_profile <= 3 * (ctl.q_order + 1):
        errors.append(
            ConfigIssue(
                "controller.q_order",
                f"filtfilt pads {3 * (ctl.q_order + 1)} samples but the profile grid has only {n_profile}.",
                "lower q_order or refine simulation.profile_dt.",
            )
        )
    elif fc is not None:
        _check_q_form(ctl.q_order, fc, profile_dt, errors)
    if ctl.lead >= n_profile:
        errors.append(
            ConfigIssue(
                "controller.lead",
                f"{ctl.lead} samples is not shorter than the profile grid ({n_profile} samples).",
                "use a lead of a few samples (default 0).",
            )
        )


def _check_q_form(q_order: int, fc: float, profile_dt: float, errors: list[ConfigIssue]) -> None:
    """Refuse a Q whose ``(b, a)`` form (B2) is unstable or inaccurate: the run would diverge, ``rho`` mislead."""
    grid = frequency_grid(profile_dt)
    pole, gain_error = q_defects(q_order, fc, profile_dt, grid)
    if pole < 1.0 - Q_POLE_MARGIN and gain_error <= Q_GAIN_TOLERANCE:
        return
    what = (
        f"unstable (a pole at |z| = {pole:.6g})"
        if pole >= 1.0 - Q_POLE_MARGIN
        else f"inaccurate (its gain is off by {gain_error:.2g} against the second-order-sections form)"
    )
    lower = next((k for k in range(q_order - 1, 0, -1) if q_sound(k, fc, profile_dt, grid)), None)
    order_fix = f"q_order <= {lower}" if lower is not None else "a lower q_order"
    errors.append(
        ConfigIssue(
            "controller.q_order",
            f"{q_order} with controller.q_cutoff = {fc:g} Hz on the profile grid (profile_dt = {profile_dt:g} s) "
            f"makes the Butterworth's (b, a) form, which Q runs through filtfilt (B2), numerically {what}; "
            "Q would not be that Butterworth (a run can diverge) and rho would mean nothing.",
            f"use {order_fix} at this cutoff, or a higher controller.q_cutoff (docs/baselines.md).",
        )
    )


def inverse_inertia(cfg: ExperimentConfig) -> np.ndarray:
    """``a_i = (M(q)^-1)_ii`` at ``q = qd(0)``: the linearised, decoupled arm of B2's ``rho`` and the step check."""
    qd0 = reference_at(cfg.reference, np.array([0.0]), cfg.n_joints)[0][0]
    return np.asarray(np.diag(np.linalg.inv(robot(cfg.plant).inertia(qd0))), dtype=float)


def feedback_poles(a: float, Kp: float, Kd: float, tau_d: float) -> np.ndarray:
    """Closed-loop poles of B1's PD on the decoupled joint ``a / s^2``.

    With the dirty derivative ``Kd s / (tau_d s + 1)`` the characteristic
    polynomial is ``tau_d s^3 + s^2 + a (Kd + Kp tau_d) s + a Kp``; with
    measured velocity (``tau_d = 0``) it is ``s^2 + a Kd s + a Kp``.
    """
    if tau_d > 0.0:
        return np.roots([tau_d, 1.0, a * (Kd + Kp * tau_d), a * Kp])
    return np.roots([1.0, a * Kd, a * Kp])


def _check_gains_step(cfg: ExperimentConfig, warnings: list[ConfigIssue]) -> None:
    """Warn when B1's feedback on the linearised arm has poles that RK4 at ``dt`` cannot follow.

    Like computed torque's check (B3), but on the decoupled joint ``a_i / s^2``
    with ``a_i`` at ``qd(0)`` (:func:`inverse_inertia`, as ``rho``): the real
    arm's inertia changes along the reference and couples the joints, so this
    is a warning, not a refusal. The wrist of a six-joint arm, with a small
    inertia, is where gains that suit the base joints reach the bound.
    """
    ctl, n, dt = block(cfg), cfg.n_joints, cfg.simulation.dt
    a = inverse_inertia(cfg)
    td = 0.0 if ctl.velocity == "measured" else tau_d(ctl)
    kp, kd = per_joint(ctl.Kp, n), per_joint(ctl.Kd, n)
    for i in range(n):
        poles = feedback_poles(float(a[i]), float(kp[i]), float(kd[i]), td)
        if rk4_stable(poles * dt):
            continue
        warnings.append(
            ConfigIssue(
                "controller.Kd" if kd[i] * kd[i] * a[i] >= 4.0 * kp[i] else "controller.Kp",
                f"joint {i + 1}: on the linearised arm (a = (M^-1)_ii = {a[i]:.4g} at qd(0)) the closed loop's "
                f"poles ({', '.join(f'{p:.4g}' for p in poles)}) times dt = {dt:g} s lie outside RK4's stability "
                "region, so the run will probably diverge by the step alone.",
                f"lower controller.Kp and Kd on this joint, or use simulation.dt <= "
                f"{round_down(max_stable_step(poles))} s.",
            )
        )


def criterion(cfg: ExperimentConfig) -> Criterion:
    """B2's ``rho`` per joint for a valid, resolved config of a learning kind (:mod:`.criterion`)."""
    ctl, n = learning_block(cfg), cfg.n_joints
    sim = cfg.simulation
    profile_dt = float(sim.profile_dt or sim.record_dt)
    a = inverse_inertia(cfg)
    td = 0.0 if ctl.velocity == "measured" else tau_d(ctl)
    return convergence_criterion(
        a,
        per_joint(ctl.Kp, n),
        per_joint(ctl.Kd, n),
        per_joint(ctl.Lp, n),
        per_joint(ctl.Ld, n),
        td,
        q_coefficients(ctl.q_order, q_cutoff(ctl), profile_dt),
        profile_dt,
    )


def check(cfg: ExperimentConfig, d: Diagnostics) -> None:
    """The baseline kinds' design checks and what ``ailc validate`` prints for them (module docstring)."""
    errors, warnings = d.errors, d.warnings
    n = cfg.n_joints
    if missing_gains(cfg):
        arm = describe_arm(cfg.plant)
    for name in missing_gains(cfg):
        default = PAPER_DEFAULTS[name]
        how = (
            "a time constant in seconds"
            if name == "tau_d"
            else f"one value for all joints or {n} values, one per joint"
        )
        errors.append(
            ConfigIssue(
                f"controller.{name}",
                f"is not given; its default ({default}) holds only for the paper's arm "
                f"(two_link_planar with the paper's parameters), and {arm}.",
                f"give controller.{name}: {how} (docs/baselines.md).",
            )
        )
    if errors:
        return
    cfg = resolve(cfg)
    ctl = block(cfg)
    for name in gain_fields(ctl):
        if name != "tau_d":
            check_per_joint(f"controller.{name}", getattr(ctl, name), n, errors)
    if errors:
        return
    _check_step(cfg, errors, warnings)
    if not errors:
        _check_gains_step(cfg, warnings)
    sim = cfg.simulation
    profile_dt = float(sim.profile_dt or sim.record_dt)
    d.kind_memory_bytes = 2 * (2 if learns(ctl) else 1) * n * 8 * (int(round(sim.T / sim.record_dt)) + 1)
    d.kind_file_bytes = sim.iterations * d.kind_memory_bytes // 2
    if not learns(ctl):
        return
    _check_q(cfg, errors)
    if errors:
        return
    n_profile = int(round(sim.T / profile_dt)) + 1
    d.kind_memory_bytes += 3 * 3 * n * 8 * n_profile
    d.kind_file_bytes += 3 * n * 8 * n_profile
    c = criterion(cfg)
    d.kind_lines.append(
        (
            "rho per joint (B2)",
            "[" + ", ".join(f"{r:.4g}" for r in c.rho) + "] at [" + ", ".join(f"{f:.3g}" for f in c.freq_hz) + "] Hz",
        )
    )
    above = [
        f"joint {i + 1} ({r:.4g} at {f:.3g} Hz)"
        for i, (r, f) in enumerate(zip(c.rho, c.freq_hz, strict=True))
        if r >= 1.0
    ]
    if above:
        warnings.append(
            ConfigIssue(
                "controller",
                f"the convergence criterion rho (B2) is not below 1 on {', '.join(above)}, so monotone "
                "convergence of the linearised arm is not guaranteed (rho < 1 is sufficient, not necessary).",
                "lower Lp or Ld of those joints, raise their Kd, or lower q_cutoff below those frequencies.",
            )
        )


#: What the three kinds share: one compiled law (:mod:`.kernel`), the Python side, the checks. Their carry
#: (``uff | e_m | ed``) goes to the results file and back by the contract's defaults, part by part.
_COMMON: dict[str, Any] = dict(
    build=build,
    kernels="ailc_cli.controllers.baselines.kernel",
    initial_state=initial_state,
    hand_over=hand_over,
    metrics=metrics,
    check=check,
    resolve=resolve,
    oracle=True,
    uses_true_state=uses_true_state,
)

#: ``pd`` (B1); an oracle only with ``velocity: measured``.
PD = ControllerKind(
    name="pd",
    config=PdConfig,
    **_COMMON,
    description="PD feedback on the measured error, no learning (baselines B1); "
    "an oracle with velocity: measured (reads the true q')",
)
#: ``pd_ilc`` (B2).
PD_ILC = ControllerKind(
    name="pd_ilc",
    config=PdIlcConfig,
    metric_info=LEARNING_METRICS,
    **_COMMON,
    description="PD-type (Arimoto) ILC with a zero-phase Q filter and PD feedback (baselines B2); "
    "an oracle with velocity: measured",
)
#: ``p_ilc`` (B2 with Ld = 0).
P_ILC = ControllerKind(
    name="p_ilc",
    config=PIlcConfig,
    metric_info=LEARNING_METRICS,
    **_COMMON,
    description="P-type ILC (pd_ilc with Ld = 0) and PD feedback (baselines B2); an oracle with velocity: measured",
)
