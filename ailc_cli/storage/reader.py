"""Reading a results file: checked before use, read whole into :class:`RunData`, or an iteration at a time.

:func:`open_results` refuses, in one paragraph each, what is not a results
file of this ailc: a missing file, a folder, another format, a damaged
file, another layout or a newer ``schema_version`` (:mod:`.layout`).
:func:`load_results` reads every dataset up to ``iterations_completed``,
after checking every declared shape against the file's attributes and the
bytes it will read against the memory available (:mod:`.bounds`). A
read that overlaps a live run's commit is repeated (a run replaces the
file at its name, :mod:`.commit`), so a reader takes no lock.

:func:`open_run` makes the same checks and returns the same
:class:`RunData`, but its signals and learned parameters are :class:`Rows`
(and its parameters stored once :class:`Stored`): nothing of them is read
until an iteration is asked for, ``rows[j]``, which reads that iteration's
slice of the resizable dataset. ``ailc report`` and the CSV export read
this way, so their memory is bounded by one iteration's slice and the
metrics, not by the file (issue 20); the memory check asks only for that
(:func:`~.bounds.bytes_to_read` with ``one_iteration``). A row is read
optimistically and kept only if the file at the path is still the one it
was read from (a live run's commit renames another copy into place and then
writes into the old one); otherwise it is read again from the new copy,
which holds the same finished iterations.

This module loads neither the engine nor the iteration loop: ``ailc report``
and ``ailc export`` read files without compiling anything.
"""

from __future__ import annotations

import os
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any, overload

import h5py
import numpy as np

from ..errors import ResultsFileError
from .bounds import bytes_to_read, memory_problem, shape_problem
from .layout import SCHEMA_VERSION


@dataclass
class DivergedTrial:
    """``/diverged``: the trial that diverged, up to its blow-up.

    ``iteration`` is 1-based, ``time`` the divergence time (s); each
    ``signals[name]`` is (N, k) (``m``: (N,)), NaN after the last healthy sample.
    """

    iteration: int
    time: float
    signals: dict[str, np.ndarray]


@dataclass
class RunData:
    """Everything in a results file, as numpy arrays (the layout: :mod:`.layout`).

    ``signals[name]`` is (J, N, n) (``m``: (J, N) or (J, N, n)), ``metrics[name]``
    (J, n) or (J,), ``parameters`` holds ``W_T, theta_T, W0, theta0`` and the
    last profiles when present, ``step_check`` is ``None`` without one;
    ``diverged`` is the :class:`DivergedTrial` of a diverged run (``None`` otherwise).
    :func:`load_results` holds arrays; :func:`open_run` holds :class:`Rows` for
    ``signals`` and the ``*_T`` parameters and :class:`Stored` for the other
    parameters, read when asked for.
    """

    path: Path
    attrs: dict[str, Any]
    config_yaml: str
    time: np.ndarray
    reference: dict[str, np.ndarray]
    schedule: dict[str, np.ndarray]
    signals: dict[str, np.ndarray | Rows]
    parameters: dict[str, np.ndarray | Rows | Stored]
    metrics: dict[str, np.ndarray]
    metric_descriptions: dict[str, str]
    step_check: dict[str, Any] | None
    diverged: DivergedTrial | None = None
    #: the open file behind :class:`Rows` and :class:`Stored` (:func:`open_run`); ``None`` when read whole
    source: _Source | None = None

    def close(self) -> None:
        """Close the file behind the lazy datasets of :func:`open_run` (a later row read opens it again)."""
        if self.source is not None:
            self.source.close()

    def __enter__(self) -> RunData:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    @property
    def status(self) -> str:
        return str(self.attrs.get("status", ""))

    @property
    def iterations(self) -> int:
        return int(self.attrs.get("iterations_completed", 0))


REQUIRED = ("config", "time", "reference", "signals", "parameters", "metrics")
RANKS = {"signals": (2, 3), "metrics": (1, 2)}


