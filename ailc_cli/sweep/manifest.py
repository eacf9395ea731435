"""The sweep manifest: base config, definition, points and their status, in ``DIR/sweep.db`` (:mod:`.state`).

Only the coordinating process writes it, holding the folder's lock
(:mod:`.lock`). A point is recorded as finished only once its file is on
disk, and each save is one SQLite transaction, durable when it returns
(issue 22). ``DIR/sweep.yaml`` is a stub of format :data:`FORMAT_VERSION`
(2) naming the database, so an older ailc, which reads format 1, refuses
the folder instead of misreading it. A folder of format 1 (the whole
manifest in ``sweep.yaml``, ailc before issue 22) is read as it is, without
writing, and migrated by its first resume (:func:`migrate_layout`, then the
first :meth:`Manifest.save`). The entries, as in format 1::

    created_utc, updated_utc
    base: {path, sha256, config}      # config: the base as plain data, set applied
    definition: {grid, zip, repeat, set, axes, iterations_to}   # of the latest command
    keys: [dotted keys]               # every key swept so far, in column order
    threshold: 1.0e-05                # of first_iter_<headline>_below; null: each headline's default
    coordinator: {host, pid, started_utc}   # the latest process that ran the sweep (see .lock)
    points:
      - {id, sha256, file, values, status, message, iterations_completed, wall_time, worker, resumed_from,
         labels (axes only), inputs (robot and table files read again on resume: {path: sha256}),
         sample (sampled points), metrics (points without a file: per-iteration metrics)}
    skipped_invalid: [{values, error, labels (a sweep with axes only)}]

``status`` is one of ``pending``, ``running``, ``complete``, ``diverged``,
``interrupted`` or ``failed``; the point files stay the truth for the
listed points (a resumed sweep re-reads them).

A sweep of more than :data:`~.prepare.CHECK_ALL` points *streams* its
points (:mod:`.state`): the manifest holds a streamed point's entry (with
its plan ``index``) only from the moment the lazy plan reaches it until its
final status is committed (:meth:`Manifest.add_streamed`, :meth:`Manifest.save`),
and a resume of the same sweep keeps one flag per plan index
(:class:`~.state.Stream`), so the coordinator's memory grows with the points
in flight, not with the points (issue 22). A finished streamed point is
taken from its row on resume: its file is not read again (reading 10^6
files is not "seconds"). :attr:`Manifest.points` are the listed points
only; :meth:`Manifest.counts` and :meth:`Manifest.unfinished` count and list
the streamed ones from the database. A point's file is ``points/<id[:2]>/<id>.h5``
(:func:`point_file`), at most 256 sub-folders of about N/256 files each; a
folder of format 1 kept them flat in ``points/``.
"""

from __future__ import annotations

import os
from contextlib import closing
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

from ..config.safe_yaml import load_yaml
from ..durable import atomic_write_bytes, fsync_dir, make_dirs_durably
from ..errors import ConfigError
from ..storage.provenance import utc_now
from .spec import SweepError, variant_keys
from .state import (
    DB_NAME,
    StateWriter,
    Stream,
    count_statuses,
    damaged,
    iter_points,
    point_file,
    read_state,
    read_stream,
)
from .summary_columns import DEFAULT_ITERATIONS_TO

MANIFEST = "sweep.yaml"
#: 2: the state is in ``sweep.db`` (issue 22); 1: the whole manifest in ``sweep.yaml``. An ailc of format 1
#: refuses a folder of format 2 by this number ("newer than this ailc reads").
FORMAT_VERSION = 2
#: The format of the folders of ailc before issue 22, read (and migrated on resume) by this one.
YAML_FORMAT = 1
POINT_STATUSES = ("pending", "running", "complete", "diverged", "interrupted", "failed")


