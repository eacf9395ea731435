"""The compiled closed loop of one plant kind and one controller kind: f(t, x) and a chunked RK4 stepper.

**This module is a template.** :mod:`ailc_cli.engine.compose` reads its text,
replaces the block between ``# <bindings>`` and ``# </bindings>`` with the
chosen plant's and controller's compiled functions, and loads the result as
a module of its own (cached on disk under a name that hashes every source
it depends on). As a plain module it binds the paper's pair, so it can be
read, imported and linted like any other; its entry points are then not
cached.

The right-hand side :func:`closed_loop_rhs` composes (spec 1-9):

1. the engine's time signals (:func:`reference_signals`: ``qd, qd', qd''`` of
   the reference and the disturbance ``d``) and the controller's
   (``ctl_time_signals``), evaluated twice per RK4 step, not four times;
2. the measured positions ``y``: the true ``q``, or with a measurement
   scenario (B4) ``q`` plus the noise sample in force, quantized; the
   controller sees nothing else unless it is an oracle;
3. the controller's ``rhs(ts, y, x, CP, CA, CW, dx, u)``: its states'
   derivatives and the torque ``u`` (or, for a kind with the fused
   extension, its ``fused_rhs``, which also takes the RK4 stage);
4. with a torque limit (``EP.limited``, issue 19) the torque clipped per
   joint, ``u = clip(u_cmd, -limit, limit)``, after the law (and a
   ``model_torque`` kind's inverse dynamics) and before the plant, its
   friction and the disturbance; the law's own ``u_cmd`` is kept for the
   record;
5. the plant: ``q' = q'``, ``q'' = forward_dynamics(q, q', u + d - F(q'))``
   with the joint-side friction ``F(q') = Fv q' + Fc sgn(q')``;
6. the quadrature ``int u dt`` (and with a limit ``int u_cmd dt``), which
   makes the recorded ``u`` (and ``u_cmd``) an exact interval average.

With ``rk_stage = 0`` it is the plain ``f(t, x)`` (:func:`rhs_at`). The
stepper :func:`simulate_chunk` is classic RK4 with ``v`` re-evaluated at
every stage (spec 9). A controller with the fused extension may take a tail
of its states through the RK4 stages itself (from its setup's
``fused_from``, ``EP.rk_end`` here; the paper's controller does for grid
rules), which the stepper then leaves alone; ``tests/test_engine.py``
compares that path step for step with plain RK4 on ``f(t, x)``.

What a kind does not define, the composer binds to the engine's defaults
(:mod:`.defaults`), which do nothing; ``CTL_FUSED`` and
``CTL_MODEL_TORQUE`` are constants of the generated module, so numba
compiles only the branch they select.

Everything here is compiled without numba's runtime (:mod:`ailc_cli.jit`):
no Python objects, no reference counting, no allocation (all buffers are
made once per run by :func:`ailc_cli.engine.layout.make_scratch`), no logging.
"""

from __future__ import annotations

import numpy as np

from ailc_cli.jit import loop_kernel, stage_block

# the composer replaces the bindings block whole: its imports stay inside it
# isort: off
# <bindings>
from ailc_cli.jit import loop_kernel as stepper_kernel  # the composer binds the cached decorator
from ailc_cli.plants.two_link_dynamics import forward_dynamics as plant_forward_dynamics
from ailc_cli.plants.two_link_dynamics import inverse_dynamics as plant_inverse_dynamics
from ailc_cli.controllers.ailc_ffnn.kernel import (
    fused_rhs as ctl_fused_rhs,
    record as ctl_record,
    record_carry as ctl_record_carry,
    rhs as ctl_rhs,
    time_signals as ctl_time_signals,
)

CTL_MODEL_TORQUE = False  # the controller's u is a torque, not an acceleration for the model (B3)
CTL_FUSED = True  # the controller has the fused extension: the loop calls ctl_fused_rhs, not ctl_rhs
# </bindings>
# isort: on

STATUS_RUNNING, STATUS_DONE, STATUS_DIVERGED = 0, 1, 2

# Rows of the engine's per-joint parameter array ``EA.joint_p``.
JP_FRIC_V, JP_FRIC_C, JP_DIST_A, JP_DIST_W, JP_DIST_PH = 0, 1, 2, 3, 4

# Entries of the cursor that carries a trial from one chunk to the next.
CUR_STEP, CUR_K, CUR_KP, CUR_UNTIL_RECORD, CUR_UNTIL_PROFILE, CUR_KN, CUR_UNTIL_NOISE = 0, 1, 2, 3, 4, 5, 6
CURSOR_SIZE = 7


