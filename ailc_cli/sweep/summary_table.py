"""The sweep's summary table: point files as rows, written to ``summary.csv`` and ``summary.h5``, and read back.

One row per point, columns in this order: ``point_id``, the point's variant
of every axis (sweeps with ``axes``, one column per axis), ``sample`` (the
point's index in the sweep's draws, only when some point is sampled; empty
for a point that is not), every swept key,
``status``, ``message``, ``iterations_completed``,
``first_iter_<headline>_below`` (one per headline of the points' controller kinds, in order of
first appearance: ``first_iter_int_ephi_sq_below`` for the paper's kind), ``iterations_to``,
then the final-iteration value of every
metric of :data:`ailc_cli.metrics.METRICS` (per joint as ``<metric>_j1``,
``<metric>_j2``; one value per iteration as ``<metric>``), then ``file``
(the columns and their values: :mod:`.summary_columns`).

``summary.h5`` holds the same table as one dataset per column
under ``/table`` (attribute ``columns`` gives the order; ``thresholds`` (JSON: first-below
column to its threshold) and ``iterations_to_threshold`` the thresholds used, and
``threshold`` the sweep's one threshold when it has one) and the metrics of
every iteration under ``/metrics/<name>``, shape (P, J, n) or (P, J),
NaN-padded where a point has fewer iterations.
"""

from __future__ import annotations

import csv
import io
import json
import pickle
import tempfile
from collections.abc import Iterable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import h5py
import numpy as np

from ..durable import atomic_write, atomic_write_bytes
from ..errors import ResultsFileError
from ..metrics import METRICS
from ..storage.provenance import utc_now
from ..storage.reader import open_results
from .converge import study_columns
from .summary_columns import (
    DEFAULT_ITERATIONS_TO,
    FIXED_COLUMNS,
    ITERATIONS_TO,
    SAMPLE,
    final_values,
    first_below_column,
    headline_first_below,
    headline_of,
    is_first_below_column,
    iterations_to,
    threshold_of,
)

FINISHED = ("complete", "diverged")


@dataclass
class PointFile:
    """What a point's results file says.

    ``usable`` is false when the file is missing, unreadable or of another
    config; ``problem`` says why.
    """

    status: str = "missing"
    message: str = ""
    iterations_completed: int = 0
    iterations_planned: int = 0
    metrics: dict[str, np.ndarray] = field(default_factory=dict)
    usable: bool = False
    problem: str = ""
    oracle: bool = False
    controller_kind: str = ""

    @property
    def finished(self) -> bool:
        """True when the point needs no rerun: complete, or diverged (deterministically)."""
        if not self.usable or self.status not in FINISHED:
            return False
        return self.status == "diverged" or self.iterations_completed == self.iterations_planned


def read_point_file(path: Path, sha256: str) -> PointFile:
    """Read a point file's status and metrics (not its signals) and check it belongs to ``sha256``."""
    if not path.exists():
        return PointFile(problem="no results file")
    try:
        f = open_results(path)
    except ResultsFileError as exc:
        return PointFile(status="corrupt", problem=str(exc))
    try:
        with f:
            attrs = f.attrs
            state = PointFile(
                status=_text(attrs.get("status", "")),
                message=_text(attrs.get("message", "")),
                iterations_completed=int(attrs.get("iterations_completed", 0)),
                iterations_planned=int(attrs.get("iterations_planned", 0)),
                metrics={k: d[...] for k, d in f["metrics"].items() if k in METRICS},
                usable=True,
                oracle=bool(attrs.get("oracle", False)),  # the controller read the true state (B1, B3)
                controller_kind=_text(attrs.get("controller_kind", "")),
            )
            if _text(attrs.get("config_sha256", "")) != sha256:
                return PointFile(status="stale", problem="the file holds another config (hash differs)")
            lengths = {v.shape[0] for v in state.metrics.values()}
            if lengths and lengths != {state.iterations_completed}:
                return PointFile(status="corrupt", problem="its metrics do not match iterations_completed")
            return state
    except (OSError, KeyError, ValueError) as exc:
        return PointFile(status="corrupt", problem=f"unreadable ({exc})")


def _text(value: Any) -> str:
    return value.decode() if isinstance(value, bytes) else str(value)


