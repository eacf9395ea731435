"""The paper's controller as compiled functions of the controller contract (spec 2-7), loaded on first use.

:func:`fused_rhs` evaluates, from the time signals, the measured positions and the
controller's states, every equation of spec sections 2-7 in the order the
signals depend on each other (there is no algebraic loop: ``u`` is an output
of the filter state, ``v`` a function of the state) and writes the
derivatives of the controller's states and the torque ``u``. The engine adds
the plant (spec 1) around it (:mod:`ailc_cli.engine.stepper`).

States (absolute offsets in :data:`~.params.Params`, laid out by :mod:`.kind`)::

    Eh = [eh; eh'] (2n) | ubar (n) | ubar' (n) | ya (n) | m (1 or n)
    | theta (2 n_theta, if gamma2 < 1) | int ephi^2 dt (n)
    | pad | xi (M) | pad | W (M n, if gamma1 < 1)

``xi`` and ``W`` come last and start on a cache line (:data:`~.params.LINE`), so that
when RK4 takes them through their stages inside :func:`fused_rhs` (grid rules:
the setup's ``fused_from`` is ``ixi``, the contract's fused extension) the
generic update stops where they start and their vector loops never straddle
two lines. ``W`` (the (M, n) weight matrix of
spec 4) is stored joint by joint: entry ``(k, i)`` at ``iW + i M + k``; the
carried profiles use the same order ([W (M n) | theta (2 n_theta)] per row).

Time signals (from ``ts_base``)::

    phi (n) | pad | W_(j-1)(t) (M n) | theta_(j-1)(t) (2 n_theta)

Recorded columns (from ``rec``), n each but ``m``:
``e_hat, e_tilde, ea, phi, ephi, v, fnn, robust, stab, m``.

What made this fast (measured with ``benchmarks/bench_engine.py``): the
per-stage blocks are inlined (:data:`ailc_cli.jit.stage_block`), time-only
inputs are computed twice per step instead of four times, ``W`` is stored
joint by joint so that its loops vectorise, and for M >= 64 rules (grid) the
weights and the basis go through each RK4 stage inside the passes that
evaluate their laws (:func:`_weight_column_stage`, :func:`_basis_stage`).
"""

from __future__ import annotations

import numpy as np

from ...jit import loop_kernel, stage_block, vector_kernel
from ..profile import profile_at
from .adaptive_law import adaptive_rate_row, adaptive_rate_scaled, iteration_update_row, iteration_update_scaled
from .boundary_layer import dead_zone, layer_decay
from .control_law import control_terms
from .filters import augmented_derivative, averaging_filter_derivative, averaging_filter_output, basis_filter_derivative
from .fnn import rule_layer
from .normalization import normalization_derivative
from .observer import observer_derivative
from .params import (
    AUX_EA,
    AUX_EH,
    AUX_EPHI,
    AUX_ET,
    AUX_FNN,
    AUX_PHI,
    AUX_ROBUST,
    AUX_STAB,
    AUX_V,
    DOT_VECTORISE_FROM,
)


@loop_kernel
def time_signals(t, CP, CA, CW, carry_prev, ts):
    """The boundary layer ``phi_i = eps_i exp(-lam t)`` (spec 5) and, when the laws read them,
    the previous iteration's profiles ``W_(j-1)(t)``, ``theta_(j-1)(t)`` (spec 7), into ``ts``."""
    decay = layer_decay(CP.lam, t)
    for i in range(CP.n):
        ts[CP.ts_phi + i] = CW.eps[i] * decay
    nW = CP.M * CP.n
    if CP.ts_W_used:
        profile_at(carry_prev, 0, nW, t, CP.inv_profile_dt, ts, CP.ts_W)
    if CP.ts_th_used:
        profile_at(carry_prev, nW, nW + 2 * CP.n_theta, t, CP.inv_profile_dt, ts, CP.ts_th)


@stage_block
def rhs(ts, y, x, CP, CA, CW, dx, u):
    """The controller's part of ``f(t, x)`` (spec 2-7): :func:`fused_rhs` at ``rk_stage = 0``."""
    fused_rhs(ts, y, x, CP, CA, CW, dx, u, 0, 0.0, x, x, x)


