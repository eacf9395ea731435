"""The paper's controller behind the controller contract: its registry entry, layout, carry, metrics (spec 2-10).

:data:`KIND` is what the registry loads: the config block (:mod:`.config`),
the metric info and the Python side, without numba; the compiled functions
are :mod:`.kernel`'s, imported when the engine first needs them.
:func:`build` lays out the states, time signals and recorded columns that
:mod:`.kernel` reads (its docstring has the picture) and turns the config
into plain data. The iteration-domain part of spec 7 lives here too: the
first trial reads ``W_0(t) = W0``, ``theta_0(t) = theta0``; trial ``j``
starts from ``W_j(0) = W_(j-1)(T)``, ``theta_j(0) = theta_(j-1)(T)`` and its
laws read trial ``j - 1``'s profiles.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from ...config.schema import ExperimentConfig, Simulation
from ...metrics import MetricInfo, euclidean_norm
from ...schedule import boundary_widths
from ..base import CarryInfo, ControllerKind, ControllerSetup, Offsets, SignalInfo
from .config import AilcFfnn
from .design import build_layout, observer_gains, scratch_size
from .diagnostics import block, check, per_joint_pairs, resolve
from .params import DOT_VECTORISE_FROM, LINE, N_AUX, NORM_SIGNAL, SWITCHING, Arrays, Params, Work

#: Recorded signals, in column order (:func:`.kernel.record`).
SIGNALS = (
    ("e_hat", "observer output eh = C^T Eh", "rad"),
    ("e_tilde", "output observation error et = e - eh", "rad"),
    ("ea", "augmented error ea = et + ya", "rad"),
    ("phi", "boundary layer phi = eps exp(-lam t)", "rad"),
    ("ephi", "dead-zone error ephi = ea - phi sat(ea / phi)", "rad"),
    ("v", "control law v = W^T xi + robust + stab (before the averaging filter)", "N m"),
    ("fnn", "filtered-FNN term W^T xi", "N m"),
    ("robust", "robust learning term sgn(ephi) theta^T Y", "N m"),
    ("stab", "stabilization term ephi Y^T Y", "N m"),
)

METRICS = (
    MetricInfo("sup_abs_ephi", "sup_t |ephi_ij(t)|, the dead-zone error"),
    MetricInfo("int_ephi_sq", "int_0^T ephi_ij^2 dt (integrated by RK4 with the loop)"),
    MetricInfo("ea_in_layer", "fraction of samples with |ea_ij| <= phi_ij + in_layer_tol"),
    MetricInfo("sup_abs_fnn", "sup_t |(W^T xi)_i|, the filtered-FNN term"),
    MetricInfo("sup_abs_robust", "sup_t |sgn(ephi_i) theta^T Y|, the robust learning term"),
    MetricInfo("sup_abs_stab", "sup_t |ephi_i Y^T Y|, the stabilization term"),
    MetricInfo("norm_W", "Frobenius norm ||W_j(T)||", per_joint=False),
    MetricInfo("norm_theta", "Euclidean norm ||theta_j(T)||", per_joint=False),
    MetricInfo(
        "theta_1", "theta_j(T) entry multiplying 1 in Y = [1, m] (per joint if robust.per_joint)", per_joint=False
    ),
    MetricInfo(
        "theta_m", "theta_j(T) entry multiplying m in Y = [1, m] (per joint if robust.per_joint)", per_joint=False
    ),
    MetricInfo("max_m", "max_t m_j(t), the normalization signal", per_joint=False),
)


def weights_to_loop(W: np.ndarray) -> np.ndarray:
    """Weights shaped (..., M, n) in the loop's order, shaped (..., n M) and contiguous (see :mod:`.kernel`)."""
    W = np.asarray(W, dtype=float)
    return np.ascontiguousarray(np.swapaxes(W, -1, -2)).reshape(*W.shape[:-2], -1)


