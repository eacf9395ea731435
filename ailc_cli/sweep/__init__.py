"""Parameter sweeps: grid/zip/repeat expansion, executors (local pool, Dask), resume, the summary table.

Flow: :mod:`.spec` (what varies) -> :mod:`.plan` (validated points) ->
:mod:`.prepare` (merged with the folder's manifest, :mod:`.manifest`: what
to run) -> :mod:`.run` (the loop, under the folder's lock, :mod:`.lock`)
with an executor from :mod:`.executors` (the contract
:class:`~.executors.base.Executor`); workers execute :mod:`.tasks` (a point,
or with ``--converge`` its convergence study, :mod:`.converge`) ->
:mod:`.summary_table` (``summary.csv``, ``summary.h5``; the columns:
:mod:`.summary_columns`). :mod:`.estimate` is the dry run's estimate,
:mod:`ailc_cli.durable` makes the coordinator's writes survive a crash,
:mod:`.command` is the CLI glue of ``ailc sweep``. The sweep's report is
:mod:`ailc_cli.report.sweep`. The user guide is ``docs/sweep.md``.

The names below load on first use (PEP 562), so that a module that needs
one part of the sweep (the sweep file's schema for ``ailc schema``, the
summary table for ``ailc export``) does not import the rest.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from ..lazy import lazy_names

if TYPE_CHECKING:
    from .executors import Executor, LocalExecutor, SerialExecutor, default_workers
    from .lock import SweepBusyError, SweepLock
    from .manifest import Manifest, load_manifest
    from .plan import Point, make_plan, plan_sweep
    from .prepare import Prepared, prepare_sweep
    from .run import SweepEvents, SweepResult, run_sweep, write_summary
    from .spec import SweepError, SweepSpec, load_sweep_file, spec_from_options
    from .summary_table import read_summary

_WHERE = {
    "Executor": "executors",
    "LocalExecutor": "executors",
    "SerialExecutor": "executors",
    "default_workers": "executors",
    "SweepBusyError": "lock",
    "SweepLock": "lock",
    "Manifest": "manifest",
    "load_manifest": "manifest",
    "Point": "plan",
    "make_plan": "plan",
    "plan_sweep": "plan",
    "Prepared": "prepare",
    "prepare_sweep": "prepare",
    "SweepEvents": "run",
    "SweepResult": "run",
    "run_sweep": "run",
    "write_summary": "run",
    "SweepError": "spec",
    "SweepSpec": "spec",
    "load_sweep_file": "spec",
    "spec_from_options": "spec",
    "read_summary": "summary_table",
}

__all__ = [
    "Executor",
    "LocalExecutor",
    "Manifest",
    "Point",
    "Prepared",
    "SerialExecutor",
    "SweepBusyError",
    "SweepError",
    "SweepEvents",
    "SweepLock",
    "SweepResult",
    "SweepSpec",
    "default_workers",
    "load_manifest",
    "load_sweep_file",
    "make_plan",
    "plan_sweep",
    "prepare_sweep",
    "read_summary",
    "run_sweep",
    "spec_from_options",
    "write_summary",
]


__getattr__, __dir__ = lazy_names(__name__, _WHERE)