@dataclass
class Manifest:
    """Everything a sweep directory records about its sweep (see the module docstring)."""

    base_path: str
    base_sha256: str
    base_config: dict[str, Any]
    definition: dict[str, Any]
    keys: list[str]
    #: of every point's ``first_iter_<headline>_below``; ``None``: each headline's default (a sweep mixing kinds
    #: whose headlines differ, and no threshold given; see :func:`~ailc_cli.sweep.prepare.prepare_sweep`)
    threshold: float | None
    points: list[dict[str, Any]] = field(default_factory=list)
    skipped_invalid: list[dict[str, Any]] = field(default_factory=list)
    created_utc: str = field(default_factory=utc_now)
    updated_utc: str = ""
    coordinator: dict[str, Any] = field(default_factory=dict)
    #: the format the folder holds on disk (``None``: nothing yet); a save below :data:`FORMAT_VERSION` migrates
    stored_format: int | None = field(default=None, repr=False, compare=False)
    #: the folder's streamed rows as flags (a resume of a lazy sweep), kept in the database only
    stream: Stream | None = field(default=None, repr=False, compare=False)
    #: ``False``: the next full save drops the folder's streamed rows (a ``--force`` rebuild for a new base)
    keep_streamed: bool = field(default=True, repr=False, compare=False)
    _writer: StateWriter | None = field(default=None, repr=False, compare=False)
    _folder: Path | None = field(default=None, repr=False, compare=False)
    _live: dict[str, dict[str, Any]] = field(default_factory=dict, repr=False, compare=False)
    _index: dict[str, int] = field(default_factory=dict, repr=False, compare=False)
    _dirty: set[int] = field(default_factory=set, repr=False, compare=False)
    _saved_points: int = field(default=-1, repr=False, compare=False)  # -1: write every point on the next save
    _saved_skipped: int = field(default=0, repr=False, compare=False)

    # ------------------------------------------------------------ points
    def entry(self, point_id: str) -> dict[str, Any]:
        """The entry of ``point_id`` (``KeyError`` if absent), by an index, not a scan; a streamed one while held."""
        live = self._live.get(point_id)
        if live is not None:
            return live
        i = self._index.get(point_id)
        if i is None or i >= len(self.points) or self.points[i]["id"] != point_id:
            self._index = {e["id"]: n for n, e in enumerate(self.points)}  # entries were added or renamed
            i = self._index.get(point_id)
            if i is None:
                raise KeyError(point_id)
        return self.points[i]

    def touch(self, point_id: str) -> None:
        """Mark an entry changed outside :meth:`set_status`, for the next :meth:`save`."""
        self.entry(point_id)
        if point_id not in self._live:  # a held streamed entry is written by every save
            self._dirty.add(self._index[point_id])

    def add_streamed(self, entry: dict[str, Any]) -> None:
        """Hold a streamed point's entry (it has its plan ``index``) until a save commits its final status."""
        if entry.get("index") is None:
            raise ValueError("a streamed entry needs its plan index")
        self._live[entry["id"]] = entry

    def held(self) -> list[dict[str, Any]]:
        """Every entry in memory: the listed points and the streamed ones held (in flight, or not saved yet)."""
        return [*self.points, *self._live.values()]

    def stored_index(self, point_id: str) -> tuple[bool, int | None]:
        """``(found, index)`` of a streamed point held or a row in the database (``index`` ``None``: a listed
        point's row). The listed points in memory are the caller's to check (:attr:`points`)."""
        live = self._live.get(point_id)
        if live is not None:
            return True, live.get("index")
        if self._writer is not None:
            return self._writer.stored_index(point_id)
        return False, None

    def ids(self) -> set[str]:
        return {e["id"] for e in self.points}

    def set_status(self, point_id: str, status: str, message: str = "", **extra: Any) -> None:
        """Record a point's status (one of :data:`POINT_STATUSES`) and optional fields."""
        if status not in POINT_STATUSES:
            raise ValueError(f"unknown point status {status!r}")
        e = self.entry(point_id)
        e["status"] = status
        e["message"] = message
        e.update(extra)
        if point_id not in self._live:
            self._dirty.add(self._index[point_id])

    @property
    def iterations_to(self) -> float:
        """Threshold (rad) of the summary's ``iterations_to``: the sweep file's, else 1e-3 (B5)."""
        return float(self.definition.get("iterations_to") or DEFAULT_ITERATIONS_TO)

    @property
    def base_kind(self) -> str | None:
        """The base config's controller kind (``None``: the default kind's)."""
        block = self.base_config.get("controller")
        return block.get("kind") if isinstance(block, dict) else None

    @property
    def variant_keys(self) -> set[str]:
        """The keys the variants of the definition's axes set (:func:`~ailc_cli.sweep.spec.variant_keys`)."""
        return variant_keys(self.definition.get("axes") or {})

    def _streams(self) -> bool:
        """The folder's database may hold streamed rows this manifest does not (a lazy sweep's, saved)."""
        return bool(self.definition.get("lazy")) and self._folder is not None and (self._folder / DB_NAME).is_file()

    def counts(self) -> dict[str, int]:
        """Number of points per status: of the database for a streamed sweep that was saved (an SQL count)."""
        if self._streams():
            assert self._folder is not None
            return count_statuses(self._folder / DB_NAME)
        out: dict[str, int] = {}
        for e in self.points:
            out[e["status"]] = out.get(e["status"], 0) + 1
        return out

    def unfinished(self, limit: int | None = None) -> list[dict[str, Any]]:
        """The entries whose status is not ``complete``, listed first, at most ``limit`` (streamed ones read
        from the database, in plan order)."""
        out = [e for e in self.points if e["status"] != "complete"][:limit]
        if self._streams() and (limit is None or len(out) < limit):
            assert self._folder is not None
            rows = iter_points(self._folder / DB_NAME, False, "idx IS NOT NULL AND status != ?", ("complete",))
            with closing(rows):
                for e in rows:
                    out.append(e)
                    if limit is not None and len(out) >= limit:
                        break
        return out

    # ----------------------------------------------------------- file I/O
    def to_dict(self) -> dict[str, Any]:
        return {
            "ailc_sweep": FORMAT_VERSION,
            "created_utc": self.created_utc,
            "updated_utc": self.updated_utc,
            "base": {"path": self.base_path, "sha256": self.base_sha256, "config": self.base_config},
            "definition": self.definition,
            "keys": self.keys,
            "threshold": self.threshold,
            "coordinator": self.coordinator,
            "points": self.points,
            "skipped_invalid": self.skipped_invalid,
        }

    def header(self) -> dict[str, Any]:
        """The folder's header (everything but the points), as the database's ``meta`` table holds it."""
        d = self.to_dict()
        names = ("created_utc", "updated_utc", "base", "definition", "keys", "threshold", "coordinator")
        return {k: d[k] for k in names}

    def save(self, sweep_dir: Path) -> Path:
        """Write the changes since the last save to ``sweep_dir/sweep.db``, in one durable transaction.

        The first save of a process writes every point (a folder of format 1
        is migrated by it: the database first, then the ``sweep.yaml`` stub,
        so a kill in between leaves the old manifest, which migrates again);
        later ones write the header, the points changed by :meth:`set_status`
        or :meth:`touch`, and the points and refused records added since.
        """
        self.updated_utc = utc_now()
        sweep_dir = Path(sweep_dir)
        self._folder = sweep_dir
        db = sweep_dir / DB_NAME
        if self._writer is None:
            make_dirs_durably(sweep_dir)
            self._writer = StateWriter(db, fresh=self.stored_format != FORMAT_VERSION)
            self._saved_points = -1
        if self._saved_points < 0:
            indices: list[int] | range = range(len(self.points))
            skipped_from = 0
        else:
            tail = range(self._saved_points, len(self.points))
            indices = sorted({*(i for i in self._dirty if i < self._saved_points), *tail})
            skipped_from = self._saved_skipped
        full = self._saved_points < 0
        self._writer.write(
            self.header(),
            self.points,
            indices,
            len(self.points),
            self.skipped_invalid,
            skipped_from,
            full,
            streamed=list(self._live.values()),
            keep_streamed=self.keep_streamed or not full,
        )
        self.keep_streamed = True  # dropped once: the streamed rows written since are this sweep's
        # a streamed point whose final status is now durable is dropped from memory (its row is the record)
        self._live = {k: e for k, e in self._live.items() if e["status"] in ("pending", "running")}
        self._dirty.clear()
        self._saved_points, self._saved_skipped = len(self.points), len(self.skipped_invalid)
        if self.stored_format != FORMAT_VERSION:
            write_stub(sweep_dir)
            self.stored_format = FORMAT_VERSION
        return db

    def close(self) -> None:
        """Close the database (a WAL one is checkpointed into one file); the next save opens it again.

        Streamed entries still held (pending or running: a save after an interrupt marks them) stay
        held for that save.
        """
        if self._writer is not None:
            self._writer.close()
            self._writer = None