@stage_block
def fused_rhs(ts, y, x, CP, CA, CW, dx, u, rk_stage, rk_coef, x_base, ksum, xs_next):
    """The controller's part of ``f(t, x)`` (spec 2-7), with the fused extension of the contract.

    ``rk_stage = 0``: write every derivative into ``dx`` (:func:`rhs`). From
    the stepper, ``rk_stage`` is the RK4 stage (1-4); when ``CP.fuse`` (grid
    rules: :func:`.kind.build` then sets the setup's ``fused_from`` to
    ``ixi``), the ``W`` and ``xi`` blocks are taken through that stage here,
    in the passes that evaluate their laws, with coefficient ``rk_coef``
    (:func:`_weight_column_stage` has the table), and their entries of
    ``dx`` are not written. For such long blocks (M >=
    :data:`~.params.DOT_VECTORISE_FROM` rules) one pass over W per stage
    evaluates ``W^T xi``, the weight law and the stage's RK4 update, and one
    over ``xi`` its filter and update: less memory moved than the laws, the
    product and the generic update apart.
    """
    n, M = CP.n, CP.M
    aux, O3, W_buf, th_buf, xin = CW.aux, CW.O3, CW.W_buf, CW.th_buf, CW.xin
    # --- errors (spec 2, 3, 5), from the measured positions y
    for i in range(n):
        e = ts[CP.ts_qd + i] - y[i]
        eh = x[CP.ieh + i]
        et = e - eh
        ea = et + x[CP.iya + i]
        phi = ts[CP.ts_phi + i]
        aux[AUX_EH, i] = eh
        aux[AUX_ET, i] = et
        aux[AUX_EA, i] = ea
        aux[AUX_PHI, i] = phi
        aux[AUX_EPHI, i] = dead_zone(ea, phi)

    # --- filtered-FNN basis (spec 4): inputs Xh = Xd - Eh, rules O3(Xh)
    for i in range(n):
        xin[i] = ts[CP.ts_qd + i] - x[CP.ieh + i]
        xin[n + i] = ts[CP.ts_qd_dot + i] - x[CP.ieh + n + i]
    rule_layer(
        xin, CA.centers, CA.inv_sigmas, CA.rule_table, CP.rule_structure, CW.mu, O3, CP.fnn_uniform, CA.fnn_chain
    )

    # --- W(t), theta(t): states, or the algebraic law for gamma = 1 (spec 7)
    xi = x[CP.ixi : CP.ixi + M]
    keep = CP.leak_keep
    if CP.W_algebraic:
        for i in range(n):
            iteration_update_row(
                ts[CP.ts_W + i * M : CP.ts_W + (i + 1) * M],
                xi,
                CP.b1 * aux[AUX_EPHI, i],
                keep,
                W_buf[i * M : (i + 1) * M],
            )
    nt = CP.n_theta
    if CP.theta_algebraic:
        for c in range(nt):
            d1, dm = _theta_drive(x, aux, CP, c)
            th_buf[c] = iteration_update_scaled(ts[CP.ts_th + c], CP.b2 * d1, keep)
            th_buf[nt + c] = iteration_update_scaled(ts[CP.ts_th + nt + c], CP.b2 * dm, keep)
    else:
        for c in range(2 * nt):
            th_buf[c] = x[CP.ith + c]

    # --- control law (spec 6) and torque u = (L(s)/F(tau s))[v] (spec 5)
    W = W_buf if CP.W_algebraic else x[CP.iW : CP.iW + n * M]
    fused = rk_stage > 0 and CP.fuse
    for i in range(n):
        if fused:  # (W^T xi)_i, and column i of W through this RK4 stage (spec 7, 9)
            a, b = CP.iW + i * M, CP.ts_W + i * M
            fnn = _weight_column_stage(
                rk_stage,
                rk_coef,
                x[a : a + M],
                ts[b : b + M],
                xi,
                CP.b1 * aux[AUX_EPHI, i],
                CP.g1,
                CP.leak,
                CP.W_rate_scale,
                x_base[a : a + M],
                ksum[a : a + M],
                xs_next[a : a + M],
            )
        else:
            fnn = _dot(W[i * M : (i + 1) * M], xi)  # (W^T xi)_i
        aux[AUX_FNN, i] = fnn
        m_i = x[CP.im + (i if CP.m_per_joint else 0)]
        c = i if CP.theta_per_joint else 0
        robust, stab, v = control_terms(fnn, aux[AUX_EPHI, i], th_buf[c], th_buf[nt + c], m_i, CP.switching, CP.width)
        aux[AUX_ROBUST, i] = robust
        aux[AUX_STAB, i] = stab
        aux[AUX_V, i] = v
        u[i] = averaging_filter_output(x[CP.iub + i], x[CP.iubd + i], CP.l0)

    # --- observer (spec 3), filters (spec 4, 5)
    for i in range(n):
        d_eh, d_ehd = observer_derivative(
            x[CP.ieh + i], x[CP.ieh + n + i], aux[AUX_ET, i], CA.k1c[i], CA.k2c[i], CA.k1o[i], CA.k2o[i]
        )
        dx[CP.ieh + i] = d_eh
        dx[CP.ieh + n + i] = d_ehd
        v = aux[AUX_V, i]
        d_ub, d_ubd = averaging_filter_derivative(x[CP.iub + i], x[CP.iubd + i], v, CP.tau)
        dx[CP.iub + i] = d_ub
        dx[CP.iubd + i] = d_ubd
        dx[CP.iya + i] = augmented_derivative(x[CP.iya + i], x[CP.iub + i], v, CP.lam)
    if fused:  # xi through this RK4 stage, after its last reader (the weight stage above)
        a = CP.ixi
        _basis_stage(rk_stage, rk_coef, xi, O3, CP.l0, x_base[a : a + M], ksum[a : a + M], xs_next[a : a + M])
    else:
        dxi = dx[CP.ixi : CP.ixi + M]
        for k in range(M):
            dxi[k] = basis_filter_derivative(xi[k], O3[k], CP.l0)

    # --- normalization (spec 5)
    if CP.m_per_joint:
        for i in range(n):
            size = abs(_norm_source(x, aux, u, CP, i))
            dx[CP.im + i] = normalization_derivative(x[CP.im + i], size, CP.delta1, CP.delta2)
    else:
        sq = 0.0
        for i in range(n):
            s_i = _norm_source(x, aux, u, CP, i)
            sq += s_i * s_i
        dx[CP.im] = normalization_derivative(x[CP.im], np.sqrt(sq), CP.delta1, CP.delta2)

    # --- adaptive laws (spec 7) for gamma < 1
    if not CP.W_algebraic and not fused:
        # (with g1 = 0 the profile rows of ts stay zero: g1 (0 - W) adds nothing)
        for i in range(n):
            a, b = CP.iW + i * M, CP.ts_W + i * M
            adaptive_rate_row(
                x[a : a + M],
                ts[b : b + M],
                xi,
                CP.b1 * aux[AUX_EPHI, i],
                CP.g1,
                CP.leak,
                CP.W_rate_scale,
                dx[a : a + M],
            )
    if not CP.theta_algebraic:
        scale = CP.theta_rate_scale
        for c in range(nt):
            d1, dm = _theta_drive(x, aux, CP, c)
            for row in range(2):
                idx = row * nt + c
                th_prev_val = ts[CP.ts_th + idx] if CP.g2 > 0.0 else 0.0
                drive = CP.b2 * (d1 if row == 0 else dm)
                dx[CP.ith + idx] = adaptive_rate_scaled(x[CP.ith + idx], th_prev_val, drive, CP.g2, CP.leak, scale)

    # --- quadrature state: int ephi^2 dt (the padding entries are never written: they stay 0)
    for i in range(n):
        dx[CP.iIe + i] = aux[AUX_EPHI, i] * aux[AUX_EPHI, i]


