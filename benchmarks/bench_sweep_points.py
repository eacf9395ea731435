"""What a small sweep point costs beyond its simulation, ``store: metrics`` and ``store: full`` (issue 22).

Points of the paper case with T = 0.2 s and one iteration (about 8 ms of
compiled loop each, 8 000 RK4 steps), a grid of ``controller.lam``. Two
measures, each in a fresh process per tree and mode:

1. **CPU per point beyond the simulation.** The sweep runs in that process
   (``SerialExecutor``: the coordinator's and the worker's work in one
   process, no pool), after an untimed run that loads the compiled loop.
   The process's CPU time over the sweep, minus the CPU time of the compiled
   loop itself (``simulate_chunk`` timed by ``time.thread_time``), divided by
   the points. By default the manifest's saves and the summary are left out
   (patched to do nothing): today's ``sweep.yaml`` is rewritten whole on
   every event, which is quadratic in the points and is replaced by the
   sweep's database (branch ``sweepdb``); ``--with-manifest`` keeps them.
2. **Wall time of N points on every core**: ``ailc sweep FILE --workers
   CORES`` as a fresh process, start-up, pool, manifest and summary included
   (``--wall-points N``, default 200, the issue's measurement; 0 skips it).

The tree under test is this checkout; the ref (default ``78553fc``, main
before this work; ``--ref``) is checked out with ``git worktree add
--detach`` into a temporary folder and removed at the end (``--ref-tree DIR``
takes an existing checkout), and measured in the same run, ``store: full``
only by default (``78553fc`` has no ``store``; ``--ref-stores metrics,full``
for a ref that has one, such as ``c302bc3``, before the points were checked
once). Each row's ratio is against the ref's row of the same store (else the
ref's first row). ``--repeat K`` measures every row K times, interleaved
(work, ref, work, ref, ...: a shared machine's load falls on both), and
shows the median. Each tree's compiled loop is keyed on its own path, so
the ref compiles once first (a few minutes, not timed). Not a test: run it
by hand from the repository root::

    python benchmarks/bench_sweep_points.py
    python benchmarks/bench_sweep_points.py --points 300 --wall-points 2000 --no-ref
    python benchmarks/bench_sweep_points.py --points 300 --wall-points 0 --with-manifest --ref c302bc3 \\
        --ref-stores metrics,full --repeat 3
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import yaml

ROOT = Path(__file__).resolve().parents[1]

#: Runs in the measured tree (PYTHONPATH=<tree>): the in-process sweep, as JSON on its last line.
CPU_SCRIPT = r"""
import json, shutil, sys, time
from pathlib import Path
sweep, out, keep_manifest = sys.argv[1], Path(sys.argv[2]), sys.argv[3] == "1"
import ailc_cli
from ailc_cli import iterations
from ailc_cli.config.loader import load_config
from ailc_cli.sweep import SerialExecutor, load_sweep_file, prepare_sweep, run_sweep
from ailc_cli.sweep import manifest as mf, run as runmod
assert Path(ailc_cli.__file__).resolve().is_relative_to(Path.cwd().resolve()), ailc_cli.__file__
if not keep_manifest:
    mf.Manifest.save = lambda self, d: Path(d) / "sweep.yaml"
    runmod.write_summary = lambda *a, **k: []
loop = [0.0]
class Timed:
    def __init__(self, m): self._m = m
    def __getattr__(self, k): return getattr(self._m, k)
    def simulate_chunk(self, *a):
        c = time.thread_time(); r = self._m.simulate_chunk(*a); loop[0] += time.thread_time() - c; return r
real = iterations.stepper_for
iterations.stepper_for = lambda *a: Timed(real(*a))
spec = load_sweep_file(sweep)
cfg = load_config(spec.base, [f"{k}={v}" for k, v in spec.set.items()])
list(iterations.iterate(cfg))  # loads (or compiles) the loop: not timed
loop[0] = 0.0
shutil.rmtree(out, ignore_errors=True)
c0, w0 = time.process_time(), time.perf_counter()
prepared = prepare_sweep(spec, out)
with SerialExecutor() as ex:
    result = run_sweep(prepared, ex)
c1, w1 = time.process_time(), time.perf_counter()
n = len(result.results)
assert n and all(r.status == "complete" for r in result.results)
print(json.dumps({"points": n, "cpu": c1 - c0, "loop": loop[0], "wall": w1 - w0}))
"""


def sweep_file(folder: Path, tree: Path, points: int, store: str | None) -> Path:
    """A grid of ``points`` values of ``controller.lam`` on the tree's paper case, T = 0.2 s, one iteration."""
    data: dict = {
        "base": str(tree / "configs" / "paper.yaml"),
        "set": {"simulation.T": 0.2, "simulation.t_settle": 0.1, "simulation.iterations": 1},
        "grid": {"controller.lam": [round(5.0 + 20.0 * i / max(1, points - 1), 6) for i in range(points)]},
    }
    if store is not None:  # the ref has no store key (it would refuse it)
        data["store"] = store
    path = folder / f"points-{points}-{store or 'default'}-{tree.name}.yaml"
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    return path


def _env(tree: Path) -> dict[str, str]:
    return {**os.environ, "PYTHONPATH": str(tree), "OMP_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1"}