# ------------------------------------------------------------------- table
@dataclass
class Row:
    """One point's line of the summary (before flattening)."""

    point_id: str
    values: dict[str, Any]
    status: str
    message: str
    iterations_completed: int
    first_below: int
    final: dict[str, float]
    file: str
    metrics: dict[str, np.ndarray]
    labels: dict[str, str] = field(default_factory=dict)
    iterations_to: int = -1
    oracle: bool = False
    #: the headline metric of the point's controller kind; ``first_below`` is of it
    headline: str = ""
    #: the point's index in the sweep's draws (a point of a ``sample:`` block; ``None``: not sampled)
    sample: int | None = None

    @property
    def first_below_column(self) -> str:
        """The summary column ``first_below`` goes in: ``first_iter_<headline>_below``."""
        return first_below_column(self.headline)


def build_rows(
    entries: Iterable[dict[str, Any]],
    sweep_dir: Path,
    threshold: float | None,
    iterations_to_threshold: float = DEFAULT_ITERATIONS_TO,
    base_kind: str | None = None,
) -> list[Row]:
    """Rows from manifest point entries (``id``, ``sha256``, ``file``, ``values``, ``status``, ``message``).

    A row's ``first_below`` is of its kind's headline (:mod:`.summary_columns`), at
    ``threshold`` if given, else at that headline's default. Its kind is its file's,
    else its recorded ``controller.kind``, else ``base_kind`` (the base config's).

    The file is the truth for status and metrics when it is usable (a file
    still ``running`` reads as ``interrupted``: nothing runs while the
    summary is written). A point without a usable file keeps the manifest's
    status and message, unless the manifest says it finished: then it is
    ``missing``, ``corrupt`` or ``stale`` (a file of another config). A point
    whose entry holds its metrics (``metrics``: a point of ``store: metrics``,
    which keeps no file) takes them from there, and its ``file`` is empty.
    """
    rows = [build_row(e, sweep_dir, threshold, iterations_to_threshold, base_kind) for e in entries]
    _fill_missing_columns(rows)
    return rows


def stored_metrics(e: dict[str, Any]) -> dict[str, np.ndarray] | None:
    """The per-iteration metrics an entry holds itself (a point that keeps no file; ``None``: it has none).

    ``metrics: {name: values}`` as a worker reported them (``PointResult.metrics``), one value (or one per
    joint) per iteration; names outside :data:`~ailc_cli.metrics.METRICS` are left out, as from a file.
    """
    raw = e.get("metrics")
    if not isinstance(raw, dict):
        return None
    out = {}
    for k, v in raw.items():
        if k in METRICS:
            arr = np.asarray(v, dtype=float)
            out[k] = arr if arr.ndim else arr.reshape(1)
    return out


def build_row(
    e: dict[str, Any],
    sweep_dir: Path,
    threshold: float | None,
    iterations_to_threshold: float = DEFAULT_ITERATIONS_TO,
    base_kind: str | None = None,
) -> Row:
    """One entry's :class:`Row` (see :func:`build_rows`); its final values lack the columns other rows add."""
    pf = read_point_file(sweep_dir / e["file"], e["sha256"])
    kept = None if pf.usable else stored_metrics(e)
    file = "" if kept is not None else e["file"]  # store: metrics keeps no file: the summary's file is empty
    if pf.usable:
        status, message, its, metrics = pf.status, pf.message, pf.iterations_completed, pf.metrics
        if status == "running":  # nothing runs while the summary is written
            status, message = "interrupted", "the run stopped without closing its file (killed?)"
    elif kept is not None:  # a point that keeps no file: its metrics are the database's (store: metrics)
        status, message = e.get("status", "pending"), e.get("message", "")
        metrics = kept
        its = int(e.get("iterations_completed") or max((len(v) for v in kept.values()), default=0))
    else:
        status = e.get("status", "pending")
        message = e.get("message", "")
        if status in FINISHED:  # the manifest says finished, but the file is gone or damaged
            status, message = pf.status, pf.problem
        its, metrics = 0, {}
    kind = pf.controller_kind if pf.usable else ""
    headline = headline_of(kind or e.get("values", {}).get("controller.kind") or base_kind)
    final: dict[str, Any] = final_values(metrics)
    if pf.usable:  # a convergence study's extrapolated values, GCIs and verdicts (ailc sweep --converge)
        final.update(study_columns(sweep_dir / e["file"]))
    return Row(
        e["id"],
        dict(e.get("values", {})),
        status,
        message,
        its,
        headline_first_below(metrics, headline, threshold),
        final,
        file,
        metrics,
        dict(e.get("labels") or {}),
        iterations_to(metrics.get("sup_abs_e_settled", np.empty((0,))), iterations_to_threshold),
        pf.oracle,
        headline,
        None if e.get("sample") is None else int(e["sample"]),
    )


