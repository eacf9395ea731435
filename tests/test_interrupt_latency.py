"""Ctrl-C and SIGTERM take effect within a chunk of the trial, not at the end of an iteration.

A trial runs in compiled chunks of ``iterations.CHUNK_SECONDS`` of simulated time;
Python's signal handlers run between chunks. The bound is therefore the
wall time of one chunk (plus the results write in progress, if any): these
tests measure it on the real command with grid rules (the slowest per step
of the paper's controller) and on the chunks themselves.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from conftest import small_config

from ailc_cli import load_results, simulate_experiment

ROOT = Path(__file__).resolve().parents[1]
pytestmark = pytest.mark.skipif(sys.platform == "win32", reason="POSIX signals")


def test_every_chunk_of_a_grid_trial_returns_within_a_fraction_of_a_second():
    cfg = small_config(
        "controller.fnn.rules=grid", "simulation.T=1.0", "simulation.t_settle=0.5", "simulation.iterations=1"
    )
    simulate_experiment(cfg)  # compile or load the stepper first
    stamps: list[float] = []
    simulate_experiment(cfg, progress=lambda j, t: stamps.append(time.perf_counter()))
    gaps = [b - a for a, b in zip(stamps, stamps[1:], strict=False)]
    assert len(stamps) >= 3
    # measured about 0.06 s per chunk on an idle 2-core machine; 0.5 s is the promise
    assert max(gaps) < 0.5, gaps


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
def test_a_signal_inside_a_long_grid_iteration_stops_the_run_quickly(tmp_path, sig):
    out = tmp_path / "grid.h5"
    ailc = Path(sys.executable).with_name("ailc")
    cmd = [
        str(ailc),
        "run",
        str(ROOT / "configs" / "paper.yaml"),
        "-o",
        str(out),
        "--set",
        "controller.fnn.rules=grid",
        "--set",
        "simulation.T=4.0",
        "--set",
        "simulation.t_settle=1.0",
        "--set",
        "simulation.iterations=4",
    ]
    proc = subprocess.Popen(
        cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=ROOT, env={**os.environ, "COLUMNS": "120"}
    )
    rows = 0
    deadline = time.monotonic() + 600
    while rows < 1 and time.monotonic() < deadline:  # iteration 1 done: the stepper is compiled
        line = proc.stdout.readline()
        if not line:
            break
        rows += bool(line.split() and line.split()[0].isdigit())
    assert rows == 1, proc.stderr.read()
    time.sleep(0.3)  # well inside iteration 2 (a 4 s grid trial takes about 1 s of wall time)
    sent = time.monotonic()
    proc.send_signal(sig)
    _, stderr = proc.communicate(timeout=60)
    latency = time.monotonic() - sent
    assert proc.returncode == 130, stderr
    assert "Traceback" not in stderr
    # one chunk (~0.06 s; the test above bounds it) plus marking the file and the interpreter's
    # exit (about 0.5 s idle, measured 1.5 s on a loaded shared machine); a whole grid iteration
    # would be several seconds here, and the file shows it was cut inside iteration 2
    assert latency < 3.0, latency
    data = load_results(out)
    assert data.status == "interrupted" and data.iterations == 1
