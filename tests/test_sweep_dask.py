"""The Dask path: a LocalCluster of 2 workers on loopback; the coordinator writes every file."""

from __future__ import annotations

import os
import signal
import sys
import threading
import time
from pathlib import Path

import h5py
import pytest
from conftest import cli_output
from typer.testing import CliRunner

import ailc_cli.experiment as experiment
from ailc_cli.cli import app
from ailc_cli.errors import AilcUserError
from ailc_cli.sweep import load_manifest, prepare_sweep, run_sweep
from ailc_cli.sweep.spec import spec_from_options

distributed = pytest.importorskip("distributed")

ROOT = Path(__file__).resolve().parents[1]
PAPER = ROOT / "configs" / "paper.yaml"
SHORT = ["simulation.T=0.5", "simulation.t_settle=0.25", "simulation.iterations=2"]
GAMMA = "controller.adaptation.gamma1"

runner = CliRunner()


def test_dask_local_cluster_runs_the_points_and_the_coordinator_writes(scratch):
    out = scratch / "s"
    args = [
        "sweep",
        str(PAPER),
        *[a for s in SHORT for a in ("--set", s)],
        "--grid",
        f"{GAMMA}=0,0.5,1",
        "--grid",
        "simulation.divergence_bound=100,0.01",
        "-o",
        str(out),
        "--executor",
        "dask-local",
        "--workers",
        "2",
    ]
    result = runner.invoke(app, args)
    text = cli_output(result, collapse=True)
    assert result.exit_code == 1, text  # the points with divergence_bound 0.01 diverge
    assert "local Dask cluster (2 worker threads)" in text
    manifest = load_manifest(out)
    by_bound = {}
    for e in manifest.points:
        by_bound.setdefault(e["values"]["simulation.divergence_bound"], []).append(e)
    assert [e["status"] for e in by_bound[100.0]] == ["complete"] * 3
    assert [e["status"] for e in by_bound[0.01]] == ["diverged"] * 3
    for e in manifest.points:
        with h5py.File(out / e["file"], "r") as f:
            assert f.attrs["status"] == e["status"]
            assert f.attrs["config_sha256"] == e["sha256"]
            assert f.attrs["iterations_completed"] == (2 if e["status"] == "complete" else 0)
    # the points ran in the cluster's worker processes (execute_point_detached writes nothing there; the
    # coordinator, this process, wrote the files above)
    pids = {int(e["worker"].rsplit(":", 1)[1]) for e in manifest.points}
    assert os.getpid() not in pids and 1 <= len(pids) <= 2
    assert (out / "summary.csv").read_text().count("\n") == 7


def test_dask_executor_on_a_running_scheduler_survives_a_killed_worker_and_continues_a_partial_point(
    scratch, monkeypatch
):
    """``--executor dask --scheduler ADDR`` (the library path against an existing cluster): a worker
    killed mid-point loses nothing (the scheduler reruns the point elsewhere), and a point left with
    finished iterations by an interrupted local sweep is continued on the cluster from its file."""
    from sweep_helpers import alive, interrupt_first_point_after, rows

    from ailc_cli.sweep import SerialExecutor
    from ailc_cli.sweep.executors.dask_cluster import DaskExecutor

    sets = ["simulation.T=1.0", "simulation.t_settle=0.5", "simulation.iterations=2"]
    spec = spec_from_options(PAPER, [f"{GAMMA}=0,0.5,1"], set_=sets)
    ref = scratch / "ref"
    with SerialExecutor() as ex:
        run_sweep(prepare_sweep(spec, ref), ex)
    out = scratch / "s"
    real = interrupt_first_point_after(monkeypatch, 1)
    with pytest.raises(KeyboardInterrupt), SerialExecutor() as ex:
        run_sweep(prepare_sweep(spec, out), ex)
    monkeypatch.setattr(experiment, "run_experiment", real)
    partial = load_manifest(out).points[0]["id"]

    killed: list[int] = []
    with distributed.LocalCluster(
        n_workers=2, threads_per_worker=1, processes=True, host="127.0.0.1", dashboard_address=None
    ) as cluster:
        prepared = prepare_sweep(spec, out)
        assert prepared.resume == {partial}
        with DaskExecutor(scheduler=cluster.scheduler_address) as ex:
            assert ex.capacity == 2 and cluster.scheduler_address in ex.description
            client = ex._client
            pids = client.run(os.getpid)  # worker address -> pid

            def kill_a_busy_worker() -> None:
                end = time.monotonic() + 120
                while time.monotonic() < end:
                    busy = [w for w, keys in client.processing().items() if keys]
                    if busy:
                        time.sleep(0.3)
                        os.kill(pids[busy[0]], signal.SIGKILL)
                        killed.append(pids[busy[0]])
                        return
                    time.sleep(0.02)

            killer = threading.Thread(target=kill_a_busy_worker, daemon=True)
            killer.start()
            result = run_sweep(prepared, ex)
            killer.join(timeout=5)
    assert killed and not alive(killed[0])
    assert result.exit_code == 0, [(r.status, r.message) for r in result.results]
    # continued from its file, never recomputed: from iteration 2, or (when the killed worker was the one that had
    # just finished it, before it could answer) nothing left to compute, resumed_from 3 = past the last iteration
    assert {r.id: r.resumed_from for r in result.results}[partial] in (2, 3), [
        (r.id, r.resumed_from, r.message) for r in result.results
    ]
    assert [e["status"] for e in load_manifest(out).points] == ["complete"] * 3
    assert rows(out) == rows(ref)  # nothing lost, nothing changed by the kill or the continuation
    # resumed with the local pool: the Dask-written files count as finished
    assert prepare_sweep(None, out).to_run == []


def test_missing_dask_is_a_user_error_naming_the_extra(monkeypatch):
    from ailc_cli.sweep.executors.dask_cluster import DaskExecutor

    monkeypatch.setitem(sys.modules, "distributed", None)  # import distributed -> ImportError
    with pytest.raises(AilcUserError, match=r"pip install 'ailc\[dask\]'"):
        DaskExecutor(workers=1).__enter__()


def test_unreachable_scheduler_is_a_user_error(scratch, monkeypatch):
    import ailc_cli.sweep.executors.dask_cluster as de

    monkeypatch.setattr(de, "CONNECT_TIMEOUT", "1s")
    result = runner.invoke(
        app,
        [
            "sweep",
            str(PAPER),
            *[a for s in SHORT for a in ("--set", s)],
            "--grid",
            f"{GAMMA}=0,1",
            "-o",
            str(scratch / "s"),
            "--executor",
            "dask",
            "--scheduler",
            "tcp://127.0.0.1:9",
        ],
    )
    assert result.exit_code == 2, cli_output(result, collapse=True)
    assert "Cannot connect to the Dask scheduler" in cli_output(result, collapse=True)
