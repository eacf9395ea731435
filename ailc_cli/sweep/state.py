"""The sweep's state in ``DIR/sweep.db``: a SQLite database, written by the coordinator alone (issue 22).

Before issue 22 the state was one YAML file (``sweep.yaml`` format 1),
rewritten whole on every event (quadratic in the points) and searched
linearly. Now ``sweep.yaml`` is a short stub of format 2 (an older ailc
refuses it by that version) and the state is here, read with the standard
library's :mod:`sqlite3`:

- ``meta(key, value)``: the folder's header as JSON values: ``base``,
  ``definition``, ``keys``, ``threshold``, ``coordinator``, ``created_utc``,
  ``updated_utc``.
- ``points``: one row per point in the sweep's order (``seq``), its ``id``
  unique (indexed: a point is found without a scan), ``sha256``, ``file``,
  ``status``, ``message``, ``iterations_completed``, ``wall_time``,
  ``worker``, ``resumed_from``, ``sample``, and as JSON ``vals`` (its swept
  values), ``labels``, ``inputs`` (robot and table files: sha256),
  ``metrics`` (per-iteration metrics of a point that keeps no file:
  name -> values), ``extra`` (any other key of its entry) and ``idx``.
- ``idx`` is the point's index in the sweep's lazy plan for a point
  *streamed*: reached one at a time by a sweep of more than
  :data:`~.prepare.CHECK_ALL` points (:meth:`~.prepare.Prepared.iter_run`),
  whose ``seq`` is then :data:`STREAM_BASE` plus it; ``NULL`` for a point
  *listed* (validated before the start, or kept from an earlier sweep of
  the folder), whose ``seq`` is its place in the list. The coordinator
  holds a listed point's entry for the whole run, a streamed one's only
  while it runs: once its final status is committed it is dropped, and a
  resume of the same sweep reads just each streamed row's index and status
  (:func:`read_stream`), so the coordinator's memory does not grow with
  the points (issue 22).
- ``skipped``: the refused points (``skipped_invalid``), one JSON record a row.

``PRAGMA user_version`` is :data:`SCHEMA_VERSION` and ``application_id``
:data:`APPLICATION_ID`. Schema 1 (no ``idx``; ailc before streamed points)
is read as it is, and its first writer adds the column; a file that is not SQLite, is damaged, or has
another schema is refused with one paragraph naming it and the fix
(:class:`~.spec.SweepError`, exit code 2; issue 20's bounded reads).

**Journal mode** (:func:`journal_mode_for`): WAL on a local file system
(readers never block the writer); on a network file system (NFS, SMB/CIFS,
Lustre, GPFS, Ceph, ...; read from ``/proc/self/mountinfo``), where WAL's
shared memory does not work across machines, the rollback journal
(``DELETE``). Both with ``synchronous=FULL``, so a committed batch is on
disk. ``AILC_SWEEP_JOURNAL=wal|delete`` overrides the choice. When the
coordinator ends normally, a WAL database is checkpointed and set back to
``DELETE``, so a finished folder is one file that readers open read-only.

Readers (``ailc report``, ``ailc export``, ``--dry-run``) open the
database read-only (``mode=ro``) and write nothing.
"""

from __future__ import annotations

import json
import os
import sqlite3
from collections.abc import Generator, Iterable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Any
from urllib.parse import quote

from ..storage.bounds import gib, memory_problem
from .spec import SweepError

DB_NAME = "sweep.db"
#: The database's schema (``PRAGMA user_version``): 2 adds ``points.idx``. A file of another is refused.
SCHEMA_VERSION = 2
#: The schemas read: 1 (no ``idx``: every point listed) is upgraded in place by its first writer.
READABLE_SCHEMAS = (1, 2)
#: ``seq`` of streamed point ``i`` is ``STREAM_BASE + i``: after every listed point (``seq`` their place).
STREAM_BASE = 1 << 40
#: The statuses of a finished point (a resume does not run it again).
FINISHED_STATUSES = ("complete", "diverged")
#: ``PRAGMA application_id`` of a sweep database ("AILS").
APPLICATION_ID = 0x41494C53
#: Points written per ``executemany`` call of a full write.
CHUNK = 10_000
#: File systems on which WAL is not used (its shared-memory index needs one machine's memory).
NETWORK_FS = (
    "nfs",
    "nfs4",
    "cifs",
    "smb3",
    "smbfs",
    "ncpfs",
    "afs",
    "9p",
    "lustre",
    "gpfs",
    "ceph",
    "glusterfs",
    "beegfs",
    "fuse.sshfs",
    "fuse.glusterfs",
    "fuse.ceph",
    "fuse.s3fs",
    "fuse.gcsfuse",
    "panfs",
    "orangefs",
    "pvfs2",
)
JOURNAL_ENV = "AILC_SWEEP_JOURNAL"

