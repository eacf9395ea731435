"""The two-link planar arm's dynamics (spec section 1): the compiled functions of the plant contract, and numpy verbs.

The model and the parameter vector ``p`` (:data:`~.two_link.PARAM_NAMES`)
are :mod:`.two_link`'s. :func:`forward_dynamics` is what the closed loop
calls; :func:`inertia`, :func:`coriolis` and :func:`gravity` are the numpy
verbs for tests and notebooks.
"""

from __future__ import annotations

import numpy as np

from ..jit import scalar_block, stage_block


@scalar_block
def _inertia_entries(c2: float, p: np.ndarray) -> tuple[float, float, float]:
    """``D11, D12, D22`` from ``c2 = cos q2``."""
    m1, m2, l1, lc1, lc2, I1, I2 = p[0], p[1], p[2], p[4], p[5], p[6], p[7]
    d11 = m1 * lc1 * lc1 + m2 * (l1 * l1 + lc2 * lc2 + 2.0 * l1 * lc2 * c2) + I1 + I2
    d12 = m2 * (lc2 * lc2 + l1 * lc2 * c2) + I2
    d22 = m2 * lc2 * lc2 + I2
    return d11, d12, d22


@stage_block
def forward_dynamics(
    q: np.ndarray, qd: np.ndarray, torque: np.ndarray, p: np.ndarray, work: np.ndarray, qdd: np.ndarray
) -> None:
    """Write ``q'' = D(q)^-1 (torque - C(q, q') q' - G(q))`` into ``qdd`` (contract: :mod:`.base`).

    Parameters
    ----------
    q, qd : ndarray, shape (2,)
        Joint positions (rad) and velocities (rad/s).
    torque : ndarray, shape (2,)
        Net applied torque ``u + d - F(q')`` in N m.
    p : ndarray, shape (9,)
        :data:`~.two_link.PARAM_NAMES`.
    work : ndarray
        Unused (:func:`~.two_link.work_size` is 0).
    qdd : ndarray, shape (2,)
        Receives the joint accelerations, rad/s^2.
    """
    m1, m2, l1, lc1, lc2, g = p[0], p[1], p[2], p[4], p[5], p[8]
    q1, q2, qd1, qd2 = q[0], q[1], qd[0], qd[1]
    s2, c2 = np.sin(q2), np.cos(q2)
    d11, d12, d22 = _inertia_entries(c2, p)
    h = m2 * l1 * lc2 * s2
    r1 = torque[0] + h * qd2 * qd1 + h * (qd1 + qd2) * qd2
    r2 = torque[1] - h * qd1 * qd1
    if g != 0.0:
        c12 = np.cos(q1 + q2)
        r1 -= (m1 * lc1 + m2 * l1) * g * np.cos(q1) + m2 * lc2 * g * c12
        r2 -= m2 * lc2 * g * c12
    inv_det = 1.0 / (d11 * d22 - d12 * d12)
    qdd[0] = (d22 * r1 - d12 * r2) * inv_det
    qdd[1] = (d11 * r2 - d12 * r1) * inv_det


@stage_block
def inverse_dynamics(
    q: np.ndarray, qd: np.ndarray, qdd: np.ndarray, p: np.ndarray, work: np.ndarray, tau: np.ndarray
) -> None:
    """Write ``tau = D(q) q'' + C(q, q') q' + G(q)`` into ``tau`` (contract: :mod:`.base`)."""
    m1, m2, l1, lc1, lc2, g = p[0], p[1], p[2], p[4], p[5], p[8]
    q1, q2, qd1, qd2 = q[0], q[1], qd[0], qd[1]
    d11, d12, d22 = _inertia_entries(np.cos(q2), p)
    h = m2 * l1 * lc2 * np.sin(q2)
    t1 = d11 * qdd[0] + d12 * qdd[1] - h * qd2 * qd1 - h * (qd1 + qd2) * qd2
    t2 = d12 * qdd[0] + d22 * qdd[1] + h * qd1 * qd1
    if g != 0.0:
        c12 = np.cos(q1 + q2)
        t1 += (m1 * lc1 + m2 * l1) * g * np.cos(q1) + m2 * lc2 * g * c12
        t2 += m2 * lc2 * g * c12
    tau[0] = t1
    tau[1] = t2


def inertia(q: np.ndarray, p: np.ndarray) -> np.ndarray:
    """``D(q)``, shape (2, 2), kg m^2."""
    d11, d12, d22 = _inertia_entries(float(np.cos(q[1])), p)
    return np.array([[d11, d12], [d12, d22]])


def coriolis(q: np.ndarray, qd: np.ndarray, p: np.ndarray) -> np.ndarray:
    """``C(q, q')``, shape (2, 2), with ``D' - 2C`` skew-symmetric."""
    h = p[1] * p[2] * p[5] * np.sin(q[1])
    return np.array([[-h * qd[1], -h * (qd[0] + qd[1])], [h * qd[0], 0.0]])


def gravity(q: np.ndarray, p: np.ndarray) -> np.ndarray:
    """``G(q)``, shape (2,), N m; zero for ``gravity = 0`` (horizontal plane)."""
    m1, m2, l1, lc1, lc2, g = p[0], p[1], p[2], p[4], p[5], p[8]
    c12 = np.cos(q[0] + q[1])
    return np.array([(m1 * lc1 + m2 * l1) * g * np.cos(q[0]) + m2 * lc2 * g * c12, m2 * lc2 * g * c12])


def potential_energy(q: np.ndarray, p: np.ndarray) -> float:
    """``P(q)`` with ``G = dP/dq``, J (zero at q1 = q2 = 0 ... up to a constant)."""
    m1, m2, l1, lc1, lc2, g = p[0], p[1], p[2], p[4], p[5], p[8]
    return float((m1 * lc1 + m2 * l1) * g * np.sin(q[0]) + m2 * lc2 * g * np.sin(q[0] + q[1]))
