"""The compiled law of the baseline kinds (B1, B2), loaded on first use: one set of functions for pd, pd_ilc, p_ilc.

Per joint ``i``, with the measured error ``e_m = qd - y``::

    ed  = (e_m - w) / tau_d,   w' = ed           (velocity: dirty_derivative, w(0) = e_m(0))
    ed  = qd' - q'                               (velocity: measured, an oracle: reads q' from x)
    tau = uff(t) + Kp e_m + Kd ed                (uff = 0 for pd)

``uff(t)`` is the learned feedforward handed over by the previous trial,
read by linear interpolation at every stage time (:func:`time_signals`).
Layout (absolute offsets in :data:`.kind.Params`): states ``w`` (n, absent for
measured velocity) at ``iw``; time signal ``uff`` (n, learning kinds only)
at ``ts_uff``; recorded ``ed`` (n) then ``uff`` (n, learning kinds) at
``rec``; the carry row is ``uff | e_m | ed`` (3n, learning kinds) on the
profile grid, which :func:`ailc_cli.controllers.baselines.learning.update`
turns into the next trial's ``uff``.
"""

from __future__ import annotations

from ...jit import loop_kernel, stage_block
from ..profile import profile_at


@loop_kernel
def time_signals(t, CP, CA, CW, carry_prev, ts):
    """``uff_j(t)``, the handed-over profile at ``t`` (B2), for the learning kinds; nothing for ``pd``."""
    if CP.learn:
        profile_at(carry_prev, 0, CP.n, t, CP.inv_profile_dt, ts, CP.ts_uff)


@stage_block
def rhs(ts, y, x, CP, CA, CW, dx, u):
    """``tau = uff + Kp e_m + Kd ed`` and ``w' = ed`` (B1, B2)."""
    for i in range(CP.n):
        em = ts[CP.ts_qd + i] - y[i]
        if CP.measured:
            ed = ts[CP.ts_qd_dot + i] - x[CP.iqd_plant + i]
        else:
            ed = (em - x[CP.iw + i]) * CP.inv_tau_d
            dx[CP.iw + i] = ed
        uff = ts[CP.ts_uff + i] if CP.learn else 0.0
        CW.em[i] = em
        CW.ed[i] = ed
        CW.uff[i] = uff
        u[i] = uff + CA.Kp[i] * em + CA.Kd[i] * ed


@stage_block
def record(k, x, CP, CA, CW, row):
    """``ed`` and (learning kinds) ``uff`` at sample ``k``."""
    for i in range(CP.n):
        row[CP.rec + i] = CW.ed[i]
    if CP.learn:
        for i in range(CP.n):
            row[CP.rec + CP.n + i] = CW.uff[i]


@stage_block
def record_carry(x, CP, CA, CW, row):
    """``uff | e_m | ed`` at a profile-grid time: what the between-trial update reads (B2)."""
    n = CP.n
    for i in range(n):
        row[i] = CW.uff[i]
        row[n + i] = CW.em[i]
        row[2 * n + i] = CW.ed[i]