#: Entry keys with a column of their own; any other goes to ``extra``.
COLUMNS = (
    "id",
    "sha256",
    "file",
    "status",
    "message",
    "iterations_completed",
    "wall_time",
    "worker",
    "resumed_from",
    "sample",
)
JSON_COLUMNS = {"values": "vals", "labels": "labels", "inputs": "inputs"}
OWN_KEYS = {*COLUMNS, *JSON_COLUMNS, "metrics", "metrics_stored", "index"}

SCHEMA = f"""
CREATE TABLE meta (key TEXT PRIMARY KEY, value TEXT NOT NULL);
CREATE TABLE points (
    seq INTEGER PRIMARY KEY,
    id TEXT NOT NULL UNIQUE,
    sha256 TEXT NOT NULL,
    file TEXT NOT NULL,
    status TEXT NOT NULL,
    message TEXT NOT NULL DEFAULT '',
    iterations_completed INTEGER NOT NULL DEFAULT 0,
    wall_time REAL,
    worker TEXT,
    resumed_from INTEGER,
    sample INTEGER,
    vals TEXT NOT NULL,
    labels TEXT,
    inputs TEXT,
    extra TEXT,
    metrics TEXT,
    idx INTEGER
);
CREATE INDEX points_idx ON points (idx) WHERE idx IS NOT NULL;
CREATE TABLE skipped (seq INTEGER PRIMARY KEY, record TEXT NOT NULL);
PRAGMA user_version = {SCHEMA_VERSION};
PRAGMA application_id = {APPLICATION_ID};
"""

_UPSERT = (
    "INSERT INTO points (seq, id, sha256, file, status, message, iterations_completed, wall_time, worker, "
    "resumed_from, sample, vals, labels, inputs, extra, metrics, idx) "
    "VALUES (?1, ?2, ?3, ?4, ?5, ?6, ?7, ?8, ?9, ?10, ?11, ?12, ?13, ?14, ?15, ?16, ?18) "
    "ON CONFLICT(id) DO UPDATE SET seq=excluded.seq, sha256=excluded.sha256, file=excluded.file, "
    "status=excluded.status, message=excluded.message, iterations_completed=excluded.iterations_completed, "
    "wall_time=excluded.wall_time, worker=excluded.worker, resumed_from=excluded.resumed_from, "
    "sample=excluded.sample, vals=excluded.vals, labels=excluded.labels, inputs=excluded.inputs, "
    "extra=excluded.extra, metrics=CASE WHEN ?17 THEN excluded.metrics ELSE points.metrics END, idx=excluded.idx"
)
_SELECT = (
    "SELECT id, sha256, file, status, message, iterations_completed, wall_time, worker, resumed_from, sample, "
    "vals, labels, inputs, extra, metrics IS NOT NULL, {idx}{metrics} FROM points {where}ORDER BY seq"
)


def _select(version: int, with_metrics: bool, where: str = "") -> str:
    """The rows' query (``where``: a condition on them); a schema-1 database has no ``idx`` (every point listed)."""
    return _SELECT.format(
        idx="idx" if version >= 2 else "NULL",
        metrics=", metrics" if with_metrics else "",
        where=f"WHERE {where} " if where else "",
    )


_UNSET = object()


def point_file(point_id: str) -> str:
    """A point's file relative to the sweep folder: ``points/<id[:2]>/<id>.h5``.

    By the id's first two hex digits: at most 256 sub-folders, so a folder
    holds about 10^4 files at 2.5 million points (issue 22). Folders of
    format 1 kept them flat (``points/<id>.h5``); those still read, and a
    resume moves them (:func:`~.manifest.migrate_layout`).
    """
    return f"points/{point_id[:2]}/{point_id}.h5"


