"""The sweep's state in SQLite (``sweep.db``, issue 22): reading it at scale, its refusals, the journal mode,
folders of older ailc (read without writing, migrated by the first resume, also after a kill mid-migration),
the metrics of points that keep no file, and the streamed summary."""

from __future__ import annotations

import csv
import os
import shutil
import sqlite3
import time
from pathlib import Path

import h5py
import numpy as np
import pytest
import yaml
from conftest import cli_output
from sweep_helpers import old_rows, rows
from typer.testing import CliRunner

import ailc_cli.sweep.state as state
from ailc_cli.cli import app
from ailc_cli.sweep import SerialExecutor, load_manifest, prepare_sweep, run_sweep
from ailc_cli.sweep.manifest import FORMAT_VERSION, Manifest
from ailc_cli.sweep.run import write_summary
from ailc_cli.sweep.spec import SweepError
from ailc_cli.sweep.summary_table import build_rows, read_summary, write_csv

ROOT = Path(__file__).resolve().parents[1]
FIXTURES = {
    "aa824c1": ROOT / "tests" / "fixtures" / "sweep-main-aa824c1",
    "b8f611f": ROOT / "tests" / "fixtures" / "sweep-b8f611f",
}
runner = CliRunner()


def _synthetic(folder: Path, n: int, close: bool = True) -> Manifest:
    """A database of ``n`` points (not runnable: the state alone, as a 10^5-point sweep leaves it)."""
    m = Manifest("/x/base.yaml", "0" * 64, {"name": "x"}, {"grid": {"k": list(range(n))}}, ["k"], 1e-5)
    for i in range(n):
        pid = f"{i:016x}"
        m.points.append(
            {
                "id": pid,
                "sha256": pid * 4,
                "file": state.point_file(pid),
                "values": {"k": i, "controller.lam": 10.0},
                "status": "complete" if i % 3 else "pending",
                "message": "",
                "iterations_completed": 5,
                "wall_time": 1.25,
                "worker": "host:1",
                "resumed_from": 0,
            }
        )
    m.save(folder)
    if close:
        m.close()
    return m


def _tree(folder: Path) -> dict[str, tuple[bytes, int]]:
    """Every file and folder under ``folder`` with its bytes and mtime (what 'writes nothing' compares)."""
    out = {}
    for p in sorted(folder.rglob("*")):
        out[str(p.relative_to(folder))] = (p.read_bytes() if p.is_file() else b"", p.stat().st_mtime_ns)
    return out


