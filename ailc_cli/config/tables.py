"""Reference tables (B4): the sample files a ``reference: {kind: table}`` block names.

Reading, checking and digesting a table belongs to the config: a table is
part of what an experiment is (its samples enter the config hash), and a
table that cannot be read or does not cover the trial makes the config
unrunnable. :mod:`ailc_cli.scenarios.references` turns the samples into the
engine's reference.
"""

from __future__ import annotations

import hashlib
import os
import warnings
from pathlib import Path

import numpy as np

from ..errors import ConfigError, ConfigIssue, shortened

#: The largest CSV table read, in bytes: 64 MiB, about 400,000 samples of seven joints (1 kHz for almost 7 minutes;
#: the shipped trials last 10 s). Parsing text costs about 0.3 s per MiB, so this bounds a refusal's cost too.
MAX_CSV_BYTES = 64 * 2**20
#: The most numbers a table may hold (rows times columns): 32 million, 256 MB of float64 (1 kHz for an hour of
#: seven joints). An NPY file's header declares its shape, which is checked before the data is read.
MAX_TABLE_NUMBERS = 32_000_000


def _refused(field: str, message: str, fix: str) -> ConfigError:
    """A table that cannot be used (missing, malformed or too short): exit code 2."""
    return ConfigError(ConfigIssue(field, message, fix))


def _is_header(line: str) -> bool:
    """Whether a CSV table's first line is a header: letters in it, and not a row of numbers (``nan``, ``inf``)."""
    if not any(c.isalpha() for c in line.replace("e", "").replace("E", "")):
        return False
    try:
        [float(field) for field in line.split(",")]
    except ValueError:
        return True
    return False  # e.g. "-0.01,nan,0.3": data, which the finite check below refuses with its place


def _numeric(data: np.ndarray, p: Path, fix: str) -> np.ndarray:
    """``data`` loaded from an NPY file as a float array; strings, records and complex numbers are refused."""
    if data.dtype.names is not None:
        raise _refused(
            "reference.path",
            f"the table '{p}' is a structured array (fields {', '.join(data.dtype.names)}), not a plain array.",
            "save the columns as one 2-D float array, e.g. np.save(path, np.column_stack([t, q1, q2])).",
        )
    if data.dtype.kind == "c":
        raise _refused(
            "reference.path",
            f"the table '{p}' holds complex numbers ({data.dtype}); positions are real.",
            "save the real part as a float array, e.g. np.save(path, data.real), if that is what was meant.",
        )
    if data.dtype.kind not in "biuf":
        what = "text" if data.dtype.kind in "US" else f"{data.dtype} values"
        raise _refused("reference.path", f"the table '{p}' holds {what} ({data.dtype}), not numbers.", fix)
    return np.asarray(data, dtype=float)


def read_table(path: str | Path, n: int | None = None) -> np.ndarray:
    """The samples of a table reference as an (N, 1 + n) float array: columns ``t, q_1..q_n`` (B4).

    Parameters
    ----------
    path : str or Path
        A CSV file (comma separated; a first line with letters that is not a
        row of numbers such as ``nan``, ``inf`` is a header) or an NPY file
        of a real numeric array.
    n : int, optional
        The arm's joint count, to check the number of columns.

    Returns
    -------
    numpy.ndarray
        The samples, finite, with strictly increasing times.

    Raises
    ------
    ConfigError
        Naming ``reference.path``, for anything else (a folder, a missing or
        unreadable file, strings, records, complex numbers, a wrong shape,
        a value that is not finite, times that do not increase).
    """
    p = Path(path)
    fix = "give a CSV or NPY file with columns t, q_1..q_n, one row per sample, t increasing."
    try:
        kind = "folder" if p.is_dir() else "file" if p.is_file() else None
    except OSError as exc:  # is_dir raises on a path too long to look up (ENAMETOOLONG)
        raise _refused("reference.path", f"cannot look up '{shortened(p)}' ({exc.strerror or exc}).", fix) from None
    if kind == "folder":
        raise _refused("reference.path", f"the table '{p}' is a folder, not a file.", fix)
    if kind is None:
        raise _refused("reference.path", f"the table '{p}' does not exist.", fix)
    _check_size(p)
    try:
        if p.suffix.lower() == ".npy":
            data = _numeric(np.load(p, allow_pickle=False), p, fix)
        else:
            text = p.read_text().splitlines()
            skip = 1 if text and _is_header(text[0]) else 0
            with warnings.catch_warnings():  # an empty file: the shape check below says so
                warnings.simplefilter("ignore", UserWarning)
                data = np.loadtxt(p, delimiter=",", skiprows=skip, ndmin=2)
    except (ValueError, TypeError, OSError, UnicodeDecodeError) as exc:
        raise _refused("reference.path", f"cannot read the table '{p}': {exc}.", fix) from None
    if data.ndim != 2 or data.shape[0] < 4 or data.shape[1] < 2:
        raise _refused(
            "reference.path",
            f"the table '{p}' has shape {data.shape}; it needs at least 4 rows and the columns t, q_1..q_n.",
            fix,
        )
    if n is not None and data.shape[1] != n + 1:
        raise _refused(
            "reference.path",
            f"the table '{p}' has {data.shape[1] - 1} position columns; the arm has {n} joints.",
            f"give the columns t, q_1..q_{n}.",
        )
    bad = np.argwhere(~np.isfinite(data))
    if bad.size:
        row, col = (int(k) for k in bad[0])
        raise _refused(
            "reference.path",
            f"the table '{p}' holds a value that is not a finite number: {data[row, col]:g} in sample row "
            f"{row + 1}, column {col + 1}.",
            fix,
        )
    if not np.all(np.diff(data[:, 0]) > 0):
        raise _refused("reference.path", f"the times of the table '{p}' do not increase strictly.", fix)
    return data


