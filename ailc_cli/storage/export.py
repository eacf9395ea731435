"""``ailc export``: a results file (or a sweep's summary) as MATLAB ``.mat``, CSV or ``.npz``.

The export holds what the file holds, whatever the controller kind recorded
(the names of ``/signals``, ``/metrics`` and ``/parameters`` are read from
the file, never assumed), with units stated, the config text and the
provenance. A diverged, interrupted or still-running file exports the
iterations it finished (and the diverged trial up to its blow-up); its
``status`` and ``message`` travel with the export.

Layouts (``K`` is the 1-based iteration; a name that is not a MATLAB
identifier, e.g. a swept key ``controller.adapt.beta1``, becomes one by
replacing other characters with ``_``):

``.mat`` (``scipy.io.savemat``, MATLAB 5 format, 1-D arrays as columns)
    ``iter_K``: struct with ``iteration``, ``time`` (N, 1) s, ``signals.<name>``
    (N, k) as stored, ``metrics.<name>`` (n, 1) or scalar, ``parameters.<c>_T``,
    ``schedule.<q0|qdot0|eps>`` (n, 1), ``provenance.{ailc_version,git_commit}``;
    ``time`` (N, 1) s, the record's time vector (also when no iteration
    finished); ``reference.{qd,qd_dot,qd_ddot}`` (N, n); ``parameters.<name>``:
    every dataset of ``/parameters`` as stored (``<c>0``, ``<c>_T`` (J, ...),
    ``<c>_profile``, the profile the next trial would apply) and
    ``parameter_attrs.<name>.<attr>`` their attributes (a profile's
    ``iteration`` and ``dt``); ``diverged`` (when the run diverged):
    ``iteration``, ``diverged_at`` (s, the trial's last healthy sample) and
    the trial's ``signals`` on ``time``, NaN after the last healthy sample;
    ``units.{time,signals,metrics,reference}.<name>``
    and ``descriptions.{signals,metrics}.<name>`` as strings; ``config``
    (the resolved config, YAML text); ``provenance``: every file attribute
    (status, message, config_sha256, git_commit, versions, dt, ...);
    ``status``, ``message``; ``iterations`` (row of the exported K).
    ``scipy.io.loadmat`` gives every array of two or more dimensions back in
    its HDF5 shape; a 1-D array of length N comes back as (N, 1).
CSV (a folder)
    ``iter_K.csv``: a header row ``t [s],e_1 [rad],e_2 [rad],...,m [1],...``
    then one row per sample, every signal of the file in alphabetical order
    (the file's), joint columns 1-based; ``metrics.csv``: a row per exported iteration, ``iteration``
    (an integer) then ``<metric>_<joint> [unit]`` columns; ``reference.csv``
    ``t [s],qd_1 [rad],...,qd_dot_1 [rad/s],...,qd_ddot_1 [rad/s^2],...``
    (the reference, the same in every iteration); ``diverged.csv`` like
    ``iter_K.csv`` for the diverged trial; ``meta.json``: status, message,
    config text, provenance, units, descriptions and the file names. The
    folder is written whole beside its target, then swapped in for an earlier
    export (:func:`_swap_in_folder`).
    Parameters (``W_T``, ``uff_profile``, ...) are in ``.mat``/``.npz`` only.
``.npz`` (``numpy.savez_compressed``, no pickled objects)
    the ``.mat`` content as flat keys: ``time``, ``iter_K/time``, ``iter_K/signals/<name>``,
    ``iter_K/metrics/<name>``, ``iter_K/parameters/<name>``, ``reference/<name>``,
    ``parameters/<name>``, ``parameter_attrs/<name>/<attr>``, ``diverged/diverged_at``,
    ``diverged/signals/<name>``, ``units/signals/<name>``, ``config``,
    ``attrs/<name>``; arrays keep their HDF5 shapes.

A sweep folder (holding ``sweep.yaml`` and ``summary.h5``) exports its
summary table: ``.mat`` ``summary.<column>`` (numbers as columns, text as
cell arrays), ``columns`` (the original names in order), ``metrics.<name>``
(P, J, n); CSV ``summary.csv``; ``.npz`` ``table/<column>``, ``metrics/<name>``.
"""

from __future__ import annotations

