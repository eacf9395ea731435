"""Time-varying boundary layer (dead zone), spec section 5.

``phi_ij(t) = eps_ij exp(-lam t)`` with ``eps_ij >= |e_ij(0)|`` (widths from
:func:`ailc_cli.schedule.boundary_widths`), and the dead-zone error
``ephi = ea - phi sat(ea / phi)``: zero inside the layer, the excess outside.
"""

from __future__ import annotations

import numpy as np

from ...jit import scalar_block


@scalar_block
def layer_decay(lam: float, t: float) -> float:
    """``exp(-lam t)``, shared by the layers of all joints: ``phi_i(t) = eps_i layer_decay(lam, t)``."""
    return float(np.exp(-lam * t))


@scalar_block
def layer_width(eps: float, lam: float, t: float) -> float:
    """``phi(t) = eps exp(-lam t)``; the layer decays at the rate of ``l(s) = s + lam``."""
    return eps * layer_decay(lam, t)


@scalar_block
def dead_zone(ea: float, phi: float) -> float:
    """``ephi = ea - phi sat(ea/phi)``, computed without dividing (spec 5).

    Equal to ``ea - phi`` above the layer, ``ea + phi`` below it and 0 inside;
    a zero width (no initial error) gives ``ephi = ea``.
    """
    if ea > phi:
        return ea - phi
    if ea < -phi:
        return ea + phi
    return 0.0