def _layout_problem(f: h5py.File) -> str | None:
    """What is missing or malformed in an opened file's layout (``None`` if it is an ailc layout).

    Which signals, metrics and parameters exist depends on the controller
    and on the ailc that wrote the file, so none is required by name; every
    per-iteration dataset must hold ``iterations_completed`` rows.
    """
    missing = [k for k in REQUIRED if k not in f]
    if missing:
        return f"it lacks {', '.join('/' + m for m in missing)}."
    for name in ("config", "time"):
        if not isinstance(f[name], h5py.Dataset):
            return f"/{name} is not a dataset."
    try:
        count = int(f.attrs.get("iterations_completed", 0))
    except (TypeError, ValueError):
        return "its iterations_completed attribute is not a number."
    for group in ("reference", "signals", "parameters", "metrics"):
        if not isinstance(f[group], h5py.Group):
            return f"/{group} is not a group."
    for group in ("signals", "metrics", "parameters"):
        for name, d in f[group].items():
            if not isinstance(d, h5py.Dataset):
                return f"/{group}/{name} is not a dataset."
            per_iteration = group != "parameters" or name.endswith("_T")
            if not per_iteration:
                continue
            ranks = RANKS.get(group)
            if ranks and d.ndim not in ranks:
                return f"/{group}/{name} has {d.ndim} dimensions, not {' or '.join(map(str, ranks))}."
            if d.ndim == 0 or d.shape[0] < count:
                return (
                    f"/{group}/{name} holds {d.shape[0] if d.ndim else 0} iterations, "
                    f"but iterations_completed says {count}."
                )
    return shape_problem(f, count)  # every declared shape within the attributes, before any read


def _fail(path: Path, what: str, fix: str) -> ResultsFileError:
    return ResultsFileError(f"Cannot read results file '{path}': {what} Fix: {fix}")


HDF5_SIGNATURE = b"\x89HDF\r\n\x1a\n"


def _has_hdf5_signature(path: Path) -> bool:
    """Whether the file starts an HDF5 superblock at 0, 512, 1024, 2048, ... bytes.

    Read directly rather than by ``h5py.is_hdf5``, which may take HDF5's
    file lock and so fail on a file that a live run holds.
    """
    try:
        size = path.stat().st_size
        with open(path, "rb") as f:
            offset = 0
            while offset + len(HDF5_SIGNATURE) <= size:
                f.seek(offset)
                if f.read(len(HDF5_SIGNATURE)) == HDF5_SIGNATURE:
                    return True
                offset = 512 if offset == 0 else offset * 2
    except OSError:
        return False
    return False


def open_results(path: str | Path) -> h5py.File:
    """Open a results file read-only after checking it is one.

    Opens without HDF5's file lock: a live run never writes the file at the
    path (see :mod:`ailc_cli.storage.commit`), so a reader needs none.

    Raises
    ------
    ResultsFileError
        Missing file, not HDF5, corrupted, not the ailc layout, or a newer
        ``schema_version`` than this code reads.
    """
    path = Path(path)
    try:
        kind = "folder" if path.is_dir() else "file" if path.exists() else None
    except OSError as exc:  # is_dir raises on a path too long to look up (ENAMETOOLONG)
        raise _fail(path, f"it cannot be looked up ({exc.strerror or exc}).", "check the path.") from None
    if kind is None:
        raise _fail(path, "no such file.", "check the path (ailc run prints where it wrote).")
    if kind == "folder":
        raise _fail(
            path,
            "it is a directory without a sweep.yaml, so neither a results file nor a sweep.",
            "name a .h5 file made by 'ailc run', or a folder made by 'ailc sweep'.",
        )
    if not _has_hdf5_signature(path):
        raise _fail(path, "it is not an HDF5 file.", "name a .h5 file made by 'ailc run'.")
    try:
        f = h5py.File(path, "r", locking=False)
    except OSError as exc:
        raise _fail(
            path, f"HDF5 could not open it ({exc}); it is probably truncated or corrupted.", "re-run the experiment."
        ) from None
    try:
        version = f.attrs.get("schema_version")
        if version is None:
            raise _fail(
                path,
                "it has no 'schema_version' attribute, so it was not written by ailc.",
                "name a file made by 'ailc run'.",
            )
        try:
            version = int(version)
        except (TypeError, ValueError):
            raise _fail(
                path,
                f"its schema_version {version!r} is not a number, so it was not written by ailc.",
                "name a file made by 'ailc run'.",
            ) from None
        if version > SCHEMA_VERSION:
            raise _fail(
                path,
                f"its schema_version {version} is newer than this ailc reads ({SCHEMA_VERSION}), "
                "so it was written by a newer ailc.",
                "upgrade ailc (pip install -U ailc).",
            )
        problem = _layout_problem(f)
        if problem:
            raise _fail(path, problem, "name a complete file made by 'ailc run'.")
    except ResultsFileError:
        f.close()
        raise
    except Exception as exc:  # HDF5 errors reading damaged metadata
        f.close()
        raise _fail(
            path, f"HDF5 could not read its layout ({exc}); it is probably corrupted.", "re-run the experiment."
        ) from None
    return f