# ------------------------------------------------------------------ where the folder lives
def _unescape(field: str) -> str:
    """A mountinfo path: spaces, tabs, newlines and backslashes are octal escapes (``\\040``)."""
    out, i = [], 0
    while i < len(field):
        if field[i] == "\\" and i + 4 <= len(field) and field[i + 1 : i + 4].isdigit():
            out.append(chr(int(field[i + 1 : i + 4], 8)))
            i += 4
        else:
            out.append(field[i])
            i += 1
    return "".join(out)


def filesystem_type(path: Path, mountinfo: str | None = None) -> str:
    """The type of the file system holding ``path`` (``ext4``, ``nfs4``, ...; ``""`` when unknown).

    Read from ``/proc/self/mountinfo`` (Linux): the mount whose mount point
    is the longest prefix of the resolved path. ``mountinfo`` replaces the
    file's text (tests).
    """
    if mountinfo is None:
        try:
            mountinfo = Path("/proc/self/mountinfo").read_text()
        except OSError:
            return ""
    target = str(Path(path).resolve())
    best, fstype = -1, ""
    for line in mountinfo.splitlines():
        left, sep, right = line.partition(" - ")
        fields = left.split()
        if not sep or len(fields) < 5 or not right.split():
            continue
        mount = _unescape(fields[4])
        inside = target == mount or target.startswith(mount.rstrip("/") + "/")
        if inside and len(mount) >= best:  # the later of two equal mount points is the one in effect
            best, fstype = len(mount), right.split()[0]
    return fstype


def journal_mode_for(folder: Path, mountinfo: str | None = None) -> str:
    """``"wal"`` on a local file system, ``"delete"`` on a network one (:data:`NETWORK_FS`); see the docstring.

    ``AILC_SWEEP_JOURNAL`` (``wal`` or ``delete``) overrides the choice.
    """
    forced = os.environ.get(JOURNAL_ENV, "").strip().lower()
    if forced in ("wal", "delete", "truncate"):
        return forced
    fstype = filesystem_type(folder, mountinfo)
    network = fstype in NETWORK_FS or fstype.startswith("nfs") or fstype.startswith("fuse.")
    return "delete" if network else "wal"


# ------------------------------------------------------------------ errors
def damaged(path: Path, what: str) -> SweepError:
    """The refusal of a database that cannot be read (one paragraph: the file, what is wrong, the fix)."""
    return SweepError(
        f"Cannot read the sweep state '{path}': {what} Fix: restore the folder from a copy; or move "
        f"'{path.name}' and 'sweep.yaml' aside and run the same 'ailc sweep' command again with "
        f"-o {path.parent}: finished point files are found and kept, so only points without a finished "
        "file are run again."
    )


def _describe(exc: sqlite3.Error) -> str:
    text = str(exc)
    if "not a database" in text or "malformed" in text:
        return f"it is not a readable SQLite database ({text})."
    return f"SQLite says: {text}."


# ------------------------------------------------------------------ rows
def _json(value: Any) -> str | None:
    return None if value is None else json.dumps(value, separators=(",", ":"))


def _row(seq: int, e: dict[str, Any]) -> tuple:
    extra = {k: v for k, v in e.items() if k not in OWN_KEYS}
    metrics = e.get("metrics", _UNSET)
    return (
        seq,
        e["id"],
        e["sha256"],
        e["file"],
        e["status"],
        e.get("message") or "",
        int(e.get("iterations_completed") or 0),
        e.get("wall_time"),
        e.get("worker"),
        e.get("resumed_from"),
        e.get("sample"),
        _json(e.get("values") or {}),
        _json(e.get("labels")),
        _json(e.get("inputs")),
        _json(extra) if extra else None,
        None if metrics is _UNSET else _json(metrics),
        metrics is not _UNSET,
        e.get("index"),
    )


def row_seq(position: int, e: dict[str, Any]) -> int:
    """The ``seq`` of an entry: a streamed one's :data:`STREAM_BASE` plus its index, a listed one's ``position``."""
    index = e.get("index")
    return position if index is None else STREAM_BASE + int(index)