@loop_kernel
def record(k, x, CP, CA, CW, row):
    """Recorded signals at sample ``k`` into ``row[CP.rec:]`` (order: :data:`.kind.SIGNALS`)."""
    n, aux, r = CP.n, CW.aux, CP.rec
    for i in range(n):
        row[r + i] = aux[AUX_EH, i]
        row[r + n + i] = aux[AUX_ET, i]
        row[r + 2 * n + i] = aux[AUX_EA, i]
        row[r + 3 * n + i] = aux[AUX_PHI, i]
        row[r + 4 * n + i] = aux[AUX_EPHI, i]
        row[r + 5 * n + i] = aux[AUX_V, i]
        row[r + 6 * n + i] = aux[AUX_FNN, i]
        row[r + 7 * n + i] = aux[AUX_ROBUST, i]
        row[r + 8 * n + i] = aux[AUX_STAB, i]
    for c in range(CP.n_m):
        row[r + 9 * n + c] = x[CP.im + c]


@loop_kernel
def record_carry(x, CP, CA, CW, row):
    """``W(t)`` (joint by joint) and ``theta(t)`` into the carry row (spec 7)."""
    nW = CP.M * CP.n
    for c in range(nW):
        row[c] = CW.W_buf[c] if CP.W_algebraic else x[CP.iW + c]
    for c in range(2 * CP.n_theta):
        row[nW + c] = CW.th_buf[c]


@stage_block
def _dot(a, b) -> float:
    """``sum_k a_k b_k`` (the FNN term ``(W^T xi)_i``, spec 6), in a fixed order.

    Short vectors (diagonal rules, M = K): four partial sums, inlined. Long
    ones (grid rules): :func:`_dot_vectorised`, a call that pays for itself.
    """
    m = a.shape[0]
    if m >= DOT_VECTORISE_FROM:
        return _dot_vectorised(a, b)
    s0 = 0.0
    s1 = 0.0
    s2 = 0.0
    s3 = 0.0
    k = 0
    while k + 4 <= m:
        s0 += a[k] * b[k]
        s1 += a[k + 1] * b[k + 1]
        s2 += a[k + 2] * b[k + 2]
        s3 += a[k + 3] * b[k + 3]
        k += 4
    while k < m:
        s0 += a[k] * b[k]
        k += 1
    return (s0 + s1) + (s2 + s3)


