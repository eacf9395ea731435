"""The compiled closed loop: one right-hand side and one RK4 iteration.

:func:`closed_loop_rhs` evaluates, at time ``t`` and state ``x``, every
equation of spec sections 1-7 in the order the signals depend on each other
(there is no algebraic loop: ``u`` is an output of the filter state, ``v`` a
function of the state), writes the derivative into ``dx`` and leaves every
intermediate signal in ``aux``. :func:`simulate_iteration` integrates one
trial ``[0, T]`` with fixed-step RK4, ``v`` re-evaluated at every stage
(spec 9), recording every ``record_every`` steps.

Everything here is ``numba.njit(cache=True)``: no Python objects, no
allocation inside the step loop (all buffers are made once per iteration),
no logging. Names of the per-joint rows of ``aux`` are in :mod:`.loop`.
"""

from __future__ import annotations

from collections import namedtuple

import numpy as np
from numba import njit

from .borrow import borrow
from ..plants.two_link import acceleration
from .loop import (
    JP_DIST_A, JP_DIST_PH, JP_DIST_W, JP_FRIC_C, JP_FRIC_V, JP_REF_A, JP_REF_OFF, JP_REF_PH, JP_REF_W,
    AUX_E, AUX_EA, AUX_EH, AUX_EPHI, AUX_ET, AUX_FNN, AUX_M, AUX_PHI, AUX_QD, AUX_QD_DDOT, AUX_QD_DOT,
    AUX_ROBUST, AUX_STAB, AUX_U, AUX_V, N_AUX,
)

STATUS_OK, STATUS_DIVERGED = 0, 1

#: Buffers of :func:`simulate_iteration`, made once per trial by :func:`make_scratch`.
Scratch = namedtuple(
    "Scratch", ["x", "dx", "ksum", "xs", "aux", "O3", "W_buf", "th_buf", "xin", "mu", "prev_buf", "Iu_last"]
)


@njit(cache=True, error_model="numpy")
def switch(x: float, kind: int, width: float) -> float:
    """``sgn(x)`` (kind 0, with sgn(0) = 0), ``sat(x/width)`` (1) or ``tanh(x/width)`` (2); spec 6."""
    if kind == 0:
        if x > 0.0:
            return 1.0
        if x < 0.0:
            return -1.0
        return 0.0
    if kind == 1:
        y = x / width
        return 1.0 if y > 1.0 else (-1.0 if y < -1.0 else y)
    return np.tanh(x / width)


@njit(cache=True, error_model="numpy")
def dead_zone(ea: float, phi: float) -> float:
    """``ephi = ea - phi sat(ea/phi)`` without dividing (spec 5); ``phi = 0`` gives ``ea``."""
    if ea > phi:
        return ea - phi
    if ea < -phi:
        return ea + phi
    return 0.0


@njit(cache=True, error_model="numpy")
def _profile_at(profile: np.ndarray, t: float, record_dt: float, out: np.ndarray) -> None:
    """Linear interpolation of a stored (N, k) profile at time ``t`` (spec 7)."""
    last = profile.shape[0] - 1
    s = t / record_dt
    k = int(s)
    if k >= last:
        k = last - 1
    if k < 0:
        k = 0
    f = s - k
    if f > 1.0:
        f = 1.0
    for c in range(profile.shape[1]):
        out[c] = (1.0 - f) * profile[k, c] + f * profile[k + 1, c]


