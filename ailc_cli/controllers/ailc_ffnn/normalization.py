"""Normalization signal, spec section 5 [choice].

``m' = -delta1 (m - 1) + delta2 ||s||``, ``m(0) = 1``, with ``s`` = ``ubar``
(default), ``v`` or ``u`` (``signal:``), one ``m`` for the arm driven by the
Euclidean norm, or one ``m_i`` per joint driven by ``|s_i|``
(``per_joint: true``). The regressor is ``Y = [1, m]^T``.
"""

from __future__ import annotations

from ...jit import scalar_block


@scalar_block
def normalization_derivative(m: float, size: float, delta1: float, delta2: float) -> float:
    """``m' = -delta1 (m - 1) + delta2 size`` where ``size`` is ``||s||`` or ``|s_i|``."""
    return -delta1 * (m - 1.0) + delta2 * size