def cpu_per_point(tree: Path, sweep: Path, out: Path, keep_manifest: bool) -> dict:
    proc = subprocess.run(
        [sys.executable, "-c", CPU_SCRIPT, str(sweep), str(out), "1" if keep_manifest else "0"],
        cwd=tree,
        env=_env(tree),
        capture_output=True,
        text=True,
    )
    if proc.returncode:
        raise SystemExit(f"the in-process sweep failed in {tree}:\n{proc.stderr[-3000:]}")
    got = json.loads(proc.stdout.strip().splitlines()[-1])
    got["beyond_ms"] = 1e3 * (got["cpu"] - got["loop"]) / got["points"]
    got["loop_ms"] = 1e3 * got["loop"] / got["points"]
    return got


def wall_of_sweep(tree: Path, sweep: Path, out: Path, workers: int) -> float:
    shutil.rmtree(out, ignore_errors=True)
    start = time.perf_counter()
    proc = subprocess.run(
        [sys.executable, "-m", "ailc_cli.cli", "sweep", str(sweep), "-o", str(out), "--workers", str(workers)],
        cwd=tree,
        env=_env(tree),
        capture_output=True,
        text=True,
    )
    wall = time.perf_counter() - start
    if proc.returncode:
        raise SystemExit(f"ailc sweep failed in {tree}:\n{proc.stdout[-2000:]}\n{proc.stderr[-2000:]}")
    return wall


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--points", type=int, default=200, help="points of the in-process CPU measure (200)")
    parser.add_argument("--wall-points", type=int, default=200, help="points of the wall-time sweep (0: skip)")
    parser.add_argument("--workers", type=int, default=os.cpu_count() or 1, help="pool of the wall-time sweep")
    parser.add_argument("--ref", default="78553fc", help="git ref to compare with (default 78553fc)")
    parser.add_argument("--ref-tree", type=Path, help="an existing checkout of the ref")
    parser.add_argument("--no-ref", action="store_true", help="measure the working tree only")
    parser.add_argument("--with-manifest", action="store_true", help="keep the manifest's saves in the CPU measure")
    parser.add_argument(
        "--ref-stores", default="default", help="stores to measure the ref with, comma-separated (default: none given)"
    )
    parser.add_argument("--stores", default="metrics,full", help="stores to measure this tree with (metrics,full)")
    parser.add_argument("--repeat", type=int, default=1, help="measures of every row, interleaved; the median shown")
    args = parser.parse_args()
    print(f"python {sys.version.split()[0]}, {os.cpu_count()} cores, load average {os.getloadavg()}")
    tmp = Path(tempfile.mkdtemp(prefix="ailc-bench-points-"))
    made_ref = None
    trees: list[tuple[str, Path, list[str | None]]] = [("work", ROOT, list(args.stores.split(",")))]
    try:
        if not args.no_ref:
            ref = args.ref_tree
            if ref is None:
                made_ref = ref = tmp / "ref"
                subprocess.run(["git", "worktree", "add", "--detach", str(ref), args.ref], cwd=ROOT, check=True)
            ref_stores = [None if s == "default" else s for s in args.ref_stores.split(",")]
            trees.append((f"ref {args.ref}", ref, ref_stores))
        measured: dict[tuple[str, str | None], list[dict]] = {}
        for _ in range(max(1, args.repeat)):  # interleaved: a change of the machine's load falls on every row
            for name, tree, stores in trees:
                for store in stores:
                    sweep = sweep_file(tmp, tree, args.points, store)
                    measured.setdefault((name, store), []).append(
                        cpu_per_point(tree, sweep, tmp / "cpu", args.with_manifest)
                    )
        rows = []
        for name, tree, stores in trees:
            for store in stores:
                runs = sorted(measured[(name, store)], key=lambda g: g["beyond_ms"])
                got = runs[len(runs) // 2]
                if len(runs) > 1:
                    got["spread"] = f"{runs[0]['beyond_ms']:.2f}-{runs[-1]['beyond_ms']:.2f}"
                wall = None
                if args.wall_points:
                    big = sweep_file(tmp, tree, args.wall_points, store)
                    wall = wall_of_sweep(tree, big, tmp / "wall", args.workers)
                rows.append((name, store or "full", got, wall))
                print(
                    f"  {name:>12} store {store or 'full':>7}: {got['beyond_ms']:7.2f} ms CPU per point beyond the "
                    f"loop ({got['loop_ms']:.2f} ms loop"
                    + (f"; {len(runs)} runs: {got['spread']} ms" if len(runs) > 1 else "")
                    + ")"
                    + (f"; {args.wall_points} points on {args.workers} workers: {wall:.1f} s" if wall else ""),
                    flush=True,
                )
        ref_rows = [r for r in rows if r[0].startswith("ref")]
        print(
            f"\n{'tree':>14} {'store':>8} {'CPU/point beyond loop':>22} {'loop/point':>11} {'wall':>9} {'vs ref':>14}"
        )
        for name, store, got, wall in rows:
            ratio = ""
            ref_row = next((r for r in ref_rows if r[1] == store), ref_rows[0] if ref_rows else None)
            if ref_row is not None:
                ratio = f"{got['beyond_ms'] / ref_row[2]['beyond_ms']:.3f}x"
                if wall and ref_row[3]:
                    ratio += f" / {wall / ref_row[3]:.2f}x"
            shown = f"{wall:.1f} s" if wall else "-"
            print(
                f"{name:>14} {store:>8} {got['beyond_ms']:>19.2f} ms {got['loop_ms']:>8.2f} ms {shown:>9} {ratio:>14}"
            )
        print(f"load average at the end {os.getloadavg()}")
    finally:
        if made_ref is not None:
            subprocess.run(["git", "worktree", "remove", "--force", str(made_ref)], cwd=ROOT, capture_output=True)
        shutil.rmtree(tmp, ignore_errors=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
