"""A results file's declared shapes, checked against its own attributes before any read (issue 20).

HDF5 lets a dataset declare any shape at no cost on disk: a file of a few
kilobytes may say that ``/signals/q`` holds 2x10^9 samples, and reading it
would then ask numpy for gigabytes (``_ArrayMemoryError``). So before a
reader touches the data, :func:`shape_problem` compares every dataset's
shape with what the file's attributes and ``/time`` allow:

- ``/time`` is 1-D, and as long as the record grid of ``T`` and
  ``record_dt`` (within one sample);
- ``/reference/*`` are ``(N, n)`` with ``N = len(time)`` and ``n`` the
  ``n_joints`` attribute; ``/schedule/*`` are ``(J_planned, n)``;
- a signal is ``(J, N)`` or ``(J, N, k)``, a metric ``(J,)`` or ``(J, k)``,
  with ``k`` at most :data:`COLUMNS_PER_JOINT` columns per joint, and ``J``
  between ``iterations_completed`` and the iterations planned (a resizable
  dataset may hold rows past the finished iterations: a run killed inside an
  append; a reader reads only the finished ones);
- a learned parameter's row (``W_T``: ``(J, M, n)``) has at most
  :data:`PARAMETER_ROW_ELEMENTS` elements, a profile or initial value at most
  :data:`PARAMETER_ELEMENTS`.

A file that breaks one is damaged (exit 2, naming the dataset). Then
:func:`bytes_to_read` says what :func:`~ailc_cli.storage.reader.load_results`
will ask for (or, for ``ailc report`` and the CSV export, which read one
iteration at a time, what :func:`~ailc_cli.storage.reader.open_run`'s
readers hold at once), which :func:`memory_problem` compares with the
memory the machine has available.
"""

from __future__ import annotations

import math
import os
from contextlib import suppress
from typing import Any

import h5py

#: Columns a signal or a metric may have per joint (the shipped kinds record 1 or n; a plug-in kind may record more).
COLUMNS_PER_JOINT = 16
#: Elements of one iteration's row of a learned parameter (the paper's ``W_T`` is M x n = 25 x 2).
PARAMETER_ROW_ELEMENTS = 10_000_000
#: Elements of a parameter stored once (an initial value, the last profile: N_p x M x n).
PARAMETER_ELEMENTS = 200_000_000


def _number(attrs: Any, name: str) -> float | None:
    try:
        value = float(attrs[name])
    except (KeyError, TypeError, ValueError):
        return None
    return value if math.isfinite(value) else None


def _problem(name: str, shape: tuple[int, ...], expected: str) -> str:
    return f"/{name} declares the shape {shape}, but {expected}; the file is damaged."


def shape_problem(f: h5py.File, count: int) -> str | None:
    """What is wrong with a results file's declared shapes (``None``: all within its attributes)."""
    time = f["time"]
    if time.ndim != 1:
        return _problem("time", time.shape, "the time grid is one-dimensional")
    n_samples = time.shape[0]
    t_end, record_dt = _number(f.attrs, "T"), _number(f.attrs, "record_dt")
    if t_end is not None and record_dt is not None and record_dt > 0:
        grid = math.floor(t_end / record_dt + 1e-9) + 1  # the record grid 0, record_dt, ..., T
        if abs(n_samples - grid) > 1:
            text = f"T = {t_end:g} s at record_dt = {record_dt:g} s has {grid} samples"
            return _problem("time", time.shape, text)
    n = _number(f.attrs, "n_joints")
    n_joints = int(n) if n is not None and n >= 1 else None
    planned = _number(f.attrs, "iterations_planned")
    most_rows = max(count, int(planned)) if planned is not None else None
    width = COLUMNS_PER_JOINT * (n_joints or 1)

    for key, d in f["reference"].items():
        want = (n_samples, n_joints) if n_joints else None
        if isinstance(d, h5py.Dataset) and want and d.shape != want and d.shape != (n_samples,):
            return _problem(f"reference/{key}", d.shape, f"the file has {n_samples} samples of {n_joints} joints")
    if "schedule" in f and isinstance(f["schedule"], h5py.Group):
        for key, d in f["schedule"].items():
            if not isinstance(d, h5py.Dataset) or d.ndim == 0:
                continue
            if (most_rows is not None and d.shape[0] > most_rows) or math.prod(d.shape[1:]) > width:
                return _problem(
                    f"schedule/{key}", d.shape, f"the file plans {most_rows} iterations of {n_joints} joints"
                )
    for group in ("signals", "metrics"):
        for key, d in f[group].items():
            rows, rest = d.shape[0], d.shape[1:]
            if most_rows is not None and rows > most_rows:
                return _problem(f"{group}/{key}", d.shape, f"the file plans {most_rows} iterations")
            if group == "signals":
                if rest[0] != n_samples:
                    return _problem(f"{group}/{key}", d.shape, f"/time has {n_samples} samples")
                rest = rest[1:]
            if math.prod(rest) > width:
                return _problem(f"{group}/{key}", d.shape, f"a row has at most {width} columns for {n_joints} joints")
    for key, d in f["parameters"].items():
        per_iteration = key.endswith("_T")
        if per_iteration and most_rows is not None and d.shape[0] > most_rows:
            return _problem(f"parameters/{key}", d.shape, f"the file plans {most_rows} iterations")
        elements = math.prod(d.shape[1:]) if per_iteration else math.prod(d.shape)
        limit = PARAMETER_ROW_ELEMENTS if per_iteration else PARAMETER_ELEMENTS
        if elements > limit:
            return _problem(f"parameters/{key}", d.shape, f"a parameter holds at most {limit:,} numbers")
    diverged = f.get("diverged")
    signals = diverged.get("signals") if isinstance(diverged, h5py.Group) else None
    for key, d in signals.items() if isinstance(signals, h5py.Group) else ():
        if isinstance(d, h5py.Dataset) and d.ndim and (d.shape[0] > n_samples or math.prod(d.shape[1:]) > width):
            return _problem(f"diverged/signals/{key}", d.shape, f"a trial has {n_samples} samples of {width} columns")
    return None