def _fill_missing_columns(rows: list[Row]) -> None:
    """Points without iterations get NaN for every per-joint column the others have."""
    names: dict[str, None] = {}
    for r in rows:
        names.update(dict.fromkeys(r.final))
    for r in rows:
        r.final = {k: r.final.get(k, float("nan")) for k in names}


def headline_columns(rows: list[Row]) -> list[str]:
    """The first-below columns of ``rows``: one per headline, in order of first appearance."""
    return list(dict.fromkeys(r.first_below_column for r in rows))


def thresholds(rows: list[Row], threshold: float | None) -> dict[str, float]:
    """Each first-below column of ``rows`` with its threshold (the sweep's ``threshold``, else its headline's)."""
    return {r.first_below_column: threshold_of(r.headline, threshold) for r in rows}


def has_sample_column(rows: Iterable[Row], sampled: bool = False) -> bool:
    """Whether the summary of ``rows`` has the ``sample`` column: ``sampled`` (the sweep has a ``sample:``
    block), or some row has a sample index. A sweep without samples keeps the columns it always had."""
    return sampled or any(r.sample is not None for r in rows)


def _ordered(point_id: str, axes: Iterable[str], sample: bool, keys: list[str], rest: list[str]) -> list[str]:
    return [point_id, *axes, *([SAMPLE] if sample else []), *keys, *rest]


def columns(rows: list[Row], keys: list[str], sampled: bool = False) -> list[str]:
    """The column names of the summary table, in order (``sampled``: with ``sample`` even if no row has one)."""
    metric_cols = list(rows[0].final) if rows else []
    axes = list(dict.fromkeys(a for r in rows for a in r.labels))
    point_id, *fixed, to, file = FIXED_COLUMNS
    rest = [*fixed, *headline_columns(rows), to, *metric_cols, file]
    return _ordered(point_id, axes, has_sample_column(rows, sampled), keys, rest)


def _cell(row: Row, col: str, keys: list[str]) -> Any:
    if col in keys:
        return row.values.get(col)
    if col in row.final:
        return row.final[col]
    if col in row.labels:
        return row.labels[col]
    if col == row.first_below_column:
        return row.first_below
    if col == SAMPLE:  # empty (NaN in summary.h5, whose column is numeric) for a point that is not sampled
        return float("nan") if row.sample is None else row.sample
    if is_first_below_column(col):  # another kind's headline: this point has no such metric
        return float("nan")
    return {
        "point_id": row.point_id,
        "status": row.status,
        "message": row.message,
        "iterations_completed": row.iterations_completed,
        ITERATIONS_TO: row.iterations_to,
        "file": row.file,
    }[col]


def _csv_text(value: Any) -> str:
    if value is None:
        return ""
    if isinstance(value, float):
        return "" if np.isnan(value) else repr(value)
    if isinstance(value, (list, dict, bool)):
        return json.dumps(value)
    return str(value)


def write_csv(rows: list[Row], keys: list[str], path: Path, sampled: bool = False) -> None:
    """Write ``summary.csv`` atomically and durably (``sampled``: see :func:`columns`)."""
    cols = columns(rows, keys, sampled)
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(cols)
    for r in rows:
        w.writerow([_csv_text(_cell(r, c, keys)) for c in cols])
    atomic_write_bytes(path, buf.getvalue().encode())


def _column_array(values: list[Any]) -> np.ndarray:
    numeric = all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in values)
    if numeric and values:
        return np.asarray(values, dtype=float)
    return np.asarray([_csv_text(v) for v in values], dtype=object)


def write_h5(rows: list[Row], keys: list[str], path: Path, attrs: dict[str, Any], sampled: bool = False) -> None:
    """Write ``summary.h5`` atomically and durably (see the module docstring for its layout; ``sampled``:
    :func:`columns`)."""
    cols = columns(rows, keys, sampled)
    atomic_write(path, lambda tmp: _write_h5(rows, keys, cols, tmp, attrs))


