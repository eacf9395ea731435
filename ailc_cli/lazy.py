"""Names a package re-exports, imported when first asked for (PEP 562): the one mechanism, for every package.

A base module (standard library only). The package root, ``storage``,
``sweep``, ``convergence`` and ``report`` re-export names of their modules
this way, so that importing a package costs nothing until a name is used:
``ailc --version`` loads neither numba, h5py nor matplotlib
(``tests/test_cheap_commands.py``).
"""

from __future__ import annotations

import importlib
import sys
from collections.abc import Callable
from typing import Any


def lazy_names(package: str, where: dict[str, str]) -> tuple[Callable[[str], Any], Callable[[], list[str]]]:
    """The ``__getattr__`` and ``__dir__`` of ``package``, which re-exports ``name`` from ``package.where[name]``.

    Use at the end of a package's ``__init__``::

        __getattr__, __dir__ = lazy_names(__name__, {"load_results": "reader"})

    A name is looked up once: its value then stands in the package's namespace.
    """

    def __getattr__(name: str) -> Any:
        home = where.get(name)
        if home is None:
            raise AttributeError(f"module {package!r} has no attribute {name!r}")
        value = getattr(importlib.import_module(f"{package}.{home}"), name)
        setattr(sys.modules[package], name, value)
        return value

    def __dir__() -> list[str]:
        return sorted({*vars(sys.modules[package]), *where})

    return __getattr__, __dir__
