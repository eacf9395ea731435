"""Every signal and metric of a few runs, bit for bit, in the working tree against a git ref (default b8f611f).

Run from the repository root::

    .venv/bin/python scripts/bit_identical.py                       # every case, against b8f611f
    .venv/bin/python scripts/bit_identical.py --case tanh --case pd  # a few cases
    .venv/bin/python scripts/bit_identical.py --ref-tree /path/to/checkout   # an existing checkout as the ref

Why: a change that only moves code (a contract, a module split) must leave
the numbers exactly as they were. Each case runs in a fresh process per tree,
with ``PYTHONPATH=<tree>`` (the working tree, and the ref checked out with
``git worktree add --detach`` unless ``--ref-tree`` names a checkout), through
the API both have (``load_config``, ``simulate_experiment``). The process
saves every iteration's status, signals, metrics and carried profiles; the
two sets are compared with ``np.array_equal`` (NaN equal to NaN) after
checking that both have the same names and shapes. It prints one row per
case and exits 1 on any difference (2 when a case cannot run).

The ref's results are kept under ``$XDG_CACHE_HOME/ailc/bit-identical/<commit>``
(``--fresh`` recomputes them): a ref does not change, so re-running the cheap
cases while working costs only the working tree's runs.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
PAPER = "configs/paper.yaml"
SHORT = ["simulation.T=2.0", "simulation.t_settle=1.0", "simulation.iterations=3"]

#: name -> (config file under ROOT, overrides, what it covers)
CASES: dict[str, tuple[str, list[str], str]] = {
    "paper": (PAPER, [], "the paper case, 10 iterations of 15 s"),
    "tanh": (PAPER, [*SHORT, "controller.robust.switching=tanh", "controller.robust.width=0.01"], "tanh switching"),
    "grid": (
        PAPER,
        ["simulation.T=0.5", "simulation.t_settle=0.25", "simulation.iterations=2", "controller.fnn.rules=grid"],
        "grid rules (the fused RK4 path)",
    ),
    "gamma1": ("configs/paper-gamma1.yaml", SHORT, "gamma1 = gamma2 = 1 (the algebraic iteration law)"),
    "per_joint": (
        PAPER,
        [
            *SHORT,
            "controller.normalization.per_joint=true",
            "controller.robust.per_joint=true",
            "controller.robust.theta0=[[0.1, 0.2], [0.1, 0.05]]",
            "plant.gravity=9.81",
            "plant.friction.viscous=[0.5, 0.2]",
            "plant.friction.coulomb=[0.3, 0.1]",
            "plant.disturbance.kind=sinusoid",
            "plant.disturbance.amplitude=[1.0, 0.5]",
            "plant.disturbance.frequency=[2.0, 3.0]",
        ],
        "per-joint m and theta, gravity, friction, a disturbance",
    ),
    "pd": ("configs/pd.yaml", SHORT, "B1 PD, dirty derivative"),
    "pd_measured": ("configs/pd.yaml", [*SHORT, "controller.velocity=measured"], "B1 PD, measured velocity (oracle)"),
    "pd_ilc": ("configs/pd_ilc.yaml", SHORT, "B2 PD-type ILC with a Q filter"),
    "p_ilc": ("configs/pd_ilc.yaml", [*SHORT, "controller.kind=p_ilc", "controller.Ld=0"], "B2 P-type ILC"),
    "computed_torque": (
        PAPER,
        [*SHORT, "controller={kind: computed_torque, model_error: 0.1}", "plant.friction.viscous=0.4"],
        "B3 computed torque with a model error",
    ),
    "puma": (
        "configs/puma560.yaml",
        ["simulation.T=0.5", "simulation.t_settle=0.25", "simulation.iterations=2"],
        "the shipped Puma 560 (serial_dh, standard DH)",
    ),
    "puma_payload": (
        "configs/puma560.yaml",
        ["simulation.T=0.5", "simulation.t_settle=0.25", "simulation.iterations=2", "plant.payload.mass=2.0"],
        "the Puma 560 with a payload at the last frame's origin (serial_dh.with_payload, no tool)",
    ),
    "noisy_pd_ilc": (
        "configs/pd_ilc.yaml",
        [
            *SHORT,
            "measurement.noise.sigma=1e-4",
            "measurement.noise.dt=0.002",
            "measurement.quantization.counts_per_rev=65536",
        ],
        "B2 with measurement noise and quantization (B4)",
    ),
}

#: Runs one case in the tree on PYTHONPATH (argv: tree, config, overrides as JSON, output .npz).
WORKER = """
import json, sys
import numpy as np
import ailc_cli
tree, config, sets, out = sys.argv[1], sys.argv[2], json.loads(sys.argv[3]), sys.argv[4]
if not ailc_cli.__file__.startswith(tree):
    sys.exit(f"ailc_cli was imported from {ailc_cli.__file__}, not from the tree {tree}")
from ailc_cli import load_config, simulate_experiment
res = simulate_experiment(load_config(config, sets))
arrays = {}
for it in res.iterations:
    j = f"it{it.j}"
    arrays[f"{j}/status"] = np.array(it.status)
    arrays[f"{j}/diverged_at"] = np.array(np.nan if it.diverged_at is None else it.diverged_at)
    for group in ("signals", "metrics", "carry_T", "carry_profile"):
        for name, value in (getattr(it, group) or {}).items():
            arrays[f"{j}/{group}/{name}"] = np.asarray(value)
