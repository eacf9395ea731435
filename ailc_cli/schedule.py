"""Trial-to-trial initial conditions and boundary-layer widths (spec 5, 8).

Pure functions of the config: the whole schedule is known before the first
iteration runs (a ``random`` schedule is seeded), so validation can check it
and the results file can store it.
"""

from __future__ import annotations

import numpy as np

from .config.schema import BoundaryLayer, InitialConditions, Reference, Sinusoid
from .numerics import per_joint
from .scenarios.references import evaluate, reference_arrays


def reference_at(ref: Reference, t: np.ndarray | float, n: int = 2) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Analytic ``qd, qd', qd''`` of the reference.

    Parameters
    ----------
    ref : Sinusoid, MinJerk, Multisine or Table
        ``qd_i = offset_i + amplitude_i sin(frequency_i t + phase_i)`` (spec 8),
        or another kind of B4 (:mod:`ailc_cli.scenarios.references`).
    t : float or ndarray, shape (N,)
    n : int
        Joints (values given once are broadcast).

    Returns
    -------
    qd, qd_dot, qd_ddot : ndarray, shape (N, n) (or (n,) for a scalar t)
    """
    if not isinstance(ref, Sinusoid):
        return evaluate(reference_arrays(ref, n, None), t)
    t_arr = np.asarray(t, dtype=float)
    a, w, ph, off = (per_joint(x, n) for x in (ref.amplitude, ref.frequency, ref.phase, ref.offset))
    arg = np.multiply.outer(t_arr, w) + ph
    s, c = np.sin(arg), np.cos(arg)
    return off + a * s, a * w * c, -a * w**2 * s


def initial_positions(ic: InitialConditions, ref: Reference, n_joints: int, iterations: int) -> np.ndarray:
    """Initial joint positions ``q_j(0)`` of iterations ``1..iterations``.

    Returns
    -------
    ndarray, shape (iterations, n_joints)
        Row ``j-1`` is iteration ``j``. After the listed positions the rule
        ``ic.then`` applies: ``repeat_last`` (spec 8 [choice]), ``cycle``, or
        ``random``: ``qd(0) + U(-bound, bound)`` per joint, from
        ``numpy.random.default_rng(seed)``.
    """
    listed = np.asarray(ic.positions, dtype=float).reshape(-1, n_joints)  # may be empty with then: random
    out = np.empty((iterations, n_joints))
    k = min(len(listed), iterations)
    out[:k] = listed[:k]
    rest = iterations - k
    if rest > 0:
        if ic.then == "repeat_last":
            out[k:] = listed[-1]
        elif ic.then == "cycle":
            out[k:] = listed[np.arange(k, iterations) % len(listed)]
        else:
            rng = np.random.default_rng(ic.random.seed)
            bound = np.broadcast_to(np.asarray(ic.random.bound, dtype=float).reshape(-1), (n_joints,))
            qd0 = reference_at(ref, 0.0, n_joints)[0]
            out[k:] = qd0 + rng.uniform(-1.0, 1.0, size=(rest, n_joints)) * bound
    return out


def initial_velocities(ic: InitialConditions, ref: Reference, n_joints: int, iterations: int) -> np.ndarray:
    """Initial joint velocities ``q_j'(0)``: zero [choice] or ``qd'(0)``; shape (iterations, n)."""
    if ic.velocity == "zero":
        return np.zeros((iterations, n_joints))
    return np.tile(reference_at(ref, 0.0, n_joints)[1], (iterations, 1))


def boundary_widths(ic: InitialConditions, ref: Reference, n_joints: int, iterations: int) -> np.ndarray:
    """Widths ``eps_ij`` of the boundary layer ``phi_ij = eps_ij exp(-lam t)``.

    ``auto`` gives ``eps_ij = |e_ij(0)| = |qd_i(0) - q_ij(0)|`` (spec 5).

    Returns
    -------
    ndarray, shape (iterations, n_joints)
    """
    layer = ic.boundary_layer if isinstance(ic.boundary_layer, BoundaryLayer) else BoundaryLayer()
    if layer.width == "auto":
        q0 = initial_positions(ic, ref, n_joints, iterations)
        return np.abs(reference_at(ref, 0.0, n_joints)[0] - q0)
    widths = np.asarray(layer.width, dtype=float)
    if widths.ndim == 1:
        return np.tile(per_joint(widths, n_joints), (iterations, 1))
    rows = np.minimum(np.arange(iterations), len(widths) - 1)
    return widths[rows]
