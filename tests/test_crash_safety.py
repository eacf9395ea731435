"""A run stopped at any instant leaves a file that opens and resumes to the clean run (issue 9).

The real command in subprocesses, on a grid-rules run recorded at every
step so that a commit (about a second: gzip of the signals, the profiles,
fsync, in both copies) is as long as an iteration. Each round starts the
command (new file, ``--resume`` of an unfinished one, or ``--overwrite`` of
a complete one) and stops it with SIGKILL, SIGINT or SIGTERM, either at a
random instant or while it writes (its ``/proc/PID/io`` write counter is
moving, i.e. inside a commit). After every stop:

* the file at the path opens and holds a prefix of the clean run's
  iterations, bit for bit, with profiles labelled as its last iteration's;
* an ``--overwrite`` stopped before its first commit left the old file
  byte for byte, and one stopped later holds the new run's iterations;
* SIGINT/SIGTERM end with exit code 130, no traceback, status ``interrupted``
  (or ``complete`` when the signal came after the last commit);

and the chain of resumes ends in a file equal to the clean run's.

Default size: 3 SIGKILLs, 1 SIGINT, 1 SIGTERM, in one chain. A long soak:
``AILC_CRASH_KILLS=40 AILC_CRASH_SIGNALS=10 pytest tests/test_crash_safety.py -s``
(prints what it did).
"""

from __future__ import annotations

import hashlib
import os
import random
import signal
import subprocess
import sys
import time
from pathlib import Path

import h5py
import numpy as np
import pytest

from ailc_cli import load_results

ROOT = Path(__file__).resolve().parents[1]
pytestmark = pytest.mark.skipif(not sys.platform.startswith("linux"), reason="POSIX signals and /proc/PID/io")

KILLS = int(os.environ.get("AILC_CRASH_KILLS", "3"))
SIGNALS = int(os.environ.get("AILC_CRASH_SIGNALS", "1"))
SEED = int(os.environ.get("AILC_CRASH_SEED", "9"))
SETS = [
    "controller.fnn.rules=grid",
    "simulation.T=0.3",
    "simulation.t_settle=0.1",
    "simulation.iterations=3",
    "simulation.record_dt=2.5e-5",
    "simulation.profile_dt=1e-3",
]


def _cmd(out: Path, *extra: str) -> list[str]:
    ailc = Path(sys.executable).with_name("ailc")
    sets = [a for s in SETS for a in ("--set", s)]
    return [str(ailc), "run", str(ROOT / "configs" / "paper.yaml"), "-o", str(out), *sets, *extra]


def _written(pid: int) -> int:
    try:
        with open(f"/proc/{pid}/io") as f:
            for line in f:
                if line.startswith("wchar:"):
                    return int(line.split()[1])
    except OSError:
        pass
    return -1


