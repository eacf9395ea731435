"""Linear filters of spec sections 4 and 5, one joint (or one basis entry) each.

- ``xi = (1/L(s))[O3]``, ``L(s) = s + l0``: :func:`basis_filter_derivative`;
- ``ubar = (1/F(tau s))[v]``, ``F(tau s) = (tau s + 1)^2``, as the state
  ``(ubar, ubar')``: :func:`averaging_filter_derivative`;
- ``u = L(s)[ubar] = ubar' + l0 ubar`` read from that state, never by
  differentiating ``v``: :func:`averaging_filter_output`. Together
  ``u = (L(s)/F(tau s))[v]``, the averaging filter;
- ``ya = (1/l(s))[ubar - v]``, ``l(s) = s + lam``: :func:`augmented_derivative`.
"""

from __future__ import annotations

from ...jit import scalar_block


@scalar_block
def basis_filter_derivative(xi: float, o3: float, l0: float) -> float:
    """``xi' = -l0 xi + O3``: one entry of the filtered basis (spec 4)."""
    return -l0 * xi + o3


@scalar_block
def averaging_filter_derivative(ubar: float, ubar_dot: float, v: float, tau: float) -> tuple[float, float]:
    """``(ubar', ubar'')`` of ``tau^2 ubar'' + 2 tau ubar' + ubar = v`` (spec 5)."""
    return ubar_dot, (v - ubar - 2.0 * tau * ubar_dot) / (tau * tau)


@scalar_block
def averaging_filter_output(ubar: float, ubar_dot: float, l0: float) -> float:
    """Torque ``u = ubar' + l0 ubar = (L(s)/F(tau s))[v]`` (spec 5)."""
    return ubar_dot + l0 * ubar


@scalar_block
def augmented_derivative(ya: float, ubar: float, v: float, lam: float) -> float:
    """``ya' = -lam ya + (ubar - v)``: the augmented signal (spec 5)."""
    return -lam * ya + (ubar - v)
