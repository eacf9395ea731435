"""Streamed points (issue 22): a large sweep's coordinator holds nothing per point, and its resume reads flags.

A sweep of more than ``check_all`` points streams them: each point's entry lives in the coordinator
from the moment the lazy plan reaches it until its final status is committed, and a resume of the same
sweep reads one flag per finished point instead of rebuilding (validating, hashing, reading the file of)
every one. The executor here answers every point at once with numbers computed from its config (the
coordinator's bookkeeping is what is under test, not the simulation), so thousands of points take
seconds; the real points' kill tests are in ``test_sweep_kill.py`` and ``test_sweep_scale.py``.
"""

from __future__ import annotations

import concurrent.futures as cf
import csv
import gc
import sqlite3
import tracemalloc
from pathlib import Path

import pytest

import ailc_cli.sweep.run as runmod
from ailc_cli.sweep import SerialExecutor, load_manifest, prepare as prepare_module, prepare_sweep, run_sweep, state
from ailc_cli.sweep.plan import LazyPlan
from ailc_cli.sweep.spec import SweepError, spec_from_dict
from ailc_cli.sweep.tasks import PointResult, PointTask

ROOT = Path(__file__).resolve().parents[1]
PAPER = ROOT / "configs" / "paper.yaml"
TINY = {"simulation.iterations": 1, "simulation.T": 0.2, "simulation.t_settle": 0.1}
BETA = "controller.adaptation.beta1"


def _spec(n: int, **kw):
    """A grid of ``n`` values of beta1 (valid, distinct points), ``store: metrics``."""
    return spec_from_dict(
        {"base": str(PAPER), "set": TINY, "grid": {BETA: [float(100 + i) for i in range(n)]}, "store": "metrics", **kw},
        "test",
    )


class Instant(SerialExecutor):
    """Answers each point at once with metrics made from its beta1 (same config, same numbers);
    ``stop_after``: a KeyboardInterrupt once that many points were answered (a Ctrl-C mid-sweep)."""

    capacity = 4

    def __init__(self, stop_after: int | None = None) -> None:
        super().__init__()
        self.stop_after = stop_after
        self.answered = 0

    def wait(self, handles: list[cf.Future], timeout: float) -> list[cf.Future]:
        done = []
        for fut in handles:
            task = self._pending.pop(fut, None)
            if task is not None:
                if self.stop_after is not None and self.answered >= self.stop_after:
                    raise KeyboardInterrupt
                fut.set_result(_answer(task))
                self.answered += 1
            done.append(fut)
        return done


def _answer(task: PointTask) -> PointResult:
    beta = float(task.config["controller"]["adaptation"]["beta1"])
    metrics = {"int_ephi_sq": [1.0 / beta], "sup_abs_e_settled": [[1e-3 / beta, 2e-3 / beta]]}
    final = {"int_ephi_sq": 1.0 / beta}
    return PointResult(task.id, "complete", "", 1, final, -1, 0.001, "instant", 0, "int_ephi_sq", metrics)


def _rows(sweep_dir: Path) -> list[dict[str, str]]:
    with open(sweep_dir / "summary.csv", newline="") as fh:
        return list(csv.DictReader(fh))


def _run(spec, out: Path, ex: SerialExecutor, check_all: int = 10):
    with ex:
        return run_sweep(prepare_sweep(spec, out, check_all=check_all), ex)


@pytest.fixture(scope="module")
def unbroken(tmp_path_factory) -> tuple[Path, list[dict[str, str]]]:
    out = tmp_path_factory.mktemp("stream") / "unbroken"
    result = _run(_spec(300), out, Instant())
    assert result.exit_code == 0 and result.ran == 300
    return out, _rows(out)


def test_a_streamed_sweep_holds_no_entry_once_its_points_are_committed(unbroken):
    out, rows = unbroken
    assert len(rows) == 300 and {r["status"] for r in rows} == {"complete"}
    assert [float(r[BETA]) for r in rows] == [float(100 + i) for i in range(300)]  # the plan's order
    con = sqlite3.connect(out / state.DB_NAME)
    seqs = con.execute("SELECT seq - ?, idx FROM points ORDER BY seq", (state.STREAM_BASE,)).fetchall()
    con.close()
    assert seqs == [(i, i) for i in range(300)]  # every point streamed, its row named by its plan index
    manifest = load_manifest(out, listed_only=True)
    assert manifest.points == [] and manifest.stream is not None
    assert (manifest.stream.finished, manifest.stream.rows, manifest.stream.done.count(1)) == (300, 300, 300)
    assert load_manifest(out).points[7]["index"] == 7  # a report still reads every entry


