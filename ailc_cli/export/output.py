"""Where an export goes, and its safety: the format and iteration checked, the path named and checked.

An export never overwrites silently (``--overwrite`` replaces an earlier
export, and only an export), never replaces its own source, and refuses a
path it cannot write before it reads anything big. The files themselves are
written durably (:mod:`ailc_cli.durable`); a CSV folder is swapped in whole
(:mod:`.csv`).
"""

from __future__ import annotations

import os
import re
from pathlib import Path

from ..errors import AilcUserError, OutputExistsError, OutputPathError
from ..storage.paths import (
    TEMPORARY_BYTES,
    can_exist,
    check_name_length,
    one_file,
    one_folder,
    path_state,
    writable_folder,
)

FORMATS = ("mat", "csv", "npz")


class ExportError(AilcUserError):
    """A bad ``ailc export`` request: format, iteration or output path."""


def parse_iteration(value: str | int | None) -> int | None:
    """``"all"`` (or ``None``) as ``None``, otherwise a positive int; :class:`ExportError` else."""
    if value is None or (isinstance(value, str) and value.strip().lower() == "all"):
        return None
    try:
        k = int(value)
    except (TypeError, ValueError):
        raise ExportError(
            f"--iteration {value!r} is neither a number nor 'all'. "
            "Fix: pass --iteration K (1-based) or --iteration all."
        ) from None
    if k < 1:
        raise ExportError(
            f"--iteration {k} is out of range: iterations count from 1. "
            "Fix: pass --iteration K with K >= 1, or --iteration all."
        )
    return k


def check_format(fmt: str) -> str:
    """``fmt`` normalized (``".MAT"`` -> ``"mat"``); :class:`ExportError` unless mat, csv or npz."""
    f = str(fmt).lower().lstrip(".")
    if f not in FORMATS:
        raise ExportError(f"Unknown export format '{fmt}'. Fix: pass --format mat, csv or npz.")
    return f


def default_output(source: Path, fmt: str, sweep: bool) -> Path:
    """Next to the source: ``<stem>.mat``/``<stem>.npz``/``<stem>-csv/``; in a sweep folder ``summary.*``."""
    if sweep:
        return source / ("summary-export.csv" if fmt == "csv" else f"summary-export.{fmt}")
    return source.with_name(f"{source.stem}-csv") if fmt == "csv" else source.with_suffix(f".{fmt}")


#: The names a CSV export writes into its folder; ``--overwrite`` replaces a folder holding only these.
CSV_EXPORT_FILE = re.compile(r"iter_[1-9][0-9]*\.csv|metrics\.csv|reference\.csv|diverged\.csv|meta\.json")
#: The temporary folder an export writes in before its files replace the old ones (left only by a kill -9).
EXPORT_TMP = re.compile(r"\.ailc-export\.[0-9]+\.tmp/")


def output_path(source: Path, fmt: str, out: str | Path | None, sweep: bool) -> Path:
    """The file or folder to write: ``out`` (default :func:`default_output`) with ``.<fmt>`` added.

    The suffix is added unless the name ends with it in any case; a run's CSV
    folder and a sweep's CSV file are taken as they are. An existing folder
    given for a single file, or a name ending in ``/``, is an
    :class:`OutputPathError`, not ``<folder>.<fmt>``.
    """
    default = default_output(source, fmt, sweep)
    if out is None:
        return default
    if fmt == "csv" and not sweep:
        return one_folder(out, "-o", "a CSV export is a folder", default.name)
    if os.fspath(out) and not can_exist(Path(out)):  # too long to look up, let alone to write
        check_name_length(Path(out), "-o", TEMPORARY_BYTES)
    if os.fspath(out) and path_state(Path(out)) == "folder":
        raise OutputPathError(
            f"-o '{out}' is a folder, but a {fmt} export is one file. Fix: name a file, e.g. "
            f"-o {Path(out) / default.name}."
        )
    out = one_file(out, "-o", f"a {fmt} export is one file", default.name)  # a folder yet to be made
    return out if fmt == "csv" or out.suffix.lower() == f".{fmt}" else out.with_name(out.name + f".{fmt}")


def check_output(out: Path, is_folder: bool, overwrite: bool) -> None:
    """Refuse an output that exists (without ``overwrite``), is of the wrong kind, or cannot be written."""
    state = path_state(out) if can_exist(out) else None
    if state != "folder":  # a new file or folder: its temporary sibling .NAME.<pid>.tmp must fit too
        check_name_length(out, "-o", TEMPORARY_BYTES)
    if is_folder:
        if state == "file":
            raise OutputPathError(f"CSV export folder '{out}' exists and is not a folder. Fix: pass another -o DIR.")
        held = sorted(p.name + ("/" if p.is_dir() else "") for p in out.iterdir()) if out.is_dir() else []
        if held and not overwrite:
            raise OutputExistsError(
                f"CSV export folder '{out}' exists and is not empty; ailc never overwrites "
                "silently. Fix: pass another -o DIR, or --overwrite to replace the earlier export."
            )
        foreign = [name for name in held if not CSV_EXPORT_FILE.fullmatch(name) and not EXPORT_TMP.fullmatch(name)]
        if foreign:
            raise OutputPathError(
                f"CSV export folder '{out}' holds files that are not a CSV export's ({', '.join(foreign[:5])}"
                f"{', ...' if len(foreign) > 5 else ''}); --overwrite replaces an export, and only an export. "
                "Fix: pass another -o DIR, or move those files out."
            )
    else:
        if state == "folder":  # output_path refuses a folder given as -o; this is a folder named like the file
            raise OutputPathError(f"Export path '{out}' is a folder. Fix: name a file with -o, or remove the folder.")
        if state == "file" and not overwrite:
            raise OutputExistsError(
                f"Export file '{out}' already exists; ailc never overwrites silently. "
                "Fix: pass another -o PATH, or --overwrite to replace it."
            )
    # a new CSV folder is written beside its target and renamed into place; an existing one is written into
    writable_folder(out if is_folder and out.is_dir() else out.parent, "export folder")


def check_not_source(target: Path, source: Path) -> None:
    """:class:`OutputPathError` when ``target`` is ``source`` (``--overwrite`` would replace the input)."""
    try:
        same = os.path.samefile(target, source)
    except OSError:  # either does not exist: not the same file
        same = False
    if same:
        other = source.with_name(f"{source.stem}-export{target.suffix or ''}")
        raise OutputPathError(
            f"Export path '{target}' is the file being exported ('{source}'); writing it would replace "
            f"the results with their export. Fix: pass another -o PATH, e.g. -o {other}."
        )


def write_error(exc: OSError, out: Path) -> OutputPathError:
    """The one paragraph for an OS error while writing the export ``out`` (a full disk, a refused rename)."""
    return OutputPathError(
        f"Cannot write the export '{out}' ({exc.strerror or exc}). Fix: free space if the disk is "
        "full, or choose with -o a path you can write to."
    )