def bytes_to_read(f: h5py.File, count: int, *, one_iteration: bool = False) -> int:
    """The bytes a reader of the file holds at once: :func:`~ailc_cli.storage.reader.load_results` (rows up to
    ``count``, the rest whole), or with ``one_iteration`` :func:`~ailc_cli.storage.reader.open_run`'s readers.

    Those (``ailc report``, the CSV export) hold one iteration's row of each per-iteration dataset whose row is
    larger than a metric's (a signal's ``N x k`` samples, ``W_T``'s ``M x n`` weights), and every iteration of
    the rest (metrics, and parameters of a metric's size such as ``theta_T``, which a figure draws against the
    iteration); the time grid, the reference, the schedule, the parameters stored once and the diverged trial
    are counted whole.
    """
    total = 0
    n = _number(f.attrs, "n_joints")
    metric_row = COLUMNS_PER_JOINT * (int(n) if n is not None and n >= 1 else 1)

    def add(d: h5py.Dataset, rows: int | None) -> None:
        nonlocal total
        if rows is not None and d.ndim and one_iteration and math.prod(d.shape[1:]) > metric_row:
            rows = min(rows, 1)
        shape = d.shape if rows is None or not d.ndim else (min(rows, d.shape[0]), *d.shape[1:])
        total += math.prod(shape) * d.dtype.itemsize

    add(f["time"], None)
    for group, per_iteration in (("reference", False), ("schedule", False), ("signals", True), ("metrics", True)):
        if group in f and isinstance(f[group], h5py.Group):
            for d in f[group].values():
                if isinstance(d, h5py.Dataset):
                    add(d, count if per_iteration else None)
    for key, d in f["parameters"].items():
        add(d, count if key.endswith("_T") else None)
    diverged = f.get("diverged")
    signals = diverged.get("signals") if isinstance(diverged, h5py.Group) else None
    for d in signals.values() if isinstance(signals, h5py.Group) else ():
        if isinstance(d, h5py.Dataset):
            add(d, None)
    return total


def available_memory() -> int | None:
    """The memory the machine can give without swapping, in bytes: Linux's ``MemAvailable`` (``None``: unknown)."""
    with suppress(OSError, ValueError, IndexError):  # no /proc (not Linux), or an unreadable line: ask sysconf
        with open("/proc/meminfo", encoding="ascii") as meminfo:
            for line in meminfo:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    try:  # free physical pages: less than MemAvailable (no reclaimable cache), so a refusal is conservative
        return os.sysconf("SC_AVPHYS_PAGES") * os.sysconf("SC_PAGE_SIZE")
    except (OSError, ValueError, AttributeError):
        return None


def gib(n_bytes: float) -> str:
    """Bytes as a message shows them (``1.5 GiB``, ``12 MiB``)."""
    if n_bytes >= 2**30:
        return f"{n_bytes / 2**30:.1f} GiB"
    return f"{n_bytes / 2**20:.0f} MiB" if n_bytes >= 2**20 else f"{n_bytes / 2**10:.0f} KiB"


def memory_problem(needed: int, what: str) -> str | None:
    """A sentence when ``needed`` bytes exceed the available memory (``None`` when they fit or it is unknown)."""
    free = available_memory()
    if free is None or needed <= free:
        return None
    return f"{what} needs about {gib(needed)} of memory, and this machine has {gib(free)} available."
