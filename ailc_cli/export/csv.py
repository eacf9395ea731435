"""The CSV export: a run as a folder of CSV files, a sweep's summary as one CSV file.

A run's folder (``K`` is the 1-based iteration):

``iter_K.csv``
    a header row ``t [s],e_1 [rad],e_2 [rad],...,m [1],...`` then one row
    per sample, every signal of the file in alphabetical order (the
    file's), joint columns 1-based;
``metrics.csv``
    a row per exported iteration: ``iteration`` (an integer), then
    ``<metric>_<joint> [unit]`` columns;
``reference.csv``
    ``t [s],qd_1 [rad],...,qd_dot_1 [rad/s],...,qd_ddot_1 [rad/s^2],...``
    (the reference, the same in every iteration);
``diverged.csv``
    like ``iter_K.csv``, for the diverged trial;
``meta.json``
    status, message, config text, provenance, units, descriptions and the
    file names.

Parameters (``W_T``, ``uff_profile``, ...) are in ``.mat``/``.npz`` only.
Numbers are written as ``repr(float)``, which reads back exactly. The folder
is written whole beside its target, then swapped in for an earlier export
(:func:`_swap_in_folder`). A sweep's ``summary.csv`` export has one column
per summary column, one row per point.
"""

from __future__ import annotations

import csv
import glob
import io
import json
import os
import shutil
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from ..durable import atomic_write_bytes, fsync_dir
from ..storage.reader import RunData
from .content import Extras, descriptions, file_attrs, metric_units, units
from .output import CSV_EXPORT_FILE

if TYPE_CHECKING:
    from ..sweep.summary_table import SummaryTable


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


def write_run_csv(target: Path, data: RunData, extras: Extras, js: list[int]) -> list[Path]:
    """The CSV export's files, written as a whole in ``target``'s place (:func:`_swap_in_folder`).

    ``data`` is read whole or by :func:`~ailc_cli.storage.reader.open_run`: each ``iter_K.csv`` takes its
    iteration's row of every signal, one iteration after the other, so the export holds one iteration's slice
    (and its CSV text) at a time (issue 20).
    """
    return _swap_in_folder(target, lambda folder: _write_csv_files(folder, data, extras, js))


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
    after the point of no return. Each file is written durably
    (:mod:`ailc_cli.durable`), and the folder whose names changed is fsynced
    after the renames, by the same rule.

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
                p for p in place.iterdir() if p.is_file() and CSV_EXPORT_FILE.fullmatch(p.name) and p.name not in names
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
    fsync_dir(place if existing else place.parent)
    return [folder / name for name in names]


def _remove_leftovers(folder: Path, prefix: str) -> None:
    """Remove the temporary folders ``<prefix><pid>.tmp`` in ``folder`` that a killed export left."""
    for left in folder.glob(f"{glob.escape(prefix)}*.tmp"):
        if left.is_dir() and left.name[len(prefix) : -len(".tmp")].isdigit():
            shutil.rmtree(left, ignore_errors=True)


def _write_csv_files(folder: Path, data: RunData, extras: Extras, js: list[int]) -> list[Path]:
    paths = []
    for j in js:
        p = folder / f"iter_{j + 1}.csv"
        atomic_write_bytes(p, _trial_csv(data.time, {k: v[j] for k, v in data.signals.items()}, extras.signal_units))
        paths.append(p)
    p = folder / "metrics.csv"
    atomic_write_bytes(p, _metrics_csv(data, js))
    paths.append(p)
    if data.reference:  # the same in every iteration: one file, to plot q_j against qd_j without the .mat
        p = folder / "reference.csv"
        order = {"qd": 0, "qd_dot": 1, "qd_ddot": 2}  # the derivatives in order, not the file's alphabetical one
        columns = dict(sorted(data.reference.items(), key=lambda kv: (order.get(kv[0], 3), kv[0])))
        atomic_write_bytes(p, _trial_csv(data.time, columns, units(data, extras)["reference"]))
        paths.append(p)
    if extras.diverged is not None:
        p = folder / "diverged.csv"
        atomic_write_bytes(p, _trial_csv(data.time, extras.diverged["signals"], extras.signal_units))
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
        "units": units(data, extras),
        "descriptions": descriptions(data, extras),
        "provenance": {
            "file": file_attrs(data),
            "per_iteration": {k: [v[j] for j in js if j < len(v)] for k, v in extras.provenance.items()},
        },
        "config": data.config_yaml,
        "not_in_csv": sorted(k for k in data.parameters),
    }
    p = folder / "meta.json"
    atomic_write_bytes(p, (json.dumps(meta, indent=2, allow_nan=True) + "\n").encode("utf-8"))
    return [*paths, p]


def write_sweep_csv(target: Path, table: SummaryTable) -> None:
    """A sweep's summary table as the one CSV file ``target``, written durably."""
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(table.columns)
    for i in range(len(table)):
        w.writerow([_sweep_cell(table.table[c][i]) for c in table.columns])
    atomic_write_bytes(target, buf.getvalue().encode("utf-8"))


def _sweep_cell(v: Any) -> str:
    if isinstance(v, bytes):
        return v.decode()
    if isinstance(v, (float, np.floating)):
        return repr(float(v))
    if isinstance(v, np.generic):
        return str(v.item())
    return str(v)