import csv
import glob
import io
import json
import os
import re
import shutil
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import AilcUserError, OutputExistsError, OutputPathError
from ..metrics import METRIC_UNITS, METRICS
from .paths import TEMPORARY_BYTES, can_exist, check_name_length, one_file, one_folder, path_state, writable_folder
from .results import SIGNAL_INFO, RunData, _attr, load_results, open_results

FORMATS = ("mat", "csv", "npz")


class ExportError(AilcUserError):
    """A bad ``ailc export`` request: format, iteration or output path."""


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


# ------------------------------------------------------------ what a file holds
@dataclass
class _Extras:
    """What :func:`load_results` leaves out.

    Attributes
    ----------
    signal_units, signal_descriptions : dict of str
        Per signal name (of ``/signals`` and ``/diverged/signals``).
    provenance : dict of list of str
        ``/provenance/<name>`` of the finished iterations.
    diverged : dict or None
        The diverged trial: ``iteration``, ``diverged_at`` (s, its last healthy
        sample; the file's ``/diverged`` attribute ``time``) and ``signals``.
    parameter_attrs : dict of dict
        The attributes of each ``/parameters`` dataset that has any (a
        profile's ``iteration`` and ``dt``).
    """

    signal_units: dict[str, str]
    signal_descriptions: dict[str, str]
    provenance: dict[str, list[str]]
    diverged: dict[str, Any] | None
    parameter_attrs: dict[str, dict[str, Any]]


def _read_extras(path: Path, count: int) -> _Extras:
    with open_results(path) as f:
        units, desc = {}, {}
        for name, d in f["signals"].items():
            default = SIGNAL_INFO.get(name, ("", ""))
            desc[name] = str(_attr(d.attrs.get("description", default[0])))
            units[name] = str(_attr(d.attrs.get("units", default[1])))
        prov = {}
        if "provenance" in f:
            for name, d in f["provenance"].items():
                prov[name] = [str(_attr(v)) for v in d[:count]]
        div: dict[str, Any] | None = None
        if "diverged" in f:
            g = f["diverged"]
            div = {
                "iteration": int(_attr(g.attrs.get("iteration", 0))),
                "diverged_at": float(_attr(g.attrs.get("time", np.nan))),
                "signals": {k: d[...] for k, d in g["signals"].items()} if "signals" in g else {},
            }
            for name in div["signals"]:
                units.setdefault(name, SIGNAL_INFO.get(name, ("", ""))[1])
                desc.setdefault(name, SIGNAL_INFO.get(name, ("", ""))[0])
        par_attrs = {k: {a: _attr(v) for a, v in d.attrs.items()} for k, d in f["parameters"].items() if d.attrs}
    return _Extras(units, desc, prov, div, par_attrs)


def metric_units(name: str) -> str:
    """The unit of a metric (empty when a plug-in kind's metric has none listed)."""
    return METRIC_UNITS.get(name, "")


def _metric_description(data: RunData, name: str) -> str:
    text = data.metric_descriptions.get(name, "")
    if not text and name in METRICS:
        text = METRICS[name].description
    return text


# --------------------------------------------------------------------- checks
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
_CSV_EXPORT_FILE = re.compile(r"iter_[1-9][0-9]*\.csv|metrics\.csv|reference\.csv|diverged\.csv|meta\.json")
#: The temporary folder an export writes in before its files replace the old ones (left only by a kill -9).
_EXPORT_TMP = re.compile(r"\.ailc-export\.[0-9]+\.tmp/")


def _check_output(out: Path, is_folder: bool, overwrite: bool) -> None:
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
        foreign = [name for name in held if not _CSV_EXPORT_FILE.fullmatch(name) and not _EXPORT_TMP.fullmatch(name)]
        if foreign:
            raise OutputPathError(
                f"CSV export folder '{out}' holds files that are not a CSV export's ({', '.join(foreign[:5])}"
                f"{', ...' if len(foreign) > 5 else ''}); --overwrite replaces an export, and only an export. "
                "Fix: pass another -o DIR, or move those files out."
            )
    else:
        if state == "folder":  # _output_path refuses a folder given as -o; this is a folder named like the file
            raise OutputPathError(f"Export path '{out}' is a folder. Fix: name a file with -o, or remove the folder.")
        if state == "file" and not overwrite:
            raise OutputExistsError(
                f"Export file '{out}' already exists; ailc never overwrites silently. "
                "Fix: pass another -o PATH, or --overwrite to replace it."
            )
    # a new CSV folder is written beside its target and renamed into place; an existing one is written into
    writable_folder(out if is_folder and out.is_dir() else out.parent, "export folder")