def test_the_coordinators_memory_does_not_grow_with_the_points(tmp_path):
    """Python memory retained by the coordinator after N points, for two N: its growth per point is the
    flags' byte, not an entry (a held entry is about 1 KiB, and the old coordinator kept one per point)."""

    def retained(side: int) -> int:
        # a cube of three axes: side**3 points from 3*side values (the plan holds its axes' values, ~300 B each)
        n = side**3
        grid = {
            BETA: [float(100 + i) for i in range(side)],
            "controller.adaptation.beta2": [float(100 + i) for i in range(side)],
            "controller.lam": [float(5 + i) for i in range(side)],
        }
        spec = spec_from_dict({"base": str(PAPER), "set": TINY, "grid": grid, "store": "metrics"}, "test")
        prepared = prepare_sweep(spec, tmp_path / f"n{n}", check_all=10)
        gc.collect()
        tracemalloc.start()
        try:
            with Instant() as ex:
                result = run_sweep(prepared, ex)
            gc.collect()
            held = tracemalloc.get_traced_memory()[0]
        finally:
            tracemalloc.stop()
        assert result.ran == n and result.results == []
        assert prepared.manifest.points == [] and prepared.manifest._live == {}
        return held

    small, large = retained(5), retained(10)  # 125 and 1000 points
    assert (large - small) / 875 < 150, (small, large)


def test_a_resume_passes_the_finished_points_without_planning_them(unbroken, tmp_path, monkeypatch):
    _, want = unbroken
    out = tmp_path / "cut"
    with pytest.raises(KeyboardInterrupt):
        _run(_spec(300), out, Instant(stop_after=120))
    stored = load_manifest(out, listed_only=True)
    assert stored.points == [] and stored.stream is not None and stored.stream.finished == 120
    planned: list[int] = []
    real = LazyPlan.point_at
    monkeypatch.setattr(LazyPlan, "point_at", lambda self, i: planned.append(i) or real(self, i))
    again = prepare_sweep(None, out)
    assert again.done == 120 and again.run_total == 180
    with Instant() as ex:
        result = run_sweep(again, ex)
    assert result.exit_code == 0 and result.ran == 180
    assert min(planned) >= 120 and len(planned) == len(set(planned))  # the finished 120 were never planned
    assert _rows(out) == want


def test_killed_between_commits_a_resume_reruns_only_what_was_not_committed(unbroken, tmp_path, monkeypatch):
    """A kill after some batches (no final save, no summary): the committed points are kept, the others run.

    Each point is its own batch here (``COMMIT_SECONDS`` 0): the instant points would otherwise share one."""
    _, want = unbroken
    monkeypatch.setattr(runmod, "COMMIT_SECONDS", 0.0)
    out = tmp_path / "killed"

    class Killed(BaseException):
        pass

    saves = []
    real_save = prepare_module.Manifest.save

    def save(self, sweep_dir):
        saves.append(1)
        if len(saves) == 30:
            raise Killed  # the process dies here: this save never commits, nothing after it runs
        return real_save(self, sweep_dir)

    monkeypatch.setattr(prepare_module.Manifest, "save", save)
    with pytest.raises(Killed):
        _run(_spec(300), out, Instant())
    monkeypatch.setattr(prepare_module.Manifest, "save", real_save)
    again = prepare_sweep(None, out)
    assert 0 < again.done < 300
    with Instant() as ex:
        result = run_sweep(again, ex)
    assert result.exit_code == 0 and result.ran == 300 - again.done
    assert _rows(out) == want
    con = sqlite3.connect(out / state.DB_NAME)
    assert con.execute("SELECT count(*), count(DISTINCT id), count(DISTINCT idx) FROM points").fetchone() == (300,) * 3
    con.close()


def test_an_unfinished_streamed_row_is_replaced_when_its_point_is_reached_again(tmp_path):
    out = tmp_path / "s"

    class Fails(Instant):
        def wait(self, handles, timeout):
            done = super().wait(handles, timeout)
            for fut in done:  # point 3 fails the first time
                r = fut.result()
                if r.final.get("int_ephi_sq") == 1.0 / 103.0:
                    fut._result = PointResult(r.id, "failed", "RuntimeError: boom")
            return done

    first = _run(_spec(20), out, Fails())
    assert first.exit_code == 1 and [e["status"] for e in first.failures] == ["failed"]
    assert first.failed == 1 and first.failures[0]["index"] == 3
    result = run_sweep(prepare_sweep(None, out), Instant())
    assert result.exit_code == 0 and result.ran == 1  # only the failed point ran again
    con = sqlite3.connect(out / state.DB_NAME)
    assert con.execute("SELECT count(*), sum(status = 'complete') FROM points").fetchone() == (20, 20)
    con.close()