def _entry(row: tuple, with_metrics: bool, decoded: tuple | None = None) -> dict[str, Any]:
    """The manifest entry of a row; ``decoded``: its ``vals``, ``labels``, ``inputs``, ``extra`` already parsed."""
    (pid, sha, file, status, message, its, wall, worker, resumed, sample, vals, labels, inputs, extra, has, idx) = row[
        :16
    ]
    if decoded is None:
        decoded = tuple(None if v is None else json.loads(v) for v in (vals, labels, inputs, extra))
    e: dict[str, Any] = {
        "id": pid,
        "sha256": sha,
        "file": file,
        "values": decoded[0],
        "status": status,
        "message": message,
        "iterations_completed": its,
        "wall_time": wall,
    }
    if worker is not None:
        e["worker"] = worker
    if resumed is not None:
        e["resumed_from"] = resumed
    if sample is not None:
        e["sample"] = sample
    if labels is not None:
        e["labels"] = decoded[1]
    if inputs is not None:
        e["inputs"] = decoded[2]
    if extra is not None:
        e.update(decoded[3])
    if idx is not None:
        e["index"] = idx
    if has:
        e["metrics_stored"] = True  # the metrics stay in the database unless asked for (:func:`iter_points`)
        if with_metrics:
            e["metrics"] = json.loads(row[16])
    return e


def _entries(rows: list[tuple], with_metrics: bool) -> list[dict[str, Any]]:
    """The entries of many rows, their JSON cells parsed by one :func:`json.loads` a column (not one a cell:
    the call's own cost dominates small cells; issue 22's resume of 10^6 points)."""
    columns = []
    for j in (10, 11, 12, 13):
        cells = [r[j] or "null" for r in rows]
        columns.append(json.loads("[" + ",".join(cells) + "]") if cells else [])
    return [_entry(r, with_metrics, d) for r, d in zip(rows, zip(*columns, strict=True), strict=True)]


# ------------------------------------------------------------------ reading
def connect_readonly(path: Path) -> sqlite3.Connection:
    """Open ``path`` read-only (``mode=ro``): nothing in the folder is written.

    Except after a coordinator was killed mid-commit in rollback-journal mode (a network file system): its
    hot ``sweep.db-journal`` must be rolled back before anyone can read, which a read-only connection may
    not do, so then the database is opened for writing, and SQLite's first read restores the last commit.
    """
    path = Path(path).resolve()
    if Path(f"{path}-journal").exists():
        return sqlite3.connect(str(path), timeout=30)
    return sqlite3.connect(f"file:{quote(str(path))}?mode=ro", uri=True, timeout=30)


def check_database(con: sqlite3.Connection, path: Path) -> int:
    """Refuse a file that is not a sweep database of a schema this ailc reads, or is cut short; its schema.

    Raises
    ------
    SweepError
    """
    app, version = con.execute("PRAGMA application_id").fetchone()[0], con.execute("PRAGMA user_version").fetchone()[0]
    if app != APPLICATION_ID:
        raise damaged(path, "it is an SQLite database, but not a sweep's (its application_id differs).")
    if version > SCHEMA_VERSION:
        raise SweepError(
            f"The sweep state '{path}' has schema version {version}, newer than this ailc reads "
            f"({SCHEMA_VERSION}). Fix: upgrade ailc."
        )
    if version not in READABLE_SCHEMAS:
        raise damaged(path, f"its schema version {version} is not one this ailc wrote ({SCHEMA_VERSION}).")
    wal = Path(f"{path}-wal")
    if not wal.exists() or wal.stat().st_size == 0:  # without a WAL the file holds every page it counts
        pages, size = con.execute("PRAGMA page_count").fetchone()[0], con.execute("PRAGMA page_size").fetchone()[0]
        if path.stat().st_size < pages * size:
            raise damaged(path, f"it is cut short ({path.stat().st_size} bytes of {pages * size}).")
    return int(version)


#: Memory a read of the state takes per byte of ``sweep.db`` (and its WAL): measured 1.3 without the metrics
#: and 6.2 with them (2,000 points of benchmarks/small_points.yaml, tracemalloc); 10 leaves room.
MEMORY_PER_BYTE = 10


def _memory_check(path: Path, share: float = 1.0) -> None:
    """Refuse a state whose read would not fit the available memory (issue 20), before any row is read.

    ``share``: the part of the rows read (the listed ones of a resume, :func:`read_state`'s ``listed_only``).
    """
    size = path.stat().st_size
    wal = Path(f"{path}-wal")
    if wal.exists():
        size += wal.stat().st_size
    size = int(size * share)
    problem = memory_problem(MEMORY_PER_BYTE * size, f"Reading the sweep state '{path}' ({gib(size)} on disk)")
    if problem:
        raise SweepError(
            f"{problem} Fix: read the folder on a machine with more free memory; a sweep state this large holds "
            "millions of points or a damaged file (a sweep state takes about 1 KiB a point)."
        )


