"""Engine speed: compiled against interpreted, diagonal against grid rules.

Run from the repository root::

    .venv/bin/python benchmarks/bench_engine.py            # about a minute
    .venv/bin/python benchmarks/bench_engine.py --quick    # shorter horizons

Prints, each measured in this same run (ratios, not absolute targets):

1. one 15 s iteration of the paper case at the default dt = 2.5e-5
   (600 000 RK4 steps), compiled, after a warm-up call (best of 3);
2. the same code with numba's JIT disabled (``NUMBA_DISABLE_JIT=1``, in a
   subprocess) on a short horizon, scaled per step, and the speed-up;
3. the full ``ailc run configs/paper.yaml`` (10 iterations) as a fresh
   process, start-up and numba cache load included;
4. one iteration with ``rules: grid`` (625 rules) against the diagonal one.

The issue's targets on one core of a 2-core machine: (1) under 0.5 s,
(3) under 10 s, (4) no worse than 10x.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PAPER = ROOT / "configs" / "paper.yaml"


def seconds_per_step(T: float, extra: list[str], disable_jit: bool) -> float:
    """Wall time per RK4 step of one iteration of horizon T, in a fresh process."""
    code = (
        "import sys\n"
        "from ailc_cli import load_config, simulate_experiment\n"
        f"T = {T!r}\n"
        "over = ['simulation.T=' + repr(T), 'simulation.t_settle=' + repr(T / 2), 'simulation.iterations=1']"
        f" + {extra!r}\n"
        f"cfg = load_config({str(PAPER)!r}, over)\n"
        "simulate_experiment(load_config(" + repr(str(PAPER)) + ", over[:0] + ['simulation.T=0.01', "
        "'simulation.t_settle=0.005', 'simulation.iterations=1'] + " + repr(extra) + "))  # warm-up: compile or load\n"
        "best = min(simulate_experiment(cfg).iterations[0].wall_time for _ in range(3 if T > 1 else 1))\n"
        "print(best / round(T / cfg.simulation.dt))\n"
    )
    env = dict(os.environ)
    if disable_jit:
        env["NUMBA_DISABLE_JIT"] = "1"
    env.setdefault("OMP_NUM_THREADS", "1")
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, cwd=ROOT, check=True)
    return float(res.stdout.strip().splitlines()[-1])


def full_run_seconds() -> float:
    """``ailc run configs/paper.yaml`` end to end, as a user types it."""
    with tempfile.TemporaryDirectory() as tmp:
        exe = Path(sys.executable).with_name("ailc")
        cmd = [str(exe) if exe.exists() else "ailc", "run", str(PAPER), "-o", str(Path(tmp) / "paper.h5")]
        start = time.perf_counter()
        subprocess.run(cmd, capture_output=True, text=True, check=True, cwd=ROOT)
        return time.perf_counter() - start


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--quick", action="store_true", help="shorter horizons (rougher numbers)")
    args = parser.parse_args()
    T_jit = 3.0 if args.quick else 15.0
    T_py = 0.02 if args.quick else 0.05

    print(f"python {sys.version.split()[0]}, {os.cpu_count()} cores; paper case, dt = 2.5e-5 s")
    jit = seconds_per_step(T_jit, [], disable_jit=False)
    print(
        f"1. compiled, diagonal rules: {jit * 600_000:8.3f} s per 15 s iteration "
        f"({jit * 1e6:.2f} us per step; target < 0.5 s)"
    )
    py = seconds_per_step(T_py, [], disable_jit=True)
    print(
        f"2. interpreted (NUMBA_DISABLE_JIT=1, T = {T_py} s): {py * 600_000:8.1f} s per 15 s iteration "
        f"-> compiled is {py / jit:,.0f}x faster"
    )
    full = full_run_seconds()
    print(f"3. 'ailc run configs/paper.yaml', 10 iterations, fresh process: {full:6.2f} s (target < 10 s)")
    grid = seconds_per_step(T_jit / 5, ["controller.fnn.rules=grid"], disable_jit=False)
    print(
        f"4. grid rules (625): {grid * 600_000:8.3f} s per 15 s iteration -> {grid / jit:.1f}x the diagonal case "
        "(target <= 10x)"
    )


if __name__ == "__main__":
    main()
