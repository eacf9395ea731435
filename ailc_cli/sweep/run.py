"""Run a sweep: lock its folder, run the points :mod:`.prepare` found unfinished, record each, write the summary.

The coordinator (this module, in the calling process) is the only writer of
``sweep.yaml``, ``summary.csv`` and ``summary.h5``, and holds the folder's
lock (:mod:`.lock`) while it runs, so a second coordinator is refused;
point files are written by exactly one process each (the local worker that
ran the point, or the coordinator for Dask results). A point file is
fsynced (with its folder) before the manifest records the point as
finished, and the manifest and summaries are replaced durably
(:mod:`.durable`). A point whose file holds finished iterations of its
config continues from them. Library use::

    from ailc_cli.sweep import load_sweep_file, prepare_sweep, run_sweep, LocalExecutor
    prepared = prepare_sweep(load_sweep_file("configs/sweeps/quick.yaml"), Path("outputs/quick"))
    with LocalExecutor(2) as ex:
        result = run_sweep(prepared, ex)
    result.exit_code                 # 0 if every point is complete, 1 otherwise
"""

from __future__ import annotations

import os
import re
import signal
import time
from collections.abc import Iterator
from contextlib import contextmanager, suppress
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from ..config.plugins import shipped_files
from ..durable import fsync_dir, fsync_file, make_dirs_durably
from .executors.base import Executor, H
from .lock import SweepLock, coordinator_info
from .manifest import FORMAT_VERSION, Manifest, load_manifest, migrate_layout
from .plan import Point
from .prepare import Prepared, prepare_sweep
from .state import DB_NAME, StateWriter, iter_points, read_header
from .summary_table import write_summary_stream
from .tasks import PointResult, PointTask

STALE_TMP = re.compile(r"\..+\.\d+\.tmp")

POLL_SECONDS = 0.5
INTERRUPT_GRACE_SECONDS = 15.0


class SweepEvents:
    """Hooks the coordinator calls; the CLI overrides them to print. All no-ops here."""

    def started(self, prepared: Prepared, executor_description: str) -> None:
        """Before the first point is submitted."""

    def point_started(self, point: Point) -> None:
        """A point was handed to a worker."""

    def point_finished(self, point: Point, result: PointResult, finished: int, total: int) -> None:
        """A point reported back (``finished`` of ``total`` to run)."""


#: At most this many points that did not complete are listed by :attr:`SweepResult.failures` (the summary
#: and the database have them all).
FAILURES_LISTED = 200
#: The longest the state goes unsaved while points run and none finishes (the points just handed out are
#: saved as ``running`` with the next batch of results, not one transaction each; issue 22).
SAVE_SECONDS = 5.0
#: A finished point waits at most this long for the commit of its batch, and is reported after it: the points
#: that finish meanwhile share one durable transaction (a commit costs about as much CPU as a small point's
#: bookkeeping; issue 22, "commit finished points in batches"). A kill -9 loses at most this much of the
#: finished work of a ``store: metrics`` sweep (never a reported point; a ``full`` point's file is kept).
COMMIT_SECONDS = 0.25


@dataclass
class SweepResult:
    """The end state of :func:`run_sweep`.

    ``results`` are the results of this run's listed points (a sweep of at most
    :data:`~.prepare.CHECK_ALL` points: every point it ran); a streamed point's
    result is counted in ``ran`` and kept in the database only, so that a large
    sweep's coordinator holds nothing per point (issue 22).
    """

    sweep_dir: Path
    manifest: Manifest
    results: list[PointResult]
    skipped: int
    ran: int = 0

    @property
    def failures(self) -> list[dict[str, Any]]:
        """Entries whose status is not ``complete``: the first :data:`FAILURES_LISTED`."""
        return self.manifest.unfinished(FAILURES_LISTED)

    @property
    def failed(self) -> int:
        """The number of points whose status is not ``complete``."""
        return sum(n for status, n in self.manifest.counts().items() if status != "complete")

    @property
    def exit_code(self) -> int:
        """0 when every point is complete, 1 otherwise (diverged, failed, interrupted)."""
        return 0 if not self.failed else 1


