"""Sweeps end to end on a short horizon: local pool, resume, failures, grid changes, Ctrl-C."""

from __future__ import annotations

import csv
import os
import re
from pathlib import Path

import h5py
import numpy as np
import pytest
import yaml
from conftest import cli_output
from typer.testing import CliRunner

import ailc_cli.experiment as experiment
from ailc_cli.cli import app
from ailc_cli.config.loader import config_hash, load_config
from ailc_cli.sweep import LocalExecutor, SerialExecutor, load_manifest, prepare_sweep, read_summary, run_sweep
from ailc_cli.sweep.run import write_summary
from ailc_cli.sweep.spec import SweepError, spec_from_options
from ailc_cli.sweep.state import point_file
from ailc_cli.sweep.summary_columns import first_below
from ailc_cli.sweep.summary_table import read_point_file

ROOT = Path(__file__).resolve().parents[1]
PAPER = ROOT / "configs" / "paper.yaml"
SHORT = ["simulation.T=0.5", "simulation.t_settle=0.25", "simulation.iterations=2"]
SHORT_OPTS = [a for s in SHORT for a in ("--set", s)]
GAMMA = "controller.adaptation.gamma1"
#: The paper controller's first-below column: its name is kept (issue 18)
FIRST_BELOW = "first_iter_int_ephi_sq_below"
BETA = "controller.adaptation.beta1"

runner = CliRunner()


def _rows(sweep_dir: Path) -> list[dict[str, str]]:
    with open(sweep_dir / "summary.csv", newline="") as fh:
        return list(csv.DictReader(fh))


def _spec(grid: list[str], sets: list[str] = ()):
    return spec_from_options(PAPER, grid, set_=[*SHORT, *sets])


def _serial(spec, sweep_dir: Path, **kw):
    prepared = prepare_sweep(spec, sweep_dir, **kw)
    with SerialExecutor() as ex:
        return prepared, run_sweep(prepared, ex)


# ------------------------------------------------------------ end to end
def test_2x2_sweep_with_the_local_pool_end_to_end(scratch):
    out = scratch / "s"
    args = [
        "sweep",
        str(PAPER),
        *SHORT_OPTS,
        "--grid",
        f"{GAMMA}=0,1",
        "--grid",
        f"{BETA}=50,5000",
        "-o",
        str(out),
        "--workers",
        "2",
    ]
    result = runner.invoke(app, args)
    text = cli_output(result, collapse=True)
    assert result.exit_code == 0, text
    assert "local pool of 2 worker processes" in text
    assert len(re.findall(r"\[\d/4\] complete", text)) == 4  # one line per finished point

    manifest = load_manifest(out)
    assert [e["status"] for e in manifest.points] == ["complete"] * 4
    assert manifest.keys == [GAMMA, BETA]
    files = sorted(str(p.relative_to(out)) for p in (out / "points").glob("*/*"))
    assert files == sorted(f"points/{e['id'][:2]}/{e['id']}.h5" for e in manifest.points)  # by id prefix (issue 22)

    rows = _rows(out)
    assert [(float(r[GAMMA]), float(r[BETA])) for r in rows] == [(0, 50), (0, 5000), (1, 50), (1, 5000)]
    for r, e in zip(rows, manifest.points, strict=True):
        assert r["point_id"] == e["id"] and r["status"] == "complete" and r["iterations_completed"] == "2"
        with h5py.File(out / r["file"], "r") as f:
            # the file is the core run's format, named by the hash of its own config
            assert f.attrs["status"] == "complete"
            assert f.attrs["config_sha256"].startswith(r["point_id"])
            cfg = load_config(PAPER, [*SHORT, f"{GAMMA}={r[GAMMA]}", f"{BETA}={r[BETA]}"])
            assert f.attrs["config_sha256"] == config_hash(cfg)
            # summary columns are the final iteration of the file's metrics
            np.testing.assert_allclose(float(r["sup_abs_e_settled_j1"]), f["metrics/sup_abs_e_settled"][-1, 0])
            np.testing.assert_allclose(float(r["norm_theta"]), f["metrics/norm_theta"][-1])
            assert int(r[FIRST_BELOW]) == first_below(f["metrics/int_ephi_sq"][...], manifest.threshold)
    # beta changes the learning: the summary does not repeat one number
    assert len({r["norm_theta"] for r in rows}) == 4

    table = read_summary(out / "summary.h5")
    assert table.columns[:3] == ["point_id", GAMMA, BETA]
    assert list(table.table["point_id"]) == [r["point_id"] for r in rows]
    assert table.metrics["int_ephi_sq"].shape == (4, 2, 2)

    # the same command again runs nothing and leaves the files alone
    mtimes = {p: p.stat().st_mtime_ns for p in (out / "points").glob("*/*")}
    again = runner.invoke(app, [*args[:-2], "--workers", "1"])
    assert again.exit_code == 0, cli_output(again, collapse=True)
    assert "4 already finished, 0 to run" in cli_output(again, collapse=True)
    assert {p: p.stat().st_mtime_ns for p in (out / "points").glob("*/*")} == mtimes