def write_stub(sweep_dir: Path) -> Path:
    """Write ``sweep.yaml`` of format 2: a pointer to ``sweep.db`` that an ailc of format 1 refuses."""
    text = (
        "# ailc sweep folder: its state (points, status, metrics) is in the SQLite database sweep.db,\n"
        "# written by 'ailc sweep' only. Format 2 (issue 22); an ailc that reads format 1 refuses it.\n"
        + yaml.safe_dump({"ailc_sweep": FORMAT_VERSION, "state": DB_NAME}, sort_keys=False)
    )
    path = Path(sweep_dir) / MANIFEST
    atomic_write_bytes(path, text.encode())
    return path


def _moved(sweep_dir: Path, e: dict[str, Any]) -> None:
    """Point a format-1 entry at its file's new place when a killed migration moved it already."""
    new = point_file(str(e["id"]))
    if e["file"] != new and not (sweep_dir / e["file"]).exists() and (sweep_dir / new).exists():
        e["file"] = new


def migrate_layout(sweep_dir: Path, manifest: Manifest) -> int:
    """Move flat point files (``points/<id>.h5``, and a study's ``<id>.levels/``) into their sub-folders.

    Each move is one :func:`os.rename` of a file the entry names, and the
    entry is updated (in memory; the caller's next save records it). A kill
    midway leaves every file in one of its two places, which
    :func:`load_manifest` of a format-1 folder looks up (:func:`_moved`), so
    the migration can start again. Returns the number of files moved.
    """
    sweep_dir = Path(sweep_dir)
    moved, folders = 0, set()
    for e in manifest.points:
        new = point_file(str(e["id"]))
        if e["file"] == new:
            continue
        old_path, new_path = sweep_dir / e["file"], sweep_dir / new
        if old_path.exists() and not new_path.exists():
            make_dirs_durably(new_path.parent)
            os.replace(old_path, new_path)
            levels = old_path.with_name(old_path.stem + ".levels")
            if levels.is_dir():
                os.replace(levels, new_path.with_name(new_path.stem + ".levels"))
            folders.update({old_path.parent, new_path.parent})
            moved += 1
        if new_path.exists() or not old_path.exists():
            e["file"] = new
    for folder in folders:
        fsync_dir(folder)
    return moved