def _task(
    point: Point,
    file: str,
    sweep_dir: Path,
    threshold: float | None,
    resume: bool,
    ships_files: bool,
    converge: dict[str, Any] | None = None,
    store: str = "full",
) -> PointTask:
    if store == "full" or converge:
        path = (sweep_dir / file).resolve()
        make_dirs_durably(path.parent)  # points/<id[:2]>/, made by the first of its points
    else:  # a metrics point has no file, hence no folder to make, and no link to resolve (issue 22: 0.1 ms a point)
        path = Path(os.path.abspath(sweep_dir / file))
    data = path.read_bytes() if resume and ships_files and store == "full" else None
    config = point.cfg.model_dump(mode="json")
    return PointTask(
        point.id,
        point.sha256,
        config,
        str(path),
        threshold,
        resume=resume,
        data=data,
        converge=converge,
        plugin_files=shipped_files(config.get("plugins", ())) if ships_files else None,
        store=store,
        checked=point.checked,  # the plan's diagnosis of the config: the worker does not make it again (issue 22)
        cfg=point.cfg,  # in this process only: a pool or a cluster gets the task without it (PointTask.__getstate__)
    )


GUARDED_SIGNALS = tuple(s for s in (signal.SIGINT, getattr(signal, "SIGTERM", None)) if s is not None)


@contextmanager
def _no_second_interrupt() -> Iterator[None]:
    """Ignore Ctrl-C and SIGTERM while the manifest and summary are written after an interrupt."""
    previous = {}
    with suppress(ValueError):  # not the main thread: signals cannot be changed there
        for sig in GUARDED_SIGNALS:
            previous[sig] = signal.signal(sig, signal.SIG_IGN)
    try:
        yield
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)


def _holder(sweep_dir: Path) -> str:
    """`` (process P on HOST, started T)`` from the manifest of a locked folder."""
    db = sweep_dir / DB_NAME
    c = read_header(db).get("coordinator") if db.is_file() else load_manifest(sweep_dir).coordinator
    if not c:
        return ""
    return f" (process {c.get('pid')} on {c.get('host')}, started {c.get('started_utc')})"


def _make_durable(sweep_dir: Path, file: str) -> None:
    """fsync a point file and its folder before the database names it finished."""
    path = sweep_dir / file
    if path.exists():
        fsync_file(path)
        fsync_dir(path.parent)


def write_summary(
    sweep_dir: Path,
    manifest: Manifest | None = None,
    csv_path: Path | None = None,
    h5_path: Path | None = None,
    requeue: bool = False,
) -> int:
    """Rewrite ``summary.csv`` and ``summary.h5`` from the folder's state and point files, as a stream.

    The rows come from ``sweep.db`` one at a time (:func:`~.state.iter_points`;
    a folder of format 1 not migrated yet: from its manifest's entries), and
    :func:`~.summary_table.write_summary_stream` holds one block of them at a
    time (issue 22). ``manifest`` defaults to the folder's. Both thresholds
    are the manifest's (``threshold``, and the sweep file's ``iterations_to``);
    ``summary.h5`` records them as attributes: ``thresholds`` (JSON) each
    first-below column's, and ``threshold`` the manifest's when it has one (a
    sweep mixing headlines without a threshold has none). ``csv_path`` and ``h5_path`` write them elsewhere
    (default ``DIR/summary.csv`` and ``DIR/summary.h5``; ``ailc export`` of a
    folder whose summary is older than its database writes a temporary
    one). ``requeue`` (the folder's lock held: the coordinator, ``--resume DIR
    --summary``): a streamed point recorded finished whose file the summary
    finds gone or damaged is set ``pending`` in ``sweep.db``, so that the next
    resume runs it again (a resume passes such a row without opening its
    file). Returns the number of rows.
    """
    sweep_dir = Path(sweep_dir)
    if manifest is None:
        manifest = load_manifest(sweep_dir)
    attrs = {
        **({"threshold": manifest.threshold} if manifest.threshold is not None else {}),
        "iterations_to_threshold": manifest.iterations_to,
        "base_sha256": manifest.base_sha256,
        "base_path": manifest.base_path,
    }
    stored = manifest.stored_format == FORMAT_VERSION and (sweep_dir / DB_NAME).is_file()
    entries = iter_points(sweep_dir / DB_NAME) if stored else iter(manifest.points)
    lost: list[tuple[str, str]] = []
    n = write_summary_stream(
        entries,
        sweep_dir,
        manifest.keys,
        manifest.threshold,
        manifest.iterations_to,
        manifest.base_kind,
        attrs,
        csv_path or sweep_dir / "summary.csv",
        h5_path or sweep_dir / "summary.h5",
        sampled=bool((manifest.definition.get("sample") or {}).get("params")),  # the column even if all refused
        lost=lost,
    )
    if requeue and stored and lost:
        writer = StateWriter(sweep_dir / DB_NAME, fresh=False)
        try:
            writer.requeue(lost)
        finally:
            writer.close()
    return n


