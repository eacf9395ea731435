"""The kind registries: plant and controller kinds by name.

A registry is a leaf of the package: it imports nothing of ailc but its
errors. Kinds register into it (:meth:`Registry.register`), and the
generic layers (config, engine, storage, report, sweep) learn about kinds
only through it, never by importing a kind's package. That is what keeps
the layers free of cycles (``docs/architecture.md``).

The shipped kinds are *declared* here by where they live
(``"module:attribute"``, as entry points name objects) and imported on first
use. A kind's module holds its config block, metric info and the Python side
of its contract; its compiled functions live in another module, imported
only when the engine needs them. So looking every kind up (``ailc schema``,
``ailc validate``, a report naming a kind's metrics) imports no numba.

A kind defined elsewhere (a test, a notebook, a user's file) is one
:meth:`Registry.register` call.
"""

from __future__ import annotations

import importlib
import inspect
from collections.abc import Iterator
from typing import TYPE_CHECKING, Any, Generic, Protocol, TypeVar

if TYPE_CHECKING:
    from .controllers.base import ControllerKind
    from .plants.base import PlantKind


def source_file(f: Any) -> str:
    """The file that defines a kind's compiled function (its Python function's): what compile caches are keyed on."""
    path = inspect.getsourcefile(f.py_func)
    if path is None:
        raise ValueError(f"{f.py_func.__qualname__} has no source file: a kind's compiled functions live in a module")
    return path


class _Named(Protocol):
    @property
    def name(self) -> str: ...


K = TypeVar("K", bound=_Named)


class Registry(Generic[K]):
    """Kinds by name: those registered, and those declared by location, loaded on first use.

    Parameters
    ----------
    what : str
        What it holds, for messages (``"plant"``, ``"controller"``).
    declared : dict of str to str
        Shipped kinds: name to ``"module:attribute"`` of the kind object.
        Their order is the registry's order (declared first, then registered).
    """

    def __init__(self, what: str, declared: dict[str, str]) -> None:
        self.what = what
        self._declared = dict(declared)
        self._kinds: dict[str, K] = {}

    def register(self, kind: K, *, replace: bool = False) -> K:
        """Add ``kind`` (``replace=True`` to redefine one, e.g. in a notebook); returns it."""
        known = self._kinds.get(kind.name)
        if known is None and kind.name in self._declared and not replace:
            known = self._load(kind.name)
        if known is not None and known is not kind and not replace:
            raise ValueError(f"{self.what} kind {kind.name!r} is already registered; pass replace=True to redefine it")
        self._kinds[kind.name] = kind
        return kind

    def pop(self, name: str, default: K | None = None) -> K | None:
        """Remove a registered kind (a test's or a notebook's); a declared one comes back on its next look-up."""
        return self._kinds.pop(name, default)

    def _load(self, name: str) -> K:
        module, _, attribute = self._declared[name].partition(":")
        kind: K = getattr(importlib.import_module(module), attribute)
        # the module may have registered (or replaced) it on import: the registered one wins
        return self._kinds.setdefault(name, kind)

    def get(self, name: str) -> K:
        """The kind ``name``; a ``ValueError`` listing the known kinds otherwise."""
        if name in self._kinds:
            return self._kinds[name]
        if name in self._declared:
            return self._load(name)
        raise ValueError(f"unknown {self.what} kind {name!r}; known kinds: {', '.join(sorted(self))}")

    def __getitem__(self, name: str) -> K:
        if name not in self:
            raise KeyError(name)
        return self.get(name)

    def __contains__(self, name: object) -> bool:
        return name in self._kinds or name in self._declared

    def __iter__(self) -> Iterator[str]:
        """Names, declared kinds first (in declaration order), without loading any."""
        yield from self._declared
        yield from (n for n in self._kinds if n not in self._declared)

    def __len__(self) -> int:
        return sum(1 for _ in self)

    def keys(self) -> list[str]:
        return list(self)

    def values(self) -> list[K]:
        """Every kind (loads the declared ones)."""
        return [self.get(n) for n in self]

    def items(self) -> list[tuple[str, K]]:
        return [(n, self.get(n)) for n in self]


#: ``plant.kind`` -> its :class:`~ailc_cli.plants.base.PlantKind`
PLANTS: Registry[PlantKind] = Registry(
    "plant",
    {
        "two_link_planar": "ailc_cli.plants.two_link:KIND",
        "serial_dh": "ailc_cli.plants.serial_dh:KIND",
        "planar": "ailc_cli.plants.planar:KIND",
        "urdf": "ailc_cli.plants.urdf:KIND",
    },
)

#: ``controller.kind`` -> its :class:`~ailc_cli.controllers.base.ControllerKind`
CONTROLLERS: Registry[ControllerKind] = Registry(
    "controller",
    {
        "ailc_ffnn": "ailc_cli.controllers.ailc_ffnn.kind:KIND",
        "pd": "ailc_cli.controllers.baselines.kind:PD",
        "pd_ilc": "ailc_cli.controllers.baselines.kind:PD_ILC",
        "p_ilc": "ailc_cli.controllers.baselines.kind:P_ILC",
        "computed_torque": "ailc_cli.controllers.computed_torque.kind:KIND",
    },
)
