"""Runs that are stopped from outside keep what they finished (issue 2).

The real command in a subprocess: Ctrl-C (SIGINT) and SIGTERM leave a file
marked ``interrupted``; SIGKILL, which nothing can catch, leaves a file still
marked ``running`` whose flushed iterations read back.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from ailc_cli import load_results

ROOT = Path(__file__).resolve().parents[1]
pytestmark = pytest.mark.skipif(sys.platform == "win32", reason="POSIX signals")


def _start(tmp_path: Path, iterations: int = 50) -> tuple[subprocess.Popen, Path]:
    out = tmp_path / "run.h5"
    ailc = Path(sys.executable).with_name("ailc")
    cmd = [
        str(ailc),
        "run",
        str(ROOT / "configs" / "paper.yaml"),
        "-o",
        str(out),
        "--set",
        "simulation.T=3.0",
        "--set",
        "simulation.t_settle=1.0",
        "--set",
        f"simulation.iterations={iterations}",
    ]
    proc = subprocess.Popen(
        cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=ROOT, env={**os.environ, "COLUMNS": "120"}
    )
    return proc, out


def _wait_for_rows(proc: subprocess.Popen, rows: int, timeout: float = 120.0) -> list[str]:
    """Read stdout until ``rows`` iteration rows have been printed."""
    seen: list[str] = []
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        line = proc.stdout.readline()
        if not line:
            break
        parts = line.split()
        if parts and parts[0].isdigit():
            seen.append(line)
            if len(seen) >= rows:
                return seen
    proc.kill()
    pytest.fail(f"the run printed {len(seen)} iteration rows before stopping: {proc.stderr.read()}")


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
def test_interrupted_run_is_marked_and_keeps_iterations(tmp_path, sig):
    proc, out = _start(tmp_path)
    _wait_for_rows(proc, 2)
    proc.send_signal(sig)
    _, stderr = proc.communicate(timeout=120)
    assert proc.returncode == 130, stderr
    assert "Traceback" not in stderr
    data = load_results(out)
    assert data.status == "interrupted"
    assert 2 <= data.iterations < 50
    assert data.signals["e"].shape[0] == data.iterations


def test_interrupted_run_resumes_from_the_command_line(tmp_path):
    """Ctrl-C, then the same command with --resume finishes the run in the same file."""
    proc, out = _start(tmp_path, iterations=8)
    _wait_for_rows(proc, 2)
    proc.send_signal(signal.SIGINT)
    proc.communicate(timeout=120)
    done_before = load_results(out).iterations
    assert load_results(out).status == "interrupted" and done_before < 8
    res = subprocess.run(proc.args + ["--resume"], capture_output=True, text=True, cwd=ROOT, timeout=300)
    assert res.returncode == 0, res.stderr
    data = load_results(out)
    assert data.status == "complete" and data.iterations == 8
    rows = [line.split()[0] for line in res.stdout.splitlines() if line.split() and line.split()[0].isdigit()]
    assert rows[0] == str(done_before + 1)  # it continued, it did not start over


def test_a_run_in_progress_can_be_read_and_reported(tmp_path):
    """The writer holds the HDF5 lock; readers still see the flushed iterations."""
    from typer.testing import CliRunner

    from ailc_cli.cli import app

    proc, out = _start(tmp_path)
    try:
        _wait_for_rows(proc, 2)
        data = load_results(out)
        assert data.status == "running" and data.iterations >= 2
        r = CliRunner().invoke(app, ["report", str(out), "--table-only"])
        assert r.exit_code == 0, r.output
    finally:
        proc.kill()
        proc.communicate(timeout=60)


def test_killed_run_leaves_a_readable_file(tmp_path):
    proc, out = _start(tmp_path)
    _wait_for_rows(proc, 2)
    proc.kill()  # SIGKILL: no handler runs
    proc.communicate(timeout=60)
    data = load_results(out)
    assert data.status == "running"  # it could not say otherwise
    assert data.iterations >= 2
    assert data.metrics["sup_abs_e"].shape == (data.iterations, 2)


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
def test_a_signal_after_the_run_has_ended_changes_nothing(tmp_path, sig):
    """Signals every 2 ms from ``status: complete`` on, until the process is gone: no traceback, file complete.

    Python's teardown takes tens of milliseconds. Before ``ailc_cli.cli.entry``
    ignored the signals there, a Ctrl-C at that moment gave a
    ``KeyboardInterrupt`` traceback from ``threading._shutdown`` or death by
    the signal (exit -2), in six tries out of six (the crash-safety soak found
    it: its signals often come just as the process ends).
    """
    out = tmp_path / "run.h5"
    ailc = Path(sys.executable).with_name("ailc")
    sets = ["simulation.T=0.2", "simulation.t_settle=0.1", "simulation.iterations=1"]
    cmd = [str(ailc), "run", str(ROOT / "configs" / "paper.yaml"), "-o", str(out)]
    proc = subprocess.Popen(
        cmd + [a for s in sets for a in ("--set", s)], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True
    )
    sent = 0
    for line in proc.stdout:
        if line.startswith("status:"):
            while proc.poll() is None and sent < 200:  # one every 2 ms until the process is gone
                proc.send_signal(sig)
                sent += 1
                time.sleep(0.002)
            break
    stdout, stderr = proc.communicate(timeout=60)
    assert sent > 0, stdout  # the signals did reach a live process
    # 130 when the first signal still found the command printing (an orderly interrupt); never a death by signal
    assert proc.returncode in (0, 130), (proc.returncode, stderr)
    assert "Traceback" not in stderr and "KeyboardInterrupt" not in stderr, stderr
    assert load_results(out).status == "complete"
