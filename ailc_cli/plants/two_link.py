"""Two-link planar arm, spec section 1 (the paper's example, parameters in spec 8).

Dynamics ``D(q) q'' + C(q, q') q' + G(q) + F(q') = u + d(t)`` with::

    D11 = m1 lc1^2 + m2 (l1^2 + lc2^2 + 2 l1 lc2 cos q2) + I1 + I2
    D12 = D21 = m2 (lc2^2 + l1 lc2 cos q2) + I2
    D22 = m2 lc2^2 + I2
    h   = m2 l1 lc2 sin q2
    C   = [[-h q2', -h (q1' + q2')], [h q1', 0]]
    G1  = (m1 lc1 + m2 l1) g cos q1 + m2 lc2 g cos(q1 + q2),  G2 = m2 lc2 g cos(q1 + q2)

(the standard model of Spong & Vidyasagar, *Robot Dynamics and Control*,
sec. 6.4). Parameters travel as a plain array ``p`` in the order of
:data:`PARAM_NAMES`, SI units. The compiled :func:`forward_dynamics` is what the
closed loop calls; :func:`inertia`, :func:`coriolis` and :func:`gravity` are
the numpy verbs for tests and notebooks.
"""

from __future__ import annotations

from typing import Literal

import numpy as np
from pydantic import Field, NonNegativeFloat, PositiveFloat

from ..config.schema import PlantConfig
from ..jit import scalar_block, stage_block
from .base import PlantKind

PARAM_NAMES = ("m1", "m2", "l1", "l2", "lc1", "lc2", "I1", "I2", "gravity")
N_JOINTS = 2


class TwoLinkPlanar(PlantConfig):
    """Two-link planar arm of spec 1 with the paper's parameters (spec 8), SI units."""

    kind: Literal["two_link_planar"] = "two_link_planar"
    m1: PositiveFloat = Field(10.0, description="mass of link 1, kg")
    m2: PositiveFloat = Field(5.0, description="mass of link 2, kg")
    l1: PositiveFloat = Field(1.0, description="length of link 1, m")
    l2: PositiveFloat = Field(0.5, description="length of link 2, m")
    lc1: PositiveFloat = Field(0.5, description="joint 1 to the centre of mass of link 1, m")
    lc2: PositiveFloat = Field(0.25, description="joint 2 to the centre of mass of link 2, m")
    I1: PositiveFloat = Field(0.83, description="inertia of link 1 about its centre of mass, kg m^2")
    I2: PositiveFloat = Field(0.3, description="inertia of link 2 about its centre of mass, kg m^2")
    gravity: NonNegativeFloat = Field(0.0, description="g in m/s^2 along -y; 0 = horizontal plane [choice]")

    @property
    def n_joints(self) -> int:
        return N_JOINTS


def parameters(plant: TwoLinkPlanar) -> np.ndarray:
    """The plant's parameters as the array ``p`` (order :data:`PARAM_NAMES`)."""
    return np.array([float(getattr(plant, k)) for k in PARAM_NAMES])


def work_size(plant: TwoLinkPlanar) -> int:
    """The closed form needs no scratch."""
    return 0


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
        :data:`PARAM_NAMES`.
    work : ndarray
        Unused (:func:`work_size` is 0).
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


#: The registry entry of this kind (:func:`ailc_cli.plants.register_plant`).
def with_payload(plant: TwoLinkPlanar, mass: float) -> TwoLinkPlanar:
    """The arm with a point mass ``mass`` (kg) at the end of link 2 (B4): link 2's mass, centre and inertia."""
    m2 = plant.m2 + mass
    lc2 = (plant.m2 * plant.lc2 + mass * plant.l2) / m2
    I2 = plant.I2 + plant.m2 * (plant.lc2 - lc2) ** 2 + mass * (plant.l2 - lc2) ** 2
    return plant.model_copy(update={"m2": m2, "lc2": lc2, "I2": I2})


def scale_inertia(plant: TwoLinkPlanar, factor: float) -> TwoLinkPlanar:
    """Masses and inertias scaled by ``factor`` (B3's model error); lengths and gravity unchanged."""
    return plant.model_copy(update={k: getattr(plant, k) * factor for k in ("m1", "m2", "I1", "I2")})


KIND = PlantKind(
    name="two_link_planar",
    config=TwoLinkPlanar,
    parameters=parameters,
    work_size=work_size,
    forward_dynamics=forward_dynamics,
    inverse_dynamics=inverse_dynamics,
    description="two-link planar arm of the paper, closed form (spec 1, 8)",
    with_payload=with_payload,
    scale_inertia=scale_inertia,
)
