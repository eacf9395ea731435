"""Sweep safety in process: the folder lock, resuming a point from its finished iterations,
durable writes (fsync before naming), the SIGTERM guard, and old folders named by an older hash."""

from __future__ import annotations

import os
import shutil
import signal
import sys
from pathlib import Path

import h5py
import numpy as np
import pytest
from conftest import cli_output
from sweep_helpers import GAMMA, PAPER, ROOT, interrupt_first_point_after, old_rows, rows, set_opts
from typer.testing import CliRunner

import ailc_cli.experiment as experiment
from ailc_cli.cli import app
from ailc_cli.config import loader
from ailc_cli.sweep import SerialExecutor, SweepBusyError, SweepLock, load_manifest, prepare_sweep, run_sweep
from ailc_cli.sweep.manifest import Manifest
from ailc_cli.sweep.run import _no_second_interrupt
from ailc_cli.sweep.spec import spec_from_options

SETS = ["simulation.T=0.5", "simulation.t_settle=0.25", "simulation.iterations=3"]
FIXTURE = ROOT / "tests" / "fixtures" / "sweep-main-aa824c1"
FIXTURE_SETS = ["simulation.T=0.2", "simulation.t_settle=0.1", "simulation.iterations=2"]

runner = CliRunner()


def _spec(sets=SETS, grid=(f"{GAMMA}=0,1",)):
    return spec_from_options(PAPER, list(grid), set_=list(sets))


def _serial(spec, out: Path):
    prepared = prepare_sweep(spec, out)
    with SerialExecutor() as ex:
        return run_sweep(prepared, ex)


# ------------------------------------------------------------------- lock
def _snapshot(folder: Path) -> dict[str, bytes]:
    return {str(p.relative_to(folder)): p.read_bytes() for p in sorted(folder.rglob("*")) if p.is_file()}


def test_a_folder_locked_by_another_coordinator_is_refused_and_left_alone(scratch):
    fresh, out = scratch / "fresh", scratch / "s"
    args = ["sweep", str(PAPER), *set_opts(FIXTURE_SETS), "--grid", f"{GAMMA}=0,1,0.5", "--workers", "1"]
    with SweepLock(fresh):  # e.g. a coordinator that has just started in an empty folder
        result = runner.invoke(app, [*args, "-o", str(fresh)])
        assert result.exit_code == 2 and "is in use by another 'ailc sweep'" in cli_output(result, collapse=True)
        assert [p.name for p in fresh.iterdir()] == [".sweep.lock"]
    _serial(_spec(sets=FIXTURE_SETS), out)  # two of the three points
    before = _snapshot(out)
    with SweepLock(out):
        for argv in ([*args, "-o", str(out)], ["sweep", "--resume", str(out)]):
            result = runner.invoke(app, argv)
            text = cli_output(result, collapse=True)
            assert result.exit_code == 2, text
            assert "is in use by another 'ailc sweep'" in text and "Traceback" not in text
            assert "wrote nothing" in text
        with pytest.raises(SweepBusyError):
            _serial(_spec(sets=FIXTURE_SETS), out)
        assert _snapshot(out) == before
    # released: the same command runs (the third point)
    result = runner.invoke(app, [*args, "-o", str(out)])
    assert result.exit_code == 0 and "2 already finished, 1 to run" in cli_output(result, collapse=True)


# ----------------------------------------------------------------- resume
def test_an_interrupted_point_continues_from_its_finished_iterations_bit_identically(scratch, monkeypatch):
    ref = scratch / "ref"
    assert _serial(_spec(), ref).exit_code == 0

    out = scratch / "s"
    real = interrupt_first_point_after(monkeypatch, 1)
    with pytest.raises(KeyboardInterrupt):
        _serial(_spec(), out)
    first = load_manifest(out).points[0]
    with h5py.File(out / first["file"], "r") as f:
        assert f.attrs["status"] == "interrupted" and f.attrs["iterations_completed"] == 1
        wall_1 = f["metrics/wall_time"][0]
    monkeypatch.setattr(experiment, "run_experiment", real)

    prepared = prepare_sweep(None, out)
    assert prepared.resume == {first["id"]} and len(prepared.to_run) == 2
    with SerialExecutor() as ex:
        result = run_sweep(prepared, ex)
    assert result.exit_code == 0
    by_id = {r.id: r for r in result.results}
    assert by_id[first["id"]].resumed_from == 2 and load_manifest(out).points[0]["resumed_from"] == 2
    assert by_id[load_manifest(out).points[1]["id"]].resumed_from == 0
    with h5py.File(out / first["file"], "r") as f, h5py.File(ref / first["file"], "r") as g:
        assert f.attrs["status"] == "complete" and f.attrs["iterations_completed"] == 3
        assert f["metrics/wall_time"][0] == wall_1  # iteration 1 was kept, not recomputed
        for name in ("signals/e", "signals/u", "signals/ephi", "parameters/W_T", "parameters/W_profile"):
            np.testing.assert_array_equal(f[name][...], g[name][...], err_msg=name)
    assert rows(out) == rows(ref)


