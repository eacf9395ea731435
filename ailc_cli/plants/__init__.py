"""Robot arms: a registry of plant kinds, each one module (contract in :mod:`.base`).

``PLANTS`` (:data:`ailc_cli.registry.PLANTS`) maps ``plant.kind`` to its
:class:`~.base.PlantKind`. The shipped kinds are declared in the registry and
imported on first use; a new kind is one module plus one
:func:`register_plant` call, anywhere (a test file or a notebook will do).
"""

from __future__ import annotations

from typing import Any

from pydantic import ValidationError

from ..config.schema import PlantConfig
from ..errors import AilcUserError
from ..registry import PLANTS
from .base import PlantKind
from .robot import Robot


def register_plant(kind: PlantKind, *, replace: bool = False) -> PlantKind:
    """Add ``kind`` to :data:`PLANTS` (``replace=True`` to redefine one, e.g. in a notebook)."""
    return PLANTS.register(kind, replace=replace)


def plant_kind(name: str) -> PlantKind:
    """The registered kind ``name``; a ``ValueError`` listing the known kinds otherwise."""
    return PLANTS.get(name)


def build(plant: Any) -> Robot:
    """The numpy verbs (``inertia``, ``coriolis``, ``gravload``, ``rne``, ``accel``) of a plant config block.

    Parameters
    ----------
    plant : PlantConfig, ExperimentConfig or dict
        A ``plant:`` block (``cfg.plant``; a whole experiment config stands
        for its plant), or its plain data (validated as the block of its
        ``kind``, default ``two_link_planar``).

    Returns
    -------
    Robot
        See :mod:`.robot` (docs/robots.md).

    Raises
    ------
    AilcUserError
        For plain data that is not a valid block (the message names the field).
    """
    if isinstance(plant, dict):
        try:
            kind = plant_kind(str(plant.get("kind", "two_link_planar")))
        except ValueError as exc:
            raise AilcUserError(f"plant.kind: {exc}.") from None
        try:
            plant = kind.config.model_validate(plant)
        except ValidationError as exc:
            first = exc.errors()[0]
            where = ".".join(str(x) for x in ("plant", *first["loc"]))
            raise AilcUserError(
                f"{where}: {first['msg']} ({exc.error_count()} problem(s) in the plant block)."
            ) from None
    if isinstance(getattr(plant, "plant", None), PlantConfig):  # an ExperimentConfig
        plant = plant.plant
    if not isinstance(plant, PlantConfig):
        raise AilcUserError(
            f"build() takes a plant config block (cfg.plant) or its data as a dict, not {type(plant).__name__}."
        )
    return Robot(plant_kind(plant.kind), plant)


__all__ = ["PLANTS", "PlantKind", "build", "plant_kind", "register_plant"]
