"""Deprecated: the sweep's coordinator is :mod:`ailc_cli.sweep.coordinator` ("runner" also named the iteration loop).

Importing this module warns once; every attribute is the one of
:mod:`ailc_cli.sweep.coordinator`.
"""

from . import coordinator as _coordinator
from .._deprecated import warn_moved_module

warn_moved_module(__name__)

__all__ = ["Prepared", "SweepEvents", "SweepResult", "prepare_sweep", "run_sweep", "write_summary"]


def __getattr__(name: str):
    return getattr(_coordinator, name)