@stage_block
def reference_signals(t, EP, EA, ts):
    """The reference ``qd, qd', qd''`` (spec 8, B4) and the disturbance ``d`` (spec 1, B4) at ``t``, into ``ts``.

    The reference is the generic form of :mod:`ailc_cli.scenarios.references`:
    a sum of sinusoids plus a piecewise polynomial (Horner's rule, piece found
    by bisection; past the last break the last piece continues).
    """
    n = EP.n
    sines, coefs, breaks = EA.ref_sines, EA.ref_coefs, EA.ref_breaks
    n_pieces = coefs.shape[1]
    piece = 0
    if n_pieces > 0:
        lo, hi = 0, n_pieces - 1  # the last piece whose break is <= t (the first one before it)
        while lo < hi:
            mid = (lo + hi + 1) // 2
            if breaks[mid] <= t:
                lo = mid
            else:
                hi = mid - 1
        piece = lo
    h = t - breaks[piece]
    jp = EA.joint_p
    for i in range(n):
        # the first term (there is always one) as the sinusoid of spec 8 always was: bit for bit, and
        # without a loop around it (a loop here cost 0.3 us per step, benchmarks/README.md)
        amp, w = sines[0, 0, i], sines[0, 1, i]
        arg = w * t + sines[0, 2, i]
        s = np.sin(arg)
        q = amp * s
        v = amp * w * np.cos(arg)
        a = -(amp * w * w) * s
        for k in range(1, sines.shape[0]):
            amp, w = sines[k, 0, i], sines[k, 1, i]
            arg = w * t + sines[k, 2, i]
            s = np.sin(arg)
            q += amp * s
            v += amp * w * np.cos(arg)
            a -= (amp * w * w) * s
        q = EA.ref_offset[i] + q
        if n_pieces > 0:
            p0, p1, p2 = 0.0, 0.0, 0.0
            for c in range(coefs.shape[0]):  # Horner for the value and both derivatives
                p2 = p2 * h + 2.0 * p1
                p1 = p1 * h + p0
                p0 = p0 * h + coefs[c, piece, i]
            q += p0
            v += p1
            a += p2
        ts[EP.ts_qd + i] = q
        ts[EP.ts_qd_dot + i] = v
        ts[EP.ts_qd_ddot + i] = a
        d = 0.0
        if EP.dist_kind == 1:
            d = jp[JP_DIST_A, i] * np.sin(jp[JP_DIST_W, i] * t + jp[JP_DIST_PH, i])
        elif EP.dist_kind == 2 and t >= EP.dist_t0:
            d = jp[JP_DIST_A, i]
        ts[EP.ts_dist + i] = d


@stage_block
def all_time_signals(t, EP, EA, CP, CA, CW, carry_prev, ts):
    """Every input that depends on time only, at ``t``: the engine's, then the controller's."""
    reference_signals(t, EP, EA, ts)
    ctl_time_signals(t, CP, CA, CW, carry_prev, ts)


@stage_block
def closed_loop_rhs(ts, x, EP, EA, plant_p, B, CP, CA, CW, dx, rk_stage, rk_coef, x_base, ksum, xs_next):
    """Derivative of the whole closed-loop state (spec 1-7), in place; see the module docstring.

    ``rk_stage = 0`` writes every entry of ``dx`` and leaves ``x`` alone:
    that is ``f(t, x)``. Stages 1-4 come from :func:`simulate_chunk` and let
    a controller with the fused extension take its fused tail through the stage.
    """
    n = EP.n
    y, u, tq = B.y, B.u, B.tq
    for i in range(n):  # measured positions: the true ones, or with the noise in force, quantized (B4)
        yi = x[EP.iq + i]
        if EP.measured:
            yi += B.noise_now[i]
            if EP.quant_step > 0.0:
                yi = np.rint(yi / EP.quant_step) * EP.quant_step
        y[i] = yi
    if CTL_FUSED:  # a compile-time constant: only one of the two calls is compiled
        ctl_fused_rhs(ts, y, x, CP, CA, CW, dx, u, rk_stage, rk_coef, x_base, ksum, xs_next)
    else:
        ctl_rhs(ts, y, x, CP, CA, CW, dx, u)
    if CTL_MODEL_TORQUE:  # a compile-time constant: u holds accelerations, the model's inverse dynamics torques (B3)
        for i in range(n):
            B.a_cmd[i] = u[i]
        plant_inverse_dynamics(x[EP.iq : EP.iq + n], x[EP.iqd : EP.iqd + n], B.a_cmd, EA.model_p, B.plant_work, u)
    if EP.limited:  # the torque limit (issue 19): one branch per stage without one, so the paper case pays nothing
        lim = EA.torque_limit
        for i in range(n):
            uc = u[i]
            B.u_cmd[i] = uc
            dx[EP.iIu_cmd + i] = uc
            if uc > lim[i]:  # two comparisons, not min/max: a NaN torque stays NaN (and is caught as divergence)
                u[i] = lim[i]
            elif uc < -lim[i]:
                u[i] = -lim[i]
    # plant (spec 1): D q'' + C q' + G + F(q') = u + d
    jp = EA.joint_p
    for i in range(n):
        qd_i = x[EP.iqd + i]
        sgn_qd = 1.0 if qd_i > 0.0 else (-1.0 if qd_i < 0.0 else 0.0)
        tq[i] = u[i] - jp[JP_FRIC_V, i] * qd_i - jp[JP_FRIC_C, i] * sgn_qd + ts[EP.ts_dist + i]
        dx[EP.iq + i] = qd_i
        dx[EP.iIu + i] = u[i]
    plant_forward_dynamics(
        x[EP.iq : EP.iq + n], x[EP.iqd : EP.iqd + n], tq, plant_p, B.plant_work, dx[EP.iqd : EP.iqd + n]
    )