def read_state(
    path: Path, with_metrics: bool = False, listed_only: bool = False
) -> tuple[dict[str, Any], list[dict[str, Any]], list[dict]]:
    """``(header, points, skipped)`` of the database at ``path``, read-only.

    ``points`` are manifest entries (dicts) in the sweep's order; a point
    with stored metrics has ``metrics_stored: True``, and its ``metrics``
    only with ``with_metrics``; a streamed point has its plan ``index``.
    ``listed_only``: the listed points alone (a coordinator's resume; the
    streamed ones are :func:`read_stream`'s).

    Raises
    ------
    SweepError
        Missing, not SQLite, damaged, or of another schema (:func:`damaged`).
    """
    path = Path(path)
    if not path.is_file():
        raise damaged(path, "no such file (the folder's sweep.yaml says its state is there).")
    try:
        with open(path, "rb") as fh:
            magic = fh.read(16)
        if magic != b"SQLite format 3\x00":
            raise damaged(path, "it is not an SQLite database (its first bytes differ).")
        if not listed_only:
            _memory_check(path)  # before the database is opened
        con = connect_readonly(path)
        try:
            version = check_database(con, path)
            listed_only = listed_only and version >= 2
            if listed_only:  # the listed rows' share of the file, by two counts
                rows, listed = con.execute("SELECT count(*), count(*) - count(idx) FROM points").fetchone()
                _memory_check(path, listed / rows if rows else 1.0)
            header = {k: json.loads(v) for k, v in con.execute("SELECT key, value FROM meta")}
            sql = _select(version, with_metrics, "idx IS NULL" if listed_only else "")
            points = []
            cursor = con.execute(sql)
            while block := cursor.fetchmany(CHUNK):
                points.extend(_entries(block, with_metrics))
            skipped = [json.loads(r[0]) for r in con.execute("SELECT record FROM skipped ORDER BY seq")]
        finally:
            con.close()
    except sqlite3.Error as exc:
        raise damaged(path, _describe(exc)) from None
    except (ValueError, TypeError) as exc:  # a JSON cell that is not JSON
        raise damaged(path, f"a stored value is not JSON ({exc}).") from None
    return header, points, skipped


def read_header(path: Path) -> dict[str, Any]:
    """The ``meta`` table alone (``coordinator``, ``base``, ...): no point is read (a busy folder's message)."""
    try:
        con = connect_readonly(path)
        try:
            check_database(con, Path(path))
            return {k: json.loads(v) for k, v in con.execute("SELECT key, value FROM meta")}
        finally:
            con.close()
    except sqlite3.Error as exc:
        raise damaged(Path(path), _describe(exc)) from None


def iter_points(
    path: Path, with_metrics: bool = True, where: str = "", args: tuple = ()
) -> Generator[dict[str, Any], None, None]:
    """The points of the database at ``path`` one at a time, in order (a stream: the summary's source).

    ``where``: an SQL condition on the rows (with ``args``), e.g. ``"idx IS NOT NULL"`` for the streamed ones.
    """
    try:
        con = connect_readonly(path)
        try:
            version = check_database(con, Path(path))
            if version < 2 and "idx" in where:
                return  # schema 1 has no streamed point
            for r in con.execute(_select(version, with_metrics, where), args):
                yield _entry(r, with_metrics)
        finally:
            con.close()
    except sqlite3.Error as exc:
        raise damaged(Path(path), _describe(exc)) from None
    except (ValueError, TypeError) as exc:  # a JSON cell that is not JSON
        raise damaged(Path(path), f"a stored value is not JSON ({exc}).") from None


@dataclass
class Stream:
    """What a coordinator keeps of a sweep's streamed rows: a flag per plan index, not an entry (issue 22).

    Attributes
    ----------
    done : bytearray
        ``done[i]`` is 1 when streamed point ``i`` is finished (:data:`FINISHED_STATUSES`) or refused, so
        that the lazy plan passes it without planning it again: one byte a point.
    finished : int
        The finished streamed rows.
    rows : int
        Every streamed row (an unfinished one is planned again when reached, and its row replaced).
    inputs : set of (str, str)
        Every (file, SHA-256) a streamed row recorded reading: checked against the files as they are now.
    """

    done: bytearray
    finished: int
    rows: int
    inputs: set[tuple[str, str]]

    def mark(self, index: int) -> None:
        """Flag ``index`` as passed (a refused point), growing the flags if needed."""
        if index >= len(self.done):
            self.done.extend(bytes(index + 1 - len(self.done)))
        self.done[index] = 1

    def passed(self, index: int) -> bool:
        return index < len(self.done) and self.done[index] == 1