def test_local_pool_pins_blas_threads_in_workers():
    saved = os.environ.get("OMP_NUM_THREADS")
    with LocalExecutor(1) as ex:
        seen = ex._pool.submit(os.getenv, "OPENBLAS_NUM_THREADS").result(timeout=60)
        omp = ex._pool.submit(os.getenv, "OMP_NUM_THREADS").result(timeout=60)
    assert (seen, omp) == ("1", "1")
    assert os.environ.get("OMP_NUM_THREADS") == saved  # the coordinator's environment is restored


# ------------------------------------------------------------------ resume
def test_resume_reruns_points_left_running_missing_or_corrupted(scratch):
    out = scratch / "s"
    spec = _spec([f"{GAMMA}=0,0.5,1", f"{BETA}=50"])
    prepared, first = _serial(spec, out)
    assert first.exit_code == 0
    ids = [e["id"] for e in first.manifest.points]

    # simulate a kill: one point's file still says 'running' and the manifest too,
    # one file is gone, one is garbage
    with h5py.File(out / point_file(ids[0]), "r+") as f:
        f.attrs["status"] = "running"
    manifest = load_manifest(out)
    manifest.set_status(ids[0], "running")
    manifest.save(out)
    (out / point_file(ids[1])).unlink()
    (out / point_file(ids[2])).write_bytes(b"not an hdf5 file")
    write_summary(out, load_manifest(out))
    assert [r["status"] for r in _rows(out)] == ["interrupted", "missing", "corrupt"]

    result = runner.invoke(app, ["sweep", "--resume", str(out), "--workers", "1"])
    text = cli_output(result, collapse=True)
    assert result.exit_code == 0, text
    assert "0 already finished, 3 to run" in text
    assert [e["status"] for e in load_manifest(out).points] == ["complete"] * 3
    assert all(
        read_point_file(out / point_file(i), e["sha256"]).finished
        for i, e in zip(ids, load_manifest(out).points, strict=True)
    )


def test_resume_skips_finished_and_reruns_only_the_broken_point(scratch):
    out = scratch / "s"
    spec = _spec([f"{GAMMA}=0,1"])
    _serial(spec, out)
    manifest = load_manifest(out)
    keep, broken = manifest.points
    keep_mtime = (out / keep["file"]).stat().st_mtime_ns
    with h5py.File(out / broken["file"], "r+") as f:
        f.attrs["status"] = "interrupted"
    prepared = prepare_sweep(None, out)
    assert [p.id for p in prepared.to_run] == [broken["id"]]
    with SerialExecutor() as ex:
        result = run_sweep(prepared, ex)
    assert result.exit_code == 0 and len(result.results) == 1
    assert (out / keep["file"]).stat().st_mtime_ns == keep_mtime


def test_resume_of_a_directory_without_manifest_is_refused(scratch):
    result = runner.invoke(app, ["sweep", "--resume", str(scratch)])
    assert result.exit_code == 2
    assert "Nothing to resume" in cli_output(result, collapse=True) and "Traceback" not in cli_output(
        result, collapse=True
    )


