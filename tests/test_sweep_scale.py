"""Issue 22 at scale: a sweep of many small ``store: metrics`` points loses nothing to kill -9, and holds nothing
per point on Dask.

Both tests run ``SCALE`` points (``AILC_SCALE_POINTS=N``; the default is what fits the suite's budget of about
90 s a test on the loaded 2-core machine, docs/sweep.md "Resume, failures, changes" and "Running"). A point is
the paper case over T = 0.01 s (200 RK4 steps at dt = 5e-5 s), one iteration, so its cost is the sweep's own
overhead, which is what scales. Two sampled keys (the gain ``lam`` and the first joint's first initial
position) give every point its own metrics, so a row or a metric filed under another point is seen.
"""

from __future__ import annotations

import gc
import os
import random
import re
import signal
import sqlite3
import subprocess
import sys
import threading
import time
import tracemalloc
from pathlib import Path

import h5py
import numpy as np
import pytest
from sweep_helpers import PAPER, children, rows, start_coordinator, wait_gone

from ailc_cli.sweep import LocalExecutor, SweepEvents, load_manifest, load_sweep_file, prepare_sweep, run_sweep
from ailc_cli.sweep.state import DB_NAME, FINISHED_STATUSES, connect_readonly, iter_points

#: Points of both tests. Issue 22 asks for "a few thousand"; AILC_SCALE_POINTS=2000 runs that (docs/sweep.md
#: states what it measured). The default keeps the two tests near a minute together on the 2-core machine (the
#: suite's budget); both stream their points from the 101st on, so they test the large sweep's path at any size.
SCALE = int(os.environ.get("AILC_SCALE_POINTS", "300"))
#: The Dask test's: 500, so that the window it measures (the last 375 points) shows a kept entry of 1 kB a
#: point well above what fills once and what the first quarter frees (up to 140 kB at 300 points).
DASK_SCALE = int(os.environ.get("AILC_SCALE_POINTS", "500"))
#: Both tests stream their points, as a sweep above :data:`~ailc_cli.sweep.prepare.CHECK_ALL` (1000) points
#: does: each is planned, validated and hashed just before it runs, and only its row in sweep.db records it
#: once committed. 300 points would otherwise be listed (held in memory, written in the manifest).
STREAM_ABOVE = 100
STREAMED = f"import ailc_cli.sweep.prepare as p; p.CHECK_ALL = {STREAM_ABOVE}"

#: One line per finished point, as the CLI prints it once the point's batch is committed:
#: ``[ 12/500] complete    7437af95d8c0e593  lam=...``.
FINISHED_LINE = re.compile(r"^\[\s*(\d+)/(\d+)\] (\w+)\s+([0-9a-f]{16})\b")


def small_points_file(folder: Path, n: int, out: Path) -> Path:
    """A sweep file of ``n`` small metrics points (benchmarks/small_points.yaml, on a shorter horizon)."""
    path = folder / f"small-{n}.yaml"
    path.write_text(
        f"base: {PAPER}\n"
        "set: {simulation.T: 0.01, simulation.t_settle: 0.005, simulation.iterations: 1, simulation.dt: 5.0e-5}\n"
        "sample:\n"
        f"  n: {n}\n"
        "  seed: 22\n"
        "  method: random\n"
        "  params:\n"
        "    controller.lam: {uniform: [5.0, 15.0]}\n"
        "    initial_conditions.positions.0.0: {uniform: [0.0, 0.1]}\n"
        "store: metrics\n"
        f"output: {out}\n"
    )
    return path


class _CommittedFirst(SweepEvents):
    """Checks, as each point is reported, that ``sweep.db`` already holds it finished (read on a connection of
    its own, so only what was committed is seen): "each batch durable before it is reported" (issue 22).

    Deterministic, where a kill -9 between the report and the commit is a race: a coordinator that reported
    first and committed after would pass most kills, and fails here at its first point. Keeps counts only.
    """

    def __init__(self, sweep_dir: Path) -> None:
        self.db = sweep_dir / DB_NAME
        self.con: sqlite3.Connection | None = None
        self.checked = 0
        self.uncommitted = 0
        self.first_uncommitted = ""

    def point_finished(self, point, result, finished: int, total: int) -> None:
        if self.con is None:
            self.con = connect_readonly(self.db)
        row = self.con.execute("SELECT status FROM points WHERE id = ?", (point.id,)).fetchone()
        self.checked += 1
        if row is None or row[0] not in FINISHED_STATUSES:
            self.uncommitted += 1
            self.first_uncommitted = self.first_uncommitted or f"{point.id} ({row and row[0]})"

    def close(self) -> None:
        if self.con is not None:
            self.con.close()