def _bad(path: Path, what: str) -> SweepError:
    return SweepError(
        f"Cannot read sweep manifest '{path}': {what} Fix: point at a directory made by 'ailc sweep', "
        "or start a new sweep in another directory."
    )


def load_manifest(sweep_dir: Path, with_metrics: bool = False, listed_only: bool = False) -> Manifest:
    """Read the sweep folder's state: ``sweep.db`` (format 2), or the whole ``sweep.yaml`` of format 1.

    Reads only, whatever the format (``ailc report``, ``ailc export`` and
    ``--dry-run`` write nothing). ``with_metrics``: the stored metrics of
    points without a file too (the report); otherwise such an entry says
    ``metrics_stored: True`` and the summary streams them from the database.
    ``listed_only``: the listed points' entries, and the streamed ones as a
    :class:`~.state.Stream` of flags (:attr:`Manifest.stream`; a coordinator
    of a large sweep); otherwise every point's entry (a report).

    Raises
    ------
    SweepError
        When it is missing, not YAML, not a sweep manifest, or its database
        is damaged or of another schema (:func:`~.state.damaged`).
    """
    path = Path(sweep_dir) / MANIFEST
    if not path.is_file():
        raise _bad(path, "no such file.")
    try:
        data = load_yaml(path.read_text(encoding="utf-8"), str(path), written_by_ailc=True)
    except ConfigError as exc:
        message = exc.issues[0].message.replace("malformed YAML", "it is not valid YAML", 1)
        raise _bad(path, message if message.endswith(".") else f"{message}.") from None
    if not isinstance(data, dict) or "ailc_sweep" not in data:
        raise _bad(path, "it has no 'ailc_sweep' version key.")
    try:
        version = int(data["ailc_sweep"])
    except (TypeError, ValueError):
        raise _bad(path, f"its 'ailc_sweep' version {data['ailc_sweep']!r} is not a number.") from None
    if version > FORMAT_VERSION:
        raise SweepError(
            f"Sweep manifest '{path}' has format {data['ailc_sweep']}, newer than this ailc reads "
            f"({FORMAT_VERSION}). Fix: upgrade ailc."
        )
    if version == FORMAT_VERSION:
        return _from_database(Path(sweep_dir), with_metrics, listed_only)
    try:
        points = list(data.get("points") or [])
        for e in points:
            if not isinstance(e, dict):
                raise TypeError("points[] entries must be mappings")
            for k in ("id", "sha256", "file", "values", "status"):
                if k not in e:
                    raise KeyError(f"points[].{k}")
            inputs = e.get("inputs", {})
            if not isinstance(inputs, dict) or not all(isinstance(v, str) for v in [*inputs, *inputs.values()]):
                raise ValueError("points[].inputs (file name: sha256)")
            _moved(Path(sweep_dir), e)
        if "threshold" not in data:  # a format-1 manifest states it (null: each headline's default)
            raise KeyError("threshold")
        return _manifest(data, points, list(data.get("skipped_invalid") or []), YAML_FORMAT)
    except (KeyError, TypeError, ValueError) as exc:
        raise _bad(path, f"it lacks or mangles {exc}.") from None