@stepper_kernel
def rhs_at(t, x, EP, EA, plant_p, B, CP, CA, CW, carry_prev, dx):
    """The plain closed-loop ``f(t, x)`` into ``dx`` (padding entries 0); ``x`` is not changed.

    The noise in force at ``t`` is the sample of the interval holding ``t`` (right-continuous).
    """
    if EP.measured:
        kn = min(int(t / EP.noise_dt + 1e-9), EP.n_noise - 1)
        for i in range(EP.n):
            B.noise_now[i] = EA.noise[kn, i]
    ts = B.ts[0]
    for c in range(ts.shape[0]):
        ts[c] = 0.0
    all_time_signals(t, EP, EA, CP, CA, CW, carry_prev, ts)
    for c in range(dx.shape[0]):
        dx[c] = 0.0
    closed_loop_rhs(ts, x, EP, EA, plant_p, B, CP, CA, CW, dx, 0, 0.0, x, B.ksum, B.xs)


@loop_kernel
def _record(k, ts, x, EP, B, CP, CA, CW, sig):
    """Sample ``k``: the engine's ``q, q', e, u`` (``u`` as its interval average), and the controller's signals.

    With a torque limit ``u`` is the applied torque, and ``u_cmd``, the commanded one, is recorded too.
    """
    n = EP.n
    row = sig[k]
    for i in range(n):
        row[i] = x[EP.iq + i]
        row[n + i] = x[EP.iqd + i]
        row[2 * n + i] = ts[EP.ts_qd + i] - x[EP.iq + i]
        if k == 0:
            row[3 * n + i] = B.u[i]
        else:  # interval average over [t_(k-1), t_k] (spec 9)
            row[3 * n + i] = (x[EP.iIu + i] - B.Iu_last[i]) / EP.record_dt
        B.Iu_last[i] = x[EP.iIu + i]
        if EP.rec_qm >= 0:  # what the controller measured at t_k (stage 1 of the step from t_k wrote it)
            row[EP.rec_qm + i] = B.y[i]
        if EP.rec_ucmd >= 0:  # the law's torque before the limit, averaged as u is (issue 19)
            if k == 0:
                row[EP.rec_ucmd + i] = B.u_cmd[i]
            else:
                row[EP.rec_ucmd + i] = (x[EP.iIu_cmd + i] - B.Iucmd_last[i]) / EP.record_dt
            B.Iucmd_last[i] = x[EP.iIu_cmd + i]
    ctl_record(k, x, CP, CA, CW, row)


@loop_kernel
def _healthy(x, EP) -> bool:
    for c in range(x.shape[0]):
        if not np.isfinite(x[c]):
            return False
    for i in range(EP.n):
        if abs(x[EP.iq + i]) > EP.q_bound:
            return False
    return True


