"""Parameter sweeps: grid/zip/repeat expansion, executors (local pool, Dask), resume, summary, plots.

Flow: :mod:`.spec` (what varies) -> :mod:`.plan` (validated points) ->
:mod:`.prepare` (manifest, resume) -> :mod:`.run` (the loop) with an executor (the protocol
:class:`.executors.base.Executor`) from :mod:`.executors`;
workers execute :mod:`.tasks` -> :mod:`.summary` (tables) ->
:mod:`.report` (figures). :mod:`.lock` keeps one coordinator per
directory, :mod:`.durable` makes its writes survive a crash.
:mod:`.command` is the ``ailc sweep`` CLI. The user guide is ``docs/sweep.md``.
"""

from .executors import Executor, LocalExecutor, SerialExecutor, default_workers
from .lock import SweepBusyError, SweepLock
from .manifest import Manifest, load_manifest
from .plan import Point, make_plan, plan_sweep
from .prepare import Prepared, prepare_sweep
from .run import SweepEvents, SweepResult, run_sweep, write_summary
from .spec import SweepError, SweepSpec, load_sweep_file, spec_from_options
from .summary_table import read_summary

__all__ = [
    "Executor",
    "LocalExecutor",
    "Manifest",
    "Point",
    "Prepared",
    "SerialExecutor",
    "SweepBusyError",
    "SweepError",
    "SweepLock",
    "SweepEvents",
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