@njit(cache=True, error_model="numpy")
def closed_loop_rhs(t, x, P, plant_p, joint_p, centers, sigmas, rule_table, eps, W_prev, th_prev,
                    dx, aux, O3, W_buf, th_buf, xin, mu, prev_buf):
    """Derivative of the full closed-loop state (spec 1-7), in place.

    Parameters
    ----------
    t : float
        Time in the trial, s.
    x : ndarray, shape (P.size,)
        State (layout in :mod:`.loop`).
    P : LoopParams
    plant_p, joint_p, centers, sigmas, rule_table : ndarray
        The fields of :data:`.loop.LoopArrays`.
    eps : ndarray, shape (n,)
        Boundary-layer widths of this iteration.
    W_prev, th_prev : ndarray, shape (N, M n) and (N, 2 n_theta)
        The previous iteration's profiles on the record grid (spec 7).
    dx : ndarray, shape (P.size,)
        Output: the derivative.
    aux : ndarray, shape (N_AUX, n)
        Output: every intermediate per-joint signal.
    O3, W_buf, th_buf, xin, mu, prev_buf : ndarray
        Scratch of sizes M, M n, 2 n_theta, 2n, 2n K and max(M n, 2 n_theta);
        ``W_buf`` and ``th_buf`` hold ``W(t)`` and ``theta(t)`` on return.
        (Dedicated buffers rather than slices of one: a slice is a new array
        view with reference counting, which costs more than the arithmetic.)
    """
    n, M = P.n, P.M
    # --- reference (spec 8) and errors (spec 2, 3, 5)
    for i in range(n):
        a, w = joint_p[JP_REF_A, i], joint_p[JP_REF_W, i]
        arg = w * t + joint_p[JP_REF_PH, i]
        s, c = np.sin(arg), np.cos(arg)
        aux[AUX_QD, i] = joint_p[JP_REF_OFF, i] + a * s
        aux[AUX_QD_DOT, i] = a * w * c
        aux[AUX_QD_DDOT, i] = -a * w * w * s
    decay = np.exp(-P.lam * t)
    for i in range(n):
        e = aux[AUX_QD, i] - x[P.iq + i]
        eh = x[P.ieh + i]
        et = e - eh
        ea = et + x[P.iya + i]
        phi = eps[i] * decay
        aux[AUX_E, i] = e
        aux[AUX_EH, i] = eh
        aux[AUX_ET, i] = et
        aux[AUX_EA, i] = ea
        aux[AUX_PHI, i] = phi
        aux[AUX_EPHI, i] = dead_zone(ea, phi)

    # --- filtered-FNN basis, layer 2-3 (spec 4): inputs Xh = Xd - Eh
    n_in = 2 * n
    for i in range(n):
        xin[i] = aux[AUX_QD, i] - x[P.ieh + i]
        xin[n + i] = aux[AUX_QD_DOT, i] - x[P.ieh + n + i]
    if P.rule_structure == 0:  # diagonal: O3_k = exp(-sum_i d_ik), one exp per rule
        for k in range(M):
            acc = 0.0
            for i in range(n_in):
                z = (xin[i] - centers[i, k]) / sigmas[i, k]
                acc += z * z
            O3[k] = np.exp(-acc)
    else:  # grid: memberships once, then products along the rule table
        K = P.K
        for i in range(n_in):
            for k in range(K):
                z = (xin[i] - centers[i, k]) / sigmas[i, k]
                mu[i * K + k] = np.exp(-z * z)
        for r in range(M):
            prod = 1.0
            for i in range(n_in):
                prod *= mu[i * K + rule_table[r, i]]
            O3[r] = prod

    # --- normalization signal and regressor Y = [1, m] (spec 5)
    # --- weights W(t), theta(t): states, or algebraic for gamma = 1 (spec 7)
    if P.W_algebraic:
        _profile_at(W_prev, t, P.record_dt, W_buf)
        inv = 1.0 / (1.0 + P.leak)
        for k in range(M):
            xk = x[P.ixi + k]
            for i in range(n):
                W_buf[k * n + i] = (W_buf[k * n + i] + P.b1 * xk * aux[AUX_EPHI, i]) * inv
    else:
        for c in range(M * n):
            W_buf[c] = x[P.iW + c]
    if P.theta_algebraic:
        _profile_at(th_prev, t, P.record_dt, th_buf)
        inv = 1.0 / (1.0 + P.leak)
        for c in range(P.n_theta):
            if P.theta_per_joint:
                a = abs(aux[AUX_EPHI, c])
            else:
                a = 0.0
                for i in range(n):
                    a += abs(aux[AUX_EPHI, i])
            mc = x[P.im + (c if P.m_per_joint else 0)]
            th_buf[c] = (th_buf[c] + P.b2 * a) * inv
            th_buf[P.n_theta + c] = (th_buf[P.n_theta + c] + P.b2 * mc * a) * inv
    else:
        for c in range(2 * P.n_theta):
            th_buf[c] = x[P.ith + c]

    # --- control law (spec 6): v = W^T xi + sgn(ephi) theta^T Y + ephi Y^T Y
    for i in range(n):
        fnn = 0.0
        for k in range(M):
            fnn += W_buf[k * n + i] * x[P.ixi + k]
        m_i = x[P.im + (i if P.m_per_joint else 0)]
        c = i if P.theta_per_joint else 0
        ephi = aux[AUX_EPHI, i]
        robust = switch(ephi, P.switching, P.width) * (th_buf[c] + th_buf[P.n_theta + c] * m_i)
        stab = ephi * (1.0 + m_i * m_i)
        aux[AUX_FNN, i] = fnn
        aux[AUX_ROBUST, i] = robust
        aux[AUX_STAB, i] = stab
        aux[AUX_V, i] = fnn + robust + stab
        aux[AUX_M, i] = m_i
        aux[AUX_U, i] = x[P.iubd + i] + P.l0 * x[P.iub + i]  # u = L(s)[ubar] (spec 5)

    # --- plant (spec 1): D q'' + C q' + G + F(q') = u + d
    for i in range(n):
        qd_i = x[P.iqd + i]
        sgn_qd = 1.0 if qd_i > 0.0 else (-1.0 if qd_i < 0.0 else 0.0)
        tq = aux[AUX_U, i] - joint_p[JP_FRIC_V, i] * qd_i - joint_p[JP_FRIC_C, i] * sgn_qd
        if P.dist_kind == 1:
            tq += joint_p[JP_DIST_A, i] * np.sin(joint_p[JP_DIST_W, i] * t + joint_p[JP_DIST_PH, i])
        xin[i] = tq  # xin is free again: reuse it for the net torque
        dx[P.iq + i] = qd_i
    acceleration(x, P.iq, P.iqd, xin, plant_p, dx, P.iqd)

    # --- observer (spec 3): Eh' = Ac Eh + Ko (e - eh)
    for i in range(n):
        eh, ehd = x[P.ieh + i], x[P.ieh + n + i]
        et = aux[AUX_ET, i]
        dx[P.ieh + i] = ehd + P.k1o * et
        dx[P.ieh + n + i] = -P.k2c * eh - P.k1c * ehd + P.k2o * et

    # --- filtered basis xi = (1/L(s))[O3] (spec 4)
    for k in range(M):
        dx[P.ixi + k] = -P.l0 * x[P.ixi + k] + O3[k]

    # --- ubar = (1/F(tau s))[v], ya = (1/l(s))[ubar - v] (spec 5)
    tau2 = P.tau * P.tau
    for i in range(n):
        ub, ubd, v = x[P.iub + i], x[P.iubd + i], aux[AUX_V, i]
        dx[P.iub + i] = ubd
        dx[P.iubd + i] = (v - ub - 2.0 * P.tau * ubd) / tau2
        dx[P.iya + i] = -P.lam * x[P.iya + i] + (ub - v)

    # --- normalization m' = -delta1 (m - 1) + delta2 ||s|| (spec 5)
    if P.m_per_joint:
        for i in range(n):
            if P.norm_signal == 0:
                s_i = x[P.iub + i]
            elif P.norm_signal == 1:
                s_i = aux[AUX_V, i]
            else:
                s_i = aux[AUX_U, i]
            dx[P.im + i] = -P.delta1 * (x[P.im + i] - 1.0) + P.delta2 * abs(s_i)
    else:
        acc = 0.0
        for i in range(n):
            if P.norm_signal == 0:
                s_i = x[P.iub + i]
            elif P.norm_signal == 1:
                s_i = aux[AUX_V, i]
            else:
                s_i = aux[AUX_U, i]
            acc += s_i * s_i
        dx[P.im] = -P.delta1 * (x[P.im] - 1.0) + P.delta2 * np.sqrt(acc)

    # --- adaptive laws (spec 7), gamma < 1:
    #     (1 - g) W' = -g W + g W_prev(t) + b1 xi ephi^T - leak W
    if not P.W_algebraic:
        inv = 1.0 / (1.0 - P.g1)
        if P.g1 > 0.0:
            _profile_at(W_prev, t, P.record_dt, prev_buf)
        for k in range(M):
            xk = x[P.ixi + k]
            for i in range(n):
                c = k * n + i
                w = x[P.iW + c]
                r = P.b1 * xk * aux[AUX_EPHI, i] - P.leak * w
                if P.g1 > 0.0:
                    r += P.g1 * (prev_buf[c] - w)
                dx[P.iW + c] = r * inv
    if not P.theta_algebraic:
        inv = 1.0 / (1.0 - P.g2)
        nt = P.n_theta
        if P.g2 > 0.0:
            _profile_at(th_prev, t, P.record_dt, prev_buf)
        for c in range(nt):
            if P.theta_per_joint:
                a = abs(aux[AUX_EPHI, c])
            else:
                a = 0.0
                for i in range(n):
                    a += abs(aux[AUX_EPHI, i])
            mc = x[P.im + (c if P.m_per_joint else 0)]
            for row in range(2):
                idx = row * nt + c
                th = x[P.ith + idx]
                y = 1.0 if row == 0 else mc
                r = P.b2 * y * a - P.leak * th
                if P.g2 > 0.0:
                    r += P.g2 * (prev_buf[idx] - th)
                dx[P.ith + idx] = r * inv

    # --- quadrature states: int u dt, int ephi^2 dt
    for i in range(n):
        dx[P.iIu + i] = aux[AUX_U, i]
        dx[P.iIe + i] = aux[AUX_EPHI, i] * aux[AUX_EPHI, i]