def test_ctrl_c_keeps_finished_points_and_the_manifest_says_which(scratch, monkeypatch):
    out = scratch / "s"
    spec = _spec([f"{GAMMA}=0,0.5,1"])
    real = experiment.run_experiment
    calls = []

    def interrupt_second(cfg, path, **kw):
        calls.append(path)
        if len(calls) == 2:
            raise KeyboardInterrupt
        return real(cfg, path, **kw)

    monkeypatch.setattr(experiment, "run_experiment", interrupt_second)
    prepared = prepare_sweep(spec, out)
    with pytest.raises(KeyboardInterrupt), SerialExecutor() as ex:
        run_sweep(prepared, ex)
    statuses = [e["status"] for e in load_manifest(out).points]
    assert statuses == ["complete", "interrupted", "pending"]
    assert [r["status"] for r in _rows(out)] == ["complete", "interrupted", "pending"]

    monkeypatch.setattr(experiment, "run_experiment", real)
    prepared = prepare_sweep(None, out)
    assert len(prepared.to_run) == 2
    with SerialExecutor() as ex:
        assert run_sweep(prepared, ex).exit_code == 0


# ---------------------------------------------------------------- failures
def test_a_diverging_and_a_raising_point_do_not_stop_the_others(scratch, monkeypatch):
    out = scratch / "s"
    real = experiment.run_experiment

    def raise_for_gamma_one(cfg, path, **kw):
        if cfg.controller.adaptation.gamma1 == 1.0 and cfg.simulation.divergence_bound > 1:
            raise RuntimeError("simulated solver crash")
        return real(cfg, path, **kw)

    monkeypatch.setattr(experiment, "run_experiment", raise_for_gamma_one)
    args = [
        "sweep",
        str(PAPER),
        *SHORT_OPTS,
        "--grid",
        f"{GAMMA}=0,1",
        "--grid",
        "simulation.divergence_bound=100,0.01",
        "-o",
        str(out),
        "--workers",
        "1",
    ]
    result = runner.invoke(app, args)
    text = cli_output(result, collapse=True)
    assert result.exit_code == 1, text
    rows = {(float(r[GAMMA]), float(r["simulation.divergence_bound"])): r for r in _rows(out)}
    assert rows[(0, 100)]["status"] == "complete"
    assert rows[(0, 0.01)]["status"] == "diverged" and "diverged in iteration 1" in rows[(0, 0.01)]["message"]
    assert rows[(1, 100)]["status"] == "failed"
    assert rows[(1, 100)]["message"] == "RuntimeError: simulated solver crash"
    assert rows[(1, 0.01)]["status"] == "diverged"
    assert "Points that did not complete" in text and "simulated solver crash" in text
    assert rows[(0, 0.01)]["iterations_completed"] == "0" and rows[(0, 0.01)]["sup_abs_e_j1"] == ""
    # the failure is printed when it happens, before the final table
    assert text.index("simulated solver crash") < text.index("Points that did not complete")
    # a failed point is rerun on resume; diverged points are final
    monkeypatch.setattr(experiment, "run_experiment", real)
    prepared = prepare_sweep(None, out)
    assert [(p.values[GAMMA], p.values["simulation.divergence_bound"]) for p in prepared.to_run] == [(1.0, 100.0)]


def test_an_invalid_point_stops_the_sweep_before_anything_runs(scratch):
    out = scratch / "s"
    args = ["sweep", str(PAPER), *SHORT_OPTS, "--grid", "controller.tau=1e-4,1e-6", "-o", str(out)]
    result = runner.invoke(app, args)
    text = cli_output(result, collapse=True)
    assert result.exit_code == 2, text
    assert "1 of 2 sweep points are invalid" in text and "tau=1e-06" in text and "Traceback" not in text
    assert not out.exists()
    result = runner.invoke(app, [*args, "--skip-invalid", "--workers", "1"])
    assert result.exit_code == 0, cli_output(result, collapse=True)
    manifest = load_manifest(out)
    assert len(manifest.points) == 1 and manifest.skipped_invalid[0]["values"] == {"controller.tau": 1e-6}


def test_dry_run_lists_points_and_estimates_without_writing(scratch):
    out = scratch / "s"
    result = runner.invoke(
        app, ["sweep", str(PAPER), *SHORT_OPTS, "--grid", f"{GAMMA}=0,1", "-o", str(out), "--dry-run", "--workers", "2"]
    )
    text = cli_output(result, collapse=True)
    assert result.exit_code == 0, text
    assert "2 points to run" in text and "on one core" in text and "MiB" in text
    assert not out.exists()