def _check_not_source(target: Path, source: Path) -> None:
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


def _write_error(exc: OSError, out: Path) -> OutputPathError:
    return OutputPathError(
        f"Cannot write the export '{out}' ({exc.strerror or exc}). Fix: free space if the disk is "
        "full, or choose with -o a path you can write to."
    )


# --------------------------------------------------------------- the content
_IDENT = re.compile(r"[^A-Za-z0-9_]")


def matlab_name(name: str) -> str:
    """``name`` as a MATLAB identifier: other characters become ``_``, a leading non-letter gets ``x``."""
    ident = _IDENT.sub("_", str(name))
    if not ident or not ident[0].isalpha():
        ident = "x" + ident
    return ident[:63]


def _iteration_content(data: RunData, extras: _Extras, j: int) -> dict[str, Any]:
    """Iteration ``j`` (0-based) as nested dicts of arrays."""
    out: dict[str, Any] = {
        "iteration": j + 1,
        "time": data.time,
        "signals": {k: v[j] for k, v in data.signals.items()},
        "metrics": {k: v[j] for k, v in data.metrics.items()},
        "parameters": {k: v[j] for k, v in data.parameters.items() if k.endswith("_T")},
        "schedule": {k: v[j] for k, v in data.schedule.items() if v.ndim and v.shape[0] > j},
        "provenance": {k: v[j] for k, v in extras.provenance.items() if len(v) > j},
    }
    return out


def _units(data: RunData, extras: _Extras) -> dict[str, Any]:
    return {
        "time": "s",
        "signals": dict(extras.signal_units),
        "metrics": {k: metric_units(k) for k in data.metrics},
        "reference": {"qd": "rad", "qd_dot": "rad/s", "qd_ddot": "rad/s^2"},
    }


def _descriptions(data: RunData, extras: _Extras) -> dict[str, Any]:
    return {
        "signals": dict(extras.signal_descriptions),
        "metrics": {k: _metric_description(data, k) for k in data.metrics},
    }


def _attrs(data: RunData) -> dict[str, Any]:
    """File attributes as plain str/int/float/bool."""
    out = {}
    for k, v in data.attrs.items():
        v = _attr(v)
        if isinstance(v, np.ndarray):
            v = v.tolist()
        out[k] = v if isinstance(v, (str, int, float, bool)) else str(v)
    return out


def _mat_value(v: Any) -> Any:
    if isinstance(v, dict):
        return {matlab_name(k): _mat_value(x) for k, x in v.items()}
    return v


def _run_content(data: RunData, extras: _Extras, js: list[int]) -> dict[str, Any]:
    """What both the .mat and the .npz export hold, before each format's naming and typing.

    ``time`` is the record's time vector, also of the diverged trial, whatever
    was exported; ``parameters`` every dataset of ``/parameters`` as stored
    (``<c>_T`` up to the finished iterations), ``parameter_attrs`` their attributes.
    """
    content: dict[str, Any] = {f"iter_{j + 1}": _iteration_content(data, extras, j) for j in js}
    content["time"] = data.time
    content["reference"] = dict(data.reference)
    content["parameters"] = dict(data.parameters)
    content["parameter_attrs"] = dict(extras.parameter_attrs)
    if extras.diverged is not None:
        content["diverged"] = extras.diverged
    content["units"] = _units(data, extras)
    content["descriptions"] = _descriptions(data, extras)
    content["config"] = data.config_yaml
    content["status"] = data.status
    return content


def _run_mat(data: RunData, extras: _Extras, js: list[int]) -> dict[str, Any]:
    content = _run_content(data, extras, js)
    content["provenance"] = _attrs(data)
    content["message"] = str(data.attrs.get("message", ""))
    content["iterations"] = np.asarray([j + 1 for j in js], dtype=float).reshape(1, -1)
    return {matlab_name(k): _mat_value(v) for k, v in content.items()}