def _unbroken(sweep_file: Path, out: Path) -> None:
    """The reference: the same sweep run once, never stopped, by a coordinator in this process; each point was committed
    before it was reported (:class:`_CommittedFirst`)."""
    committed = _CommittedFirst(out)
    try:
        with LocalExecutor(2) as ex:
            result = run_sweep(prepare_sweep(load_sweep_file(sweep_file), out, check_all=STREAM_ABOVE), ex, committed)
    finally:
        committed.close()
    assert result.exit_code == 0 and result.ran == SCALE, result.failures[:3]
    assert committed.checked == SCALE, committed.checked
    assert not committed.uncommitted, (
        f"{committed.uncommitted} points were reported before their batch was committed, "
        f"the first {committed.first_uncommitted}"
    )


def _db_points(sweep_dir: Path) -> list[dict]:
    """Every row of ``sweep.db``'s points, with its stored metrics."""
    return list(iter_points(sweep_dir / DB_NAME, with_metrics=True))


def _finished_ids(sweep_dir: Path) -> set[str]:
    return {e["id"] for e in _db_points(sweep_dir) if e["status"] in ("complete", "diverged")}


def _summary_h5_by_id(sweep_dir: Path) -> dict[str, dict[str, object]]:
    """``summary.h5`` as point id -> {column or ``metrics/NAME``: value}, every iteration's metrics included."""
    with h5py.File(sweep_dir / "summary.h5", "r") as f:
        table = {c: (d.asstr()[...] if h5py.check_string_dtype(d.dtype) else d[...]) for c, d in f["table"].items()}
        metrics = {f"metrics/{k}": d[...] for k, d in f["metrics"].items()}
    ids = list(table["point_id"])
    assert len(set(ids)) == len(ids), "a point twice in summary.h5"
    out: dict[str, dict[str, object]] = {}
    for i, pid in enumerate(ids):
        out[pid] = {c: v[i] for c, v in table.items()} | {k: v[i] for k, v in metrics.items()}
    return out


def _same_cells(a: dict[str, object], b: dict[str, object]) -> bool:
    if a.keys() != b.keys():
        return False
    for k in a:
        x, y = np.asarray(a[k]), np.asarray(b[k])
        if x.dtype.kind == "f":
            if not np.array_equal(x, y, equal_nan=True):
                return False
        elif not np.array_equal(x, y):
            return False
    return True


def _run_until(args: list[str], goal: int, done_before: int, delay: float) -> tuple[list[str], int, list[int]]:
    """Start a coordinator; kill -9 it ``delay`` s after ``goal`` points of the sweep are reported finished.

    Returns the point ids it printed as finished (each printed only once its batch was committed), its return
    code, and the pool's worker pids seen just before the kill (a few lines before it when ``delay`` is 0, so
    that the kill follows the line at once). Its output is read as it comes (thousands of lines would fill the
    pipe and stall it).
    """
    proc = start_coordinator(args, STREAMED)
    assert proc.stdout is not None
    printed: list[str] = []
    workers: set[int] = set()
    killed = False
    for line in proc.stdout:
        m = FINISHED_LINE.match(line)
        if m:
            printed.append(m.group(4))
        reached = done_before + len(printed)
        if not killed and reached >= goal - 3 and not workers:
            workers.update(children(proc.pid))
        if not killed and reached >= goal:
            if delay > 0:  # anywhere in the coordinator's loop: mid-save, mid-point, idle
                time.sleep(delay)
                workers.update(children(proc.pid))
            proc.kill()  # with delay 0: just after a batch was reported, the instant a late commit would lose
            killed = True
    proc.wait(timeout=60)
    return printed, proc.returncode, sorted(workers)