@vector_kernel
def _dot_vectorised(a, b) -> float:
    """``sum_k a_k b_k`` with the additions reassociated, so that it runs on vector registers.

    About 3x faster for M = 625 than four scalar partial sums; what
    reassociation does to reproducibility is in :mod:`ailc_cli.jit`.
    """
    s = 0.0
    for k in range(a.shape[0]):
        s += a[k] * b[k]
    return s


@stage_block
def _basis_stage(stage, h, xi, o3, l0, base, ksum, nxt) -> None:
    """The filtered basis ``xi`` (spec 4) through RK4 stage ``stage`` in one pass.

    ``r_k = basis_filter_derivative(xi_k, O3_k)`` and the RK4 bookkeeping of
    :func:`_weight_column_stage`, whose table applies with ``xi`` for ``w``.
    """
    m = xi.shape[0]
    if stage == 1:
        for k in range(m):
            r = basis_filter_derivative(xi[k], o3[k], l0)
            ksum[k] = r
            nxt[k] = base[k] + h * r
    elif stage < 4:
        for k in range(m):
            r = basis_filter_derivative(xi[k], o3[k], l0)
            ksum[k] += 2.0 * r
            xi[k] = base[k] + h * r
    else:
        for k in range(m):
            r = basis_filter_derivative(xi[k], o3[k], l0)
            base[k] += h * (ksum[k] + r)


@vector_kernel
def _weight_column_stage(stage, h, w, wp, xi, drive, g, leak, scale, base, ksum, nxt) -> float:
    """Column ``i`` of ``W`` through RK4 stage ``stage`` in one pass; returns ``(W^T xi)_i``.

    At the stage's weights ``w``, the weight law of spec 7,
    ``r_k = adaptive_rate(w_k, wp_k, drive xi_k)`` with ``drive = b1 ephi_i``,
    and the classic RK4 bookkeeping of spec 9 for these entries (``base`` is
    the step's start, ``ksum`` the running ``k1 + 2 k2 + 2 k3 + k4``)::

        stage 1:     ksum = r,      nxt = base + h r      (h = dt/2)
        stages 2, 3: ksum += 2 r,   w   = base + h r      (h = dt/2, dt; in place)
        stage 4:                    base = base + h (ksum + r)   (h = dt/6; the new step)

    exactly what the stepper does for the other states, which never read
    these entries after this call.
    """
    s = 0.0
    m = w.shape[0]
    if stage == 1:
        for k in range(m):
            wk = w[k]
            s += wk * xi[k]
            r = adaptive_rate_scaled(wk, wp[k], drive * xi[k], g, leak, scale)
            ksum[k] = r
            nxt[k] = base[k] + h * r
    elif stage < 4:
        for k in range(m):
            wk = w[k]
            s += wk * xi[k]
            r = adaptive_rate_scaled(wk, wp[k], drive * xi[k], g, leak, scale)
            ksum[k] += 2.0 * r
            w[k] = base[k] + h * r
    else:
        for k in range(m):
            wk = w[k]
            s += wk * xi[k]
            r = adaptive_rate_scaled(wk, wp[k], drive * xi[k], g, leak, scale)
            base[k] += h * (ksum[k] + r)
    return s


@loop_kernel
def _theta_drive(x, aux, CP, c):
    """Drive of theta column ``c`` before ``b2``: ``sum_i Y_i |ephi_i|`` as (row 1, row m) (spec 7).

    Per-joint theta: column ``c`` sees joint ``c`` only, ``Y_c |ephi_c|``.
    Shared theta: the sum over joints, which is ``Y ||ephi||_1`` of spec 7
    when m is shared; with per-joint m each joint contributes its own
    ``Y_i = [1, m_i]``, the term that multiplies theta in its control law.
    """
    if CP.theta_per_joint:
        a = abs(aux[AUX_EPHI, c])
        return a, x[CP.im + (c if CP.m_per_joint else 0)] * a
    d1 = 0.0
    dm = 0.0
    for i in range(CP.n):
        a = abs(aux[AUX_EPHI, i])
        d1 += a
        dm += x[CP.im + (i if CP.m_per_joint else 0)] * a
    return d1, dm


@loop_kernel
def _norm_source(x, aux, u, CP, i):
    """Joint ``i`` of the signal driving m: ubar, v or u (spec 5 [choice])."""
    if CP.norm_signal == 0:
        return x[CP.iub + i]
    if CP.norm_signal == 1:
        return aux[AUX_V, i]
    return u[i]