@njit(cache=True, error_model="numpy")
def _record(k, x, P, aux, W_buf, th_buf, Iu_last, sig, m_out, W_out, th_out):
    n = P.n
    for i in range(n):
        sig[0, k, i] = x[P.iq + i]
        sig[1, k, i] = x[P.iqd + i]
        sig[2, k, i] = aux[AUX_E, i]
        sig[3, k, i] = aux[AUX_EH, i]
        sig[4, k, i] = aux[AUX_ET, i]
        sig[5, k, i] = aux[AUX_EA, i]
        sig[6, k, i] = aux[AUX_PHI, i]
        sig[7, k, i] = aux[AUX_EPHI, i]
        sig[8, k, i] = aux[AUX_V, i]
        if k == 0:
            sig[9, k, i] = aux[AUX_U, i]
        else:  # interval average over [t_(k-1), t_k] (spec 9)
            sig[9, k, i] = (x[P.iIu + i] - Iu_last[i]) / P.record_dt
        Iu_last[i] = x[P.iIu + i]
        sig[10, k, i] = aux[AUX_FNN, i]
        sig[11, k, i] = aux[AUX_ROBUST, i]
        sig[12, k, i] = aux[AUX_STAB, i]
    for c in range(P.n_m):
        m_out[k, c] = x[P.im + c]
    for c in range(W_out.shape[1]):
        W_out[k, c] = W_buf[c]
    for c in range(th_out.shape[1]):
        th_out[k, c] = th_buf[c]


