"""Speed-up of ``ailc sweep`` with the local process pool: one worker against all cores.

Runs the same 16-point sweep (gamma1 x beta1 on the paper case, short
horizon) three times, each into a fresh temporary directory:

1. in this process (what ``--workers 1`` does),
2. on a pool of one worker process,
3. on a pool of one worker per core,

and prints the wall times and the speed-ups. Expect the pool speed-up to
approach the number of cores when a point takes much longer than a
worker's start-up (a spawned worker imports ailc and loads the compiled
engine from numba's cache, about 1-2 s); on a machine shared with other
jobs it will be lower. Not a test: run it by hand::

    python benchmarks/sweep_speedup.py                  # T = 4 s, 3 iterations per point
    python benchmarks/sweep_speedup.py --T 2 --workers 4
"""

from __future__ import annotations

import argparse
import shutil
import tempfile
import time
from pathlib import Path

from ailc_cli.sweep import LocalExecutor, SerialExecutor, default_workers, prepare_sweep, run_sweep
from ailc_cli.sweep.spec import spec_from_options

ROOT = Path(__file__).resolve().parents[1]
GRID = ["controller.adaptation.gamma1=0,0.25,0.5,0.75", "controller.adaptation.beta1=50,500,5000,50000"]


def timed_sweep(executor, T: float, iterations: int) -> tuple[float, int]:
    """Wall time of the whole 16-point sweep on ``executor`` (pool start-up included)."""
    spec = spec_from_options(
        ROOT / "configs" / "paper.yaml",
        GRID,
        set_=[f"simulation.T={T}", f"simulation.t_settle={T / 2}", f"simulation.iterations={iterations}"],
    )
    work = Path(tempfile.mkdtemp(prefix="ailc-bench-"))
    try:
        prepared = prepare_sweep(spec, work / "sweep")
        start = time.perf_counter()
        with executor as ex:
            result = run_sweep(prepared, ex)
        elapsed = time.perf_counter() - start
        if result.exit_code:
            raise SystemExit(f"benchmark sweep had failures: {result.failures}")
        return elapsed, len(result.results)
    finally:
        shutil.rmtree(work, ignore_errors=True)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--T", type=float, default=4.0, help="horizon of each point, s (default 4)")
    ap.add_argument("--iterations", type=int, default=3, help="iterations per point (default 3)")
    ap.add_argument("--workers", type=int, default=default_workers(), help="pool size of the parallel run")
    args = ap.parse_args()

    # warm numba's on-disk cache so that no run pays a compile
    timed_sweep(SerialExecutor(), 0.05, 1)
    print(f"16 points, T = {args.T:g} s, {args.iterations} iterations each; {default_workers()} cores available")
    serial, n = timed_sweep(SerialExecutor(), args.T, args.iterations)
    print(f"  in-process, 1 worker     : {serial:7.2f} s  ({serial / n:.2f} s per point)")
    pool1, _ = timed_sweep(LocalExecutor(1), args.T, args.iterations)
    print(f"  pool of 1 worker process : {pool1:7.2f} s")
    pooln, _ = timed_sweep(LocalExecutor(args.workers), args.T, args.iterations)
    print(f"  pool of {args.workers} worker processes: {pooln:7.2f} s")
    print(
        f"speed-up, {args.workers} workers against 1: {pool1 / pooln:.2f}x over the pool of 1, "
        f"{serial / pooln:.2f}x over the in-process run (ideal {args.workers}x)"
    )


if __name__ == "__main__":
    main()