@stepper_kernel
def simulate_chunk(EP, EA, plant_p, B, CP, CA, CW, carry_prev, cursor, max_steps, sig, carry_out):
    """Advance one trial by at most ``max_steps`` RK4 steps, from where ``cursor`` says (spec 9).

    Parameters
    ----------
    EP, EA : namedtuple
        Engine parameters and arrays (:mod:`ailc_cli.engine.layout`).
    plant_p : ndarray
        The plant's parameter vector for this trial.
    B : namedtuple
        Engine scratch; ``B.x`` holds the state (set by the caller before the
        first chunk, carried between chunks).
    CP, CA, CW : namedtuple
        The controller's parameters, arrays and scratch.
    carry_prev : ndarray, shape (N_p, carry_width)
        What the previous trial handed over (read by the controller's time signals).
    cursor : ndarray of int64, shape (CURSOR_SIZE,)
        ``step, k, kp, until_record, until_profile, kn, until_noise``; all 0 before the first chunk.
    max_steps : int
    sig : ndarray, shape (N, record_width)
        Output: the recorded samples.
    carry_out : ndarray, shape (N_p, carry_width)
        Output: this trial's carry on the profile grid.

    Returns
    -------
    status : int
        ``STATUS_RUNNING`` (more steps to go), ``STATUS_DONE`` or
        ``STATUS_DIVERGED`` (non-finite state or ``|q| > q_bound``); the
        last recorded sample is ``cursor[CUR_K] - 1``.
    """
    S = EP.size
    x, dx, ksum, xs = B.x, B.dx, B.ksum, B.xs
    dt = EP.dt
    half = 0.5 * dt
    sixth = dt / 6.0
    n_steps = (EP.n_samples - 1) * EP.record_every
    step = cursor[CUR_STEP]
    k = cursor[CUR_K]
    kp = cursor[CUR_KP]
    until_record = cursor[CUR_UNTIL_RECORD]
    until_profile = cursor[CUR_UNTIL_PROFILE]
    kn = cursor[CUR_KN]
    until_noise = cursor[CUR_UNTIL_NOISE]
    if step == 0:
        for r in range(3):  # rows a law does not read stay zero
            row = B.ts[r]
            for c in range(row.shape[0]):
                row[c] = 0.0
        for c in range(S):  # padding entries are never written: they stay 0 all along
            dx[c] = 0.0
            ksum[c] = 0.0
        for i in range(EP.n):
            B.Iu_last[i] = 0.0
            B.Iucmd_last[i] = 0.0
    generic = EP.rk_end  # the states the stepper takes through RK4: all, or those before a fused tail
    stop = step + max_steps
    status = STATUS_RUNNING
    # Rows of B.ts: the step's start, middle and end. The end row becomes the next step's start.
    # Each block below has ONE call site (numba builds an inlined callee anew at every site, so a
    # second site of the right-hand side doubled the compile time, benchmarks/README.md).
    r_start, r_end = 0, 2
    first_row = 0  # the chunk's first step also evaluates its start row (a function of t only)
    finished = False
    while True:
        if EP.measured and until_noise == 0:  # the next noise sample, held until the one after (B4)
            for i in range(EP.n):
                B.noise_now[i] = EA.noise[kn, i]
            kn += 1
            until_noise = EP.noise_every
        # the middle and end rows only for a step that is taken: never past the chunk's stop or past T
        last_row = 3 if (step < stop and step < n_steps) else 1
        for r in range(first_row, last_row):
            row_t = r_start if r == 0 else (1 if r == 1 else r_end)
            all_time_signals((step + 0.5 * r) * dt, EP, EA, CP, CA, CW, carry_prev, B.ts[row_t])
        first_row = 1
        for stage in range(1, 5):
            # stage 1 writes k1 straight into ksum (ksum = k1 + 2 k2 + 2 k3 + k4 is built
            # in place; the last stage and the update share one pass)
            h = half if stage <= 2 else (dt if stage == 3 else sixth)
            row_s = r_start if stage == 1 else (1 if stage < 4 else r_end)
            x_in = x if stage == 1 else xs
            d_out = ksum if stage == 1 else dx
            closed_loop_rhs(B.ts[row_s], x_in, EP, EA, plant_p, B, CP, CA, CW, d_out, stage, h, x, ksum, xs)
            if stage == 1:
                if until_profile == 0:
                    if EP.carry_width > 0:
                        ctl_record_carry(x, CP, CA, CW, carry_out[kp])
                    kp += 1
                    until_profile = EP.profile_every
                if until_record == 0:
                    if not _healthy(x, EP):
                        status = STATUS_DIVERGED
                        finished = True
                        break
                    _record(k, B.ts[r_start], x, EP, B, CP, CA, CW, sig)
                    k += 1
                    until_record = EP.record_every
                    if step == n_steps:
                        status = STATUS_DONE
                        finished = True
                        break
                if step == stop:
                    finished = True
                    break
                until_record -= 1
                until_profile -= 1
                until_noise -= 1
                for c in range(generic):
                    xs[c] = x[c] + half * ksum[c]
            elif stage < 4:
                for c in range(generic):
                    ksum[c] += 2.0 * dx[c]
                    xs[c] = x[c] + h * dx[c]
            else:
                for c in range(generic):
                    x[c] += sixth * (ksum[c] + dx[c])
        if finished:
            break
        r_start, r_end = r_end, r_start
        step += 1
    cursor[CUR_STEP] = step
    cursor[CUR_K] = k
    cursor[CUR_KP] = kp
    cursor[CUR_UNTIL_RECORD] = until_record
    cursor[CUR_UNTIL_PROFILE] = until_profile
    cursor[CUR_KN] = kn
    cursor[CUR_UNTIL_NOISE] = until_noise
    return status
