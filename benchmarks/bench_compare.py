"""Engine speed, working tree against a git ref, both measured in the same run.

Guards a rewrite of the compiled loop (issue 8, "Open the engine") against
slowing it down. The ref (by default ``aa824c1``, the last commit before that
work) is checked out next to the working tree with ``git worktree add
--detach`` into a temporary directory; both trees use the same interpreter
and installed dependencies. Every measurement runs in a fresh subprocess with
``PYTHONPATH=<tree>`` first and the tree as working directory; the subprocess
checks that ``ailc_cli`` really came from that tree (the editable install of
the working tree must not shadow the ref). Each tree compiles its own loop
into its own temporary ``NUMBA_CACHE_DIR`` (so neither reads the other's
cache, nor a stale cache of an edited tree) in an untimed warm-up first.

Run from the repository root::

    .venv/bin/python benchmarks/bench_compare.py            # a few minutes
    .venv/bin/python benchmarks/bench_compare.py --quick    # fewer repetitions, rougher
    .venv/bin/python benchmarks/bench_compare.py --ref HEAD~3 --no-puma

Measures, through the library API both trees have (``load_config``,
``ailc_cli.iterations.iterate``, ``IterationResult.wall_time`` = seconds in the
compiled loop):

1. the paper case (``configs/paper.yaml``, T = 15 s, dt = 2.5e-5 s):
   seconds per iteration, limit 1.05x the ref;
2. grid rules (``controller.fnn.rules=grid``, 625 rules, T = 2 s):
   seconds per iteration, limit 1.10x the ref;
3. ``ailc run configs/paper.yaml -o TMP --overwrite`` (10 iterations) as a
   fresh process, wall clock, best of 3 (reported, no limit);
4. the working tree only: one Puma 560 iteration of the paper's controller
   (``configs/puma560.yaml``), its cost per RK4 step against the paper
   arm's, and the share of the step spent in the plant's
   ``forward_dynamics`` (a compiled loop calling it 4 x steps times on the
   iteration's recorded states, divided by the iteration's time).

For 1 and 2 the two trees alternate, one fresh process per run (ref, work,
ref, work, ...), each run timing several iterations after an in-process
warm-up; a run's number is its fastest iteration and a tree's number the
best of its runs (at least 5, 3 with ``--quick``), because the machine is
noisy and noise only ever adds time. Ratios are work / ref, measured in this
run. Exit code 0 if both limits hold, 1 if one fails, 2 on bad input
(unknown ref, missing config).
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
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
DEFAULT_REF = "aa824c1"  # the last commit before issue 8's engine work
PAPER = "configs/paper.yaml"
PUMA = "configs/puma560.yaml"
RESULT = "BENCH-RESULT "  # prefix of the worker's one line of JSON on stdout

#: The timed cases of the comparison: name -> (overrides of configs/paper.yaml, limit on work / ref)
CASES: dict[str, tuple[list[str], float]] = {
    "paper": ([], 1.05),
    "grid": (["controller.fnn.rules=grid", "simulation.T=2.0", "simulation.t_settle=1.0"], 1.10),
}
#: Overrides of the in-process warm-up (compiles the loop or loads its cache; not timed).
WARM = ["simulation.T=0.01", "simulation.t_settle=0.005", "simulation.iterations=1"]


class BenchError(Exception):
    """A problem with the benchmark's input or a tree; printed as one paragraph, exit code 2."""


# --------------------------------------------------------------------------------------------------
# Worker side: runs in a fresh subprocess whose PYTHONPATH starts with one tree.
# --------------------------------------------------------------------------------------------------


def _import_from(tree: str):
    """Import ``ailc_cli`` and check that it is the copy in ``tree``, not a shadowing install."""
    import ailc_cli

    got = Path(ailc_cli.__file__).resolve()
    if not got.is_relative_to(Path(tree).resolve()):
        raise BenchError(
            f"the subprocess for {tree} imported ailc_cli from {got}, not from that tree: "
            "another install shadows PYTHONPATH. Fix: run the benchmark with an interpreter "
            "whose site-packages has no path-first install of ailc (e.g. a fresh venv)."
        )
    return ailc_cli