def test_a_new_grid_in_the_folder_of_a_streamed_sweep_lists_its_points(unbroken, tmp_path):
    """Another definition gives plan indices other points: the old streamed rows become listed ones, kept."""
    import shutil

    out = tmp_path / "grown"
    shutil.copytree(unbroken[0], out)
    bigger = spec_from_dict(
        {"base": str(PAPER), "set": TINY, "grid": {BETA: [float(100 + i) for i in range(320)]}, "store": "metrics"},
        "test",
    )
    prepared = prepare_sweep(bigger, out, check_all=10)
    assert prepared.manifest.stream is None and len(prepared.points) == 300 and prepared.done == 300
    with Instant() as ex:
        result = run_sweep(prepared, ex)
    assert result.exit_code == 0 and result.ran == 20
    rows = _rows(out)
    assert sorted(float(r[BETA]) for r in rows) == [float(100 + i) for i in range(320)]
    assert rows[:300] == unbroken[1]  # the earlier points first, unchanged


def test_a_streamed_duplicate_is_refused_by_an_indexed_lookup(tmp_path, monkeypatch):
    """Two indices of one experiment in a lazy plan (here made by a patched hash: a grid's own repeats are
    refused at plan time): the second is refused with its index, whether the first is held or committed."""
    real = LazyPlan.point_at

    def point_at(self, i):
        p = real(self, i)
        if i in (2, 10):  # point 2 is still held when it is reached, point 10 long committed and dropped
            p.sha256 = real(self, 1).sha256
        return p

    out = tmp_path / "dup"
    prepared = prepare_sweep(_spec(12), out, check_all=1)  # its checks planned before the patch
    monkeypatch.setattr(LazyPlan, "point_at", point_at)
    with Instant() as ex:
        result = run_sweep(prepared, ex)
    assert result.ran == 10
    skipped = load_manifest(out).skipped_invalid
    assert [r["index"] for r in skipped] == [2, 10]
    assert all(f"same experiment as point {{'{BETA}': 101.0}}" in r["error"] for r in skipped)


def test_a_schema_1_database_is_upgraded_by_its_first_writer(unbroken, tmp_path):
    """A folder of the ailc before streamed points (no ``idx`` column, every point listed) reads and resumes."""
    import shutil

    out = tmp_path / "v1"
    shutil.copytree(unbroken[0], out)
    con = sqlite3.connect(out / state.DB_NAME)
    con.executescript(
        "DROP INDEX points_idx; UPDATE points SET seq = seq - (1 << 40); ALTER TABLE points DROP COLUMN idx; "
        "PRAGMA user_version = 1;"
    )
    con.close()
    listed = load_manifest(out, listed_only=True)
    assert len(listed.points) == 300 and listed.stream is None and "index" not in listed.points[0]
    with Instant() as ex:
        result = run_sweep(prepare_sweep(None, out), ex)
    assert result.exit_code == 0 and result.ran == 0
    con = sqlite3.connect(out / state.DB_NAME)
    assert con.execute("PRAGMA user_version").fetchone()[0] == state.SCHEMA_VERSION
    con.close()
    assert _rows(out) == unbroken[1]