@njit(cache=True, error_model="numpy")
def _healthy(x, P) -> bool:
    for c in range(x.shape[0]):
        if not np.isfinite(x[c]):
            return False
    for i in range(P.n):
        if abs(x[P.iq + i]) > P.q_bound:
            return False
    return True


def make_scratch(P: "LoopParams") -> Scratch:
    """Every buffer :func:`simulate_iteration` needs, allocated once, in Python."""
    n, S = P.n, P.size
    return Scratch(
        x=np.empty(S), dx=np.empty(S), ksum=np.empty(S), xs=np.empty(S),
        aux=np.zeros((N_AUX, n)), O3=np.empty(P.M), W_buf=np.empty(P.M * n), th_buf=np.empty(2 * P.n_theta),
        xin=np.empty(2 * n), mu=np.empty(2 * n * P.K), prev_buf=np.empty(max(P.M * n, 2 * P.n_theta)),
        Iu_last=np.zeros(n),
    )


@njit(cache=True, error_model="numpy")
def simulate_iteration(P, A, B, x0, eps, W_prev, th_prev, sig, m_out, W_out, th_out, x_final):
    """Integrate one trial over ``[0, T]`` with RK4 (spec 9).

    Parameters
    ----------
    P : LoopParams
    A : LoopArrays
    B : Scratch
        Buffers from :func:`make_scratch`; their contents on entry do not
        matter. Allocated by the caller so that the loop allocates nothing
        and every array it borrows (:mod:`.borrow`) outlives the call.
    x0 : ndarray, shape (P.size,)
        Initial state: ``q_j(0)``, ``q_j'(0)``, ``m(0) = 1``, ``W_j(0)``,
        ``theta_j(0)``; zero elsewhere (spec 3-5).
    eps : ndarray, shape (n,)
        Boundary-layer widths ``eps_ij``.
    W_prev, th_prev : ndarray, shape (N, M n), (N, 2 n_theta)
        Previous iteration's profiles (``W_0(t) = W0``, ``theta_0(t) = theta0``).
    sig : ndarray, shape (13, N, n)
        Output: the signals of :data:`.loop.RECORDED`.
    m_out : ndarray, shape (N, n_m)
    W_out, th_out : ndarray, same shapes as ``W_prev``, ``th_prev``
        Output: this iteration's profiles.
    x_final : ndarray, shape (P.size,)
        Output: the state at the last step taken.

    Returns
    -------
    status : int
        ``STATUS_OK`` or ``STATUS_DIVERGED`` (non-finite state or
        ``|q| > q_bound``).
    k_last : int
        Index of the last sample recorded (``N - 1`` when complete).
    """
    S = P.size
    x, dx, ksum, xs = borrow(B.x), borrow(B.dx), borrow(B.ksum), borrow(B.xs)
    aux, O3, W_buf, th_buf = borrow(B.aux), borrow(B.O3), borrow(B.W_buf), borrow(B.th_buf)
    xin, mu, prev_buf, Iu_last = borrow(B.xin), borrow(B.mu), borrow(B.prev_buf), borrow(B.Iu_last)
    plant_p, joint_p = borrow(A.plant_p), borrow(A.joint_p)
    centers, sigmas, rule_table = borrow(A.centers), borrow(A.sigmas), borrow(A.rule_table)
    eps, W_prev, th_prev = borrow(eps), borrow(W_prev), borrow(th_prev)
    sig, m_out, W_out, th_out = borrow(sig), borrow(m_out), borrow(W_out), borrow(th_out)
    for c in range(S):
        x[c] = x0[c]
    for i in range(P.n):
        Iu_last[i] = 0.0
    dt = P.dt
    half = 0.5 * dt
    sixth = dt / 6.0
    n_steps = (P.n_samples - 1) * P.record_every

    # Two call sites of the right-hand side: stage 1, which is also the
    # evaluation recorded at sample times, and stages 2-4.
    step = 0
    k = 0
    while True:
        t = step * dt
        closed_loop_rhs(t, x, P, plant_p, joint_p, centers, sigmas, rule_table, eps, W_prev, th_prev,
                        dx, aux, O3, W_buf, th_buf, xin, mu, prev_buf)
        if step % P.record_every == 0:
            if not _healthy(x, P):
                x_final[:] = x
                return STATUS_DIVERGED, max(k - 1, 0)
            _record(k, x, P, aux, W_buf, th_buf, Iu_last, sig, m_out, W_out, th_out)
            k += 1
            if step == n_steps:
                break
        for c in range(S):
            ksum[c] = dx[c]
            xs[c] = x[c] + half * dx[c]
        for stage in range(2, 5):
            ts = t + dt if stage == 4 else t + half
            closed_loop_rhs(ts, xs, P, plant_p, joint_p, centers, sigmas, rule_table, eps, W_prev, th_prev,
                            dx, aux, O3, W_buf, th_buf, xin, mu, prev_buf)
            if stage < 4:
                h = dt if stage == 3 else half
                for c in range(S):
                    ksum[c] += 2.0 * dx[c]
                    xs[c] = x[c] + h * dx[c]
            else:
                for c in range(S):
                    ksum[c] += dx[c]
        for c in range(S):
            x[c] += sixth * ksum[c]
        step += 1
    x_final[:] = x
    return STATUS_OK, P.n_samples - 1
