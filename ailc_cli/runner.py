"""Deprecated: the iteration loop is :mod:`ailc_cli.iterations` ("runner" also named the sweep's coordinator).

Importing this module warns once; every attribute is the one of
:mod:`ailc_cli.iterations` (setting one here does not change the loop).
"""

from . import iterations as _iterations
from ._deprecated import warn_moved_module

warn_moved_module(__name__)

__all__ = list(_iterations.__all__)


def __getattr__(name: str):
    return getattr(_iterations, name)
