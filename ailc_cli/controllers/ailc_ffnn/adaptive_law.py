"""Adaptive laws mixing time and iteration domain, spec section 7.

For one parameter entry ``w`` (of ``W`` or ``theta``) with drive ``r``
(``b1 xi_k ephi_i`` for ``W``; ``b2 Y ||ephi||_1`` for the shared theta,
``b2 sum_i Y_i |ephi_i|`` when m is per joint, ``b2 Y_i |ephi_i|`` for
column i of a per-joint theta) and leakage ``sigma``::

    (1 - g) w_j'(t) = -g w_j(t) + g w_(j-1)(t) + r(t) - sigma w_j(t)      0 <= g < 1
    w_j(t) = (w_(j-1)(t) + r(t)) / (1 + sigma)                             g = 1

``g = 0`` is pure time-domain adaptation (an integrator of the drive),
``g = 1`` pure iteration-domain adaptation (algebraic). ``w_(j-1)(t)`` is
the previous iteration's profile on the profile grid (``simulation.profile_dt``,
default ``record_dt``), interpolated linearly.
"""

from __future__ import annotations

import numpy as np

from ...jit import scalar_block, stage_block


@scalar_block
def adaptive_rate(w: float, w_prev: float, drive: float, g: float, leak: float) -> float:
    """``w'`` of the combined law for ``0 <= g < 1`` (spec 7)."""
    return adaptive_rate_scaled(w, w_prev, drive, g, leak, 1.0 / (1.0 - g))


@stage_block
def adaptive_rate_scaled(w: float, w_prev: float, drive: float, g: float, leak: float, scale: float) -> float:
    """:func:`adaptive_rate` with ``scale = 1 / (1 - g)`` given.

    A stage block (inlined), not a plain ``njit`` helper: numba compiles a
    helper once, with the flags of its first caller, and the fused weight
    stage (:data:`ailc_cli.jit.vector_kernel`, reassociating) calls this one.
    Inlined, every caller gets it with its own flags.

    The loop evaluates the law for all M n entries of ``W`` at every stage;
    a multiplication there instead of a division is measurable.
    """
    return (g * (w_prev - w) + drive - leak * w) * scale


@scalar_block
def iteration_update(w_prev: float, drive: float, leak: float) -> float:
    """``w_j(t)`` of the algebraic law for ``g = 1`` (spec 7)."""
    return iteration_update_scaled(w_prev, drive, 1.0 / (1.0 + leak))


@scalar_block
def iteration_update_scaled(w_prev: float, drive: float, scale: float) -> float:
    """:func:`iteration_update` with ``scale = 1 / (1 + leak)`` given."""
    return (w_prev + drive) * scale


@stage_block
def adaptive_rate_row(
    w: np.ndarray,
    w_prev: np.ndarray,
    xi: np.ndarray,
    drive: float,
    g: float,
    leak: float,
    scale: float,
    out: np.ndarray,
) -> None:
    """:func:`adaptive_rate_scaled` for one column of ``W``: entries ``k`` of a joint,
    driven by ``drive * xi_k`` (``drive = b1 ephi_i``), into ``out`` (spec 7).

    All arrays are contiguous slices of length M, so the loop vectorises.
    """
    for k in range(w.shape[0]):
        out[k] = adaptive_rate_scaled(w[k], w_prev[k], drive * xi[k], g, leak, scale)


@stage_block
def iteration_update_row(w_prev: np.ndarray, xi: np.ndarray, drive: float, keep: float, out: np.ndarray) -> None:
    """:func:`iteration_update_scaled` for one column of ``W`` (``g = 1``), into ``out`` (spec 7)."""
    for k in range(w_prev.shape[0]):
        out[k] = iteration_update_scaled(w_prev[k], drive * xi[k], keep)