def _flat(prefix: str, v: Any, out: dict[str, np.ndarray]) -> None:
    if isinstance(v, dict):
        for k, x in v.items():
            _flat(f"{prefix}/{k}" if prefix else str(k), x, out)
        return
    arr = np.asarray(v)
    if arr.dtype == object:
        arr = np.asarray([str(x) for x in arr.ravel()]).reshape(arr.shape)
    out[prefix] = arr


def _run_npz(data: RunData, extras: _Extras, js: list[int]) -> dict[str, np.ndarray]:
    content = _run_content(data, extras, js)
    content["attrs"] = _attrs(data)
    content["iterations"] = np.asarray([j + 1 for j in js], dtype=np.int64)
    out: dict[str, np.ndarray] = {}
    _flat("", content, out)
    return out


def _unit_label(unit: str) -> str:
    return f" [{unit}]" if unit else ""


def _columns(name: str, arr: np.ndarray, unit: str) -> tuple[list[str], np.ndarray]:
    """One signal (N,) or (N, k) of one trial as CSV columns ``name_1 [unit]``...; ``(N,)`` as ``name [unit]``."""
    arr = np.asarray(arr, dtype=float)
    if arr.ndim == 1:
        return [f"{name}{_unit_label(unit)}"], arr[:, None]
    flat = arr.reshape(arr.shape[0], -1)
    if arr.ndim == 2:
        names = [f"{name}_{i + 1}{_unit_label(unit)}" for i in range(arr.shape[1])]
    else:  # a signal with more than one axis per sample: C order, indices joined by '_'
        names = ["_".join([name, *(str(i + 1) for i in idx)]) + _unit_label(unit) for idx in np.ndindex(*arr.shape[1:])]
    return names, flat


def _csv_bytes(header: list[str], table: np.ndarray, index: list[int] | None = None) -> bytes:
    """``header`` then a row per row of ``table``, numbers as ``repr(float)`` (exact round trip).

    ``index``, when given, is a leading integer column (``metrics.csv``'s iteration).
    """
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(header)
    for i, row in enumerate(table):
        w.writerow([*([str(index[i])] if index is not None else []), *(repr(float(x)) for x in row)])
    return buf.getvalue().encode("utf-8")


def _trial_csv(time: np.ndarray, signals: dict[str, np.ndarray], units: dict[str, str]) -> bytes:
    rows = min([len(time), *(np.shape(a)[0] for a in signals.values())])
    signals = {k: np.asarray(a)[:rows] for k, a in signals.items()}
    header, blocks = ["t [s]"], [np.asarray(time, dtype=float)[:rows, None]]
    for name, arr in signals.items():
        names, cols = _columns(name, arr, units.get(name, ""))
        header += names
        blocks.append(cols)
    return _csv_bytes(header, np.hstack(blocks))


def _metrics_csv(data: RunData, js: list[int]) -> bytes:
    header, blocks = ["iteration"], [np.empty((len(js), 0))]
    for name, arr in data.metrics.items():
        rows = np.asarray(arr, dtype=float)[js]
        unit = metric_units(name)
        if rows.ndim == 1:
            header.append(f"{name}{_unit_label(unit)}")
            blocks.append(rows[:, None])
        else:
            flat = rows.reshape(rows.shape[0], -1)
            header += [f"{name}_{i + 1}{_unit_label(unit)}" for i in range(flat.shape[1])]
            blocks.append(flat)
    return _csv_bytes(header, np.hstack(blocks), [j + 1 for j in js])


# --------------------------------------------------------------------- writes
def _atomic(path: Path, write: Callable[[Path], None]) -> None:
    """Write through a temporary file beside ``path``, then rename it into place."""
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    try:
        write(tmp)
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise


def _write_mat(path: Path, content: dict[str, Any]) -> None:
    from scipy.io import savemat

    def write(tmp: Path) -> None:  # opened here: savemat would replace the OS error by its own words
        with open(tmp, "wb") as f:
            # scipy takes an open file (documented), its type stubs only a path
            savemat(f, content, oned_as="column", long_field_names=True, do_compression=True)  # type: ignore[arg-type]

    _atomic(path, write)