# ------------------------------------------------------------ grid changes
def test_a_larger_grid_adds_points_and_a_new_base_is_refused_without_force(scratch):
    out = scratch / "s"
    _serial(_spec([f"{GAMMA}=0,1"]), out)
    old = {e["id"]: (out / e["file"]).stat().st_mtime_ns for e in load_manifest(out).points}

    prepared, result = _serial(_spec([f"{GAMMA}=0,1", f"{BETA}=50,500"]), out)
    assert prepared.added == 2 and len(result.results) == 2  # (0, 500) and (1, 500) are the old points
    manifest = load_manifest(out)
    assert len(manifest.points) == 4 and manifest.keys == [GAMMA, BETA]
    assert {e["id"]: (out / e["file"]).stat().st_mtime_ns for e in manifest.points if e["id"] in old} == old
    assert {(e["values"][GAMMA], e["values"][BETA]) for e in manifest.points} == {(0, 50), (0, 500), (1, 50), (1, 500)}

    changed = _spec([f"{GAMMA}=0,1"], ["controller.lam=5"])
    with pytest.raises(SweepError, match="base config differs.*--force"):
        prepare_sweep(changed, out)
    prepared = prepare_sweep(changed, out, force=True)
    assert prepared.dropped == 4 and len(prepared.to_run) == 2 and len(prepared.manifest.points) == 2


def test_changed_base_is_refused_on_the_command_line(scratch):
    out = scratch / "s"
    _serial(_spec([f"{GAMMA}=0,1"]), out)
    result = runner.invoke(
        app, ["sweep", str(PAPER), *SHORT_OPTS, "--set", "controller.l0=5", "--grid", f"{GAMMA}=0,1", "-o", str(out)]
    )
    assert result.exit_code == 2
    assert "base config differs" in cli_output(result, collapse=True) and "Traceback" not in cli_output(
        result, collapse=True
    )


@pytest.mark.parametrize(
    ("args", "needle"),
    [
        (["sweep"], "Name a config or sweep file"),
        (["sweep", str(PAPER), "--grid", "controller.lam"], "not of the form key=v1,v2"),
        (["sweep", str(PAPER), "--executor", "dask"], "needs --scheduler"),
        (["sweep", str(PAPER), "--scheduler", "tcp://127.0.0.1:1"], "only used with --executor dask"),
        (["sweep", str(PAPER), "--workers", "0"], "need at least 1"),
        (["sweep", str(PAPER), "--resume", "x"], "takes no CONFIG"),
    ],
)
def test_bad_command_lines_exit_2_with_one_message(args, needle):
    result = runner.invoke(app, args)
    assert result.exit_code == 2, cli_output(result, collapse=True)
    assert needle in cli_output(result, collapse=True) and "Traceback" not in cli_output(result, collapse=True)


def test_sweep_file_with_unknown_key_exits_2(scratch):
    f = scratch / "bad.yaml"
    f.write_text(f"base: {PAPER}\ngrid: {{controller.lam: [5, 10]}}\nworkers: 3\n")
    result = runner.invoke(app, ["sweep", str(f), "--dry-run"])
    assert result.exit_code == 2
    assert "workers: unknown key" in cli_output(result, collapse=True)


def test_sweep_file_runs_with_its_output_and_threshold(scratch):
    f = scratch / "s.yaml"
    f.write_text(
        yaml.safe_dump(
            {
                "base": str(PAPER),
                "set": {"simulation.T": 0.5, "simulation.t_settle": 0.25, "simulation.iterations": 2},
                "grid": {GAMMA: [0.0, 1.0]},
                "output": "out",
                "threshold": 1.0e-12,
            }
        )
    )
    result = runner.invoke(app, ["sweep", str(f), "--workers", "1", "--set", "simulation.iterations=1"])
    assert result.exit_code == 0, cli_output(result, collapse=True)
    rows = _rows(scratch / "out")
    assert len(rows) == 2 and {r["iterations_completed"] for r in rows} == {"1"}  # --set overrides the file
    assert load_manifest(scratch / "out").threshold == 1.0e-12
    assert read_summary(scratch / "out" / "summary.h5").attrs["threshold"] == 1.0e-12
    # int ephi^2 of this short run stays above 1e-12: never below
    assert [r[FIRST_BELOW] for r in rows] == ["-1", "-1"]
