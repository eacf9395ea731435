"""Adaptive laws mixing time and iteration domain, spec section 7.

For one parameter entry ``w`` (of ``W`` or ``theta``) with drive ``r``
(``b1 xi_k ephi_i`` for ``W``; ``b2 Y ||ephi||_1`` or ``b2 Y_i |ephi_i|``
for ``theta``) and leakage ``sigma``::

    (1 - g) w_j'(t) = -g w_j(t) + g w_(j-1)(t) + r(t) - sigma w_j(t)      0 <= g < 1
    w_j(t) = (w_(j-1)(t) + r(t)) / (1 + sigma)                             g = 1

``g = 0`` is pure time-domain adaptation (an integrator of the drive),
``g = 1`` pure iteration-domain adaptation (algebraic). ``w_(j-1)(t)`` is
the previous iteration's profile on the record grid, interpolated linearly.
"""

from __future__ import annotations

from numba import njit


@njit(cache=True, error_model="numpy")
def adaptive_rate(w: float, w_prev: float, drive: float, g: float, leak: float) -> float:
    """``w'`` of the combined law for ``0 <= g < 1`` (spec 7)."""
    return (g * (w_prev - w) + drive - leak * w) / (1.0 - g)


@njit(cache=True, error_model="numpy")
def iteration_update(w_prev: float, drive: float, leak: float) -> float:
    """``w_j(t)`` of the algebraic law for ``g = 1`` (spec 7)."""
    return (w_prev + drive) / (1.0 + leak)