def read_stream(path: Path) -> Stream | None:
    """The streamed rows of the database at ``path`` as a :class:`Stream` (``None``: it has none).

    Reads one integer a finished row (about 0.3 s for 10^6 rows), so a resume of a large sweep reads its
    state in seconds (issue 22).
    """
    try:
        con = connect_readonly(path)
        try:
            if check_database(con, Path(path)) < 2:
                return None
            rows, top = con.execute("SELECT count(*), max(idx) FROM points WHERE idx IS NOT NULL").fetchone()
            if not rows:
                return None
            done = bytearray(int(top) + 1)
            finished = 0
            marks = ",".join("?" * len(FINISHED_STATUSES))
            cursor = con.execute(
                f"SELECT idx FROM points WHERE idx IS NOT NULL AND status IN ({marks})", FINISHED_STATUSES
            )
            while block := cursor.fetchmany(CHUNK):
                for (i,) in block:
                    done[i] = 1
                finished += len(block)
            inputs: set[tuple[str, str]] = set()
            for (cell,) in con.execute(
                "SELECT DISTINCT inputs FROM points WHERE idx IS NOT NULL AND inputs IS NOT NULL"
            ):
                inputs.update((str(f), str(d)) for f, d in json.loads(cell).items())
        finally:
            con.close()
    except sqlite3.Error as exc:
        raise damaged(Path(path), _describe(exc)) from None
    except (ValueError, TypeError, AttributeError) as exc:
        raise damaged(Path(path), f"a stored value is not what ailc wrote ({exc}).") from None
    return Stream(done, finished, int(rows), inputs)


def count_statuses(path: Path) -> dict[str, int]:
    """The number of points per status in the database at ``path`` (an SQL count; no row is read)."""
    try:
        con = connect_readonly(path)
        try:
            check_database(con, Path(path))
            return {str(s): int(n) for s, n in con.execute("SELECT status, count(*) FROM points GROUP BY status")}
        finally:
            con.close()
    except sqlite3.Error as exc:
        raise damaged(Path(path), _describe(exc)) from None


