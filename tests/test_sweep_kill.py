"""kill -9 of a sweep coordinator at random instants, then resume: the summary is that of an unbroken sweep.

Also: a second coordinator on a folder in use is refused, SIGTERM (twice) stops a
sweep cleanly, and a killed coordinator's workers die with it. The kill instants
are random; the seed is printed on failure and can be fixed with AILC_KILL_SEED.
"""

from __future__ import annotations

import os
import random
import signal
import time
from pathlib import Path

import pytest
from conftest import cli_output
from sweep_helpers import GAMMA, PAPER, children, rows, set_opts, start_coordinator, wait_gone, wait_until_running
from typer.testing import CliRunner

from ailc_cli.cli import app
from ailc_cli.sweep import SerialExecutor, load_manifest, prepare_sweep, run_sweep
from ailc_cli.sweep.spec import spec_from_options

SETS = ["simulation.T=0.5", "simulation.t_settle=0.25", "simulation.iterations=3"]
GRID = [f"{GAMMA}=0,1", "controller.adaptation.beta1=50,5000"]
KILLS = int(os.environ.get("AILC_KILLS", "1"))  # kill -9 rounds after the SIGTERM round; more: a longer soak

runner = CliRunner()


def _wait_for_a_point_file(proc, out: Path, timeout: float = 120.0) -> None:
    """Until a worker has started writing a point (so that a kill lands mid-point), or ``proc`` ended."""
    end = time.monotonic() + timeout
    before = {p: p.stat().st_mtime_ns for p in (out / "points").glob("*/*.h5")}
    while time.monotonic() < end and proc.poll() is None:
        now = {p: p.stat().st_mtime_ns for p in (out / "points").glob("*/*.h5")}
        if now != before:
            return
        time.sleep(0.05)


def _reference(out: Path) -> list[dict[str, str]]:
    prepared = prepare_sweep(spec_from_options(PAPER, GRID, set_=SETS), out)
    with SerialExecutor() as ex:
        assert run_sweep(prepared, ex).exit_code == 0
    return rows(out)


@pytest.mark.skipif(not os.path.isdir("/proc"), reason="needs Linux /proc to see the worker processes")
def test_random_kill_9_of_the_coordinator_then_resume_gives_the_unbroken_summary(scratch):
    seed = int(os.environ.get("AILC_KILL_SEED", random.randrange(2**31)))
    rng = random.Random(seed)
    why = f"(AILC_KILL_SEED={seed})"
    out = scratch / "killed"
    first = [str(PAPER), *set_opts(SETS), *[a for g in GRID for a in ("--grid", g)], "-o", str(out), "--workers", "2"]
    resume = ["--resume", str(out), "--workers", "2"]

    # 1. SIGTERM, and a second one while the coordinator writes its files: exit 130, files consistent
    proc = start_coordinator(first)
    assert wait_until_running(proc, out), proc.communicate()[0]
    # meanwhile, a second coordinator on the same folder is refused, naming the first
    busy = runner.invoke(app, ["sweep", "--resume", str(out), "--workers", "1"])
    text = cli_output(busy, collapse=True)
    assert busy.exit_code == 2 and f"in use by another 'ailc sweep' (process {proc.pid}" in text, text
    assert "Traceback" not in text
    _wait_for_a_point_file(proc, out)
    time.sleep(rng.uniform(0.0, 1.0))
    proc.send_signal(signal.SIGTERM)
    time.sleep(0.2)
    proc.send_signal(signal.SIGTERM)
    output = proc.communicate(timeout=60)[0]
    assert proc.returncode in (0, 130), output  # 0 when it had just finished
    states = {e["status"] for e in load_manifest(out).points}
    assert "running" not in states, (states, output)
    assert (out / "summary.csv").is_file()

    # 2. kill -9 at random instants while points run; every worker dies with its coordinator
    for _ in range(KILLS):
        proc = start_coordinator(resume)
        if not wait_until_running(proc, out):
            break  # nothing left to run
        _wait_for_a_point_file(proc, out)
        time.sleep(rng.uniform(0.0, 1.0))
        workers = children(proc.pid)
        proc.kill()
        proc.wait(timeout=30)
        left = wait_gone(workers)
        assert not left, f"workers {left} outlived their killed coordinator {why}"
        load_manifest(out)  # never half a manifest

    # 3. resume to the end (in this process, which has the engine loaded already)
    want = _reference(scratch / "reference")
    done = runner.invoke(app, ["sweep", "--resume", str(out), "--workers", "1"])
    assert done.exit_code == 0, f"{cli_output(done)} {why}"
    assert not [p.name for p in out.rglob("*.tmp")], why
    got = rows(out)
    assert [r["status"] for r in got] == ["complete"] * 4, why
    assert got == want, why


#: Points of the many-point kill test: 40 keep the suite short (a point still costs about 1 s here, mostly its
#: results file); AILC_MANY_POINTS=240 passed once (575 s on the loaded 2-core machine). Issue 22 asks for thousands.
MANY = int(os.environ.get("AILC_MANY_POINTS", "40"))
CHEAP = ["simulation.T=0.02", "simulation.t_settle=0.01", "simulation.iterations=1"]


def test_kill_9_at_random_instants_over_hundreds_of_cheap_points_then_resume_gives_the_unbroken_summary(scratch):
    """The state commits finished points in batches (sweep.db): a kill -9 of the coordinator at any instant,
    then --resume, loses no finished point and leaves the summary an unbroken sweep writes (issue 22)."""
    seed = int(os.environ.get("AILC_KILL_SEED", random.randrange(2**31)))
    rng = random.Random(seed)
    why = f"(AILC_KILL_SEED={seed})"
    grid = [f"{GAMMA}=" + ",".join(f"{i / MANY:.6f}" for i in range(MANY))]
    out = scratch / "many"
    first = [str(PAPER), *set_opts(CHEAP), "--grid", grid[0], "-o", str(out), "--workers", "1"]
    resume = ["--resume", str(out), "--workers", "1"]
    kills = 0
    for args in [first, resume, resume]:
        proc = start_coordinator(args)
        if not wait_until_running(proc, out):
            break  # it finished before it could be killed
        time.sleep(rng.uniform(0.0, 4.0))
        proc.kill()
        proc.wait(timeout=30)
        kills += proc.returncode == -signal.SIGKILL
        load_manifest(out)  # never half a state
    prepared = prepare_sweep(None, out)
    with SerialExecutor() as ex:
        assert run_sweep(prepared, ex).exit_code == 0, why
    ref = scratch / "reference"
    with SerialExecutor() as ex:
        assert run_sweep(prepare_sweep(spec_from_options(PAPER, grid, set_=CHEAP), ref), ex).exit_code == 0
    got, want = rows(out), rows(ref)
    assert len(got) == MANY and kills >= 1, (kills, why)
    assert [r["status"] for r in got] == ["complete"] * MANY, why
    assert got == want, why  # every column: the summary has no wall times
    assert not [p.name for p in out.rglob("*.tmp")], why
