"""Instructions per RK4 step of the working tree against git refs, counted by valgrind: free of the VM's noise.

Run from the repository root (needs ``valgrind``: ``apt install valgrind``)::

    .venv/bin/python benchmarks/bench_instructions.py                         # against aa824c1, paper case
    .venv/bin/python benchmarks/bench_instructions.py --ref aa824c1 --ref main~1 --case grid

Why: on this project's shared VM even timings interleaved in one process
move by 20 % from one run to the next, which hides a regression of 10 %.
The number of instructions a trial executes does not depend on the load.
It is not the time (a cache miss or a mispredicted branch costs more than
an add), so a change that moves memory or branches must still be timed;
but a per-step count that grows by 10 % is a per-step cost that grew.

How: each tree (the working tree, and every ``--ref`` checked out with
``git worktree add --detach``) runs one iteration of the case through the
API every version has (``load_config`` and ``iterate``) in a fresh process
with ``PYTHONPATH=<tree>``, natively first (compiling into a cache of its
own), then twice under ``valgrind --tool=cachegrind --cache-sim=no`` with
horizons ``T1 < T2``. The difference of the two counts divided by the
difference in RK4 steps is the count per step: start-up, imports, loading
the cache and the per-iteration bookkeeping cancel out. numba compiles for
the processor it sees, and valgrind presents another one, so every process
is told the host's name and features (``NUMBA_CPU_NAME``,
``NUMBA_CPU_FEATURES``): the code counted is the code that runs natively,
read from the cache the native run wrote. The iteration loop's wall-time
chunk sizer is switched off (valgrind is ~50x slower, so the sizer would
cut the trial into a varying number of calls); the chunks are then the
fixed cap. OpenBLAS runs on one thread: its idle threads spin after a call,
and valgrind counted the spinning (identical trees 4 % apart).

Repeated counts of one tree agree to 0.3 % or better (benchmarks/README.md);
the ratio against the first tree (the working tree) is the number to read.
"""

from __future__ import annotations

import argparse
import os
import re
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
CASES = {  # overrides, and the two horizons (s) whose difference is counted; the config is configs/paper.yaml
    "paper": (["simulation.t_settle=0.1"], 0.25, 1.25),
    "grid": (["controller.fnn.rules=grid", "simulation.t_settle=0.02"], 0.05, 0.25),
    "puma": (["simulation.t_settle=0.005"], 0.01, 0.05),
}
#: Cases run on another config than configs/paper.yaml.
CONFIGS = {"puma": "configs/puma560.yaml"}

#: One iteration of the case in the tree on ``sys.path`` (argv: case overrides as one string, T, tree, config).
TRIAL = """
import importlib, os, sys
import ailc_cli
here = os.path.dirname(ailc_cli.__file__)
if not here.startswith(sys.argv[3]):
    sys.exit(f"ailc_cli was imported from {here}, not from the tree {sys.argv[3]}")
name = "iterations" if os.path.exists(os.path.join(here, "iterations.py")) else "runner"
loop = importlib.import_module("ailc_cli." + name)
if hasattr(loop, "CHUNK_WALL_SECONDS"):
    loop.CHUNK_WALL_SECONDS = 1e9
from ailc_cli.config.loader import load_config
sets = [s for s in sys.argv[1].split(";") if s]
cfg = load_config(sys.argv[4], sets + [f"simulation.T={sys.argv[2]}", "simulation.iterations=1"])
for r in loop.iterate(cfg):
    print(round(cfg.simulation.T / cfg.simulation.dt))
"""


def host_cpu() -> dict[str, str]:
    """``NUMBA_CPU_NAME`` and ``NUMBA_CPU_FEATURES`` of this processor."""
    import llvmlite.binding as ll

    return {"NUMBA_CPU_NAME": ll.get_host_cpu_name(), "NUMBA_CPU_FEATURES": ll.get_host_cpu_features().flatten()}