def test_a_point_file_that_cannot_be_continued_is_rerun_from_the_start(scratch, monkeypatch):
    ref = scratch / "ref"
    _serial(_spec(grid=[f"{GAMMA}=1"]), ref)
    out = scratch / "s"
    real = interrupt_first_point_after(monkeypatch, 2)
    with pytest.raises(KeyboardInterrupt):
        _serial(_spec(grid=[f"{GAMMA}=1"]), out)
    monkeypatch.setattr(experiment, "run_experiment", real)
    entry = load_manifest(out).points[0]
    with h5py.File(out / entry["file"], "r+") as f:
        del f["parameters/W_profile"]  # what a continued run starts from
    prepared = prepare_sweep(None, out)
    assert prepared.resume == {entry["id"]}
    with SerialExecutor() as ex:
        result = run_sweep(prepared, ex)
    (r,) = result.results
    assert r.status == "complete" and r.resumed_from == 0 and "rerun from the start" in r.message
    assert rows(out) == rows(ref)


# ---------------------------------------------------------------- durable
def test_every_file_is_fsynced_before_it_is_renamed_or_named_finished(scratch, monkeypatch):
    """Record fsync and os.replace: each replace follows an fsync of the new file and precedes one
    of its folder; a point is saved as finished in the manifest only after its file was fsynced."""
    if not Path("/proc/self/fd").is_dir():
        pytest.skip("needs /proc to name the fsynced descriptors")
    log: list[tuple[str, str]] = []
    real_fsync, real_replace, real_save = os.fsync, os.replace, Manifest.save

    def fsync(fd):
        log.append(("fsync", os.readlink(f"/proc/self/fd/{fd}")))
        return real_fsync(fd)

    def replace(src, dst):
        log.append(("replace", f"{os.path.realpath(src)} -> {os.path.realpath(dst)}"))
        return real_replace(src, dst)

    def save(self, sweep_dir):
        for e in self.points:
            if e["status"] == "complete":
                path = os.path.realpath(Path(sweep_dir) / e["file"])
                assert ("fsync", path) in log, f"{path} named finished before it was fsynced"
                assert ("fsync", os.path.dirname(path)) in log
        return real_save(self, sweep_dir)

    monkeypatch.setattr(os, "fsync", fsync)
    monkeypatch.setattr(os, "replace", replace)
    monkeypatch.setattr(Manifest, "save", save)
    out = scratch / "s"
    _serial(_spec(sets=FIXTURE_SETS), out)
    replaces = [i for i, (kind, _) in enumerate(log) if kind == "replace"]
    names = {os.path.basename(log[i][1].split(" -> ")[1]) for i in replaces}
    assert {"sweep.yaml", "summary.csv", "summary.h5"} <= names
    for i in replaces:
        src, dst = log[i][1].split(" -> ")
        if "points" in Path(dst).parts[-3:-1]:  # points/<id[:2]>/<id>.h5 (issue 22)
            # a point file's own commits (hard-linked copies, storage/commit.py) are the results
            # writer's, tested in test_results_safety and test_crash_safety; here it counts that
            # the finished file and its folder were synced before the manifest named it (save above)
            continue
        assert ("fsync", src) in log[:i], f"{dst} replaced by an unsynced file"
        # the folder is synced right after the rename, or after the renames of the same swap
        # (the results file's commit renames twice in one folder, then syncs it once: storage/commit.py)
        k = i + 1
        while (
            k < len(log)
            and log[k][0] == "replace"
            and os.path.dirname(log[k][1].split(" -> ")[1]) == os.path.dirname(dst)
        ):
            k += 1
        assert k < len(log) and log[k] == ("fsync", os.path.dirname(dst)), (
            f"folder of {dst} not synced after the rename"
        )


# ---------------------------------------------------------------- signals
@pytest.mark.skipif(sys.platform == "win32", reason="POSIX signals")
def test_the_cleanup_after_an_interrupt_ignores_a_second_sigint_or_sigterm():
    def raise_interrupt(signum, frame):
        raise KeyboardInterrupt

    saved = {s: signal.signal(s, raise_interrupt) for s in (signal.SIGINT, signal.SIGTERM)}
    try:
        with _no_second_interrupt():
            for s in (signal.SIGTERM, signal.SIGINT):
                os.kill(os.getpid(), s)  # delivered at once to the main thread: ignored
        assert signal.getsignal(signal.SIGTERM) is raise_interrupt  # restored after
        with pytest.raises(KeyboardInterrupt):
            os.kill(os.getpid(), signal.SIGTERM)
    finally:
        for s, h in saved.items():
            signal.signal(s, h)


# ------------------------------------------------- folders of older versions
@pytest.fixture
def old_folder(scratch) -> Path:
    out = scratch / "old"
    shutil.copytree(FIXTURE, out)
    return out


def _files(folder: Path) -> dict[str, bytes]:
    return {p.name: p.read_bytes() for p in sorted((folder / "points").rglob("*.h5"))}