def _write_h5(rows: list[Row], keys: list[str], cols: list[str], tmp: Path, attrs: dict[str, Any]) -> None:
    with h5py.File(tmp, "w") as f:
        f.attrs.update(
            {
                **attrs,
                "columns": json.dumps(cols),
                "keys": json.dumps(keys),
                "n_points": len(rows),
                "created_utc": utc_now(),
            }
        )
        table = f.create_group("table")
        for c in cols:
            arr = _column_array([_cell(r, c, keys) for r in rows])
            if arr.dtype == object:
                table.create_dataset(c, data=arr.astype(str).tolist(), dtype=h5py.string_dtype())
            else:
                table.create_dataset(c, data=arr)
        met = f.create_group("metrics")
        J = max((r.iterations_completed for r in rows), default=0)
        for name in (n for n in METRICS if any(n in r.metrics for r in rows)):
            shapes = [r.metrics[name].shape[1:] for r in rows if name in r.metrics and r.metrics[name].size]
            tail = shapes[0] if shapes else ()
            out = np.full((len(rows), J, *tail), np.nan)
            for i, r in enumerate(rows):
                got = r.metrics.get(name)
                if got is not None and got.size and got.shape[1:] == tail:
                    out[i, : got.shape[0]] = got
            met.create_dataset(name, data=out)


# ------------------------------------------------------------------ streamed
@dataclass
class _Shape:
    """What the streamed summary learns of its rows in the first pass: enough to write both files."""

    n: int = 0
    final: dict[str, None] = field(default_factory=dict)
    axes: dict[str, None] = field(default_factory=dict)
    headlines: dict[str, None] = field(default_factory=dict)
    thresholds: dict[str, float] = field(default_factory=dict)
    tails: dict[str, tuple[int, ...]] = field(default_factory=dict)  # metric -> per-iteration shape
    iterations: int = 0
    sampled: bool = False  # some row has a sample index (or the sweep has a sample block)

    def add(self, r: Row, threshold: float | None) -> None:
        self.n += 1
        self.final.update(dict.fromkeys(r.final))
        self.axes.update(dict.fromkeys(r.labels))
        self.headlines[r.first_below_column] = None
        self.thresholds[r.first_below_column] = threshold_of(r.headline, threshold)
        self.iterations = max(self.iterations, r.iterations_completed)
        self.sampled = self.sampled or r.sample is not None
        for name, v in r.metrics.items():
            if name not in self.tails and v.size:
                self.tails[name] = tuple(v.shape[1:])

    def columns(self, keys: list[str]) -> list[str]:
        point_id, *fixed, to, file = FIXED_COLUMNS
        return _ordered(point_id, self.axes, self.sampled, keys, [*fixed, *self.headlines, to, *self.final, file])


def _spooled(spool: Any) -> Iterator[Row]:
    spool.seek(0)
    while True:
        try:
            yield pickle.load(spool)
        except EOFError:
            return


def write_summary_stream(
    entries: Iterable[dict[str, Any]],
    sweep_dir: Path,
    keys: list[str],
    threshold: float | None,
    iterations_to_threshold: float,
    base_kind: str | None,
    attrs: dict[str, Any],
    csv_path: Path | None,
    h5_path: Path | None,
    sampled: bool = False,
    lost: list[tuple[str, str]] | None = None,
) -> int:
    """Write ``summary.csv`` and ``summary.h5`` from ``entries`` one at a time, not all rows in memory (issue 22).

    The same files as :func:`write_csv` and :func:`write_h5` of
    :func:`build_rows`. Each point file is read once, its row spooled to a
    temporary file while the columns are learnt (a column a later row adds
    is NaN in earlier ones), then both files are written from the spool, the
    HDF5 datasets in blocks of :data:`H5_BLOCK` rows. Memory: one block.
    ``attrs`` go to ``summary.h5`` (``thresholds`` is added). ``sampled``: the
    sweep has a ``sample:`` block, so the ``sample`` column is written even if
    no row has an index (every draw refused); without it the column is there
    when some row has one. ``lost``: a list to which ``(id, message)`` is
    appended for every streamed entry (one with a plan ``index``) recorded
    finished whose file the summary found missing, damaged or of another
    config (the caller requeues them: :meth:`~.state.StateWriter.requeue`).
    Returns the number of rows.
    """
    shape = _Shape(sampled=sampled)
    with tempfile.TemporaryFile(prefix="ailc-summary-") as spool:
        for e in entries:
            r = build_row(e, sweep_dir, threshold, iterations_to_threshold, base_kind)
            if lost is not None and e.get("index") is not None and e.get("status") in FINISHED:
                if r.status not in FINISHED:  # the row says finished, its file does not
                    lost.append((e["id"], f"its file was {r.status} at the summary ({r.message}): run again"))
            shape.add(r, threshold)
            pickle.dump(r, spool, protocol=pickle.HIGHEST_PROTOCOL)
        cols = shape.columns(keys)
        names = set(shape.final)
        numeric = dict.fromkeys(cols, shape.n > 0)

        def cells(r: Row) -> list[Any]:
            r.final = {k: r.final.get(k, float("nan")) for k in shape.final}
            return [_cell(r, c, keys) if c not in names else r.final[c] for c in cols]

        def write_csv_file(tmp: Path) -> None:
            with open(tmp, "w", newline="", encoding="utf-8") as fh:
                w = csv.writer(fh, lineterminator="\n")
                w.writerow(cols)
                for r in _spooled(spool):
                    row = cells(r)
                    for c, v in zip(cols, row, strict=True):
                        if numeric[c] and not (isinstance(v, (int, float)) and not isinstance(v, bool)):
                            numeric[c] = False
                    w.writerow([_csv_text(v) for v in row])

        if csv_path is not None:
            atomic_write(csv_path, write_csv_file)
        else:  # the h5 alone still needs each column's type
            for r in _spooled(spool):
                for c, v in zip(cols, cells(r), strict=True):
                    if numeric[c] and not (isinstance(v, (int, float)) and not isinstance(v, bool)):
                        numeric[c] = False
        if h5_path is not None:
            all_attrs = {**attrs, "thresholds": json.dumps(shape.thresholds)}
            atomic_write(h5_path, lambda tmp: _stream_h5(spool, shape, keys, cols, numeric, cells, tmp, all_attrs))
    return shape.n