def count(tree: Path, env: dict[str, str], sets: list[str], T: float, valgrind: bool, config: str) -> tuple[int, int]:
    """``(instructions, RK4 steps)`` of one iteration (instructions 0 when not under valgrind)."""
    cmd = [sys.executable, "-c", TRIAL, ";".join(sets), str(T), str(tree), config]
    if valgrind:
        cmd = ["valgrind", "--tool=cachegrind", "--cache-sim=no", "--cachegrind-out-file=/dev/null", *cmd]
    res = subprocess.run(cmd, cwd=tree, env=env, capture_output=True, text=True)
    if res.returncode:
        raise RuntimeError(f"{tree}: the trial failed:\n{res.stderr[-2000:]}")
    steps = int(res.stdout.split()[-1])
    if not valgrind:
        return 0, steps
    found = re.search(r"I\s+refs:\s+([\d,]+)", res.stderr)
    if found is None:
        raise RuntimeError(f"{tree}: no instruction count in valgrind's output:\n{res.stderr[-2000:]}")
    return int(found.group(1).replace(",", "")), steps


def per_step(tree: Path, cache: Path, case: str, cpu: dict[str, str]) -> float:
    sets, t1, t2 = CASES[case]
    env = {
        **os.environ,
        **cpu,
        "PYTHONPATH": str(tree),
        "AILC_CACHE_DIR": str(cache / "steppers"),
        "NUMBA_CACHE_DIR": str(cache / "numba"),
        # OpenBLAS's idle threads spin for a while after a call, and valgrind counts what they spin
        "OPENBLAS_NUM_THREADS": "1",
        "OMP_NUM_THREADS": "1",
        "PYTHONHASHSEED": "0",
    }
    config = CONFIGS.get(case, "configs/paper.yaml")
    count(tree, env, sets, t1, valgrind=False, config=config)  # compile natively, into this tree's cache
    i1, s1 = count(tree, env, sets, t1, valgrind=True, config=config)
    i2, s2 = count(tree, env, sets, t2, valgrind=True, config=config)
    return (i2 - i1) / (s2 - s1)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--ref", action="append", help="git ref to compare (repeatable; default aa824c1)")
    parser.add_argument("--case", choices=sorted(CASES), default="paper")
    args = parser.parse_args()
    if shutil.which("valgrind") is None:
        print("valgrind is not installed. Fix: apt install valgrind (it counts the instructions).")
        return 2
    refs = args.ref or ["aa824c1"]
    cpu = host_cpu()
    with tempfile.TemporaryDirectory(prefix="ailc-bench-ir-") as tmp:
        tmp_path = Path(tmp)
        trees = [("work", ROOT)]
        try:
            for k, ref in enumerate(refs):
                wt = tmp_path / f"ref{k}"
                res = subprocess.run(
                    ["git", "-C", str(ROOT), "worktree", "add", "--detach", str(wt), ref],
                    capture_output=True,
                    text=True,
                )
                if res.returncode:
                    print(f"Cannot check out '{ref}': {res.stderr.strip()} Fix: give a commit, branch or tag.")
                    return 2
                trees.append((ref, wt))
            counts = [per_step(tree, tmp_path / f"cache{k}", args.case, cpu) for k, (_, tree) in enumerate(trees)]
        finally:
            for _, wt in trees[1:]:
                subprocess.run(["git", "-C", str(ROOT), "worktree", "remove", "--force", str(wt)], capture_output=True)
    print(f"case {args.case}, instructions per RK4 step (valgrind, {cpu['NUMBA_CPU_NAME']} code)")
    print(f"{'tree':<14}{'per step':>12}{'vs work':>10}")
    for (label, _), c in zip(trees, counts, strict=True):
        print(f"{label:<14}{c:>12.0f}{c / counts[0]:>9.3f}x")
    return 0


if __name__ == "__main__":
    sys.exit(main())