def weights_from_loop(w: np.ndarray, M: int, n: int) -> np.ndarray:
    """Inverse of :func:`weights_to_loop`: (..., n M) in the loop's order to (..., M, n), contiguous."""
    w = np.asarray(w, dtype=float)
    return np.ascontiguousarray(np.swapaxes(w.reshape(*w.shape[:-1], n, M), -1, -2))


def theta0_matrix(ctl: AilcFfnn, n: int) -> np.ndarray:
    """``theta_0`` as a (2, n_theta) array: rows multiply ``Y = [1, m]``."""
    n_theta = n if ctl.robust.per_joint else 1
    th = ctl.robust.theta0
    if isinstance(th, (int, float)):
        return np.full((2, n_theta), float(th))
    a = np.asarray(th, dtype=float)
    if a.ndim == 1:
        return np.tile(a[:, None], (1, n_theta))
    return a.copy()


def build(
    cfg: ExperimentConfig,
    base: Offsets,
    *,
    dt: float,
    profile_dt: float,
    aligned: Callable[..., np.ndarray] = np.zeros,
    fuse: bool = True,
) -> ControllerSetup:
    """The paper's controller for ``cfg`` as plain data (contract: :mod:`ailc_cli.controllers.base`).

    Parameters
    ----------
    cfg : ExperimentConfig
        Validated and resolved (``Ko`` numeric).
    base : Offsets
        Where its blocks start in the engine's state, time-signal row and record row.
    dt, profile_dt : float
        The step and the profile grid, s.
    aligned : callable
        Allocator of zeroed, cache-line-aligned float64 buffers (the engine's).
    fuse : bool
        Allow the fused RK4 path for long blocks (tests turn it off to compare with plain ``f(t, x)``).
    """
    ctl, n = block(cfg), cfg.n_joints
    fnn = build_layout(ctl.fnn, n)
    M = fnn.n_rules
    n_m = n if ctl.normalization.per_joint else 1
    n_theta = n if ctl.robust.per_joint else 1
    W_alg = ctl.adaptation.gamma1 >= 1.0
    th_alg = ctl.adaptation.gamma2 >= 1.0

    sizes = [
        ("ieh", 2 * n),
        ("iub", n),
        ("iubd", n),
        ("iya", n),
        ("im", n_m),
        ("ith", 0 if th_alg else 2 * n_theta),
        ("iIe", n),
        ("ixi", M),
        ("iW", 0 if W_alg else M * n),
    ]
    off: dict[str, int] = {}
    pads: list[tuple[int, int]] = []  # (start, length) of the padding before each O(M) block
    pos = base.state
    for name, size in sizes:
        if name in ("ixi", "iW"):
            pads.append((pos, -pos % LINE))
            pos += pads[-1][1]
        off[name] = pos
        pos += size

    ts_phi = base.time_signal
    ts_W = -(-(ts_phi + n) // LINE) * LINE  # the W profile starts a cache line, as in the state
    ts_end = ts_W + M * n + 2 * n_theta
    k12 = per_joint_pairs(ctl.observer.Kc, n)
    kc = np.array([observer_gains(row) for row in k12])
    ko = per_joint_pairs(ctl.observer.Ko, n)
    g1, g2 = float(ctl.adaptation.gamma1), float(ctl.adaptation.gamma2)
    fuse_on = bool(fuse and not W_alg and M >= DOT_VECTORISE_FROM)
    params = Params(
        n=n,
        M=M,
        n_m=n_m,
        n_theta=n_theta,
        **off,
        ipad_xi=pads[0][0],
        npad_xi=pads[0][1],
        ipad_W=pads[1][0],
        npad_W=pads[1][1],
        ts_qd=base.reference,
        ts_qd_dot=base.reference + n,
        ts_phi=ts_phi,
        ts_W=ts_W,
        ts_th=ts_W + M * n,
        ts_W_used=bool(W_alg or g1 > 0.0),
        ts_th_used=bool(th_alg or g2 > 0.0),
        rec=base.record,
        lam=float(ctl.lam),
        l0=float(ctl.l0),
        tau=float(ctl.tau),
        delta1=float(ctl.normalization.delta1),
        delta2=float(ctl.normalization.delta2),
        norm_signal=NORM_SIGNAL[ctl.normalization.signal],
        m_per_joint=bool(ctl.normalization.per_joint),
        K=int(fnn.centers.shape[1]),
        rule_structure=int(fnn.structure),
        fnn_uniform=bool(fnn.uniform),
        switching=SWITCHING[ctl.robust.switching],
        width=float(ctl.robust.width),
        theta_per_joint=bool(ctl.robust.per_joint),
        g1=g1,
        g2=g2,
        b1=float(ctl.adaptation.beta1),
        b2=float(ctl.adaptation.beta2),
        leak=float(ctl.adaptation.leakage),
        W_algebraic=bool(W_alg),
        theta_algebraic=bool(th_alg),
        W_rate_scale=0.0 if W_alg else 1.0 / (1.0 - g1),
        theta_rate_scale=0.0 if th_alg else 1.0 / (1.0 - g2),
        leak_keep=1.0 / (1.0 + ctl.adaptation.leakage),
        inv_profile_dt=1.0 / profile_dt,
        fuse=fuse_on,
    )
    c = np.ascontiguousarray
    arrays = Arrays(
        k1c=c(kc[:, 0]),
        k2c=c(kc[:, 1]),
        k1o=c(ko[:, 0]),
        k2o=c(ko[:, 1]),
        centers=c(fnn.centers),
        inv_sigmas=c(1.0 / fnn.sigmas),
        rule_table=fnn.rule_table,
        fnn_chain=c(fnn.chain, dtype=float),
    )
    work = Work(
        aux=aligned((N_AUX, n)),
        O3=aligned(M),
        W_buf=aligned(M * n),
        th_buf=aligned(2 * n_theta),
        xin=aligned(2 * n),
        mu=aligned(scratch_size(fnn)),
        eps=aligned(n),
    )
    signals = tuple(SignalInfo(name, n, desc, units) for name, desc, units in SIGNALS) + (
        SignalInfo("m", n_m, "normalization signal m(t)", ""),
    )
    carry = (
        CarryInfo("W", (M, n), "FNN weights W (spec 4, 7)"),
        CarryInfo("theta", (2, n_theta), "robust parameters theta; rows multiply Y = [1, m] (spec 6, 7)"),
    )
    J = cfg.simulation.iterations
    eps = boundary_widths(cfg.initial_conditions, cfg.reference, n, J)
    W0 = np.full((M, n), float(ctl.fnn.W0))
    return ControllerSetup(
        params=params,
        arrays=arrays,
        work=work,
        n_states=pos - base.state,
        n_time_signals=ts_end - ts_phi,
        signals=signals,
        carry=carry,
        reads_carry=bool(params.ts_W_used or params.ts_th_used),
        fused_from=off["ixi"] if fuse_on else None,
        extra={
            "eps": eps,
            "W0": W0,
            "theta0": theta0_matrix(ctl, n),
            "n_rules": M,
            "output_initial_state": ctl.observer.initial_state == "output",
        },
    )


def initial_carry(setup: ControllerSetup, n_profile: int) -> np.ndarray:
    """What the first trial's laws read: ``W_0(t) = W0``, ``theta_0(t) = theta0`` on the profile grid."""
    row = np.concatenate([weights_to_loop(setup.extra["W0"]), setup.extra["theta0"].reshape(-1)])
    return np.ascontiguousarray(np.broadcast_to(row, (n_profile, row.size)).copy())


def initial_state(
    setup: ControllerSetup, j: int, x0: np.ndarray, y0: np.ndarray, e0: np.ndarray, carry_prev: np.ndarray
) -> None:
    """Trial ``j``'s controller states at ``t = 0`` (spec 3-7), into ``x0``; sets its boundary layer.

    ``m(0) = 1``; ``Eh(0) = 0`` [choice] or ``eh(0) = e(0)``; ``W_j(0) = W_(j-1)(T)``,
    ``theta_j(0) = theta_(j-1)(T)`` (the last row of ``carry_prev``; unused for an algebraic law).
    """
    P = setup.params
    n, M, nW = P.n, P.M, P.M * P.n
    x0[P.im : P.im + P.n_m] = 1.0
    if setup.extra["output_initial_state"]:
        x0[P.ieh : P.ieh + n] = e0
    if not P.W_algebraic:
        x0[P.iW : P.iW + M * n] = carry_prev[-1, :nW]
    if not P.theta_algebraic:
        x0[P.ith : P.ith + 2 * P.n_theta] = carry_prev[-1, nW:]
    setup.work.eps[:] = setup.extra["eps"][j - 1]


def carry_arrays(setup: ControllerSetup, rows: np.ndarray) -> dict[str, np.ndarray]:
    """Carry rows (..., M n + 2 n_theta) as ``W`` (..., M, n) and ``theta`` (..., 2, n_theta)."""
    P = setup.params
    nW = P.M * P.n
    return {
        "W": weights_from_loop(rows[..., :nW], P.M, P.n),
        "theta": np.ascontiguousarray(rows[..., nW:].reshape(*rows.shape[:-1], 2, P.n_theta)),
    }


def carry_from_arrays(setup: ControllerSetup, arrays: dict[str, np.ndarray]) -> np.ndarray:
    """Inverse of :func:`carry_arrays` (``--resume`` reads the stored profiles back)."""
    P = setup.params
    W = weights_to_loop(np.asarray(arrays["W"], dtype=float))
    th = np.asarray(arrays["theta"], dtype=float).reshape(*W.shape[:-1], 2 * P.n_theta)
    return np.ascontiguousarray(np.concatenate([W, th], axis=-1))


def metrics(
    setup: ControllerSetup,
    time: np.ndarray,
    signals: dict[str, np.ndarray],
    carry_T: dict[str, np.ndarray],
    x_final: np.ndarray,
    sim: Simulation,
) -> dict[str, np.ndarray | np.float64]:
    """The paper controller's own metrics of spec 10 (the common ones are :mod:`ailc_cli.metrics`')."""
    P = setup.params
    ephi, ea, phi = signals["ephi"], signals["ea"], signals["phi"]
    theta_T = np.asarray(carry_T["theta"])

    def squeeze(a: np.ndarray) -> np.ndarray:  # one theta pair for all joints: a scalar per iteration
        return a[0] if theta_T.shape[1] == 1 else a

    return {
        "sup_abs_ephi": np.max(np.abs(ephi), axis=0),
        "int_ephi_sq": np.asarray(x_final[P.iIe : P.iIe + P.n], dtype=float).copy(),
        "ea_in_layer": np.mean(np.abs(ea) <= phi + sim.in_layer_tol, axis=0),
        "sup_abs_fnn": np.max(np.abs(signals["fnn"]), axis=0),
        "sup_abs_robust": np.max(np.abs(signals["robust"]), axis=0),
        "sup_abs_stab": np.max(np.abs(signals["stab"]), axis=0),
        "norm_W": euclidean_norm(carry_T["W"]),
        "norm_theta": euclidean_norm(theta_T),
        "theta_1": squeeze(theta_T[0]).copy(),
        "theta_m": squeeze(theta_T[1]).copy(),
        "max_m": np.float64(np.max(signals["m"])),
    }


#: The registry entry of the paper's controller (declared in :data:`ailc_cli.registry.CONTROLLERS`). Its
#: trials hand their profiles over as they are (spec 7): the default ``hand_over``, the identity.
KIND = ControllerKind(
    name="ailc_ffnn",
    config=AilcFfnn,
    build=build,
    kernels="ailc_cli.controllers.ailc_ffnn.kernel",
    initial_state=initial_state,
    initial_carry=initial_carry,
    carry_arrays=carry_arrays,
    carry_from_arrays=carry_from_arrays,
    metrics=metrics,
    metric_info=METRICS,
    headline="int_ephi_sq",
    check=check,
    resolve=resolve,
    description="observer-based AILC with a filtered fuzzy neural network (the paper's controller, spec 2-7)",
)
