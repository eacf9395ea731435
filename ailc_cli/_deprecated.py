"""Old names that keep working for a while, each with a ``DeprecationWarning`` naming its successor.

Issue 11 ("names that do not collide") renamed what the README had shown
users and what notebooks import; the old spellings resolve to the very same
objects, so old code gets the new behaviour unchanged and is told what to
write instead:

- a renamed attribute of a module (``ailc_cli.simulate``) warns when it is
  looked up (:func:`renamed_attributes`, PEP 562 ``__getattr__``);
- a moved module (``ailc_cli.runner``) is a shim that warns once, when it is
  first imported (:func:`warn_moved_module`), and forwards every attribute.

Both warnings point at the line that used the old name (not at ailc or the
import machinery), so Python's default filters show them in ``__main__``
and notebooks.
"""

from __future__ import annotations

import importlib
import warnings
from typing import Any, Callable

#: What the warnings say will happen to the old names.
REMOVAL = "the old name will be removed in a future release"

#: Moved modules: old dotted name -> new one. Each old one is a shim that warns on import.
MOVED_MODULES = {
    "ailc_cli.runner": "ailc_cli.iterations",
    "ailc_cli.sweep.runner": "ailc_cli.sweep.coordinator",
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
        warnings.warn(f"{module}.{name} is deprecated: use {target_module}.{target} (the same object under its "
                      f"new name; {REMOVAL}).", DeprecationWarning, stacklevel=2)
        return getattr(importlib.import_module(target_module), target)

    return __getattr__


def warn_moved_module(old: str) -> None:
    """Warn, from the body of the shim ``old`` (in :data:`MOVED_MODULES`), where its module is now.

    The warning names the line that imported the shim.
    """
    new = MOVED_MODULES[old]
    # frames: this function, the shim's body, its importer (warnings skips the import machinery's frames)
    warnings.warn(f"module {old} is deprecated: import {new} instead (same contents; {REMOVAL}).",
                  DeprecationWarning, stacklevel=3)
