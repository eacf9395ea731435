"""``ailc export``: a results file (or a sweep's summary) as MATLAB ``.mat``, CSV or ``.npz``.

One entry, :func:`export_results`, and a module per format, each of which
documents its layout: :mod:`.mat`, :mod:`.csv`, :mod:`.npz`. What they share
is :mod:`.content` (what a file holds) and :mod:`.output` (where the export
goes, and its safety). Every file is written durably (:mod:`ailc_cli.durable`).

The export holds what the file holds, whatever the controller kind recorded
(the names of ``/signals``, ``/metrics`` and ``/parameters`` are read from
the file, never assumed), with units stated, the config text and the
provenance. A diverged, interrupted or still-running file exports the
iterations it finished (and the diverged trial up to its blow-up); its
``status`` and ``message`` travel with the export. A name that is not a
MATLAB identifier, e.g. a swept key ``controller.adapt.beta1``, becomes one
by replacing other characters with ``_`` (:func:`~.mat.matlab_name`).

A sweep folder (holding ``sweep.yaml``, and ``sweep.db`` since issue 22)
exports its summary table, in each format as its module says: its
``summary.h5`` when that is as new as the folder's database, else a summary
streamed from the database into a temporary folder (nothing in the sweep
folder is written).
"""

from __future__ import annotations

import tempfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from ..config.plugins import load_recorded
from ..storage.bounds import memory_problem
from ..storage.reader import RunData, load_results, open_run
from .content import read_extras
from .csv import write_run_csv, write_sweep_csv
from .mat import matlab_name, run_mat, sweep_mat, write_mat
from .npz import run_npz, sweep_npz, write_npz
from .output import (
    FORMATS,
    ExportError,
    check_format,
    check_not_source,
    check_output,
    output_path,
    parse_iteration,
    write_error,
)


@dataclass
class Export:
    """What :func:`export_results` wrote.

    Attributes
    ----------
    source : Path
    fmt : str
    paths : list of Path
        The written files (the ``.mat``/``.npz`` file, or every CSV file).
    output : Path
        The ``.mat``/``.npz`` file or the CSV folder.
    status, message : str
        The run's status and message (a sweep: ``"sweep"`` and its point count).
    iterations : list of int
        1-based iterations exported (empty for a sweep).
    diverged : bool
        Whether the diverged trial was exported.
    """

    source: Path
    fmt: str
    output: Path
    paths: list[Path] = field(default_factory=list)
    status: str = ""
    message: str = ""
    iterations: list[int] = field(default_factory=list)
    diverged: bool = False
    notes: list[str] = field(default_factory=list)


def export_results(
    source: str | Path,
    fmt: str = "mat",
    iteration: str | int | None = None,
    out: str | Path | None = None,
    *,
    overwrite: bool = False,
) -> Export:
    """Export a results file, or a sweep folder's summary, as ``.mat``, CSV or ``.npz``.

    Parameters
    ----------
    source : str or Path
        A results file of ``ailc run``, or a sweep folder (``sweep.yaml`` and ``summary.h5``).
    fmt : {"mat", "csv", "npz"}
    iteration : int, "all" or None
        1-based iteration to export; ``None``/``"all"``: every finished one
        (the only choice for a sweep, whose summary holds every point).
    out : str or Path, optional
        The ``.mat``/``.npz`` file (the suffix is added when missing, in any
        case; an existing folder is refused) or the CSV folder; default next
        to the source (:func:`~.output.default_output`). Never the source itself.
    overwrite : bool
        Replace an existing export (otherwise :class:`OutputExistsError`).

    Returns
    -------
    Export

    Raises
    ------
    ailc_cli.errors.ResultsFileError
        Missing, corrupt or not an ailc file (or sweep summary).
    ExportError
        Unknown format, iteration out of range.
    ailc_cli.errors.OutputPathError, ailc_cli.errors.OutputExistsError
        The output cannot be written, or exists without ``overwrite``.
    """
    fmt = check_format(fmt)
    k = parse_iteration(iteration)
    source = Path(source)
    sweep = source.is_dir() and (source / "sweep.yaml").is_file()
    if sweep:
        if k is not None:
            raise ExportError(
                f"--iteration {k}: '{source}' is a sweep folder, whose summary table holds every "
                "point's final iteration (and every iteration's metrics). Fix: leave out --iteration, "
                "or export one point's file from its points/ folder."
            )
        return _export_sweep(source, fmt, output_path(source, fmt, out, True), overwrite)
    # .mat and .npz hold the whole content at once (estimated and refused past the memory, _check_memory); CSV
    # writes a file per iteration, so it reads one iteration at a time and holds only that one (issue 20)
    data = open_run(source) if fmt == "csv" else load_results(source)
    try:
        return _export_run(source, data, fmt, k, out, overwrite)
    finally:
        data.close()