def _moved_rows(folder: Path) -> list[dict[str, str]]:
    """:func:`old_rows`, with each file where a resume moved it: ``points/<id[:2]>/<id>.h5`` (issue 22)."""
    out = old_rows(folder)
    for r in out:
        assert r["file"] == f"points/{r['point_id'][:2]}/{r['point_id']}.h5", r["file"]
        r["file"] = f"points/{r['point_id']}.h5"
    return out


def _fixture_spec():
    return _spec(sets=FIXTURE_SETS)


def test_a_folder_made_by_main_at_aa824c1_resumes_without_rerunning(old_folder):
    files = _files(old_folder)
    assert len(files) == 2
    assert prepare_sweep(None, old_folder).to_run == []
    prepared = prepare_sweep(_fixture_spec(), old_folder)  # the same command again
    assert prepared.to_run == [] and prepared.added == 0
    with SerialExecutor() as ex:
        result = run_sweep(prepared, ex)
    assert result.exit_code == 0 and result.results == []
    assert _files(old_folder) == files
    assert _moved_rows(old_folder) == rows(FIXTURE)  # the fixture's columns unchanged; newer ones added
    assert all(r["iterations_to"] for r in rows(old_folder))


def _new_hash_scheme(monkeypatch):
    """Simulate a config_hash that changed since aa824c1, with today's kept as legacy_config_hash."""
    import hashlib

    old = loader.config_hash

    def new(cfg):
        return hashlib.sha256(b"v2:" + old(cfg).encode()).hexdigest()

    monkeypatch.setattr(loader, "legacy_config_hash", old, raising=False)
    for name, mod in list(sys.modules.items()):
        if name.startswith("ailc_cli") and getattr(mod, "config_hash", None) is old:
            monkeypatch.setattr(mod, "config_hash", new)
    return new


def test_points_named_by_the_older_hash_are_recognised_after_the_hash_changes(old_folder, monkeypatch):
    files = _files(old_folder)
    new = _new_hash_scheme(monkeypatch)
    assert prepare_sweep(None, old_folder).to_run == []
    prepared = prepare_sweep(_fixture_spec(), old_folder)  # the base is recognised by its old hash too
    assert prepared.to_run == [] and prepared.added == 0 and len(prepared.manifest.points) == 2
    with SerialExecutor() as ex:
        assert run_sweep(prepared, ex).results == []
    assert _files(old_folder) == files and _moved_rows(old_folder) == rows(FIXTURE)

    # a point whose old file is gone is rerun, under the new name
    lost = load_manifest(old_folder).points[1]
    (old_folder / lost["file"]).unlink()
    prepared = prepare_sweep(None, old_folder)
    (point,) = prepared.to_run
    assert point.sha256 == new(point.cfg) and point.file != lost["file"]
    with SerialExecutor() as ex:
        assert run_sweep(prepared, ex).exit_code == 0
    with h5py.File(old_folder / point.file, "r") as f:
        assert f.attrs["config_sha256"] == point.sha256
    assert [r["status"] for r in rows(old_folder)] == ["complete", "complete"]
    assert _moved_rows(old_folder)[0] == rows(FIXTURE)[0]
    keep = {k: v for k, v in rows(FIXTURE)[1].items() if k not in ("point_id", "file")}
    assert {k: v for k, v in old_rows(old_folder)[1].items() if k not in ("point_id", "file")} == keep


# ------------------------------------------------------------- full disk
def test_a_full_disk_stops_the_sweep_with_one_paragraph_and_resume_finishes_it(scratch, monkeypatch):
    import sqlite3

    import ailc_cli.sweep.run as run_module
    import ailc_cli.sweep.state as state_module

    real = state_module._row
    calls = []

    def full_after_four(seq, entry):
        calls.append(seq)
        if len(calls) > 4:  # the disk fills up after the first point was recorded (3 rows, then 1 running)
            raise sqlite3.OperationalError("database or disk is full")
        return real(seq, entry)

    monkeypatch.setattr(state_module, "_row", full_after_four)
    # each finished point its own commit, so that the disk fills after the first (points that finish within
    # COMMIT_SECONDS of each other share one: fast ones would all be finished, in their files, before it)
    monkeypatch.setattr(run_module, "COMMIT_SECONDS", 0.0)
    out = scratch / "s"
    args = [
        "sweep",
        str(PAPER),
        *set_opts(FIXTURE_SETS),
        "--grid",
        f"{GAMMA}=0,1,0.5",
        "-o",
        str(out),
        "--workers",
        "1",
    ]
    result = runner.invoke(app, args)
    text = cli_output(result, collapse=True)
    assert result.exit_code == 2, text
    assert "database or disk is full" in text and "--resume" in text and "Traceback" not in text
    monkeypatch.setattr(state_module, "_row", real)
    again = runner.invoke(app, ["sweep", "--resume", str(out), "--workers", "1"])
    text = cli_output(again, collapse=True)
    assert again.exit_code == 0, text
    assert "1 already finished, 2 to run" in text or "2 already finished, 1 to run" in text
    assert [r["status"] for r in rows(out)] == ["complete"] * 3
