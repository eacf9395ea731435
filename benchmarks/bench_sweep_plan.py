"""Planning a sweep: ``ailc sweep FILE --dry-run`` time and peak memory against the point count (issue 22).

For each count (10^3 to 10^6 by default) a sweep file of three grid keys of
equal length on the paper case is written to a temporary folder, and
``ailc sweep FILE --dry-run`` runs in a fresh process; the script reports its
wall time, its CPU time and its peak resident memory (``os.wait4``'s
``ru_maxrss``: the whole process, the interpreter and imports included), and
a 10^12-point grid's refusal. Issue 22 asks for at most 10 s and 500 MB at
10^6 points, and the refusal within 3 s. Not a test: run it by hand::

    python benchmarks/bench_sweep_plan.py
    python benchmarks/bench_sweep_plan.py --counts 1000 1000000
"""

from __future__ import annotations

import argparse
import math
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import yaml

ROOT = Path(__file__).resolve().parents[1]
PAPER = ROOT / "configs" / "paper.yaml"


def shape_of(count: int, axes: int = 3) -> list[int]:
    """``axes`` lengths whose product is ``count`` (a power of 10), as even as powers of 10 allow."""
    exponent = round(math.log10(count))
    if 10**exponent != count:
        raise SystemExit(f"--counts takes powers of 10, not {count}")
    digits = [exponent // axes + (1 if i < exponent % axes else 0) for i in range(axes)]
    return [10**d for d in digits]


def sweep_file(folder: Path, count: int, axes: int = 3) -> Path:
    """A sweep of ``axes`` grid keys on the paper case whose lengths multiply to ``count`` (:func:`shape_of`)."""
    keys = ["controller.lam", "controller.adaptation.gamma1", "controller.adaptation.beta1", "controller.l0"]
    keys += [f"controller.adaptation.{k}" for k in ("gamma2", "beta2")]
    ranges = {
        "controller.lam": (1.0, 20.0),
        "controller.l0": (1.0, 20.0),
        "controller.adaptation.gamma1": (0.0, 1.0),
        "controller.adaptation.gamma2": (0.0, 1.0),
    }
    grid = {}
    for key, n in zip(keys[:axes], shape_of(count, axes), strict=True):
        lo, hi = ranges.get(key, (50.0, 5000.0))
        grid[key] = [round(lo + (hi - lo) * i / max(1, n - 1), 6) for i in range(n)]
    path = folder / f"plan-{count}.yaml"
    data = {
        "base": str(PAPER),
        "set": {"simulation.T": 0.2, "simulation.t_settle": 0.1, "simulation.iterations": 1},
        "grid": grid,
        "max_points": max(count, 10**7),
    }
    path.write_text(yaml.safe_dump(data))
    return path


def measure(path: Path, out: Path) -> tuple[int, float, float, float, str]:
    """(exit code, wall s, CPU s, peak MB, last line) of ``ailc sweep PATH --dry-run`` in a fresh process."""
    env = {**os.environ, "PYTHONPATH": str(ROOT), "COLUMNS": "120"}
    argv = [sys.executable, "-m", "ailc_cli.cli", "sweep", str(path), "-o", str(out), "--dry-run"]
    start = time.perf_counter()
    proc = subprocess.Popen(argv, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, env=env)
    assert proc.stdout is not None
    output = proc.stdout.read().decode()
    _, status, usage = os.wait4(proc.pid, 0)
    wall = time.perf_counter() - start
    proc.returncode = os.waitstatus_to_exitcode(status)
    cpu = usage.ru_utime + usage.ru_stime
    lines = [line for line in output.splitlines() if line.strip()]
    return proc.returncode, wall, cpu, usage.ru_maxrss / 1024, lines[-1][:160] if lines else ""


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--counts", type=int, nargs="+", default=[10**3, 10**4, 10**5, 10**6])
    args = parser.parse_args()
    print("| points | grid | exit | wall (s) | CPU (s) | peak memory (MB) |")
    print("| --- | --- | --- | --- | --- | --- |")
    with tempfile.TemporaryDirectory(prefix="ailc-bench-plan-") as tmp:
        folder = Path(tmp)
        for count in args.counts:
            path = sweep_file(folder, count)
            shape = " x ".join(map(str, shape_of(count)))
            code, wall, cpu, peak, last = measure(path, folder / f"out-{count}")
            print(f"| {count:,} | {shape} | {code} | {wall:.1f} | {cpu:.1f} | {peak:.0f} |", flush=True)
            if code != 0:
                print(f"    {last}", file=sys.stderr)
        huge = sweep_file(folder, 10**12, axes=6)
        data = yaml.safe_load(huge.read_text())
        data.pop("max_points")
        huge.write_text(yaml.safe_dump(data))
        code, wall, cpu, peak, _ = measure(huge, folder / "out-huge")
        print(f"| 10^12 (refused) | 100 ^ 6 | {code} | {wall:.1f} | {cpu:.1f} | {peak:.0f} |")


if __name__ == "__main__":
    main()