@pytest.mark.skipif(not os.path.isdir("/proc"), reason="needs Linux /proc to see the pool's processes")
def test_kill_9_of_the_coordinator_at_three_instants_of_a_large_metrics_sweep_loses_nothing(scratch):
    """kill -9 of the coordinator (and, with it, its pool) early, midway and near the end of ``SCALE`` small
    ``store: metrics`` points, each followed by ``--resume``: every point reported finished before a kill is
    in ``sweep.db`` after it, no point is reported finished twice, each point is in ``sweep.db`` exactly once
    and complete, and ``summary.csv``, ``summary.h5`` (every iteration's metrics) and the stored metrics are an
    unbroken run's, row by row (issue 22, "Nothing is lost at scale")."""
    seed = int(os.environ.get("AILC_KILL_SEED", random.randrange(2**31)))
    rng = random.Random(seed)
    why = f"(AILC_KILL_SEED={seed}, AILC_SCALE_POINTS={SCALE})"
    out = scratch / "killed"
    sweep_file = small_points_file(scratch, SCALE, out)
    # one instant early, one midway, one near the end, as fractions of the points reported finished
    goals = [round(SCALE * rng.uniform(lo, hi)) for lo, hi in ((0.03, 0.12), (0.40, 0.60), (0.82, 0.92))]
    # the first kill lands just after a batch was reported; the others a random moment later
    delays = [0.0, rng.uniform(0.0, 0.4), rng.uniform(0.0, 0.4)]
    first = [str(sweep_file), "--workers", "2"]
    resume = ["--resume", str(out), "--workers", "2"]
    reported: list[str] = []  # every point printed as finished, by every coordinator in turn
    durable: set[str] = set()  # the points finished in sweep.db after the last kill
    kills = 0
    began = time.monotonic()
    for args, goal, delay in zip([first, resume, resume], goals, delays, strict=True):
        printed, code, workers = _run_until(args, goal, len(durable), delay)
        # a point is printed once its batch is committed, and a committed point is never run again
        assert not set(printed) & durable, f"a point finished before a kill was run again {why}"
        assert len(set(printed)) == len(printed), f"a point reported finished twice {why}"
        reported += printed
        if code != -signal.SIGKILL:
            assert code == 0, f"exit {code} {why}"
            break  # it finished before the kill landed
        kills += 1
        left = wait_gone(workers)
        assert not left, f"workers {left} outlived their killed coordinator {why}"
        assert load_manifest(out).definition.get("lazy"), f"the points were not streamed {why}"  # never half a state
        now = _finished_ids(out)
        lost = (set(reported) | durable) - now
        assert not lost, f"{len(lost)} points finished before the kill are not finished in sweep.db after it {why}"
        durable = now
    assert kills == 3, f"only {kills} kills landed before the sweep ended {why}"

    # resume to the end, by the CLI as a user would
    proc = start_coordinator(resume)
    output, _ = proc.communicate(timeout=600)
    assert proc.returncode == 0, f"{output[-3000:]} {why}"
    last = [m.group(4) for m in map(FINISHED_LINE.match, output.splitlines()) if m]
    assert not set(last) & durable and len(set(last)) == len(last), f"a point finished twice {why}"
    # what the last resume ran is exactly what the kills left unfinished: nothing lost, nothing run twice
    assert len(durable) + len(last) == SCALE, f"{len(durable)} finished before, {len(last)} after {why}"

    killed_s = time.monotonic() - began
    ref = scratch / "reference"
    _unbroken(sweep_file, ref)
    print(
        f"\n{SCALE} points: killed after {goals} reported (delays {[round(d, 3) for d in delays]} s), "
        f"{len(durable)} durable at the last kill, {len(last)} run by the last resume; "
        f"kills and resumes {killed_s:.1f} s, unbroken run {time.monotonic() - began - killed_s:.1f} s {why}"
    )

    # sweep.db: each point once, complete, with the unbroken run's stored metrics
    got_db, want_db = _db_points(out), _db_points(ref)
    assert len(got_db) == SCALE and len({e["id"] for e in got_db}) == SCALE, why
    assert {e["status"] for e in got_db} == {"complete"}, why
    assert durable | set(last) == {e["id"] for e in got_db}, why
    want_metrics = {e["id"]: (e["sha256"], e["values"], e["metrics"]) for e in want_db}
    assert {e["id"]: (e["sha256"], e["values"], e["metrics"]) for e in got_db} == want_metrics, why
    assert not list(load_manifest(out).skipped_invalid), why

    # summary.csv: the unbroken run's rows, in the sweep's order (the points' order in sweep.db)
    got, want = rows(out), rows(ref)
    assert len(got) == SCALE, why
    assert sorted(got, key=lambda r: r["point_id"]) == sorted(want, key=lambda r: r["point_id"]), why
    assert [r["point_id"] for r in got] == [r["point_id"] for r in want], f"rows in another order {why}"
    # summary.h5: the same table and every iteration's metrics, point by point
    got_h5, want_h5 = _summary_h5_by_id(out), _summary_h5_by_id(ref)
    assert got_h5.keys() == want_h5.keys(), why
    differ = [pid for pid in want_h5 if not _same_cells(got_h5[pid], want_h5[pid])]
    assert not differ, f"{len(differ)} points differ in summary.h5, e.g. {differ[:3]} {why}"
    assert not [p.name for p in out.rglob("*.tmp")], why