#: Rows per block of the streamed ``summary.h5``.
H5_BLOCK = 4096


def _stream_h5(spool, shape: _Shape, keys, cols, numeric, cells, tmp: Path, attrs: dict[str, Any]) -> None:
    n, J = shape.n, shape.iterations
    with h5py.File(tmp, "w") as f:
        f.attrs.update(
            {**attrs, "columns": json.dumps(cols), "keys": json.dumps(keys), "n_points": n, "created_utc": utc_now()}
        )
        table = f.create_group("table")
        sets = {
            c: table.create_dataset(c, shape=(n,), dtype=float if numeric[c] else h5py.string_dtype()) for c in cols
        }
        met = f.create_group("metrics")
        names = [m for m in METRICS if m in shape.tails]
        msets = {m: met.create_dataset(m, shape=(n, J, *shape.tails[m]), dtype=float, fillvalue=np.nan) for m in names}
        block: list[Row] = []

        def flush(start: int) -> None:
            rows_cells = [cells(r) for r in block]
            for j, c in enumerate(cols):
                values = [rc[j] for rc in rows_cells]
                if numeric[c]:
                    sets[c][start : start + len(block)] = np.asarray(values, dtype=float)
                else:
                    sets[c][start : start + len(block)] = [_csv_text(v) for v in values]
            for m in names:
                tail = shape.tails[m]
                out = np.full((len(block), J, *tail), np.nan)
                for i, r in enumerate(block):
                    got = r.metrics.get(m)
                    if got is not None and got.size and got.shape[1:] == tail:
                        out[i, : got.shape[0]] = got
                msets[m][start : start + len(block)] = out

        start = 0
        for r in _spooled(spool):
            block.append(r)
            if len(block) >= H5_BLOCK:
                flush(start)
                start += len(block)
                block = []
        if block:
            flush(start)


@dataclass
class SummaryTable:
    """``summary.h5`` read back: columns by name and per-iteration metrics."""

    columns: list[str]
    keys: list[str]
    table: dict[str, np.ndarray]
    metrics: dict[str, np.ndarray]
    attrs: dict[str, Any]

    def __len__(self) -> int:
        return int(self.attrs.get("n_points", 0))


def read_summary(path: Path) -> SummaryTable:
    """Read ``summary.h5`` (see the module docstring).

    Raises
    ------
    ResultsFileError
        When it is missing or not a sweep summary.
    """
    if not path.is_file():
        raise ResultsFileError(f"No sweep summary '{path}'. Fix: run or resume the sweep (ailc sweep --resume DIR).")
    try:
        with h5py.File(path, "r") as f:
            cols = json.loads(f.attrs["columns"])
            table = {}
            for c in cols:
                d = f["table"][c]
                table[c] = d.asstr()[...] if h5py.check_string_dtype(d.dtype) else d[...]
            attrs = {k: (v.decode() if isinstance(v, bytes) else v) for k, v in f.attrs.items()}
            return SummaryTable(
                cols, json.loads(f.attrs["keys"]), table, {k: d[...] for k, d in f["metrics"].items()}, attrs
            )
    except (OSError, KeyError, ValueError) as exc:
        raise ResultsFileError(
            f"Cannot read sweep summary '{path}' ({exc}). Fix: rebuild it with ailc sweep --resume DIR."
        ) from None