def _sha(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def _stop(
    proc: subprocess.Popen, sig: int, during_write: bool, rng: random.Random, window: float, remaining: int
) -> str:
    """Send ``sig`` at a random instant, or inside a random iteration's commit; say which."""
    start = time.monotonic()
    while proc.poll() is None and time.monotonic() - start < 120:  # past imports and config: the header line
        line = proc.stdout.readline()
        if "->" in line:
            break
    if during_write:
        rows = rng.randint(0, max(remaining - 1, 0))  # commits of iterations printed so far are over
        while rows and proc.poll() is None:
            parts = proc.stdout.readline().split()
            rows -= bool(parts and parts[0].isdigit())
        quiet_since, last = time.monotonic(), _written(proc.pid)
        while proc.poll() is None and time.monotonic() - quiet_since < 0.3:  # the loop computes: no writes
            time.sleep(0.01)
            now = _written(proc.pid)
            if now != last:
                quiet_since, last = time.monotonic(), now
        while proc.poll() is None and _written(proc.pid) - last < 1 << 18:  # the iteration's commit began
            time.sleep(0.002)
        time.sleep(rng.uniform(0.0, 0.3))
        what = "inside a commit"
    else:
        time.sleep(rng.uniform(0.0, window))
        what = "at a random instant"
    if proc.poll() is not None:
        return "after it ended"
    proc.send_signal(sig)
    return what


def _check_prefix(path: Path, clean) -> int:
    """The file opens and holds the clean run's first iterations exactly; its profiles are the last one's."""
    data = load_results(path)
    k = data.iterations
    assert data.status in ("running", "interrupted", "complete"), data.status
    for group in ("signals", "metrics"):
        ours, ref = getattr(data, group), getattr(clean, group)
        assert set(ours) == set(ref) or k == 0 and not ours, (group, set(ours) ^ set(ref))
        for name in ours:
            if name != "wall_time":
                np.testing.assert_array_equal(ours[name], ref[name][:k], err_msg=f"{group}/{name}")
    for name in ("W_T", "theta_T"):
        if k:
            np.testing.assert_array_equal(data.parameters[name], clean.parameters[name][:k])
    if k:
        with h5py.File(path, "r", locking=False) as f:
            for name in ("W_profile", "theta_profile"):
                assert int(f["parameters"][name].attrs["iteration"]) == k, name
    if k == clean.iterations:
        for name in ("W_profile", "theta_profile"):
            np.testing.assert_array_equal(data.parameters[name], clean.parameters[name])
    return k


def _chain(tmp_path: Path, plan: list[tuple[int, bool]], rng: random.Random) -> list[str]:
    clean_path = tmp_path / "clean.h5"
    t0 = time.monotonic()
    res = subprocess.run(_cmd(clean_path), capture_output=True, text=True, cwd=ROOT, timeout=600)
    window = time.monotonic() - t0  # a whole run: random instants cover all of it
    assert res.returncode == 0, res.stderr
    clean = load_results(clean_path)
    assert clean.iterations == 3
    out = tmp_path / "run.h5"
    log: list[str] = []
    queue = list(plan)
    while True:
        mode = "new"
        extra: list[str] = []
        old_sha = None
        if out.exists():
            status = load_results(out).status
            if status == "complete":
                if not queue:
                    break
                mode, extra, old_sha = "overwrite", ["--overwrite"], _sha(out)
            else:
                mode, extra = "resume", ["--resume"]
        proc = subprocess.Popen(
            _cmd(out, *extra),
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
            cwd=ROOT,
            env={**os.environ, "COLUMNS": "160"},
        )
        if queue:
            sig, during_write = queue.pop(0)
            done = load_results(out).iterations if mode == "resume" else 0
            what = _stop(proc, sig, during_write, rng, window, clean.iterations - done)
        else:
            sig, what = None, "not stopped"
        stdout, stderr = proc.communicate(timeout=600)
        k = _check_prefix(out, clean) if out.exists() else None
        log.append(
            f"{mode:9s} {signal.Signals(sig).name if sig else '-':7s} {what:20s} -> exit {proc.returncode},"
            f" {k} iterations kept"
        )
        if sig in (signal.SIGINT, signal.SIGTERM):
            assert "Traceback" not in stderr, stderr
            assert proc.returncode in (130, 0), (proc.returncode, stderr)
            if out.exists() and proc.returncode == 130:
                assert load_results(out).status in ("interrupted", "complete")
        elif sig is None:
            assert proc.returncode == 0, stderr
        if mode == "overwrite" and out.exists():
            new = load_results(out)
            if _sha(out) != old_sha:  # replaced: only by a new run with a committed iteration
                assert new.iterations >= 1 or new.status == "complete", log[-1]
        assert not (tmp_path / "run.h5.spare").exists() or sig == signal.SIGKILL
    final = load_results(out)
    assert final.status == "complete" and _check_prefix(out, clean) == clean.iterations
    assert not (tmp_path / "run.h5.partial").exists() and not (tmp_path / "run.h5.spare").exists()
    return log


def test_stops_at_any_instant_leave_a_file_that_resumes_to_the_clean_run(tmp_path):
    rng = random.Random(SEED)
    kills = [(signal.SIGKILL, i % 3 != 0) for i in range(KILLS)]  # two of three inside a commit
    soft = [(s, i % 2 == 0) for i in range(SIGNALS) for s in (signal.SIGINT, signal.SIGTERM)]
    # pairs alternate while both lists last, then the longer one's tail follows
    plan = [p for pair in zip(kills, soft, strict=False) for p in pair] + kills[len(soft) :] + soft[len(kills) :]
    log = _chain(tmp_path, plan, rng)
    inside = sum("inside" in line for line in log)
    print("\n".join(["", f"{KILLS} SIGKILL, {SIGNALS} SIGINT, {SIGNALS} SIGTERM ({inside} inside a commit):", *log]))
