"""The engine's defaults for a controller kind's optional compiled functions: each does nothing.

:mod:`.compose` binds these in a generated stepper where the kind defines
no function of that name (contract: :mod:`ailc_cli.controllers.base`). They
are inlined (:data:`~ailc_cli.jit.stage_block`), so a default costs no call.
"""

from __future__ import annotations

from ..jit import stage_block


@stage_block
def no_time_signals(t, CP, CA, CW, carry_prev, ts):
    """No time signals of its own: the engine's ``qd, qd', qd'', d`` are the whole row."""


@stage_block
def no_record(k, x, CP, CA, CW, row):
    """Records nothing of its own."""


@stage_block
def no_record_carry(x, CP, CA, CW, row):
    """Carries nothing to the next trial (the stepper calls it only with a carry, so never)."""


@stage_block
def no_fused_rhs(ts, y, x, CP, CA, CW, dx, u, rk_stage, rk_coef, x_base, ksum, xs_next):
    """No fused extension: the stepper calls the kind's plain ``rhs`` (``CTL_FUSED`` is false, so never this)."""