# ------------------------------------------------------------------ scale
def test_the_state_of_1e5_points_is_read_in_seconds_with_a_constant_number_of_queries(tmp_path, monkeypatch):
    n = 100_000
    start = time.perf_counter()
    _synthetic(tmp_path, n)
    written = time.perf_counter() - start
    statements: list[str] = []
    real = state.connect_readonly

    def traced(path):
        con = real(path)
        con.set_trace_callback(statements.append)
        return con

    monkeypatch.setattr(state, "connect_readonly", traced)
    start = time.perf_counter()
    m = load_manifest(tmp_path)
    read = time.perf_counter() - start
    print(f"\nstate of {n} points: written in {written:.2f} s, read in {read:.2f} s")
    assert len(m.points) == n and m.points[12345]["values"] == {"k": 12345, "controller.lam": 10.0}
    assert m.entry(f"{99_999:016x}")["id"] == f"{99_999:016x}"  # found by the index
    assert m.counts() == {"complete": n - (n + 2) // 3, "pending": (n + 2) // 3}
    assert len(statements) <= 10, statements  # one SELECT of the points, not one per point
    assert read < 60.0  # a generous bound for a loaded 2-core machine; measured 1.3 s of CPU there


def test_a_save_writes_the_changed_points_only(tmp_path):
    m = _synthetic(tmp_path, 2000, close=False)
    before = m._writer.con.total_changes
    m.set_status(f"{7:016x}", "failed", "boom")
    m.points.append({**m.points[0], "id": "f" * 16, "file": state.point_file("f" * 16)})
    m.save(tmp_path)
    changes = m._writer.con.total_changes - before
    m.close()
    assert changes <= 2 + len(m.header()) + 1  # two points and the header rows, not 2001 points
    again = load_manifest(tmp_path)
    assert again.entry(f"{7:016x}")["status"] == "failed" and len(again.points) == 2001


# ------------------------------------------------------------------ refusals (issue 20)
def _garbage(db: Path) -> None:
    db.write_bytes(os.urandom(4096))


def _truncated(db: Path) -> None:
    data = db.read_bytes()
    db.write_bytes(data[: len(data) // 2])


def _wrong_schema(db: Path) -> None:
    with sqlite3.connect(db) as con:
        con.execute("PRAGMA user_version = 99")


def _foreign(db: Path) -> None:
    db.unlink()
    with sqlite3.connect(db) as con:
        con.execute("CREATE TABLE t (x)")


@pytest.mark.parametrize("damage", [_garbage, _truncated, _wrong_schema, _foreign])
def test_a_damaged_or_foreign_database_is_refused_with_one_paragraph(tmp_path, damage):
    folder = tmp_path / "s"
    _synthetic(folder, 3000)
    (folder / "sweep.yaml").write_text(yaml.safe_dump({"ailc_sweep": FORMAT_VERSION, "state": "sweep.db"}))
    damage(folder / "sweep.db")
    with pytest.raises(SweepError) as caught:
        load_manifest(folder)
    message = str(caught.value)
    assert str(folder / "sweep.db") in message and "Fix:" in message and "\n" not in message
    for args in (
        ["report", str(folder), "-o", str(tmp_path / "r")],
        ["export", str(folder), "-f", "csv", "-o", str(tmp_path / "e.csv")],
        ["sweep", "--resume", str(folder), "--dry-run"],
        ["sweep", "--resume", str(folder), "--summary"],
    ):
        result = runner.invoke(app, args)
        text = cli_output(result, collapse=True)
        assert result.exit_code == 2 and "sweep.db" in text and "Traceback" not in text, text
    if damage is _wrong_schema:
        assert "schema version 99, newer than this ailc reads" in message


# ------------------------------------------------------------------ journal mode
MOUNTS = """\
22 1 0:21 / / rw,relatime - ext4 /dev/sda1 rw
40 22 0:40 / /scratch rw,relatime - nfs4 server:/export rw,vers=4.2
41 40 0:41 / /scratch/local\\040disk rw - xfs /dev/sdb1 rw
"""


def test_the_journal_mode_follows_the_file_system(monkeypatch):
    monkeypatch.delenv(state.JOURNAL_ENV, raising=False)
    assert state.filesystem_type(Path("/scratch/run/x"), MOUNTS) == "nfs4"
    assert state.journal_mode_for(Path("/scratch/run"), MOUNTS) == "delete"
    assert state.journal_mode_for(Path("/home/me"), MOUNTS) == "wal"
    assert state.filesystem_type(Path("/scratch/local disk/a"), MOUNTS) == "xfs"
    assert state.journal_mode_for(Path("/scratch/local disk/a"), MOUNTS) == "wal"
    monkeypatch.setenv(state.JOURNAL_ENV, "delete")
    assert state.journal_mode_for(Path("/home/me"), MOUNTS) == "delete"


@pytest.mark.parametrize("mode", ["wal", "delete"])
def test_the_writer_uses_its_journal_mode_with_full_sync_and_leaves_one_file(tmp_path, monkeypatch, mode):
    monkeypatch.setenv(state.JOURNAL_ENV, mode)
    m = _synthetic(tmp_path, 10)
    m.stored_format = FORMAT_VERSION
    m.save(tmp_path)
    con = m._writer.con
    assert con.execute("PRAGMA journal_mode").fetchone()[0] == mode
    assert con.execute("PRAGMA synchronous").fetchone()[0] == 2  # FULL
    m.close()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["sweep.db", "sweep.yaml"]  # checkpointed into one file


# ------------------------------------------------------------------ folders of older ailc
@pytest.fixture(params=sorted(FIXTURES))
def old(request, scratch) -> tuple[Path, Path]:
    out = scratch / request.param
    shutil.copytree(FIXTURES[request.param], out)
    return FIXTURES[request.param], out


def test_report_export_and_dry_run_read_an_old_folder_without_writing_anything(old, tmp_path):
    _, folder = old
    before = _tree(folder)
    for args in (
        ["report", str(folder), "-o", str(tmp_path / "report")],
        ["report", str(folder), "--table-only"],
        ["export", str(folder), "--format", "csv", "-o", str(tmp_path / "e.csv")],
        ["sweep", "--resume", str(folder), "--dry-run"],
    ):
        result = runner.invoke(app, args)
        assert result.exit_code == 0, cli_output(result)
    assert _tree(folder) == before


def test_the_summary_on_demand_of_an_old_folder_writes_the_summary_and_changes_nothing_else(old):
    """``--resume DIR --summary`` of a format-1 folder: summary.csv and .h5 (and the lock file), no migration.

    An unsampled sweep's summary is the one its ailc wrote: b8f611f's ``summary.csv`` comes back byte for byte
    (aa824c1's lacks the later ``iterations_to``).
    """
    fixture, folder = old
    before = _tree(folder)
    result = runner.invoke(app, ["sweep", "--resume", str(folder), "--summary"])
    assert result.exit_code == 0 and "summary of 2 points" in cli_output(result, collapse=True), cli_output(result)
    after = _tree(folder)
    written = {"summary.csv", "summary.h5", ".sweep.lock"}
    assert {k: v for k, v in after.items() if k not in written} == {
        k: v for k, v in before.items() if k not in written
    }  # sweep.yaml, points/ and every point file: the same bytes and mtimes, no sweep.db, no sub-folder
    assert set(after) - set(before) <= {".sweep.lock"}
    assert yaml.safe_load((folder / "sweep.yaml").read_text())["ailc_sweep"] == 1
    assert load_manifest(folder).stored_format == 1
    if fixture.name.endswith("b8f611f"):
        assert (folder / "summary.csv").read_bytes() == (fixture / "summary.csv").read_bytes()
        with h5py.File(folder / "summary.h5", "r") as f, h5py.File(fixture / "summary.h5", "r") as g:
            assert f.attrs["columns"] == g.attrs["columns"]
    else:
        assert old_rows(folder) == rows(fixture)


def test_the_first_resume_migrates_an_old_folder_without_rerunning_it(old):
    fixture, folder = old
    names = {p.name: p.read_bytes() for p in (folder / "points").glob("*.h5")}
    with SerialExecutor() as ex:
        result = run_sweep(prepare_sweep(None, folder), ex)
    assert result.exit_code == 0 and result.results == []  # nothing rerun
    assert not list((folder / "points").glob("*.h5"))
    assert {p.name: p.read_bytes() for p in (folder / "points").glob("*/*.h5")} == names
    for p in (folder / "points").glob("*/*.h5"):
        assert p.parent.name == p.stem[:2]
    # the stub: an ailc of format 1 refuses 'ailc_sweep' above 1 ("newer than this ailc reads")
    assert yaml.safe_load((folder / "sweep.yaml").read_text()) == {"ailc_sweep": 2, "state": "sweep.db"}
    assert load_manifest(folder).stored_format == FORMAT_VERSION
    got, want = rows(folder), rows(fixture)
    for r in got:
        assert r["file"] == f"points/{r['point_id'][:2]}/{r['point_id']}.h5"
    kept = [k for k in want[0] if k != "file"]  # the fixture's columns (newer ailc add some)
    assert [{k: r[k] for k in kept} for r in got] == [{k: r[k] for k in kept} for r in want]
    # and it resumes again as a folder of this format, still without running anything
    with SerialExecutor() as ex:
        assert run_sweep(prepare_sweep(None, folder), ex).results == []


def test_a_migration_killed_midway_leaves_a_folder_that_still_migrates(old):
    """Killed after moving one file and while writing the database: sweep.yaml still of format 1."""
    fixture, folder = old
    first = sorted((folder / "points").glob("*.h5"))[0]
    target = folder / state.point_file(first.stem)
    target.parent.mkdir()
    os.replace(first, target)
    (folder / "sweep.db").write_bytes(b"SQLite format 3\x00" + os.urandom(500))  # half a database
    (folder / "sweep.db-journal").write_bytes(os.urandom(100))
    assert prepare_sweep(None, folder).to_run == []  # read as format 1, the moved file found where it went
    with SerialExecutor() as ex:
        assert run_sweep(prepare_sweep(None, folder), ex).results == []
    assert yaml.safe_load((folder / "sweep.yaml").read_text())["ailc_sweep"] == 2
    assert [r["status"] for r in rows(folder)] == [r["status"] for r in rows(fixture)]
    assert not (folder / "sweep.db-journal").exists()


# ------------------------------------------------------------------ points without a file; the streamed summary
@pytest.fixture
def migrated(scratch) -> Path:
    out = scratch / "migrated"
    shutil.copytree(FIXTURES["b8f611f"], out)
    with SerialExecutor() as ex:
        run_sweep(prepare_sweep(None, out), ex)
    return out


def test_a_point_whose_metrics_the_database_holds_needs_no_file(migrated):
    m = load_manifest(migrated)
    kept, gone = m.points
    before = {r["point_id"]: r for r in rows(migrated)}[gone["id"]]
    with h5py.File(migrated / gone["file"], "r") as f:  # the metrics a worker of store: metrics would report
        metrics = {k: f["metrics"][k][...].tolist() for k in f["metrics"]}
    (migrated / gone["file"]).unlink()
    m.set_status(gone["id"], "complete", "", iterations_completed=2, metrics=metrics)
    m.save(migrated)
    m.close()
    again = load_manifest(migrated)
    assert again.entry(gone["id"])["metrics_stored"] and "metrics" not in again.entry(gone["id"])
    assert load_manifest(migrated, with_metrics=True).entry(gone["id"])["metrics"] == metrics
    assert prepare_sweep(None, migrated).to_run == []  # finished without a file: not rerun
    write_summary(migrated)
    after = {r["point_id"]: r for r in rows(migrated)}[gone["id"]]
    skip = {"file"}  # the file column names where the file would be
    assert {k: v for k, v in after.items() if k not in skip} == {k: v for k, v in before.items() if k not in skip}
    # a later save that does not touch the metrics keeps them
    m = load_manifest(migrated)
    m.stored_format = FORMAT_VERSION
    m.set_status(kept["id"], "complete", "")
    m.save(migrated)
    m.close()
    assert load_manifest(migrated, with_metrics=True).entry(gone["id"])["metrics"] == metrics


def test_the_streamed_summary_is_the_one_built_in_memory(migrated, tmp_path, monkeypatch):
    monkeypatch.setattr("ailc_cli.sweep.summary_table.H5_BLOCK", 1)  # a block per row: the blocks' seams too
    write_summary(migrated)
    m = load_manifest(migrated)
    rows_ = build_rows(m.points, migrated, m.threshold, m.iterations_to, m.base_kind)
    write_csv(rows_, m.keys, tmp_path / "summary.csv")
    assert (migrated / "summary.csv").read_bytes() == (tmp_path / "summary.csv").read_bytes()
    table = read_summary(migrated / "summary.h5")
    with open(tmp_path / "summary.csv", newline="") as fh:
        want = list(csv.DictReader(fh))
    assert len(table) == len(want) == 2
    for c in table.columns:
        col = table.table[c]
        for i, r in enumerate(want):
            if col.dtype.kind == "f":
                assert (np.isnan(col[i]) and r[c] == "") or col[i] == float(r[c]), c
            else:
                assert str(col[i]) == r[c], c
    for name, arr in table.metrics.items():
        for i, r in enumerate(rows_):
            np.testing.assert_array_equal(arr[i, : r.iterations_completed], r.metrics[name])


def test_export_and_the_summary_on_demand_read_the_database(migrated, tmp_path):
    want = (migrated / "summary.csv").read_text()
    for name in ("summary.csv", "summary.h5"):
        (migrated / name).unlink()
    before = _tree(migrated)
    result = runner.invoke(app, ["export", str(migrated), "-f", "csv", "-o", str(tmp_path / "e.csv")])
    assert result.exit_code == 0, cli_output(result)
    assert _tree(migrated) == before  # streamed into a temporary folder, not into the sweep's
    with open(tmp_path / "e.csv", newline="") as fh:
        exported = list(csv.DictReader(fh))
    assert [r["point_id"] for r in exported] == [e["id"] for e in load_manifest(migrated).points]
    result = runner.invoke(app, ["sweep", "--resume", str(migrated), "--summary"])
    assert result.exit_code == 0 and "summary of 2 points" in cli_output(result, collapse=True), cli_output(result)
    assert (migrated / "summary.csv").read_text() == want
    refused = runner.invoke(app, ["sweep", str(ROOT / "configs" / "paper.yaml"), "--summary"])
    assert refused.exit_code == 2 and "--resume DIR" in cli_output(refused, collapse=True)


def test_a_full_rewrite_in_another_order_keeps_the_stored_metrics_and_drops_unlisted_points(tmp_path):
    """A --force rebuild lists the points anew: rows are matched by id, not by position."""
    m = _synthetic(tmp_path, 50, close=False)
    m.set_status(m.points[30]["id"], "complete", "", metrics={"rms_e": [[0.5, 0.25]]})
    m.save(tmp_path)
    m.close()
    again = load_manifest(tmp_path)
    again.points = list(reversed(again.points))[:40]  # another order, and 10 points no longer listed
    for e in again.points:
        e.pop("metrics_stored", None)
    again.save(tmp_path)
    again.close()
    back = load_manifest(tmp_path, with_metrics=True)
    assert [e["id"] for e in back.points] == [f"{i:016x}" for i in range(49, 9, -1)]
    assert back.entry(f"{30:016x}")["metrics"] == {"rms_e": [[0.5, 0.25]]}
    assert sum("metrics" in e for e in back.points) == 1


def test_a_state_too_large_for_the_memory_is_refused_before_a_row_is_read(tmp_path, monkeypatch):
    """Issue 20: the read's memory (MEMORY_PER_BYTE per byte on disk, measured) is checked against MemAvailable."""
    from ailc_cli.storage import bounds

    folder = tmp_path / "s"
    _synthetic(folder, 2000)
    size = (folder / "sweep.db").stat().st_size
    monkeypatch.setattr(bounds, "available_memory", lambda: state.MEMORY_PER_BYTE * size - 1)
    queries = []
    real = state.connect_readonly
    monkeypatch.setattr(state, "connect_readonly", lambda p: queries.append(p) or real(p))
    with pytest.raises(SweepError, match=r"Reading the sweep state .* needs about .* of memory.* Fix:"):
        load_manifest(folder)
    assert queries == []  # refused before the database was opened
    result = runner.invoke(app, ["report", str(folder), "-o", str(tmp_path / "r")])
    text = cli_output(result, collapse=True)
    assert result.exit_code == 2 and "needs about" in text and "Traceback" not in text, text
    monkeypatch.setattr(bounds, "available_memory", lambda: state.MEMORY_PER_BYTE * size)
    assert len(load_manifest(folder).points) == 2000  # at the limit it reads