def _write_npz(path: Path, content: Mapping[str, Any]) -> None:
    def write(tmp: Path) -> None:
        with open(tmp, "wb") as f:
            np.savez_compressed(f, **content)

    _atomic(path, write)


def _write_bytes(path: Path, data: bytes) -> None:
    def write(tmp: Path) -> None:
        tmp.write_bytes(data)

    _atomic(path, write)


def _output_path(source: Path, fmt: str, out: str | Path | None, sweep: bool) -> Path:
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
        to the source (:func:`default_output`). Never the source itself.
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
        return _export_sweep(source, fmt, _output_path(source, fmt, out, True), overwrite)
    data = load_results(source)
    target = _output_path(source, fmt, out, False)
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
    extras = _read_extras(source, J)
    _check_not_source(target, source)
    _check_output(target, fmt == "csv", overwrite)
    result = Export(
        source,
        fmt,
        target,
        status=data.status,
        message=str(data.attrs.get("message", "")),
        iterations=[j + 1 for j in js],
        diverged=extras.diverged is not None,
    )
    try:
        if fmt == "mat":
            _write_mat(target, _run_mat(data, extras, js))
            result.paths = [target]
        elif fmt == "npz":
            _write_npz(target, _run_npz(data, extras, js))
            result.paths = [target]
        else:
            result.paths = _write_run_csv(target, data, extras, js)
    except OSError as exc:
        raise _write_error(exc, target) from None
    return result


def _swap_in_folder(folder: Path, write: Callable[[Path], list[Path]]) -> list[Path]:
    """Write a folder's files with ``write(tmp)`` into a temporary folder, then move them into ``folder``.

    A new ``folder`` is the temporary one renamed into place. An existing one
    (the current directory, a symlink's target, a mount point) stays the same
    folder: the new files are written into a hidden ``.ailc-export.PID.tmp``
    inside it, renamed over the old ones one by one, and the earlier export's
    files that the new one does not have (``iter_3.csv`` of a longer export,
    a ``diverged.csv``) removed. Any failure while writing, a full disk or a
    Ctrl-C, leaves the previous export as it was and removes the temporary
    folder; only the renames of the last step, which do not write data, come
    after the point of no return.

    Returns
    -------
    list of Path
        The written files, under ``folder``.
    """
    place = Path(os.path.realpath(folder))  # "-o ." and a symlink name the folder the files go in
    existing = place.is_dir()
    _remove_leftovers(place.parent, f".{place.name}.")  # of a killed export into a new folder: beside it
    if existing:
        _remove_leftovers(place, ".ailc-export.")  # of a killed export into this folder: inside it
    pid = os.getpid()
    tmp = place / f".ailc-export.{pid}.tmp" if existing else place.with_name(f".{place.name}.{pid}.tmp")
    try:
        tmp.mkdir()
        names = [p.name for p in write(tmp)]
        if existing:
            stale = [
                p for p in place.iterdir() if p.is_file() and _CSV_EXPORT_FILE.fullmatch(p.name) and p.name not in names
            ]
            for name in names:
                os.replace(tmp / name, place / name)
            for p in stale:
                p.unlink()
            tmp.rmdir()
        else:
            os.rename(tmp, place)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    return [folder / name for name in names]


def _remove_leftovers(folder: Path, prefix: str) -> None:
    """Remove the temporary folders ``<prefix><pid>.tmp`` in ``folder`` that a killed export left."""
    for left in folder.glob(f"{glob.escape(prefix)}*.tmp"):
        if left.is_dir() and left.name[len(prefix) : -len(".tmp")].isdigit():
            shutil.rmtree(left, ignore_errors=True)


def _write_run_csv(target: Path, data: RunData, extras: _Extras, js: list[int]) -> list[Path]:
    """The CSV export's files, written as a whole in ``target``'s place (:func:`_swap_in_folder`)."""
    return _swap_in_folder(target, lambda folder: _write_csv_files(folder, data, extras, js))


