"""Controllers: a registry of controller kinds, each one package or module (contract in :mod:`.base`).

``CONTROLLERS`` maps ``controller.kind`` to its :class:`~.base.ControllerKind`.
The shipped kinds are ``ailc_ffnn`` (:mod:`.ailc_ffnn`, the paper's
controller) and the baselines of spec B1-B3: ``pd``, ``pd_ilc``, ``p_ilc``
(:mod:`.baselines`) and ``computed_torque`` (:mod:`.computed_torque`); each
package's ``kind`` module is its registry entry (no numba), its ``kernel``
module its compiled functions (imported on first use). A new kind is a config
block, ``build`` and one compiled ``rhs`` plus one :func:`register_controller`
call, anywhere (a test file or a notebook will do).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from ..registry import CONTROLLERS
from .base import CarryInfo, ControllerKind, ControllerSetup, Offsets, SignalInfo

if TYPE_CHECKING:  # the config schema imports this registry
    from ..config.schema import ExperimentConfig


def register_controller(kind: ControllerKind, *, replace: bool = False) -> ControllerKind:
    """Add ``kind`` to :data:`CONTROLLERS` (``replace=True`` to redefine one, e.g. in a notebook)."""
    return CONTROLLERS.register(kind, replace=replace)


def controller_kind(name: str) -> ControllerKind:
    """The registered kind ``name``; a ``ValueError`` listing the known kinds otherwise."""
    return CONTROLLERS.get(name)


def is_oracle(cfg: ExperimentConfig) -> bool:
    """Whether ``cfg``'s controller reads the true plant state (an oracle: not realisable from positions)."""
    kind = controller_kind(cfg.controller.kind)
    return bool(kind.oracle and kind.uses_true_state(cfg))


__all__ = [
    "CONTROLLERS",
    "CarryInfo",
    "ControllerKind",
    "ControllerSetup",
    "Offsets",
    "SignalInfo",
    "controller_kind",
    "is_oracle",
    "register_controller",
]
