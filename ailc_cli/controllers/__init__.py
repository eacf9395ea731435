"""Controllers: a registry of controller kinds, each one package or module (contract in :mod:`.base`).

``CONTROLLERS`` maps ``controller.kind`` to its :class:`~.base.ControllerKind`.
The shipped kinds are ``ailc_ffnn`` (:mod:`.ailc_ffnn`, the paper's
controller) and the baselines of spec B1-B3: ``pd``, ``pd_ilc``, ``p_ilc``
(:mod:`.baselines`) and ``computed_torque`` (:mod:`.computed_torque`). A new kind is one module plus
one :func:`register_controller` call, anywhere (a test file or a notebook will do).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from .base import CarryInfo, ControllerKind, ControllerSetup, Offsets, SignalInfo

if TYPE_CHECKING:  # the config schema imports this registry
    from ..config.schema import ExperimentConfig

#: controller ``kind:`` -> its registered :class:`~.base.ControllerKind`
CONTROLLERS: dict[str, ControllerKind] = {}


def register_controller(kind: ControllerKind, *, replace: bool = False) -> ControllerKind:
    """Add ``kind`` to :data:`CONTROLLERS` (``replace=True`` to redefine one, e.g. in a notebook)."""
    if kind.name in CONTROLLERS and not replace and CONTROLLERS[kind.name] is not kind:
        raise ValueError(f"controller kind {kind.name!r} is already registered; pass replace=True to redefine it")
    CONTROLLERS[kind.name] = kind
    return kind


def controller_kind(name: str) -> ControllerKind:
    """The registered kind ``name``; a ``ValueError`` listing the known kinds otherwise."""
    try:
        return CONTROLLERS[name]
    except KeyError:
        raise ValueError(f"unknown controller kind {name!r}; known kinds: {', '.join(sorted(CONTROLLERS))}") from None


def is_oracle(cfg: ExperimentConfig) -> bool:
    """Whether ``cfg``'s controller reads the true plant state (an oracle: not realisable from positions)."""
    kind = controller_kind(cfg.controller.kind)
    return bool(kind.oracle and kind.uses_true_state(cfg))


from .ailc_ffnn.kind import KIND as _AILC_FFNN  # noqa: E402  (shipped kinds register below)
from .baselines.kind import P_ILC as _P_ILC, PD as _PD, PD_ILC as _PD_ILC  # noqa: E402
from .computed_torque import KIND as _COMPUTED_TORQUE  # noqa: E402

for _kind in (_AILC_FFNN, _PD, _PD_ILC, _P_ILC, _COMPUTED_TORQUE):
    register_controller(_kind)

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
