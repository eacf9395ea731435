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
:meth:`Registry.register` call. An installed package may register kinds
through the entry-point group :data:`ENTRY_POINT_GROUP` (``ailc.kinds``, as
pytest plugins use ``pytest11``; issue 21): the first look-up of a name that
no kind has loads every entry point of the group once
(:func:`discover_entry_points`), and what they register is known from then on.
A look-up of a known kind never reads the installed packages' metadata.
"""

from __future__ import annotations

import importlib
import inspect
from collections.abc import Iterator
from dataclasses import dataclass, field
from importlib import metadata
from typing import TYPE_CHECKING, Any, Generic, Protocol, TypeVar

from .errors import AilcUserError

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

    def __init__(self, what: str, declared: dict[str, str], kind_class: str = "") -> None:
        self.what = what
        self._declared = dict(declared)
        self._kinds: dict[str, K] = {}
        #: ``"module:attribute"`` of the class of its kinds: an entry point naming a kind object is registered
        #: in the registry whose class it is
        self.kind_class = kind_class
        #: names a plugin being loaded may register again without ``replace=True``: kinds of other plugin
        #: files, e.g. a second copy of the same file (:mod:`ailc_cli.config.plugins` sets it while loading)
        self.replaceable: set[str] = set()
        #: counts the changes of :attr:`_kinds` (a register, a pop, a declared kind loaded): a table built
        #: from the kinds is current while it is unchanged (:data:`ailc_cli.metrics.METRICS`)
        self.version = 0

    def registered(self) -> dict[str, K]:
        """The kinds registered so far, by name (a copy; declared kinds not yet loaded are not in it)."""
        return dict(self._kinds)

    def register(self, kind: K, *, replace: bool = False) -> K:
        """Add ``kind`` (``replace=True`` to redefine one, e.g. in a notebook); returns it."""
        known = self._kinds.get(kind.name)
        if known is None and kind.name in self._declared and not replace:
            known = self._load(kind.name)
        if known is not None and known is not kind and not replace and kind.name not in self.replaceable:
            raise ValueError(f"{self.what} kind {kind.name!r} is already registered; pass replace=True to redefine it")
        self._kinds[kind.name] = kind
        self.version += 1
        return kind

    def pop(self, name: str, default: K | None = None) -> K | None:
        """Remove a registered kind (a test's or a notebook's); a declared one comes back on its next look-up."""
        self.version += 1
        return self._kinds.pop(name, default)

    def _load(self, name: str) -> K:
        module, _, attribute = self._declared[name].partition(":")
        kind: K = getattr(importlib.import_module(module), attribute)
        # the module may have registered (or replaced) it on import: the registered one wins
        self.version += 1
        return self._kinds.setdefault(name, kind)

    def get(self, name: str) -> K:
        """The kind ``name``; a ``ValueError`` listing the known kinds otherwise."""
        if name in self._kinds:
            return self._kinds[name]
        if name in self._declared:
            return self._load(name)
        if discover_entry_points() and name in self._kinds:  # an installed package's kind (entry points)
            return self._kinds[name]
        raise ValueError(
            f"unknown {self.what} kind {name!r}; known kinds: {', '.join(sorted(self))} (a kind of your own: "
            "name the Python file or module that defines it under the config's 'plugins:' key, "
            "docs/extending.md)"
        )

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
    kind_class="ailc_cli.plants.base:PlantKind",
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
    kind_class="ailc_cli.controllers.base:ControllerKind",
)

REGISTRIES: tuple[Registry[Any], ...] = (PLANTS, CONTROLLERS)


# ------------------------------------------------------------------ entry points
#: The entry-point group through which an installed package registers kinds (issue 21).
ENTRY_POINT_GROUP = "ailc.kinds"


class PluginError(AilcUserError):
    """A plugin (a file, a module or an entry point) that cannot be loaded or registers no kind (exit 2)."""


@dataclass
class EntryPointKinds:
    """What one entry point of :data:`ENTRY_POINT_GROUP` registered, and the distribution it came from."""

    name: str
    value: str
    distribution: str
    version: str
    kinds: list[tuple[str, str]] = field(default_factory=list)  # (registry's what, kind name)

    def record(self) -> dict[str, str]:
        """Its provenance: entry point, distribution and version (what hashes and results files record)."""
        return {"entry_point": self.name, "distribution": self.distribution, "version": self.version}


_DISCOVERED: list[EntryPointKinds] | None = None


def entry_point_kinds() -> list[EntryPointKinds]:
    """The entry points loaded so far (empty until a look-up of an unknown name loaded them)."""
    return list(_DISCOVERED or [])


def origin_of(what: str, name: str) -> EntryPointKinds | None:
    """The entry point that registered kind ``name`` of registry ``what``, if one did."""
    return next((e for e in _DISCOVERED or [] if (what, name) in e.kinds), None)


def snapshot() -> dict[str, dict[str, Any]]:
    """Every registry's registered kinds by name: compared before and after code runs, what it registered."""
    return {r.what: r.registered() for r in REGISTRIES}


def registered_since(before: dict[str, dict[str, Any]]) -> list[tuple[str, str]]:
    """``(what, name)`` of each kind registered (or replaced) since :func:`snapshot` gave ``before``."""
    return [
        (r.what, name) for r in REGISTRIES for name, k in r.registered().items() if before[r.what].get(name) is not k
    ]


def register_object(obj: Any) -> bool:
    """Register ``obj`` if it is a kind object (a registry's ``kind_class``) not yet registered; whether it is one."""
    for r in REGISTRIES:
        module, _, attribute = r.kind_class.partition(":")
        if module and isinstance(obj, getattr(importlib.import_module(module), attribute)):
            if r.registered().get(obj.name) is not obj:
                r.register(obj)
            return True
    return False


def discover_entry_points() -> bool:
    """Load every entry point of :data:`ENTRY_POINT_GROUP` once per process; ``True`` the first time.

    An entry point names a module whose import registers kinds
    (``pid = my_package.kinds``) or a kind object (``pid =
    my_package.kinds:KIND``), which is registered here if its module did not.

    Raises
    ------
    PluginError
        An entry point that fails to load, or that registers no kind.
    """
    global _DISCOVERED
    if _DISCOVERED is not None:
        return False
    _DISCOVERED = []
    for ep in metadata.entry_points(group=ENTRY_POINT_GROUP):
        dist = getattr(ep, "dist", None)
        found = EntryPointKinds(
            ep.name,
            ep.value,
            dist.name if dist is not None else "",
            dist.version if dist is not None else "",
        )
        where = f"the entry point '{ep.name} = {ep.value}' (group {ENTRY_POINT_GROUP}" + (
            f", distribution {found.distribution} {found.version})" if dist is not None else ")"
        )
        before = snapshot()
        try:
            register_object(ep.load())
        except Exception as exc:  # the package's own error, quoted in one line: no traceback of ailc's frames
            raise PluginError(
                f"Cannot load {where}: {type(exc).__name__}: {exc}. Fix: repair or uninstall that package."
            ) from None
        found.kinds = registered_since(before)
        if not found.kinds:
            raise PluginError(
                f"{where[0].upper()}{where[1:]} registers no plant or controller kind. Fix: have the module call "
                "register_plant or register_controller, or point the entry point at a kind object (module:KIND)."
            )
        _DISCOVERED.append(found)
    return True