# --- Dask: nothing held per point ------------------------------------------------------------------------------

#: A LocalCluster of 2 single-threaded workers in a process of its own, so that the coordinator's memory (this
#: process) is the coordinator's only: the scheduler's own bounded logs (its transition log keeps up to 10^5
#: records) are not mistaken for the sweep's.
CLUSTER_SCRIPT = """
import sys
import distributed

if __name__ == "__main__":
    cluster = distributed.LocalCluster(
        n_workers=2, threads_per_worker=1, processes=True, host="127.0.0.1", dashboard_address=None
    )
    print(cluster.scheduler_address, flush=True)
    sys.stdin.read()  # until the test closes our stdin
    cluster.close()
"""

#: Growth of the coordinator's retained memory allowed per point, between 25 % and 100 % of the points, beside
#: what fills once (below). A sweep that keeps one small dict per point (its id, hash, values, status: about
#: 1 KB with the dict's own table) grows 10 times faster; one that keeps each point's result, 80 times.
BYTES_PER_POINT = 100
#: The same in allocated blocks (objects): a kept entry is ten or more a point, a kept result about 150.
BLOCKS_PER_POINT = 2
#: What fills once and then stays, allowed beside the per-point growth: distributed keeps some recent
#: messages' objects and numpy and the plan cache a few (measured 17 to 40 kB and 200 to 350 blocks, whether
#: at 500 or 2,000 points). A kept entry (1 kB a point) is 375 kB over the 375 points measured at 500.
FILL_ONCE_BYTES = 64 * 1024
FILL_ONCE_BLOCKS = 1000

#: The client keeps its last ``distributed.admin.low-level-log-length`` (default 1000) batches of messages to
#: the scheduler for debugging (``BatchedSend.recent_message_log``), each submitted point's pickled task among
#: them: bounded, so flat at a million points, but about 1 KB a point until the first thousand. Shortened here so
#: that it is not mistaken for what the sweep keeps.
QUIET_DASK_LOG = {"distributed.admin.low-level-log-length": 10}


def _scheduler_tasks(client) -> int:
    return client.run_on_scheduler(lambda dask_scheduler: len(dask_scheduler.tasks))