def run_sweep(prepared: Prepared, executor: Executor[H], events: SweepEvents | None = None) -> SweepResult:
    """Lock the folder, run the points of ``prepared`` that are not finished, then write the summary.

    Parameters
    ----------
    prepared : Prepared
        From :func:`prepare_sweep`; merged again with the folder under its
        lock (another sweep may have finished points since), and updated in
        place.
    executor : Executor
        An entered executor: :class:`~ailc_cli.sweep.executors.serial.SerialExecutor`,
        :class:`~ailc_cli.sweep.executors.local.LocalExecutor`,
        :class:`~ailc_cli.sweep.executors.dask_cluster.DaskExecutor` or any object
        with the members of the protocol :class:`~ailc_cli.sweep.executors.base.Executor`.
    events : SweepEvents, optional

    Returns
    -------
    SweepResult
        A ``KeyboardInterrupt`` propagates after the manifest and summary
        were written with every finished point kept.

    Raises
    ------
    SweepBusyError
        Another coordinator holds the folder (nothing was written).
    """
    with SweepLock(prepared.sweep_dir, holder=lambda: _holder(prepared.sweep_dir)):
        fresh = prepare_sweep(prepared.spec, prepared.sweep_dir, plan=prepared.plan, **prepared.options)
        prepared.__dict__.update(fresh.__dict__)
        return _run_locked(prepared, executor, events or SweepEvents())


def _remove_stale_temporaries(sweep_dir: Path) -> None:
    """Drop the temporary files (``.NAME.PID.tmp``) of a coordinator killed mid-write; safe under the lock."""
    for folder in (sweep_dir, sweep_dir / "points", *(sweep_dir / "points").glob("??")):
        for p in folder.glob(".*.tmp"):
            if STALE_TMP.fullmatch(p.name):
                p.unlink(missing_ok=True)