def plain_value(value: Any) -> Any:
    """An HDF5 attribute as plain Python: bytes as ``str``, a NumPy scalar as its Python number."""
    if isinstance(value, bytes):
        return value.decode()
    if isinstance(value, np.generic):
        return value.item()
    return value


def as_text(value: Any) -> str:
    """A stored string (bytes or ``str``) as ``str``."""
    return value.decode() if isinstance(value, bytes) else str(value)


def _rows(d: h5py.Dataset, count: int, per_iteration: bool) -> np.ndarray:
    return np.asarray(d[:count] if per_iteration and d.ndim and d.maxshape and d.maxshape[0] is None else d[...])


def _stamp(path: Path) -> tuple[int, int, int, int] | None:
    try:
        st = os.stat(path)
    except OSError:
        return None
    return (st.st_dev, st.st_ino, st.st_size, st.st_mtime_ns)


def load_results(path: str | Path) -> RunData:
    """Read a whole results file into memory (see :class:`RunData`).

    Per-iteration datasets are read up to ``iterations_completed``. A read
    that overlaps a live run's commit (the file at the path was replaced
    meanwhile) is repeated.
    """
    return _load_consistently(Path(path), lazy=False)


def _load_consistently(path: Path, lazy: bool) -> RunData:
    """:func:`_load`, repeated (up to 5 times) while the file at ``path`` was replaced during the read."""
    for attempt in range(5):
        before = _stamp(path)
        try:
            data = _load(path, lazy=lazy)
        except ResultsFileError:
            if attempt < 4 and _stamp(path) != before:
                continue
            raise
        if _stamp(path) == before:
            return data
    return data


def _load(path: Path, lazy: bool) -> RunData:
    with open_results(path) as f:
        count = int(f.attrs.get("iterations_completed", 0))
        too_much = memory_problem(
            bytes_to_read(f, count, one_iteration=lazy), "Reading one iteration" if lazy else "Reading it whole"
        )
        if too_much:
            raise _fail(
                path,
                too_much,
                "read it on a machine with more memory"
                + ("." if lazy else ", or one iteration at a time with ailc_cli.open_run (docs/results.md)."),
            )
        source = _Source(path, count, _identity(f)) if lazy else None

        def per_iteration(group: str, k: str, d: h5py.Dataset) -> np.ndarray | Rows:
            if source is None:
                return _rows(d, count, True)
            return Rows(source, f"{group}/{k}", count, tuple(d.shape[1:]), d.dtype)

        def parameter(k: str, d: h5py.Dataset) -> np.ndarray | Rows | Stored:
            if k.endswith("_T"):
                return per_iteration("parameters", k, d)
            return Stored(source, f"parameters/{k}", tuple(d.shape), d.dtype) if source else _rows(d, count, False)

        try:
            cfg_text = f["config"][()]
            data = RunData(
                path=path,
                attrs={k: plain_value(v) for k, v in f.attrs.items()},
                config_yaml=as_text(cfg_text),
                time=f["time"][...],
                reference={k: d[...] for k, d in f["reference"].items()},
                schedule={k: d[...] for k, d in f["schedule"].items()} if "schedule" in f else {},
                signals={k: per_iteration("signals", k, d) for k, d in f["signals"].items()},
                parameters={k: parameter(k, d) for k, d in f["parameters"].items()},
                metrics={k: _rows(d, count, True) for k, d in f["metrics"].items()},
                metric_descriptions={
                    k: str(plain_value(d.attrs.get("description", ""))) for k, d in f["metrics"].items()
                },
                step_check=None,
                source=source,
            )
            if "diverged" in f and isinstance(f["diverged"], h5py.Group):
                g = f["diverged"]
                sig = g.get("signals")
                data.diverged = DivergedTrial(
                    iteration=int(plain_value(g.attrs.get("iteration", 0))),
                    time=float(plain_value(g.attrs.get("time", np.nan))),
                    signals={k: d[...] for k, d in sig.items()} if isinstance(sig, h5py.Group) else {},
                )
            if "step_check" in f:
                g = f["step_check"]
                data.step_check = {
                    "attrs": {k: plain_value(v) for k, v in g.attrs.items()},
                    "relative_change": {k: float(d[()]) for k, d in g["relative_change"].items()},
                    "flagged": {k: bool(d.attrs.get("flagged", False)) for k, d in g["relative_change"].items()},
                    "metrics_fine": {k: d[...] for k, d in g["metrics_fine"].items()},
                }
        except (KeyError, OSError, TypeError, ValueError) as exc:
            raise _fail(path, f"its layout is damaged ({exc}).", "re-run the experiment.") from None
    return data


