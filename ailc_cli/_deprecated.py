"""Old names that keep working for a while, each with a ``DeprecationWarning`` naming its successor.

Issue 11 ("names that do not collide") renamed what the README had shown
users and what notebooks import; the old spellings resolve to the very same
objects, so old code gets the new behaviour unchanged and is told what to
write instead:

- a renamed attribute of a module (``ailc_cli.simulate``) warns when it is
  looked up (:func:`renamed_attributes`, PEP 562 ``__getattr__``);
- a moved module (``ailc_cli.runner``) is made on import by a finder
  (:class:`MovedModules`, installed by ``ailc_cli/__init__.py``): it warns
  once, when first imported, and forwards every attribute to the new
  module. No file stays at the old path, so that git follows the rename
  (a file there would take a merged change to the old module instead).

Both warnings point at the line that used the old name (not at ailc or the
import machinery), so Python's default filters show them in ``__main__``
and notebooks.
"""

from __future__ import annotations

import importlib
import importlib.abc
import importlib.util
import sys
import warnings
from collections.abc import Callable, Sequence
from importlib.machinery import ModuleSpec
from types import ModuleType
from typing import Any

#: What the warnings say will happen to the old names.
REMOVAL = "the old name will be removed in a future release"

#: Moved modules: old dotted name -> new one. Importing an old one warns and gives a module forwarding to the new.
MOVED_MODULES = {
    "ailc_cli.runner": "ailc_cli.iterations",
    "ailc_cli.sweep.runner": "ailc_cli.sweep.run",
}


def renamed_attributes(module: str, renamed: dict[str, str]) -> Callable[[str], Any]:
    """A module ``__getattr__`` that resolves old attribute names, warning on each lookup.

    Parameters
    ----------
    module : str
        The module's dotted name (for messages).
    renamed : dict
        Old attribute name -> the new one's ``"package.module:name"``.

    Returns
    -------
    callable
        Assign it to the module's ``__getattr__``; names not in ``renamed``
        raise ``AttributeError`` as usual.
    """

    def __getattr__(name: str) -> Any:
        if name not in renamed:
            raise AttributeError(f"module {module!r} has no attribute {name!r}")
        target_module, target = renamed[name].split(":")
        # frames: this function, then the code that looked the name up (an import statement calls it directly)
        warnings.warn(
            f"{module}.{name} is deprecated: use {target_module}.{target} (the same object under its "
            f"new name; {REMOVAL}).",
            DeprecationWarning,
            stacklevel=2,
        )
        return getattr(importlib.import_module(target_module), target)

    return __getattr__


class MovedModules(importlib.abc.MetaPathFinder, importlib.abc.Loader):
    """Finds the modules of :data:`MOVED_MODULES` (last on ``sys.meta_path``: only once no file has the name).

    The module made for an old name warns when it is first imported (the
    warning names the importing line) and resolves every attribute, private
    ones too, on the new module; ``from old import *`` gives the new module's
    ``__all__``. Setting an attribute on it does not change the new module.
    """

    def find_spec(
        self, fullname: str, path: Sequence[str] | None, target: ModuleType | None = None
    ) -> ModuleSpec | None:
        if fullname not in MOVED_MODULES:
            return None
        return importlib.util.spec_from_loader(fullname, self)

    def create_module(self, spec: ModuleSpec) -> ModuleType | None:
        return None  # the usual module object

    def exec_module(self, module: ModuleType) -> None:
        old = module.__name__
        new = importlib.import_module(MOVED_MODULES[old])
        module.__doc__ = f"Deprecated: {old} is now :mod:`{new.__name__}` (this module forwards to it)."
        module.__all__ = list(getattr(new, "__all__", ()))  # type: ignore[attr-defined]

        def __getattr__(name: str) -> Any:
            return getattr(new, name)

        module.__getattr__ = __getattr__  # type: ignore[method-assign]
        # frames: this method, then the importer (warnings skips the import machinery's frames)
        warnings.warn(
            f"module {old} is deprecated: import {new.__name__} instead (same contents; {REMOVAL}).",
            DeprecationWarning,
            stacklevel=2,
        )


def install_moved_modules() -> None:
    """Put one :class:`MovedModules` at the end of ``sys.meta_path`` (again after a reload: still one)."""
    if not any(type(f).__name__ == MovedModules.__name__ and type(f).__module__ == __name__ for f in sys.meta_path):
        sys.meta_path.append(MovedModules())