np.savez(out, **arrays)
"""


def run_case(tree: Path, case: str, out: Path) -> float:
    """Run ``case`` in ``tree`` in a fresh process; its arrays go to ``out``; returns the wall time."""
    config, sets, _ = CASES[case]
    env = {**os.environ, "PYTHONPATH": str(tree), "PYTHONHASHSEED": "0"}
    start = time.perf_counter()
    cmd = [sys.executable, "-c", WORKER, str(tree), str(ROOT / config), json.dumps(sets), str(out)]
    res = subprocess.run(cmd, cwd=tree, env=env, capture_output=True, text=True)
    if res.returncode:
        raise RuntimeError(f"case {case} failed in {tree}:\n{res.stderr[-3000:]}")
    return time.perf_counter() - start


def compare(a: Path, b: Path) -> tuple[int, list[str]]:
    """``(arrays compared, differences)`` of two saved runs."""
    with np.load(a) as fa, np.load(b) as fb:
        diffs = [f"only in the working tree: {k}" for k in sorted(set(fa) - set(fb))]
        diffs += [f"only in the ref: {k}" for k in sorted(set(fb) - set(fa))]
        common = sorted(set(fa) & set(fb))
        for k in common:
            x, y = fa[k], fb[k]
            if x.shape != y.shape or x.dtype != y.dtype:
                diffs.append(f"{k}: {x.dtype}{x.shape} against {y.dtype}{y.shape}")
            elif not np.array_equal(x, y, equal_nan=x.dtype.kind in "fc"):
                worst = float(np.nanmax(np.abs(x - y))) if x.dtype.kind in "fc" else float("nan")
                diffs.append(f"{k}: differs (max |diff| {worst:.3g})")
    return len(common), diffs


def _commit(tree: Path) -> str | None:
    """The commit ``tree`` is checked out at, if it is clean (its results can then be kept)."""
    head = subprocess.run(["git", "-C", str(tree), "rev-parse", "HEAD"], capture_output=True, text=True)
    dirty = subprocess.run(["git", "-C", str(tree), "status", "--porcelain"], capture_output=True, text=True)
    if head.returncode or dirty.returncode or dirty.stdout.strip():
        return None
    return head.stdout.strip()


def _kept(commit: str | None, case: str) -> Path | None:
    if commit is None:
        return None
    base = Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache") / "ailc" / "bit-identical" / commit
    config, sets, _ = CASES[case]
    spec = hashlib.sha256(json.dumps([(ROOT / config).read_text(), sets]).encode()).hexdigest()[:12]
    return base / f"{case}-{spec}.npz"


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--case", action="append", choices=sorted(CASES), help="a case (repeatable; default all)")
    parser.add_argument("--ref", default="b8f611f", help="git ref to compare with (default b8f611f)")
    parser.add_argument("--ref-tree", type=Path, help="an existing checkout of the ref (instead of a worktree)")
    parser.add_argument("--tree", type=Path, default=ROOT, help="the tree under test (default this one)")
    parser.add_argument("--fresh", action="store_true", help="recompute the ref's kept results")
    args = parser.parse_args()
    cases = args.case or list(CASES)
    tree = args.tree.resolve()
    with tempfile.TemporaryDirectory(prefix="ailc-bit-identical-") as tmp:
        tmp_path = Path(tmp)
        ref_tree = args.ref_tree.resolve() if args.ref_tree else tmp_path / "ref"
        if args.ref_tree is None:
            res = subprocess.run(
                ["git", "-C", str(ROOT), "worktree", "add", "--detach", str(ref_tree), args.ref],
                capture_output=True,
                text=True,
            )
            if res.returncode:
                print(f"Cannot check out '{args.ref}': {res.stderr.strip()} Fix: give a commit, branch or tag.")
                return 2
        try:
            commit = _commit(ref_tree)
            print(f"working tree {tree}\nref          {ref_tree} ({commit or 'not clean: nothing kept'})\n")
            print(f"{'case':<17}{'arrays':>8}{'differ':>8}{'work s':>9}{'ref s':>9}  result")
            failed = False
            for case in cases:
                mine, theirs = tmp_path / f"{case}-work.npz", tmp_path / f"{case}-ref.npz"
                try:
                    t_work = run_case(tree, case, mine)
                    kept = _kept(commit, case)
                    if kept is not None and kept.exists() and not args.fresh:
                        theirs, t_ref = kept, None
                    else:
                        t_ref = run_case(ref_tree, case, theirs)
                        if kept is not None:
                            kept.parent.mkdir(parents=True, exist_ok=True)
                            kept.write_bytes(theirs.read_bytes())
                except RuntimeError as exc:
                    print(exc)
                    return 2
                n, diffs = compare(mine, theirs)
                failed |= bool(diffs)
                verdict = "identical" if not diffs else "DIFFERENT"
                ref_s = "kept" if t_ref is None else f"{t_ref:.1f}"
                print(f"{case:<17}{n:>8}{len(diffs):>8}{t_work:>9.1f}{ref_s:>9}  {verdict}: {CASES[case][2]}")
                for d in diffs[:10]:
                    print(f"    {d}")
        finally:
            if args.ref_tree is None:
                subprocess.run(["git", "-C", str(ROOT), "worktree", "remove", "--force", str(ref_tree)])
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