# ------------------------------------------------------------ one iteration at a time (issue 20)
def _identity(f: h5py.File) -> tuple[str, str]:
    """What names one run's file in all its committed copies: its config hash and creation time."""
    return (as_text(f.attrs.get("config_sha256", "")), as_text(f.attrs.get("created_utc", "")))


class _Source:
    """The results file behind :class:`Rows`: an open handle, and the check that it is still the file at the path.

    A read is kept when the path's stamp (device, inode, size, mtime) is the one
    the handle was opened at. Otherwise a commit of a live run has renamed
    another copy into place, and may be writing into the copy the handle
    holds, so the read is repeated on the file now at the path: a copy of the
    same run (same config hash and creation time) that has finished at least
    the iterations read (:mod:`.commit`), whose finished rows are the same.
    """

    def __init__(self, path: Path, count: int, identity: tuple[str, str]):
        self.path, self.count, self.identity = path, count, identity
        self._file: h5py.File | None = None
        self._stamp: tuple[int, int, int, int] | None = None

    def _open(self) -> h5py.File:
        for _ in range(5):
            before = _stamp(self.path)
            try:
                f = h5py.File(self.path, "r", locking=False)
            except OSError:
                if _stamp(self.path) != before:
                    continue
                raise _fail(self.path, "it can no longer be opened.", "read it again.") from None
            if _stamp(self.path) != before:
                f.close()
                continue
            try:
                same = _identity(f) == self.identity and int(f.attrs.get("iterations_completed", 0)) >= self.count
            except (TypeError, ValueError):
                same = False
            if not same:
                f.close()
                raise _fail(
                    self.path,
                    "it was replaced by another run while it was read.",
                    "read it again once that run is done.",
                )
            self._file, self._stamp = f, before
            return f
        raise _fail(self.path, "it kept changing while it was read.", "read it again once its run is done.")

    def read(self, get: Callable[[h5py.File], np.ndarray]) -> np.ndarray:
        """``get(file)``, from a copy that stayed the file at the path while it was read."""
        for _ in range(5):
            f = self._file if self._file is not None else self._open()
            try:
                value = get(f)
            except (KeyError, OSError, TypeError, ValueError) as exc:
                if _stamp(self.path) == self._stamp:
                    raise _fail(self.path, f"its layout is damaged ({exc}).", "re-run the experiment.") from None
            else:
                if _stamp(self.path) == self._stamp:
                    return value
            self.close()  # a commit swapped the copies: read again from the one now at the path
        raise _fail(self.path, "it kept changing while it was read.", "read it again once its run is done.")

    def close(self) -> None:
        if self._file is not None:
            self._file.close()
            self._file = None