def test_a_stream_of_2e5_finished_points_is_read_as_one_byte_a_point(tmp_path):
    """The flags of a resume: its memory per point, against an entry's ~1 KiB."""
    db = tmp_path / state.DB_NAME
    writer = state.StateWriter(db, fresh=True)
    n = 200_000
    header = {"base": {"path": "/x", "sha256": "0" * 64, "config": {}}, "definition": {"lazy": True}}
    for start in range(0, n, 50_000):
        entries = [
            {
                "id": f"{i:016x}",
                "sha256": f"{i:016x}" * 4,
                "file": state.point_file(f"{i:016x}"),
                "values": {"k": i},
                "status": "complete" if i % 5 else "failed",
                "index": i,
                "metrics": {"int_ephi_sq": [0.5]},
            }
            for i in range(start, start + 50_000)
        ]
        writer.write(header, [], [], 0, [], 0, streamed=entries)
    writer.close()
    gc.collect()
    tracemalloc.start()
    try:
        stream = state.read_stream(db)
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert stream is not None and (stream.rows, stream.finished) == (n, n - n // 5)
    assert stream.passed(1) and not stream.passed(0) and not stream.passed(n)
    assert peak < n + 200 * state.CHUNK, peak  # one byte a point, and a block of CHUNK rows fetched at a time


def test_an_edited_file_of_a_finished_streamed_point_stops_its_resume(tmp_path, monkeypatch):
    """Streamed rows are not rebuilt, so the files they read are digested again: an edit is refused, and with
    --force the points that read it are planned and run again."""
    monkeypatch.setattr(prepare_module, "CHECK_COMBINATIONS", 0)
    table = tmp_path / "ref.csv"
    import numpy as np

    t = np.linspace(0.0, 0.2, 21)
    table.write_text("t,q1,q2\n" + "".join(f"{x},{0.1 * x},{0.2 * x}\n" for x in t))
    s = spec_from_dict(
        {
            "base": str(PAPER),
            "set": {**TINY, "reference": {"kind": "table", "path": str(table)}},
            "grid": {BETA: [300.0, 400.0, 500.0]},
            "store": "metrics",
        },
        "test",
    )
    out = tmp_path / "tab"
    with Instant() as ex:
        assert run_sweep(prepare_sweep(s, out, check_all=1), ex).ran == 3
    table.write_text("t,q1,q2\n" + "".join(f"{x},{0.3 * x},{0.2 * x}\n" for x in t))
    with pytest.raises(SweepError, match=r"changed since sweep directory .* Fix: restore the file"):
        prepare_sweep(None, out)
    again = prepare_sweep(None, out, force=True)
    assert again.done == 0
    with Instant() as ex:
        assert run_sweep(again, ex).ran == 3


def test_the_console_lists_the_first_failures_and_counts_the_rest(tmp_path, monkeypatch):
    """A sweep of many failed points prints the first ``FAILURES_LISTED`` of them and says how many more."""
    from ailc_cli.sweep import console as sweep_console, run as run_module

    class AllFail(Instant):
        def wait(self, handles, timeout):
            done = super().wait(handles, timeout)
            for fut in done:
                r = fut.result()
                fut._result = PointResult(r.id, "failed", "RuntimeError: boom")
            return done

    monkeypatch.setattr(run_module, "FAILURES_LISTED", 5)
    result = _run(_spec(30), tmp_path / "f", AllFail())
    assert (result.failed, len(result.failures)) == (30, 5)
    with sweep_console.console.capture() as out, sweep_console.err_console.capture() as err:
        sweep_console._print_result(result)
    assert "30 failed" in out.get()
    listed = err.get()
    assert sum(e["id"] in listed for e in _rows_failed(tmp_path / "f")) == 5
    assert "and 25 more points that did not complete" in listed


def _rows_failed(sweep_dir: Path) -> list[dict[str, str]]:
    return [{"id": r["point_id"]} for r in _rows(sweep_dir) if r["status"] == "failed"]


def test_a_lost_file_of_a_finished_streamed_point_is_run_again_after_the_summary_finds_it(tmp_path):
    """A resume passes a finished streamed row without opening its file; the summary does open it, marks a lost
    one ``missing``, and sets its row pending, so the next resume runs that point (and only it) again."""
    from ailc_cli.sweep import write_summary
    from ailc_cli.sweep.lock import SweepLock

    spec = spec_from_dict({"base": str(PAPER), "set": TINY, "grid": {BETA: [300.0, 400.0, 500.0]}}, "test")
    out = tmp_path / "full"
    with SerialExecutor() as ex:
        first = run_sweep(prepare_sweep(spec, out, check_all=1), ex)
    assert first.exit_code == 0 and first.ran == 3
    want = {r["point_id"]: r for r in _rows(out)}
    lost = sorted(out.glob("points/*/*.h5"))[1]
    lost.unlink()
    again = prepare_sweep(None, out)
    assert again.done == 3  # passed by its row: the file is not opened
    with SweepLock(out, holder=lambda: ""):
        write_summary(out, requeue=True)
    rows = {r["point_id"]: r for r in _rows(out)}
    assert rows[lost.stem]["status"] == "missing"
    con = sqlite3.connect(out / state.DB_NAME)
    assert con.execute("SELECT status FROM points WHERE id = ?", (lost.stem,)).fetchone() == ("pending",)
    con.close()
    resumed = prepare_sweep(None, out)
    assert resumed.done == 2
    with SerialExecutor() as ex:
        result = run_sweep(resumed, ex)
    assert result.exit_code == 0 and result.ran == 1 and lost.is_file()
    got = {r["point_id"]: r for r in _rows(out)}
    assert got.keys() == want.keys() and all(got[k]["status"] == "complete" for k in got)
    assert got == want  # the same point run again: the summary of the unbroken sweep (it has no wall times)
