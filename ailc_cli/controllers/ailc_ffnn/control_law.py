"""Control law, spec section 6.

``v_j = W_j^T xi_j + sgn(ephi_j) (theta_j^T Y_j) + ephi_j (Y_j^T Y_j)`` per
joint: the filtered-FNN term, the robust learning term and the
stabilization term; ``u_j = (L(s)/F(tau s))[v_j]`` (:mod:`.filters`).
``sgn`` may be replaced by ``sat(x/width)`` or ``tanh(x/width)``
(``switching:``), which makes the closed loop smooth.
"""

from __future__ import annotations

import numpy as np

from ...jit import scalar_block
from .params import SAT, SIGN


@scalar_block
def switch(x: float, kind: int, width: float) -> float:
    """``sgn(x)`` (``SIGN``, with sgn(0) = 0), ``sat(x/width)`` (``SAT``) or ``tanh(x/width)`` (``TANH``)."""
    if kind == SIGN:
        if x > 0.0:
            return 1.0
        if x < 0.0:
            return -1.0
        return 0.0
    if kind == SAT:
        y = x / width
        return 1.0 if y > 1.0 else (-1.0 if y < -1.0 else y)
    return float(np.tanh(x / width))


@scalar_block
def control_terms(
    fnn: float, ephi: float, theta_1: float, theta_m: float, m: float, kind: int, width: float
) -> tuple[float, float, float]:
    """``(robust, stab, v)`` of one joint (spec 6).

    Parameters
    ----------
    fnn : float
        ``(W^T xi)_i``, the filtered-FNN term.
    ephi : float
        Dead-zone error of the joint.
    theta_1, theta_m : float
        The robust parameters multiplying ``Y = [1, m]``.
    m : float
        Normalization signal seen by the joint.
    """
    robust = switch(ephi, kind, width) * (theta_1 + theta_m * m)
    stab = ephi * (1.0 + m * m)
    return robust, stab, fnn + robust + stab