def _npy_shape(p: Path) -> tuple[tuple[int, ...], np.dtype, int]:
    """An NPY file's declared shape, dtype and header length, read from its header alone."""
    with p.open("rb") as f:
        version = np.lib.format.read_magic(f)
        read_header = np.lib.format.read_array_header_1_0 if version == (1, 0) else np.lib.format.read_array_header_2_0
        shape, _, dtype = read_header(f, max_header_size=10_000)
        return shape, dtype, f.tell()


def _check_size(p: Path) -> None:
    """Refuse a table past :data:`MAX_CSV_BYTES` or :data:`MAX_TABLE_NUMBERS` before reading its samples."""
    size = p.stat().st_size
    fix = "resample it to fewer samples (a cubic spline through 1 kHz samples is already smooth), or shorten it."
    if p.suffix.lower() != ".npy":
        if size > MAX_CSV_BYTES:
            raise _refused(
                "reference.path",
                f"the CSV table '{shortened(p)}' is {size / 2**20:.0f} MiB; at most {MAX_CSV_BYTES >> 20} MiB is read.",
                f"save it as NPY (up to {MAX_TABLE_NUMBERS:,} numbers), or {fix}",
            )
        return
    try:
        shape, dtype, offset = _npy_shape(p)
    except (ValueError, OSError, SyntaxError) as exc:
        raise _refused("reference.path", f"cannot read the NPY header of '{shortened(p)}': {exc}.", fix) from None
    numbers = int(np.prod(shape, dtype=np.float64)) if shape else 1
    if numbers > MAX_TABLE_NUMBERS:
        raise _refused(
            "reference.path",
            f"the table '{shortened(p)}' declares the shape {shape}, {numbers:,} numbers; "
            f"at most {MAX_TABLE_NUMBERS:,} are read.",
            fix,
        )
    if dtype.hasobject:
        return  # np.load(allow_pickle=False) refuses it with its own message
    if offset + numbers * dtype.itemsize != size:
        raise _refused(
            "reference.path",
            f"the table '{shortened(p)}' declares {numbers * dtype.itemsize:,} bytes of data but holds "
            f"{size - offset:,}; it is truncated or damaged.",
            "save it again with np.save.",
        )


_DIGESTS: dict[tuple[str, int, int], str] = {}


def table_digest(path: str | Path) -> str:
    """SHA-256 of a table's samples (what a config hash covers instead of the file's name).

    Cached by the file's path, size and modification time (in ns), so the
    points of a sweep over a table reference read it once.
    """
    try:
        st = os.stat(path)
        key = (str(Path(path).resolve()), st.st_size, st.st_mtime_ns)
    except OSError:
        key = None
    if key is not None and key in _DIGESTS:
        return _DIGESTS[key]
    try:
        data = read_table(path)
    except ConfigError:
        return "unreadable"  # the config's checks refuse it with the reason
    digest = hashlib.sha256(np.ascontiguousarray(data).tobytes()).hexdigest()
    if key is not None:
        if len(_DIGESTS) >= 64:
            _DIGESTS.pop(next(iter(_DIGESTS)))
        _DIGESTS[key] = digest
    return digest


def table_samples(path: str | Path, n: int, T: float | None) -> np.ndarray:
    """:func:`read_table`, checked to cover the trial ``[0, T]`` (not checked when ``T`` is None).

    Raises
    ------
    ConfigError
        Naming ``reference.path``, as :func:`read_table`, or for a table that does not cover ``[0, T]``.
    """
    data = read_table(path, n)
    t = data[:, 0]
    if T is not None and (t[0] > 0.0 or t[-1] < T):
        raise _refused(
            "reference.path",
            f"the table '{path}' covers [{t[0]:g}, {t[-1]:g}] s, not the trial [0, {T:g}] s.",
            "extend the samples to cover [0, T], or shorten simulation.T.",
        )
    return data
