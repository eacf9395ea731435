"""An n-link planar arm in a vertical plane, mapped onto :mod:`.serial_dh` (issue "Open the engine").

The conventions are ``two_link_planar``'s (spec 1): the arm moves in the
x-y plane, ``q_1`` is measured from the x axis and ``q_i`` (i > 1) from
link i-1, positive counter-clockwise, and gravity ``g`` acts along -y
(``G_1 = (m_1 lc_1 + m_2 l_1) g cos q_1 + ...`` for two links); ``gravity:
0`` makes the plane horizontal. Per link: length ``l``, mass ``m``,
distance ``lc`` from the joint to the centre of mass along the link,
inertia ``I`` about the centre of mass (normal to the plane), and
optionally a motor ``Jm``, ``G`` as in :mod:`.serial_dh`.

As a DH table (``to_serial_dh``): ``a = l``, ``alpha = d = offset = 0``,
``r = (lc - l, 0, 0)`` (link frame j is at the far end of link j, x along
the link), ``I = [0, 0, I]`` and ``gravity = [0, -g, 0]``. The compiled
functions are serial_dh's.
"""

from __future__ import annotations

from typing import Literal

import numpy as np
from pydantic import Field, NonNegativeFloat, PositiveFloat

from ..config.schema import PlantConfig, Strict
from . import serial_dh
from .base import PlantKind


class PlanarLink(Strict):
    """One link of a planar arm, SI units."""

    l: PositiveFloat = Field(description="length: joint i to joint i+1, m")
    m: PositiveFloat = Field(description="mass, kg")
    lc: float = Field(description="joint i to the centre of mass, along the link, m")
    I: NonNegativeFloat = Field(description="inertia about the centre of mass, normal to the plane, kg m^2")
    Jm: NonNegativeFloat = Field(0.0, description="motor inertia, kg m^2, motor side")
    G: float = Field(1.0, description="gear ratio; G^2 Jm is added to the diagonal of the inertia matrix")


def _paper_arm() -> list[PlanarLink]:
    """The paper's two-link arm (spec 8)."""
    return [PlanarLink(l=1.0, m=10.0, lc=0.5, I=0.83), PlanarLink(l=0.5, m=5.0, lc=0.25, I=0.3)]


class Planar(PlantConfig):
    """An n-link planar arm in a vertical plane (module docstring); the default is the paper's arm under gravity."""

    kind: Literal["planar"] = "planar"
    links: list[PlanarLink] = Field(default_factory=_paper_arm, min_length=1, description="base to tip")
    gravity: NonNegativeFloat = Field(9.81, description="g in m/s^2 along -y; 0 makes the plane horizontal")

    @property
    def n_joints(self) -> int:
        return len(self.links)

    def to_serial_dh(self) -> serial_dh.SerialDH:
        """The same arm as a :class:`~.serial_dh.SerialDH` block (same friction and disturbance)."""
        return serial_dh.SerialDH(
            links=[
                serial_dh.Link(a=lk.l, m=lk.m, r=[lk.lc - lk.l, 0.0, 0.0], I=[0.0, 0.0, lk.I], Jm=lk.Jm, G=lk.G)
                for lk in self.links
            ],
            gravity=[0.0, -self.gravity, 0.0],
            friction=self.friction,
            disturbance=self.disturbance,
        )


def parameters(plant: Planar) -> np.ndarray:
    """serial_dh's ``p`` of :meth:`Planar.to_serial_dh`."""
    return serial_dh.parameters(plant.to_serial_dh())


def work_size(plant: Planar) -> int:
    """serial_dh's scratch for n links."""
    return serial_dh.work_size(plant.to_serial_dh())


def with_payload(plant: Planar, mass: float) -> Planar:
    """The arm with a point mass ``mass`` (kg) at the end of its last link (B4)."""
    last = plant.links[-1]
    m = last.m + mass
    lc = (last.m * last.lc + mass * last.l) / m
    inertia = last.I + last.m * (last.lc - lc) ** 2 + mass * (last.l - lc) ** 2
    link = last.model_copy(update={"m": m, "lc": lc, "I": inertia})
    return plant.model_copy(update={"links": [*plant.links[:-1], link]})


def scale_inertia(plant: Planar, factor: float) -> Planar:
    """Every link's mass, inertia and motor inertia scaled by ``factor`` (B3's model error)."""
    return plant.model_copy(
        update={
            "links": [
                lk.model_copy(update={"m": lk.m * factor, "I": lk.I * factor, "Jm": lk.Jm * factor})
                for lk in plant.links
            ]
        }
    )


#: The registry entry of this kind (:func:`ailc_cli.plants.register_plant`).
KIND = PlantKind(
    name="planar",
    config=Planar,
    parameters=parameters,
    work_size=work_size,
    kernels="ailc_cli.plants.serial_dh_dynamics",  # a planar chain is a DH table: the same compiled dynamics
    description="n-link planar arm in a vertical plane, gravity along -y, mapped onto serial_dh (docs/robots.md)",
    with_payload=with_payload,
    scale_inertia=scale_inertia,
)
