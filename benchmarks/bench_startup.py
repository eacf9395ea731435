"""Start-up time of commands that compute nothing, working tree against a git ref, in the same run.

Run from the repository root::

    .venv/bin/python benchmarks/bench_startup.py                 # against b8f611f, 15 runs each
    .venv/bin/python benchmarks/bench_startup.py --ref HEAD~1 --runs 30

Each command runs as a whole fresh process, as the console script does
(``python -c "from ailc_cli.cli import entry; entry()"`` with the tree first
on ``PYTHONPATH``), trees alternating run by run so that the machine's load
falls on both alike. The number of a tree is its fastest run (noise only
ever adds time), with the median beside it. The target (issue 18): ``ailc
--version`` in at most 0.4 s as a whole process on the project's 2-core
machine, and no numba imported by ``--version``, ``schema``, ``report`` or
``export`` (that part is a test: ``tests/test_cheap_commands.py``).
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
COMMANDS = {"--version": ["--version"], "schema": ["schema"], "validate --help": ["validate", "--help"]}
ENTRY = "import sys; from ailc_cli.cli import entry; sys.argv = ['ailc', *sys.argv[1:]]; entry()"


def time_command(tree: Path, args: list[str]) -> float:
    """Wall time of one fresh process running ``ailc ARGS`` from ``tree``."""
    env = {**os.environ, "PYTHONPATH": str(tree)}
    t0 = time.perf_counter()
    proc = subprocess.run([sys.executable, "-c", ENTRY, *args], cwd=tree, env=env, capture_output=True, timeout=120)
    elapsed = time.perf_counter() - t0
    if proc.returncode != 0:
        raise SystemExit(f"ailc {' '.join(args)} failed in {tree}:\n{proc.stderr.decode()[-2000:]}")
    return elapsed


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--ref", default="b8f611f", help="git ref to compare with (default: b8f611f)")
    parser.add_argument("--runs", type=int, default=15, help="fresh processes per command and tree")
    opts = parser.parse_args(argv)
    sha = subprocess.run(["git", "rev-parse", opts.ref], cwd=ROOT, capture_output=True, text=True, check=True)
    with tempfile.TemporaryDirectory() as tmp:
        ref_dir = Path(tmp) / "ref"
        subprocess.run(["git", "worktree", "add", "--detach", str(ref_dir), sha.stdout.strip()], cwd=ROOT, check=True)
        try:
            trees = {"work": ROOT, opts.ref: ref_dir}
            print(f"{'command':<18}{'tree':<10}{'best s':>9}{'median s':>10}{'ratio':>8}")
            for name, args in COMMANDS.items():
                times: dict[str, list[float]] = {t: [] for t in trees}
                for path in trees.values():  # one untimed run each: the OS file cache, .pyc files
                    time_command(path, args)
                for _ in range(opts.runs):
                    for t, path in trees.items():
                        times[t].append(time_command(path, args))
                base = min(times[opts.ref])
                for t in trees:
                    best = min(times[t])
                    print(f"{name:<18}{t:<10}{best:9.3f}{statistics.median(times[t]):10.3f}{best / base:8.2f}x")
        finally:
            subprocess.run(["git", "worktree", "remove", "--force", str(ref_dir)], cwd=ROOT, capture_output=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