def _write_csv_files(folder: Path, data: RunData, extras: _Extras, js: list[int]) -> list[Path]:
    paths = []
    for j in js:
        p = folder / f"iter_{j + 1}.csv"
        _write_bytes(p, _trial_csv(data.time, {k: v[j] for k, v in data.signals.items()}, extras.signal_units))
        paths.append(p)
    p = folder / "metrics.csv"
    _write_bytes(p, _metrics_csv(data, js))
    paths.append(p)
    if data.reference:  # the same in every iteration: one file, to plot q_j against qd_j without the .mat
        p = folder / "reference.csv"
        order = {"qd": 0, "qd_dot": 1, "qd_ddot": 2}  # the derivatives in order, not the file's alphabetical one
        columns = dict(sorted(data.reference.items(), key=lambda kv: (order.get(kv[0], 3), kv[0])))
        _write_bytes(p, _trial_csv(data.time, columns, _units(data, extras)["reference"]))
        paths.append(p)
    if extras.diverged is not None:
        p = folder / "diverged.csv"
        _write_bytes(p, _trial_csv(data.time, extras.diverged["signals"], extras.signal_units))
        paths.append(p)
    meta = {
        "source": str(data.path),
        "status": data.status,
        "message": str(data.attrs.get("message", "")),
        "iterations": [j + 1 for j in js],
        "diverged": None
        if extras.diverged is None
        else {
            "iteration": extras.diverged["iteration"],
            "diverged_at": extras.diverged["diverged_at"],
            "file": "diverged.csv",
        },
        "files": [x.name for x in paths],
        "units": _units(data, extras),
        "descriptions": _descriptions(data, extras),
        "provenance": {
            "file": _attrs(data),
            "per_iteration": {k: [v[j] for j in js if j < len(v)] for k, v in extras.provenance.items()},
        },
        "config": data.config_yaml,
        "not_in_csv": sorted(k for k in data.parameters),
    }
    p = folder / "meta.json"
    _write_bytes(p, (json.dumps(meta, indent=2, allow_nan=True) + "\n").encode("utf-8"))
    return [*paths, p]


# ---------------------------------------------------------------------- sweeps
def _export_sweep(folder: Path, fmt: str, target: Path, overwrite: bool) -> Export:
    from ..sweep.summary_table import read_summary

    table = read_summary(folder / "summary.h5")
    _check_not_source(target, folder / "summary.h5")
    _check_output(target, False, overwrite)  # every format is one file here
    n = len(table)
    result = Export(folder, fmt, target, status="sweep", message=f"{n} point{'s' if n != 1 else ''}")
    try:
        if fmt == "mat":
            summary = {}
            for c in table.columns:
                col = table.table[c]
                summary[matlab_name(c)] = (
                    np.asarray(col, dtype=object) if col.dtype.kind in "OUS" else np.asarray(col, dtype=float)
                )
            content = {
                "summary": summary,
                "columns": np.asarray(table.columns, dtype=object).reshape(1, -1),
                "keys": np.asarray(table.keys, dtype=object).reshape(1, -1),
                "metrics": {matlab_name(k): v for k, v in table.metrics.items()},
                "units": {"metrics": {matlab_name(k): metric_units(k) for k in table.metrics}},
                "attrs": {
                    matlab_name(k): (v if isinstance(v, (str, int, float)) else str(v)) for k, v in table.attrs.items()
                },
            }
            _write_mat(target, content)
        elif fmt == "npz":
            content = {
                f"table/{c}": np.asarray(table.table[c]).astype(str)
                if table.table[c].dtype.kind in "OS"
                else np.asarray(table.table[c])
                for c in table.columns
            }
            content.update({f"metrics/{k}": v for k, v in table.metrics.items()})
            content["columns"] = np.asarray(table.columns, dtype=str)
            content["keys"] = np.asarray(table.keys, dtype=str)
            _write_npz(target, content)
        else:
            buf = io.StringIO()
            w = csv.writer(buf, lineterminator="\n")
            w.writerow(table.columns)
            for i in range(n):
                w.writerow([_sweep_cell(table.table[c][i]) for c in table.columns])
            _write_bytes(target, buf.getvalue().encode("utf-8"))
    except OSError as exc:
        raise _write_error(exc, target) from None
    result.paths = [target]
    return result


def _sweep_cell(v: Any) -> str:
    if isinstance(v, bytes):
        return v.decode()
    if isinstance(v, (float, np.floating)):
        return repr(float(v))
    if isinstance(v, np.generic):
        return str(v.item())
    return str(v)