class _Watch(SweepEvents):
    """Samples the scheduler's task count and the coordinator's traced memory as points are reported.

    The task count is sampled when a point is reported (just after its future was released) and, in between,
    every 50 ms by a thread, so that every phase of the coordinator's loop (submitting, waiting, collecting)
    is seen; only the maxima and counts are kept, so the watch holds nothing per point itself. Tracing starts
    after a tenth of the points (compiled caches, the database, the client's connections warm); the traced
    memory is read after a full collection at a quarter of the points, after the snapshot taken there (the
    snapshot is traced too, and alive at the end), and at the last point, before its snapshot.
    """

    def __init__(self, client, total: int) -> None:
        self.client = client
        self.every = max(1, total // 200)
        self.warm = max(1, total // 10)
        self.first = total // 4
        self.reported_max = self.reported_n = 0  # the task count when a point is reported
        self.polled_max = self.polled_n = 0  # the task count polled by the thread
        self.traced: dict[int, int] = {}
        self.snapshots: dict[int, tracemalloc.Snapshot] = {}
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._poll, daemon=True)

    def _poll(self) -> None:
        while not self._stop.wait(0.05):
            self.polled_max = max(self.polled_max, _scheduler_tasks(self.client))
            self.polled_n += 1

    def started(self, prepared, executor_description: str) -> None:
        self._thread.start()

    def stop(self) -> None:
        self._stop.set()
        if self._thread.is_alive():
            self._thread.join(timeout=10)

    def point_finished(self, point, result, finished: int, total: int) -> None:
        if finished % self.every == 0 or finished == total:
            self.reported_max = max(self.reported_max, _scheduler_tasks(self.client))
            self.reported_n += 1
        if finished == self.warm:
            gc.collect()
            tracemalloc.start(1)
        elif finished == self.first and tracemalloc.is_tracing():
            gc.collect()
            self.snapshots[finished] = tracemalloc.take_snapshot()
            self.traced[finished] = tracemalloc.get_traced_memory()[0]
        elif finished == total and tracemalloc.is_tracing():
            gc.collect()
            self.traced[finished] = tracemalloc.get_traced_memory()[0]
            self.snapshots[finished] = tracemalloc.take_snapshot()


@pytest.fixture
def dask_cluster_address(scratch):
    pytest.importorskip("distributed")
    script = scratch / "cluster.py"
    script.write_text(CLUSTER_SCRIPT)
    proc = subprocess.Popen(
        [sys.executable, str(script)],
        stdin=subprocess.PIPE,
        stdout=subprocess.PIPE,
        text=True,
        start_new_session=True,  # its nanny's workers are in its process group
    )
    try:
        assert proc.stdout is not None
        address = proc.stdout.readline().strip()
        assert address.startswith("tcp://"), address
        yield address
    finally:
        assert proc.stdin is not None
        proc.stdin.close()
        try:
            proc.wait(timeout=30)
        except subprocess.TimeoutExpired:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait(timeout=10)


def test_dask_sweep_of_many_small_points_holds_nothing_per_point(scratch, dask_cluster_address):
    """``DASK_SCALE`` small ``store: metrics`` points on a local Dask cluster: (a) the scheduler never holds more
    tasks than the executor's capacity plus a few (points are submitted as workers free up, and released once
    collected); (b) the coordinator's retained Python memory grows by less than ``BYTES_PER_POINT`` a point
    (beside ``FILL_ONCE_BYTES``) from a quarter of the points to the end (tracemalloc, after warm-up and a full
    collection; issue 22, "Dask at scale": nothing held per point beyond its row in the database)."""
    import dask

    from ailc_cli.sweep.executors.dask_cluster import DaskExecutor

    out = scratch / "dask"
    prepared = prepare_sweep(load_sweep_file(small_points_file(scratch, DASK_SCALE, out)), out, check_all=STREAM_ABOVE)
    assert prepared.lazy is not None  # streamed
    try:
        with dask.config.set(QUIET_DASK_LOG), DaskExecutor(scheduler=dask_cluster_address) as ex:
            watch = _Watch(ex._client, DASK_SCALE)
            try:
                result = run_sweep(prepared, ex, watch)
            finally:
                watch.stop()
            capacity = ex.capacity
    finally:
        tracemalloc.stop()
    assert result.exit_code == 0, result.failures[:3]
    assert len(rows(out)) == DASK_SCALE and result.ran == DASK_SCALE

    # (a) the scheduler's tasks stay within the points in flight
    most = max(watch.reported_max, watch.polled_max)
    assert capacity == 2 and watch.reported_n >= min(DASK_SCALE, 100) and watch.polled_n > 0, (
        capacity,
        watch.reported_n,
    )
    assert most <= capacity + 2, f"the scheduler held up to {most} tasks; the capacity is {capacity}"

    # (b) the coordinator's memory does not grow with the points
    first, last = watch.first, DASK_SCALE
    diff = watch.snapshots[last].compare_to(watch.snapshots[first], "lineno")
    # One block at a line, new since the first snapshot, is a table that grew by doubling (a dict or list made
    # before tracing began, e.g. the interpreter's interned strings when pathlib interns a new name): it is
    # traced whole when it is reallocated, a step of megabytes that does not scale with the points. What a
    # coordinator keeps per point is new objects, many blocks: those are what is counted.
    resized = [s for s in diff if s.count == 1 and s.count_diff == 1]
    growth = sum(s.size_diff for s in diff if s not in resized)
    per_point = growth / (last - first)
    blocks = sum(s.count_diff for s in diff) / (last - first)
    where = "\n".join(str(s) for s in diff[:8])
    print(
        f"\n{DASK_SCALE} points: scheduler tasks at most {watch.reported_max} when a point is reported "
        f"({watch.reported_n} samples), {watch.polled_max} polled ({watch.polled_n} polls); coordinator memory "
        f"{growth} B over {last - first} points = {per_point:.1f} B/point, {blocks:.3f} blocks/point (traced in "
        f"all: {watch.traced[last] - watch.traced[first]} B; single blocks resized: "
        f"{sum(s.size_diff for s in resized)} B)\n{where}"
    )
    measured = last - first
    assert blocks * measured < FILL_ONCE_BLOCKS + BLOCKS_PER_POINT * measured, (
        f"the coordinator kept {blocks:.2f} new blocks a point; grew most at:\n{where}"
    )
    assert growth < FILL_ONCE_BYTES + BYTES_PER_POINT * measured, (
        f"the coordinator kept {per_point:.0f} B per point ({growth} B from point {first} to {last}); grew most at:\n"
        f"{where}"
    )