def _export_run(
    source: Path, data: RunData, fmt: str, k: int | None, out: str | Path | None, overwrite: bool
) -> Export:
    """:func:`export_results` of a results file, read whole (``.mat``, ``.npz``) or by :func:`open_run` (CSV)."""
    notes = load_recorded(data.attrs.get("plugins"))  # the kinds the file was made with (issue 21)
    target = output_path(source, fmt, out, False)
    J = data.iterations
    if k is not None and k > J:
        raise ExportError(
            f"--iteration {k} is out of range: '{source}' holds {J} finished iteration"
            f"{'s' if J != 1 else ''} (status {data.status}). "
            + (
                f"Fix: pass --iteration 1 to {J}, or --iteration all."
                if J
                else "Fix: export with --iteration all (only the diverged trial, if any, is there)."
            )
        )
    js = list(range(J)) if k is None else [k - 1]
    if fmt in ("mat", "npz"):
        _check_memory(data, fmt)
    extras = read_extras(source, J)
    check_not_source(target, source)
    check_output(target, fmt == "csv", overwrite)
    result = Export(
        source,
        fmt,
        target,
        status=data.status,
        message=str(data.attrs.get("message", "")),
        iterations=[j + 1 for j in js],
        diverged=extras.diverged is not None,
        notes=notes,
    )
    try:
        if fmt == "mat":
            write_mat(target, run_mat(data, extras, js))
            result.paths = [target]
        elif fmt == "npz":
            write_npz(target, run_npz(data, extras, js))
            result.paths = [target]
        else:
            result.paths = write_run_csv(target, data, extras, js)
    except OSError as exc:
        raise write_error(exc, target) from None
    return result


def _current_summary(folder: Path, tmp: Path) -> Path:
    """The folder's ``summary.h5`` when it is as new as its state, else one written from the state into ``tmp``.

    The state is the folder's database (``sweep.db``), read read-only: a
    damaged one is refused (exit code 2). A summary older than its last
    commit (a sweep still running, or killed) is rebuilt from it, streamed,
    outside the folder. A folder of an ailc before issue 22 exports its
    ``summary.h5`` (its manifest, ``sweep.yaml``, only when it has none).
    """
    # deferred for start-up time, as in _export_sweep
    from ..sweep import load_manifest, write_summary
    from ..sweep.manifest import FORMAT_VERSION
    from ..sweep.state import DB_NAME

    manifest = load_manifest(folder)
    summary, db = folder / "summary.h5", folder / DB_NAME
    if manifest.stored_format != FORMAT_VERSION:  # an older ailc's folder: its summary, as that ailc exported it
        newest = 0
    else:
        newest = max(p.stat().st_mtime_ns for p in (db, Path(f"{db}-wal")) if p.exists())
    if summary.is_file() and summary.stat().st_mtime_ns >= newest:
        return summary
    write_summary(folder, manifest, tmp / "summary.csv", tmp / "summary.h5")
    return tmp / "summary.h5"


def _export_sweep(folder: Path, fmt: str, target: Path, overwrite: bool) -> Export:
    """A sweep folder's summary table as one file in each format."""
    # deferred for start-up time: the sweep package loads its coordinator and with it the engine and numba,
    # which the export of a run file, the common case, does not need
    from ..sweep import read_summary

    check_not_source(target, folder / "summary.h5")
    with tempfile.TemporaryDirectory(prefix="ailc-export-") as tmp:
        table = read_summary(_current_summary(folder, Path(tmp)))
    check_output(target, False, overwrite)  # every format is one file here
    n = len(table)
    result = Export(folder, fmt, target, status="sweep", message=f"{n} point{'s' if n != 1 else ''}")
    try:
        if fmt == "mat":
            write_mat(target, sweep_mat(table))
        elif fmt == "npz":
            write_npz(target, sweep_npz(table))
        else:
            write_sweep_csv(target, table)
    except OSError as exc:
        raise write_error(exc, target) from None
    result.paths = [target]
    return result


__all__ = ["FORMATS", "Export", "ExportError", "export_results", "matlab_name"]


def _check_memory(data: RunData, fmt: str) -> None:
    """Refuse a ``.mat`` or ``.npz`` export that cannot fit in memory: both build the whole content at once.

    The content is what was read (:func:`~ailc_cli.storage.reader.load_results` checked that it fits) plus the
    format's copy of it, so about twice the arrays' bytes (issue 20).
    """
    arrays: list[Any] = [data.time, *data.reference.values(), *data.schedule.values(), *data.signals.values()]
    arrays += [*data.metrics.values(), *data.parameters.values()]
    problem = memory_problem(sum(int(a.nbytes) for a in arrays), f"The .{fmt} export (its copy of the content)")
    if problem:
        raise ExportError(f"{problem} Fix: export as csv (a file per iteration), or one iteration with --iteration K.")