def _iteration_times(load_config, iterate, path: str, overrides: list[str], iterations: int) -> dict:
    """``wall_time`` of each iteration of ``path`` with ``overrides`` after an untimed warm-up, and T / dt.

    ``iterations = 0`` runs the warm-up only (compiles the loop into the tree's cache).
    """
    for _ in iterate(load_config(path, overrides + WARM)):
        pass
    if not iterations:
        return {"walls": [], "cpus": [], "steps": 0}
    cfg = load_config(path, overrides + [f"simulation.iterations={iterations}"])
    walls, cpus = [], []
    before = time.thread_time()
    for r in iterate(cfg):
        now = time.thread_time()
        walls.append(r.wall_time)
        cpus.append(now - before)  # this thread's CPU time from yield to yield: the loop plus bookkeeping
        before = now
    return {"walls": walls, "cpus": cpus, "steps": round(cfg.simulation.T / cfg.simulation.dt)}


def _iterate_of_tree():
    """The tree's ``iterate``: in ``ailc_cli.iterations``, or ``ailc_cli.runner`` in trees older than the rename.

    Decided by the file, not by trying the import: the working tree's editable
    install finds ``ailc_cli.iterations`` for any tree, in the working tree.
    """
    import importlib

    import ailc_cli

    here = Path(ailc_cli.__file__).parent
    name = "iterations" if (here / "iterations.py").exists() else "runner"
    return importlib.import_module(f"ailc_cli.{name}").iterate


def _worker_cases(job: dict) -> dict:
    """Time the cases of ``job["cases"]`` in this process: each iteration's seconds in the loop."""
    _import_from(job["tree"])
    from ailc_cli import load_config

    iterate = _iterate_of_tree()

    return {
        name: _iteration_times(load_config, iterate, PAPER, CASES[name][0], job["iterations"]) for name in job["cases"]
    }