# ------------------------------------------------------------------ writing
class StateWriter:
    """The coordinator's connection to ``sweep.db`` (its one writer, under the folder's lock).

    Parameters
    ----------
    path : Path
    fresh : bool
        Replace any database there (a folder whose ``sweep.yaml`` does not
        name it yet: a stale file of a killed first write or migration).
    """

    def __init__(self, path: Path, fresh: bool) -> None:
        self.path = Path(path)
        if fresh:
            for suffix in ("", "-wal", "-shm", "-journal"):
                Path(f"{self.path}{suffix}").unlink(missing_ok=True)
        self.mode = journal_mode_for(self.path.parent)
        try:
            self.con = sqlite3.connect(str(self.path), timeout=30, isolation_level=None)
            version = SCHEMA_VERSION if fresh else check_database(self.con, self.path)
            self.con.execute(f"PRAGMA journal_mode={self.mode}")
            self.con.execute("PRAGMA synchronous=FULL")
            if fresh:
                self.con.executescript(SCHEMA)
            elif version < SCHEMA_VERSION:  # schema 1: every point listed; streamed points need their index
                self.con.executescript(
                    "BEGIN IMMEDIATE; ALTER TABLE points ADD COLUMN idx INTEGER; "
                    "CREATE INDEX points_idx ON points (idx) WHERE idx IS NOT NULL; "
                    f"PRAGMA user_version = {SCHEMA_VERSION}; COMMIT;"
                )
        except sqlite3.Error as exc:
            raise damaged(self.path, _describe(exc)) from None

    @contextmanager
    def _transaction(self) -> Iterator[sqlite3.Connection]:
        """One write transaction, durable when the block ends; a failure rolls it back and is refused with the fix."""
        con = self.con
        try:
            con.execute("BEGIN IMMEDIATE")
            yield con
            con.execute("COMMIT")
        except sqlite3.Error as exc:
            if con.in_transaction:
                con.execute("ROLLBACK")
            raise SweepError(
                f"Cannot write the sweep state '{self.path}' ({exc}). Fix: free disk space or check the folder's "
                "file system, then resume with 'ailc sweep --resume DIR' (finished point files are kept)."
            ) from None

    def stored_index(self, point_id: str) -> tuple[bool, int | None]:
        """``(found, idx)`` of the row of ``point_id`` (an indexed lookup: a duplicate's check, not a scan)."""
        try:
            row = self.con.execute("SELECT idx FROM points WHERE id = ?", (point_id,)).fetchone()
        except sqlite3.Error as exc:
            raise damaged(self.path, _describe(exc)) from None
        return (False, None) if row is None else (True, row[0])

    def write(
        self,
        header: dict[str, Any],
        points: list[dict[str, Any]],
        indices: Iterable[int],
        total: int,
        skipped: list[dict[str, Any]],
        skipped_from: int,
        full: bool = False,
        streamed: Iterable[dict[str, Any]] = (),
        keep_streamed: bool = True,
    ) -> None:
        """Write the header, the listed points at ``indices`` (0-based positions), the ``streamed`` entries,
        and the refused records from ``skipped_from``, in one transaction; drop listed points beyond
        ``total``. Durable on return.

        Rows are matched by point id, so a stored ``metrics`` cell survives an entry that does not carry it.
        ``full``: ``indices`` are every listed point, perhaps in another order than the stored one (a
        ``--force`` rebuild): the stored rows are first moved out of the way (negative ``seq``), and those
        no entry names any more are dropped; the streamed rows too unless ``keep_streamed`` (the folder's
        sweep goes on: its streamed rows stay in the database only). A streamed entry replaces the row of
        its plan index (one of an earlier hash of that point, say).
        """
        with self._transaction() as con:
            if full:
                con.execute(
                    "UPDATE points SET seq = -seq - 1" + (" WHERE seq < ?" if keep_streamed else ""),
                    (STREAM_BASE,) if keep_streamed else (),
                )
            con.executemany(
                "INSERT OR REPLACE INTO meta (key, value) VALUES (?, ?)",
                [(k, _json(v) or "null") for k, v in header.items()],
            )
            batch: list[tuple] = []
            for i in indices:
                batch.append(_row(i, points[i]))
                if len(batch) >= CHUNK:
                    con.executemany(_UPSERT, batch)
                    batch = []
            if batch:
                con.executemany(_UPSERT, batch)
            con.execute("DELETE FROM points WHERE (seq >= ? AND seq < ?) OR seq < 0", (total, STREAM_BASE))
            for e in streamed:
                row = _row(row_seq(0, e), e)
                con.execute("DELETE FROM points WHERE seq = ? AND id != ?", (row[0], row[1]))
                con.execute(_UPSERT, row)
            if skipped_from == 0:
                con.execute("DELETE FROM skipped")
            con.executemany(
                "INSERT OR REPLACE INTO skipped (seq, record) VALUES (?, ?)",
                [(i, _json(skipped[i])) for i in range(skipped_from, len(skipped))],
            )

    def requeue(self, lost: Iterable[tuple[str, str]]) -> int:
        """Set the rows of ``lost`` (``(id, message)``) ``pending`` with that message, in one transaction.

        A streamed point's finished row is passed by a resume without its file being opened
        (:meth:`Stream.passed`); when the summary finds that file gone or damaged, this row makes the next
        resume run the point again. Returns the rows changed.
        """
        with self._transaction() as con:
            n = 0
            for point_id, message in lost:
                n += con.execute(
                    "UPDATE points SET status = 'pending', message = ?, iterations_completed = 0 WHERE id = ?",
                    (message, point_id),
                ).rowcount
        return n

    def close(self) -> None:
        """Checkpoint a WAL database back into one file (``DELETE`` mode), then close."""
        try:
            if self.mode == "wal":
                self.con.execute("PRAGMA wal_checkpoint(TRUNCATE)")
                self.con.execute("PRAGMA journal_mode=DELETE")
        except sqlite3.Error:
            pass  # a reader holds the WAL: it stays, and the next writer or reader goes on with it
        finally:
            self.con.close()


__all__ = [
    "DB_NAME",
    "SCHEMA_VERSION",
    "STREAM_BASE",
    "StateWriter",
    "Stream",
    "count_statuses",
    "damaged",
    "filesystem_type",
    "iter_points",
    "journal_mode_for",
    "point_file",
    "read_state",
    "read_stream",
    "row_seq",
]
