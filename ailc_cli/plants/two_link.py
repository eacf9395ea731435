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
:data:`PARAM_NAMES`, SI units. This module is the kind's config
block and registry entry; the dynamics (the compiled ``forward_dynamics``
the closed loop calls, and the numpy verbs ``inertia``, ``coriolis``,
``gravity`` for tests and notebooks) are in :mod:`.two_link_dynamics`,
imported when first used.
"""

from __future__ import annotations

from typing import Literal

import numpy as np
from pydantic import Field, NonNegativeFloat, PositiveFloat

from ..config.schema import PlantConfig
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


def with_payload(plant: TwoLinkPlanar, mass: float) -> TwoLinkPlanar:
    """The arm with a point mass ``mass`` (kg) at the end of link 2 (B4): link 2's mass, centre and inertia."""
    m2 = plant.m2 + mass
    lc2 = (plant.m2 * plant.lc2 + mass * plant.l2) / m2
    I2 = plant.I2 + plant.m2 * (plant.lc2 - lc2) ** 2 + mass * (plant.l2 - lc2) ** 2
    return plant.model_copy(update={"m2": m2, "lc2": lc2, "I2": I2})


def scale_inertia(plant: TwoLinkPlanar, factor: float) -> TwoLinkPlanar:
    """Masses and inertias scaled by ``factor`` (B3's model error); lengths and gravity unchanged."""
    return plant.model_copy(update={k: getattr(plant, k) * factor for k in ("m1", "m2", "I1", "I2")})


#: The registry entry of this kind (:data:`ailc_cli.registry.PLANTS`).
KIND = PlantKind(
    name="two_link_planar",
    config=TwoLinkPlanar,
    parameters=parameters,
    work_size=work_size,
    kernels="ailc_cli.plants.two_link_dynamics",
    description="two-link planar arm of the paper, closed form (spec 1, 8)",
    with_payload=with_payload,
    scale_inertia=scale_inertia,
)