def _manifest(
    header: dict[str, Any], points: list[dict[str, Any]], skipped: list[dict[str, Any]], stored_format: int
) -> Manifest:
    """A :class:`Manifest` from its stored header (a format-1 ``sweep.yaml``'s mapping, or ``sweep.db``'s meta).

    Raises ``KeyError``, ``TypeError`` or ``ValueError`` for a header that lacks or mangles a key.
    """
    base, threshold = header["base"], header.get("threshold")
    return Manifest(
        base_path=str(base["path"]),
        base_sha256=str(base["sha256"]),
        base_config=dict(base["config"]),
        definition=dict(header.get("definition") or {}),
        keys=list(header.get("keys") or []),
        threshold=None if threshold is None else float(threshold),
        points=points,
        skipped_invalid=skipped,
        created_utc=str(header.get("created_utc", "")),
        updated_utc=str(header.get("updated_utc", "")),
        coordinator=dict(header.get("coordinator") or {}),
        stored_format=stored_format,
    )


def _from_database(sweep_dir: Path, with_metrics: bool, listed_only: bool = False) -> Manifest:
    """The manifest of a folder of format 2, read from its ``sweep.db`` (:func:`~.state.read_state`)."""
    db = sweep_dir / DB_NAME
    header, points, skipped = read_state(db, with_metrics, listed_only)
    try:
        manifest = _manifest(header, points, skipped, FORMAT_VERSION)
    except (KeyError, TypeError, ValueError) as exc:
        raise damaged(db, f"its header lacks or mangles {exc}.") from None
    manifest._folder = sweep_dir
    if listed_only:
        manifest.stream = read_stream(db)
    return manifest


def streamed_entries(sweep_dir: Path) -> list[dict[str, Any]]:
    """Every streamed row of the folder's database as a listed entry (its ``index`` dropped): a sweep of
    another definition in the folder lists them, since their plan indices are not its own."""
    out = []
    for e in iter_points(Path(sweep_dir) / DB_NAME, False, "idx IS NOT NULL"):
        e.pop("index", None)
        out.append(e)
    return out
