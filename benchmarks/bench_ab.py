"""The working tree against git refs, interleaved in ONE process: steadier than separate processes.

Run from the repository root::

    .venv/bin/python benchmarks/bench_ab.py                       # against aa824c1, paper case
    .venv/bin/python benchmarks/bench_ab.py --ref aa824c1 --ref main~3 --case grid --repeats 40

Why: on this project's shared 2-core VM the speed of the machine itself
drifts by up to 2x from one minute to the next, so ``bench_compare.py``'s
fresh processes (one tree after the other) cannot resolve a few per cent.
Here every tree's ``ailc_cli`` is copied into a temporary folder under a
package name of its own (``ailc_t0``, ``ailc_t1``, ...; every ``ailc_cli`` in
its text renamed), all are imported into this one process, each compiles
its loop untimed, and then the trees take turns trial by trial (T = 1 s of
the paper case, 40 000 RK4 steps; grid rules: T = 0.25 s), so that a slow
minute slows every tree alike. Each tree's number is its fastest trial
(``wall_time``, the seconds in the compiled loop) per RK4 step; the ratio is
against the first tree (the working tree).

**Not for a few per cent.** Identical copies of one tree in one process
measured up to 1.21x apart, best of 20-30 trials each (four runs on the
2-core AMD EPYC machine; the fastest copy was the first imported in three of
them and the third in the fourth), so each copy's compiled code has its own
speed, whatever the order. Decide a few per cent with
``bench_instructions.py`` (instruction counts, repeatable to 0.3 %) and
``bench_compare.py`` (fresh processes, which the users run); this script
shows how trees drift together.
"""

from __future__ import annotations

import argparse
import importlib
import os
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
CASES = {
    "paper": ["simulation.T=1.0", "simulation.t_settle=0.5"],
    "grid": ["controller.fnn.rules=grid", "simulation.T=0.25", "simulation.t_settle=0.1"],
}


def _iteration_loop(package: str):
    """The tree's iteration loop module: ``iterations`` (``runner`` in trees older than the rename)."""
    try:
        return importlib.import_module(f"{package}.iterations")
    except ModuleNotFoundError:
        return importlib.import_module(f"{package}.runner")


def copy_renamed(tree: Path, name: str, into: Path) -> None:
    """``tree/ailc_cli`` as package ``name`` in ``into`` (every ``ailc_cli`` in its text replaced)."""
    dst = into / name
    shutil.copytree(tree / "ailc_cli", dst, ignore=shutil.ignore_patterns("__pycache__"))
    for path in dst.rglob("*"):
        if path.is_file() and path.suffix in (".py", ".j2", ".css", ".json"):
            text = path.read_text(encoding="utf-8")
            if "ailc_cli" in text:
                path.write_text(text.replace("ailc_cli", name), encoding="utf-8")


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--ref", action="append", help="git ref to compare (repeatable; default aa824c1)")
    parser.add_argument("--case", choices=sorted(CASES), default="paper")
    parser.add_argument("--repeats", type=int, default=30, help="trials per tree (default 30)")
    args = parser.parse_args()
    refs = args.ref or ["aa824c1"]
    with tempfile.TemporaryDirectory(prefix="ailc-bench-ab-") as tmp:
        tmp = Path(tmp)
        trees = [("work", ROOT)]
        for k, ref in enumerate(refs):
            wt = tmp / f"ref{k}"
            res = subprocess.run(
                ["git", "-C", str(ROOT), "worktree", "add", "--detach", str(wt), ref], capture_output=True, text=True
            )
            if res.returncode:
                print(f"Cannot check out '{ref}': {res.stderr.strip()} Fix: give a commit, branch or tag.")
                return 2
            trees.append((ref, wt))
        pkgs = tmp / "pkgs"
        pkgs.mkdir()
        for k, (_, tree) in enumerate(trees):
            copy_renamed(tree, f"ailc_t{k}", pkgs)
        os.environ.setdefault("AILC_CACHE_DIR", str(tmp / "steppers"))
        os.environ.setdefault("NUMBA_CACHE_DIR", str(tmp / "numba"))
        sys.path.insert(0, str(pkgs))
        runs = []
        for k, (label, _) in enumerate(trees):
            loader = importlib.import_module(f"ailc_t{k}.config.loader")
            loop = _iteration_loop(f"ailc_t{k}")
            cfg = loader.load_config(
                str(ROOT / "configs" / "paper.yaml"), CASES[args.case] + ["simulation.iterations=1"]
            )
            for _ in loop.iterate(cfg):  # compile or load the cache: untimed
                pass
            runs.append((label, loop, cfg))
        best = [float("inf")] * len(runs)
        for _ in range(args.repeats):
            for k, (_, loop, cfg) in enumerate(runs):
                for r in loop.iterate(cfg):
                    best[k] = min(best[k], r.wall_time / round(cfg.simulation.T / cfg.simulation.dt))
        for _, wt in trees[1:]:
            subprocess.run(["git", "-C", str(ROOT), "worktree", "remove", "--force", str(wt)], capture_output=True)
    load = os.getloadavg()
    print(
        f"case {args.case}, best of {args.repeats} interleaved trials per tree, one process; "
        f"load average {load[0]:.2f} on {os.cpu_count()} cores"
    )
    print(f"{'tree':<14}{'us per step':>12}{'vs work':>10}")
    for (label, _, _), b in zip(runs, best, strict=True):
        print(f"{label:<14}{b * 1e6:>12.3f}{b / best[0]:>9.3f}x")
    return 0


if __name__ == "__main__":
    sys.exit(main())