def _dynamics_sweep(forward_dynamics):
    """A compiled loop making ``calls`` serially dependent calls of ``forward_dynamics`` along a trajectory.

    The rows of ``Q, QD, TAU`` are visited in order, each for an equal share
    of the calls. Every call's ``q`` is the row plus ``0.0 * qdd`` of the
    previous call: the same numbers, but a data dependence, as between the
    stages of an RK4 step, so that the compiler can neither hoist a call out
    of the loop nor overlap consecutive calls. Returns a sum over every
    call's output so that none is optimised away.
    """
    from ailc_cli.jit import loop_kernel

    @loop_kernel
    def sweep(Q, QD, TAU, p, work, q, qdd, calls):  # pragma: no cover - compiled
        rows, n = Q.shape
        per_row = max(calls // rows, 1)
        r, k, acc = 0, 0, 0.0
        for _ in range(calls):
            for i in range(n):
                q[i] = Q[r, i] + 0.0 * qdd[i]
            forward_dynamics(q, QD[r], TAU[r], p, work, qdd)
            acc += qdd[0]
            k += 1
            if k == per_row:
                k = 0
                r = r + 1 if r + 1 < rows else 0
        return acc

    return sweep


def _no_dynamics(q, qd, tau, p, work, qdd):
    """The cheapest plant: ``qdd = q``; times the harness of :func:`_dynamics_sweep` alone."""
    for i in range(qdd.shape[0]):
        qdd[i] = q[i]


def _worker_puma(job: dict) -> dict:
    """Per-step cost of the Puma config's iterations and the time its plant's dynamics take alone."""
    import numpy as np

    _import_from(job["tree"])
    from ailc_cli import load_config
    from ailc_cli.errors import AilcUserError
    from ailc_cli.iterations import iterate
    from ailc_cli.plants import PLANTS

    path = job["config"]
    try:
        cfg = load_config(path, [f"simulation.iterations={job['iterations']}"])
        for _ in iterate(load_config(path, WARM)):
            pass
    except AilcUserError as exc:
        raise BenchError(f"{path} does not load in {job['tree']}: {exc}") from None
    walls, last = [], None
    for r in iterate(cfg):
        walls.append(r.wall_time)
        last = r
    if last.status != "ok":
        raise BenchError(
            f"{path}: iteration {last.j} ended {last.status!r}; the per-step cost of a diverged "
            "iteration means nothing. Fix: use a config that runs."
        )
    missing = [k for k in ("q", "q_dot", "u") if k not in last.signals]
    if missing:
        raise BenchError(
            f"{path}: the iteration recorded no {missing} signals, which the dynamics timing "
            f"replays (it has {sorted(last.signals)})."
        )
    kind = PLANTS[cfg.plant.kind]
    p = np.ascontiguousarray(kind.parameters(cfg.plant), dtype=np.float64)
    work = np.zeros(max(int(kind.work_size(cfg.plant)), 1))
    Q, QD, TAU = (np.ascontiguousarray(last.signals[k], dtype=np.float64) for k in ("q", "q_dot", "u"))
    qdd = np.zeros(Q.shape[1])
    steps = round(cfg.simulation.T / cfg.simulation.dt)
    from ailc_cli.jit import stage_block

    timed = {}
    for name, fd in (("dynamics", kind.forward_dynamics), ("harness", stage_block(_no_dynamics))):
        sweep = _dynamics_sweep(fd)
        q = np.zeros(Q.shape[1])
        sweep(Q, QD, TAU, p, work, q, qdd, 4)  # compile
        timed[name] = []
        for _ in range(job["repeats"]):
            start = time.perf_counter()
            sweep(Q, QD, TAU, p, work, q, qdd, 4 * steps)
            timed[name].append(time.perf_counter() - start)
    return {
        "walls": walls,
        "steps": steps,
        "dynamics": timed["dynamics"],
        "harness": timed["harness"],
        "kind": cfg.plant.kind,
        "n": int(Q.shape[1]),
        "T": cfg.simulation.T,
        "dt": cfg.simulation.dt,
    }


def worker_main(job: dict) -> None:
    """Entry of ``--worker``: run one job, print its result (or its error) as one JSON line."""
    try:
        result = {"cases": _worker_cases, "puma": _worker_puma}[job["kind"]](job)
    except BenchError as exc:
        result = {"error": str(exc)}
    print(RESULT + json.dumps(result), flush=True)


# --------------------------------------------------------------------------------------------------
# Driver side.
# --------------------------------------------------------------------------------------------------


@dataclass
class Tree:
    """One tree under test: its label, its source root and the numba cache it compiles into."""

    label: str
    path: Path
    cache: Path
    runs: dict[str, list[float]] = field(default_factory=dict)  # case -> each run's fastest iteration
    full: list[float] = field(default_factory=list)  # wall clock of each ``ailc run``
    cpus: dict[str, list[float]] = field(default_factory=dict)  # case -> each run's least CPU time per iteration
    steps: dict[str, int] = field(default_factory=dict)  # case -> RK4 steps per iteration (T / dt)

    def env(self) -> dict[str, str]:
        env = dict(os.environ)
        env["PYTHONPATH"] = os.pathsep.join([str(self.path)] + ([env["PYTHONPATH"]] if env.get("PYTHONPATH") else []))
        env["NUMBA_CACHE_DIR"] = str(self.cache)
        env.setdefault("OMP_NUM_THREADS", "1")
        return env


def _git(*args: str, cwd: Path = ROOT) -> str:
    res = subprocess.run(["git", *args], cwd=cwd, capture_output=True, text=True)
    if res.returncode:
        raise BenchError(f"git {' '.join(args)} failed in {cwd}: {res.stderr.strip()}")
    return res.stdout.strip()


def describe(path: Path) -> str:
    """Short commit of ``path``'s checkout, with ``+dirty`` if tracked files differ from it."""
    try:
        head = _git("rev-parse", "--short", "HEAD", cwd=path)
        dirty = _git("status", "--porcelain", "--untracked-files=no", cwd=path)
    except BenchError:
        return "not a git checkout"
    return head + ("+dirty" if dirty else "")


def run_worker(tree: Tree, job: dict, timeout: float = 900.0) -> dict:
    """Run ``job`` in a fresh ``python bench_compare.py --worker`` for ``tree``; its result dict."""
    job = dict(job, tree=str(tree.path))
    cmd = [sys.executable, str(Path(__file__).resolve()), "--worker", json.dumps(job)]
    try:
        res = subprocess.run(cmd, cwd=tree.path, env=tree.env(), capture_output=True, text=True, timeout=timeout)
    except subprocess.TimeoutExpired:
        raise BenchError(
            f"a {job['kind']} job for {tree.label} took over {timeout:.0f} s; the machine is "
            "overloaded or the loop hangs."
        ) from None
    lines = [ln for ln in res.stdout.splitlines() if ln.startswith(RESULT)]
    if res.returncode or not lines:
        tail = "\n".join(res.stderr.strip().splitlines()[-15:])
        raise BenchError(
            f"the {job['kind']} job for {tree.label} ({tree.path}) failed with exit code {res.returncode}:\n{tail}"
        )
    out = json.loads(lines[-1][len(RESULT) :])
    if "error" in out:
        raise BenchError(out["error"])
    return out


def full_run(tree: Tree, tmp: Path, overrides: list[str] = ()) -> float:
    """Wall clock of ``ailc run configs/paper.yaml -o TMP --overwrite`` in a fresh process of ``tree``."""
    code = (
        "import sys, pathlib, ailc_cli\n"
        f"if not pathlib.Path(ailc_cli.__file__).resolve().is_relative_to({str(tree.path.resolve())!r}):\n"
        "    sys.exit('ailc_cli imported from ' + ailc_cli.__file__ + ', not from the tree under test')\n"
        "from ailc_cli.cli import app\n"
        "sys.argv[0] = 'ailc'\n"
        "app()\n"
    )
    sets = [a for o in overrides for a in ("--set", o)]
    cmd = [sys.executable, "-c", code, "run", PAPER, "-o", str(tmp / f"{tree.label}.h5"), "--overwrite", *sets]
    start = time.perf_counter()
    res = subprocess.run(cmd, cwd=tree.path, env=tree.env(), capture_output=True, text=True)
    elapsed = time.perf_counter() - start
    if res.returncode:
        tail = "\n".join((res.stderr.strip() or res.stdout.strip()).splitlines()[-15:])
        raise BenchError(f"'ailc run {PAPER}' in {tree.label} ({tree.path}) exited {res.returncode}:\n{tail}")
    return elapsed


def warm_up(tree: Tree, tmp: Path) -> None:
    """Compile ``tree``'s loop into its cache and go once through ``ailc run``: nothing timed."""
    run_worker(tree, {"kind": "cases", "cases": list(CASES), "iterations": 0})
    full_run(tree, tmp, WARM)


def _progress(msg: str) -> None:
    print(f"  [{time.strftime('%H:%M:%S')}] {msg}", file=sys.stderr, flush=True)


def compare(ref: Tree, work: Tree, repeats: int, iterations: int, full_repeats: int, tmp: Path) -> None:
    """Alternate ref and work runs of every case, then of the full ``ailc run``; fills the trees' records."""
    for r in range(repeats):
        for tree in (ref, work) if r % 2 == 0 else (work, ref):  # alternate who goes first, too
            out = run_worker(tree, {"kind": "cases", "cases": list(CASES), "iterations": iterations})
            for name, got in out.items():
                tree.runs.setdefault(name, []).append(min(got["walls"]))
                tree.cpus.setdefault(name, []).append(min(got["cpus"]))
                tree.steps[name] = got["steps"]
        _progress(
            f"run {r + 1}/{repeats}: "
            + ", ".join(f"{n} {ref.runs[n][-1]:.3f}/{work.runs[n][-1]:.3f} s" for n in CASES)
            + " (ref/work)"
        )
    for r in range(full_repeats):
        for tree in (ref, work) if r % 2 == 0 else (work, ref):
            tree.full.append(full_run(tree, tmp))
        _progress(f"ailc run {r + 1}/{full_repeats}: {ref.full[-1]:.2f}/{work.full[-1]:.2f} s (ref/work)")


def report(ref: Tree, work: Tree) -> bool:
    """Print the comparison table; True if every limit holds."""
    ok = True
    print(f"\n{'':30s} {'ref':>10s} {'work':>10s} {'work/ref':>9s} {'limit':>6s}  verdict")
    for name, (_, limit) in CASES.items():
        a, b = min(ref.runs[name]), min(work.runs[name])
        ratio = b / a
        ok &= ratio <= limit
        label = {"paper": "paper case, s per iteration", "grid": "grid rules, s per iteration"}[name]
        print(f"{label:30s} {a:10.4f} {b:10.4f} {ratio:8.3f}x {limit:5.2f}x  {'PASS' if ratio <= limit else 'FAIL'}")
        print(f"{'  us per RK4 step':30s} {a / ref.steps[name] * 1e6:10.3f} {b / work.steps[name] * 1e6:10.3f}")
        a, b = min(ref.cpus[name]), min(work.cpus[name])
        print(f"{'  CPU s per iteration (check)':30s} {a:10.4f} {b:10.4f} {b / a:8.3f}x")
    a, b = min(ref.full), min(work.full)
    print(f"{'ailc run paper.yaml (10 it), s':30s} {a:10.2f} {b:10.2f} {b / a:8.3f}x {'-':>6s}  (fresh process)")
    print("\nevery run (fastest iteration of each, s):")
    for name in CASES:
        for tree in (ref, work):
            print(f"  {name:6s} {tree.label:4s}: " + " ".join(f"{x:.4f}" for x in tree.runs[name]))
    for tree in (ref, work):
        print(f"  ailc run {tree.label:4s}: " + " ".join(f"{x:.2f}" for x in tree.full))
    return ok


def puma(work: Tree, config: Path, paper_per_step: float, iterations: int, repeats: int) -> None:
    """Print the Puma 560 iteration's cost per step against the paper arm's and its dynamics share."""
    out = run_worker(work, {"kind": "puma", "config": str(config), "iterations": iterations, "repeats": repeats})
    wall, steps = min(out["walls"]), out["steps"]
    raw, harness = min(out["dynamics"]), min(out["harness"])
    dyn = max(raw - harness, 0.0)
    per_step = wall / steps
    print(
        f"\nPuma 560 ({config.name}: plant {out['kind']}, n = {out['n']}, T = {out['T']:g} s, "
        f"dt = {out['dt']:g} s, {steps} RK4 steps), working tree only:"
    )
    print(
        f"  one iteration: {wall:.3f} s (best of {len(out['walls'])}), {per_step * 1e6:.3f} us per step "
        f"= {per_step / paper_per_step:.2f}x the paper arm's {paper_per_step * 1e6:.3f} us"
    )
    print(
        f"  forward_dynamics alone, 4 x {steps} dependent calls on the iteration's recorded (q, q_dot, u): "
        f"{dyn:.3f} s = {dyn / wall:.0%} of the iteration ({dyn / steps * 1e6:.3f} us per step; "
        f"{raw:.3f} s minus {harness:.3f} s of harness)"
    )


def load_average() -> str:
    try:
        return " ".join(f"{x:.2f}" for x in os.getloadavg())
    except OSError:
        return "unknown"


def overloaded() -> bool:
    """True if more processes were runnable, over the last 5 minutes, than there are cores."""
    try:
        return os.getloadavg()[1] > (os.cpu_count() or 1)
    except OSError:
        return False


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--ref", default=DEFAULT_REF, help=f"git ref to compare against (default {DEFAULT_REF})")
    ap.add_argument("--work", type=Path, default=ROOT, help="the tree under test (default: this checkout)")
    ap.add_argument("--quick", action="store_true", help="3 runs instead of 5, one full run: rougher numbers")
    ap.add_argument("--repeats", type=int, help="alternated runs of each tree (default 5, --quick 3)")
    ap.add_argument(
        "--puma-config", type=Path, help=f"the Puma 560 experiment config (default: {PUMA} of the working tree)"
    )
    ap.add_argument("--no-puma", action="store_true", help="skip the Puma 560 part")
    ap.add_argument("--worker", help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.worker is not None:
        worker_main(json.loads(args.worker))
        return 0

    repeats = args.repeats if args.repeats is not None else (3 if args.quick else 5)
    if repeats < 1:
        raise BenchError(f"--repeats {repeats}: a tree needs at least one run. Fix: pass --repeats 5 (or more).")
    full_repeats = 1 if args.quick else 3
    iterations = 2 if args.quick else 3
    work_path = args.work.resolve()
    puma_config = None
    if not args.no_puma:
        puma_config = (args.puma_config or work_path / PUMA).resolve()
        if not puma_config.is_file():
            raise BenchError(
                f"the Puma 560 config {puma_config} does not exist. The Puma part needs the working "
                f"tree's {PUMA} and its plant kind serial_dh (branch 'plants'). Fix: merge them, "
                "pass --puma-config PATH, or skip the part with --no-puma."
            )
    if not (work_path / "ailc_cli" / "__init__.py").is_file():
        raise BenchError(f"--work {work_path} has no ailc_cli package. Fix: point --work at a checkout of ailc.")
    found = subprocess.run(
        ["git", "rev-parse", "--verify", "--quiet", f"{args.ref}^{{commit}}"], cwd=ROOT, capture_output=True, text=True
    )
    sha = found.stdout.strip()
    if found.returncode or not sha:
        raise BenchError(f"--ref {args.ref!r} is not a commit of {ROOT}. Fix: pass a commit, branch or tag.")

    busy = overloaded()
    tmp = Path(tempfile.mkdtemp(prefix="ailc-bench-compare-"))
    ref_dir = tmp / "ref"
    try:
        _git("worktree", "add", "--detach", str(ref_dir), sha)
        ref = Tree("ref", ref_dir, tmp / "numba-ref")
        work = Tree("work", work_path, tmp / "numba-work")
        print(
            f"python {sys.version.split()[0]} ({sys.executable}), {os.cpu_count()} cores, load average {load_average()}"
        )
        print(f"ref : {args.ref} = {sha[:10]} (checked out in {ref_dir})")
        print(f"work: {work_path} ({describe(work_path)})")
        print(
            f"{repeats} alternated runs per tree, {iterations} timed iterations per run; "
            f"'ailc run' best of {full_repeats}",
            flush=True,
        )
        start = time.perf_counter()
        with ThreadPoolExecutor(2) as pool:  # both trees compile at once (untimed): one core each
            for done in [pool.submit(warm_up, tree, tmp) for tree in (ref, work)]:
                done.result()
        _progress(f"warm-up of both trees (each compiles its loop): {time.perf_counter() - start:.1f} s")
        compare(ref, work, repeats, iterations, full_repeats, tmp)
        ok = report(ref, work)
        if puma_config is not None:
            puma(
                work,
                puma_config,
                min(work.runs["paper"]) / work.steps["paper"],
                iterations=2 if args.quick else 3,
                repeats=3,
            )
        print(f"\nload average at the end: {load_average()}")
        if busy or overloaded():
            print(
                f"WARNING: the machine was busier than its {os.cpu_count()} cores during the run: every process "
                "got a fraction of a core, so the wall-clock times are inflated and their ratios noisy. The "
                "'CPU s per iteration' rows (the worker's CPU time, blind to waiting for a core) are often, "
                "not always, steadier; rerun on a quieter machine before trusting a FAIL (or a PASS)."
            )
        print(
            "verdict: "
            + ("PASS" if ok else "FAIL")
            + " (limits: paper 1.05x, grid 1.10x the ref"
            + (f"; only {repeats} runs per tree, the issue asks for at least 5)" if repeats < 5 else ")")
        )
        return 0 if ok else 1
    finally:
        subprocess.run(["git", "worktree", "remove", "--force", str(ref_dir)], cwd=ROOT, capture_output=True)
        shutil.rmtree(tmp, ignore_errors=True)


if __name__ == "__main__":
    try:
        sys.exit(main())
    except BenchError as exc:
        print(f"bench_compare: {exc}", file=sys.stderr)
        sys.exit(2)
    except KeyboardInterrupt:
        sys.exit(130)
