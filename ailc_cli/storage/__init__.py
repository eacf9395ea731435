"""HDF5 results files (h5py lives only here): layout, writer, reader, commits, output paths; the sink contract.

:mod:`.layout` names what a file holds, :mod:`.writer` writes it iteration by
iteration through the crash-safe commits of :mod:`.commit` (:mod:`.locks`
keeps one writer per file), :mod:`.reader` reads it, :mod:`.paths` checks an
output before anything is written, :mod:`.run_summary` is a file's gist for
``ailc run --json``, :mod:`.provenance` the versions recorded in it, and
:mod:`.sink` the contract a run's results go through.

The names below load on first use (PEP 562): importing a module of this
package, e.g. ``ailc_cli.storage.provenance`` for ``ailc --version`` or the
reader for ``ailc report``, loads neither h5py nor the writer, whose
iteration loop loads numba.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from ..lazy import lazy_names

if TYPE_CHECKING:
    from .layout import SCHEMA_VERSION
    from .reader import RunData, load_results, open_results, open_run
    from .sink import ResultsSink
    from .writer import ResultsWriter, StepCheck

_HOME = {
    "SCHEMA_VERSION": "layout",
    "ResultsSink": "sink",
    "ResultsWriter": "writer",
    "RunData": "reader",
    "StepCheck": "writer",
    "load_results": "reader",
    "open_results": "reader",
    "open_run": "reader",
}


__getattr__, __dir__ = lazy_names(__name__, _HOME)


__all__ = [
    "SCHEMA_VERSION",
    "ResultsSink",
    "ResultsWriter",
    "RunData",
    "StepCheck",
    "load_results",
    "open_results",
    "open_run",
]