class Rows:
    """A per-iteration dataset of :func:`open_run`, read one iteration (row) at a time.

    ``rows[j]`` reads iteration ``j + 1``'s slice (0-based ``j``, negative from
    the end), ``rows[:k]`` is the first ``k`` iterations (nothing read),
    iteration over ``rows`` reads one row after the other. ``shape``, ``ndim``,
    ``dtype`` and ``nbytes`` describe the finished iterations, without a read.
    It has no ``__array__``: code that would read every iteration at once
    fails instead (:meth:`read_all` says so when it is meant).
    """

    def __init__(self, source: _Source, name: str, count: int, row_shape: tuple[int, ...], dtype: np.dtype):
        self._source, self.name, self._count = source, name, count
        self.shape = (count, *row_shape)
        self.dtype = dtype

    @property
    def ndim(self) -> int:
        return len(self.shape)

    @property
    def row_nbytes(self) -> int:
        """Bytes of one iteration's row."""
        return int(np.prod(self.shape[1:], dtype=np.int64)) * self.dtype.itemsize

    @property
    def nbytes(self) -> int:
        """Bytes of every finished iteration (what :meth:`read_all` would take)."""
        return self._count * self.row_nbytes

    def __len__(self) -> int:
        return self._count

    @overload
    def __getitem__(self, key: int) -> np.ndarray: ...
    @overload
    def __getitem__(self, key: slice) -> Rows: ...
    def __getitem__(self, key: int | slice) -> np.ndarray | Rows:
        if isinstance(key, slice):
            if key.start not in (None, 0) or key.step not in (None, 1):
                raise TypeError(f"Rows of /{self.name} take [j] or [:k], not {key}.")
            count = len(range(self._count)[key])
            return Rows(self._source, self.name, count, self.shape[1:], self.dtype)
        j = int(key)
        if not -self._count <= j < self._count:
            raise IndexError(f"iteration index {j} of /{self.name}, which holds {self._count} iterations")
        j %= self._count
        name = self.name
        return np.asarray(self._source.read(lambda f: f[name][j]))

    def __iter__(self) -> Iterator[np.ndarray]:
        for j in range(self._count):
            yield self[j]

    def read_all(self) -> np.ndarray:
        """Every finished iteration at once, ``(J, ...)``: for rows as small as a metric's (``theta_T``)."""
        count, name = self._count, self.name
        return np.asarray(self._source.read(lambda f: f[name][:count]))

    def __array__(self, *args: Any, **kwargs: Any) -> np.ndarray:
        raise TypeError(f"/{self.name} is read one iteration at a time: take rows[j], or read_all() if it is small.")


class Stored:
    """A dataset stored once (``W0``, a last profile) of :func:`open_run`, read whole when it is used."""

    def __init__(self, source: _Source, name: str, shape: tuple[int, ...], dtype: np.dtype):
        self._source, self.name, self.shape, self.dtype = source, name, shape, dtype

    @property
    def ndim(self) -> int:
        return len(self.shape)

    @property
    def nbytes(self) -> int:
        return int(np.prod(self.shape, dtype=np.int64)) * self.dtype.itemsize

    def read(self) -> np.ndarray:
        name = self.name
        return np.asarray(self._source.read(lambda f: f[name][()]))

    def __array__(self, dtype: Any = None, copy: Any = None) -> np.ndarray:
        value = self.read()
        return value if dtype is None else value.astype(dtype)

    def __getitem__(self, key: Any) -> Any:
        return self.read()[key]


def whole(values: np.ndarray | Rows | Stored) -> np.ndarray:
    """``values`` as one array: itself, a :class:`Stored` dataset read, or every row of a small :class:`Rows`."""
    if isinstance(values, Rows):
        return values.read_all()
    return np.asarray(values)


def open_run(path: str | Path) -> RunData:
    """A results file as a :class:`RunData` whose signals and parameters are read when asked for (issue 20).

    The checks are :func:`load_results`' (the layout, every declared shape),
    and the memory asked for is what a reader of one iteration at a time
    holds: the time grid, the reference, the schedule, every iteration's
    metrics and one iteration's row of each signal
    (:func:`~.bounds.bytes_to_read` with ``one_iteration``). ``signals`` and
    the ``*_T`` parameters are :class:`Rows`, the other parameters
    :class:`Stored`. Use it as a context manager, or call
    :meth:`RunData.close`, to close the file.
    """
    return _load_consistently(Path(path), lazy=True)