def _run_locked(prepared: Prepared, executor: Executor[H], events: SweepEvents) -> SweepResult:
    sweep_dir, manifest = prepared.sweep_dir, prepared.manifest
    make_dirs_durably(sweep_dir / "points")
    _remove_stale_temporaries(sweep_dir)
    if manifest.stored_format != FORMAT_VERSION:  # a folder of an ailc before issue 22: files into sub-folders
        migrate_layout(sweep_dir, manifest)
    manifest.coordinator = coordinator_info()
    manifest.save(sweep_dir)  # the first save writes every point (and migrates sweep.yaml); later ones the changes
    # the points come one at a time (Prepared.iter_run): at most `capacity` of them are held, in flight (issue 22)
    queue = prepared.iter_run()
    total = prepared.run_total
    inflight: dict[H, tuple[Point, PointTask]] = {}
    results: list[PointResult] = []  # of listed points only: a streamed point's is in the database
    unreported: list[tuple[Point, PointResult]] = []
    oldest = 0.0  # when the first of ``unreported`` was recorded (time.monotonic)
    ran = 0
    ships = bool(getattr(executor, "ships_files", False))  # executors written before the protocol may lack it
    events.started(prepared, executor.description)
    exhausted = False

    def record(point: Point, result: PointResult) -> None:
        """Note a finished point in the manifest; it is reported once its batch is committed (:func:`report`)."""
        nonlocal ran, oldest
        entry = manifest.entry(point.id)
        _make_durable(sweep_dir, entry["file"])
        extra: dict[str, Any] = {}
        metrics = getattr(result, "metrics", None)  # a point that keeps no file (store: metrics) reports them
        if metrics is not None:
            extra["metrics"] = metrics
        manifest.set_status(
            point.id,
            result.status,
            result.message,
            iterations_completed=result.iterations_completed,
            wall_time=round(result.wall_time, 3),
            worker=result.worker,
            resumed_from=result.resumed_from,
            **extra,
        )
        ran += 1
        if entry.get("index") is None:
            results.append(result)
        if not unreported:
            oldest = time.monotonic()
        unreported.append((point, result))

    def report() -> None:
        """Tell the events of the points of the batch just committed."""
        before = ran - len(unreported)
        for k, (point, result) in enumerate(unreported):
            events.point_finished(point, result, before + k + 1, total)
        unreported.clear()

    saved = time.monotonic()
    try:
        while not exhausted or inflight:
            submitted = False
            while not exhausted and len(inflight) < executor.capacity:
                pulled = next(queue, None)
                if pulled is None:
                    exhausted = True
                    break
                point, resume = pulled
                task = _task(
                    point,
                    manifest.entry(point.id)["file"],
                    sweep_dir,
                    manifest.threshold,
                    resume,
                    ships,
                    manifest.definition.get("converge"),
                    manifest.definition.get("store") or "full",
                )
                inflight[executor.submit(task)] = (point, task)
                manifest.set_status(point.id, "running", "")
                events.point_started(point)
                submitted = True
            if submitted and time.monotonic() - saved > SAVE_SECONDS:  # else with the next batch: one commit
                manifest.save(sweep_dir)
                saved = time.monotonic()
            waiting = COMMIT_SECONDS - (time.monotonic() - oldest) if unreported else POLL_SECONDS
            done = executor.wait(list(inflight), min(POLL_SECONDS, max(0.0, waiting)))
            for handle in done:
                point, task = inflight.pop(handle)
                try:
                    result = executor.collect(handle, task)
                except Exception as exc:  # e.g. the file could not be written
                    result = PointResult(point.id, "failed", f"{type(exc).__name__}: {exc}")
                record(point, result)
            # one transaction for the batch, durable before any of its points is reported: when its first point
            # has waited COMMIT_SECONDS, or the sweep has nothing left to run
            if unreported and (time.monotonic() - oldest >= COMMIT_SECONDS or (exhausted and not inflight)):
                manifest.save(sweep_dir)
                saved = time.monotonic()
                report()
    except KeyboardInterrupt:
        with _no_second_interrupt():
            finished = executor.interrupt(list(inflight), INTERRUPT_GRACE_SECONDS)
            for handle in finished:
                point, task = inflight.pop(handle)
                try:
                    record(point, executor.collect(handle, task))
                except Exception as exc:
                    record(point, PointResult(point.id, "interrupted", f"{type(exc).__name__}: {exc}"))
            for point, _ in inflight.values():
                manifest.set_status(point.id, "interrupted", "the sweep was interrupted before this point finished")
            started = {e["id"] for e in manifest.points if e["status"] != "pending"}
            for point in prepared.to_run:  # the listed points not pulled yet (a lazy plan's have no entry yet)
                if point.id not in started:
                    manifest.set_status(point.id, "pending", "not started: the sweep was interrupted")
            for e in manifest.held():  # a point caught between its submission and the bookkeeping
                if e["status"] == "running":
                    manifest.set_status(e["id"], "interrupted", "the sweep was interrupted before this point finished")
        raise
    finally:
        with _no_second_interrupt():
            try:
                manifest.save(sweep_dir)
                report()
            finally:
                manifest.close()  # a WAL database is checkpointed into sweep.db before the summary is read from it
            write_summary(sweep_dir, manifest, requeue=True)
    return SweepResult(sweep_dir, manifest, results, prepared.done, ran)


__all__ = ["SweepEvents", "SweepResult", "run_sweep", "write_summary"]
