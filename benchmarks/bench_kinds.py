"""Cost per RK4 step of every controller kind against the paper's controller, on the same arm, in one run.

Run from the repository root::

    .venv/bin/python benchmarks/bench_kinds.py            # T = 2 s per trial, best of 7 trials per kind
    .venv/bin/python benchmarks/bench_kinds.py --quick    # T = 0.5 s, best of 3

Issue "Baselines, scenarios and comparisons" asks that ``pd``, ``pd_ilc`` and
``computed_torque`` cost less per step than ``ailc_ffnn`` on the same arm.
Every registered shipped kind runs on the paper's arm (``configs/paper.yaml``
with its controller block replaced by the kind's defaults, gravity on so that
computed torque's model does some work). The kinds alternate trial by trial
(``ailc_ffnn, pd, ..., ailc_ffnn, pd, ...``) in this one process after each
has compiled, so that a noisy machine slows all of them alike; each kind's
number is its fastest trial (``wall_time``, the seconds in the compiled loop)
divided by the steps. The ratio column is that against ``ailc_ffnn``.
"""

from __future__ import annotations

import argparse
import copy
import os
from pathlib import Path

import yaml

ROOT = Path(__file__).resolve().parents[1]
PAPER = ROOT / "configs" / "paper.yaml"
#: A kind's own defaults on the paper's arm; ailc_ffnn keeps the paper's block.
KINDS = ("ailc_ffnn", "pd", "pd_ilc", "p_ilc", "computed_torque")


def config(kind: str, T: float):
    """The paper's config with ``kind``'s default gains (B1-B3), then gravity on.

    The defaults hold only on the paper's arm, which has no gravity; so they are
    resolved there first and then given explicitly to the arm with gravity.
    """
    from ailc_cli.config.loader import load_config

    raw = yaml.safe_load(PAPER.read_text())
    raw = copy.deepcopy(raw)
    raw["simulation"].update(T=T, t_settle=T / 2, iterations=1)
    if kind != "ailc_ffnn":
        raw["controller"] = {"kind": kind}
        raw["controller"] = load_config(None, data=raw).controller.model_dump(mode="json")
    raw["plant"]["gravity"] = 9.81
    return load_config(None, data=raw)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="T = 0.5 s, best of 3")
    args = parser.parse_args()
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    from ailc_cli.controllers import CONTROLLERS
    from ailc_cli.iterations import iterate

    T, repeats = (0.5, 3) if args.quick else (2.0, 7)
    kinds = [k for k in KINDS if k in CONTROLLERS]
    cfgs = {k: config(k, T) for k in kinds}
    for k in kinds:  # compile (or load the cache) untimed
        list(iterate(cfgs[k]))
    best = {k: float("inf") for k in kinds}
    for _ in range(repeats):
        for k in kinds:
            for r in iterate(cfgs[k]):
                best[k] = min(best[k], r.wall_time)
    steps = round(T / cfgs[kinds[0]].simulation.dt)
    ref = best["ailc_ffnn"] / steps
    load = os.getloadavg()
    print(
        f"paper arm with gravity, T = {T:g} s, {steps} RK4 steps per trial, best of {repeats} alternated trials; "
        f"load average {load[0]:.2f} on {os.cpu_count()} cores"
    )
    print(f"{'kind':<18}{'us per step':>12}{'vs ailc_ffnn':>14}")
    for k in kinds:
        us = best[k] / steps * 1e6
        print(f"{k:<18}{us:>12.3f}{best[k] / steps / ref:>13.2f}x")
    missing = [k for k in KINDS if k not in CONTROLLERS]
    if missing:
        print(f"(not registered in this tree: {', '.join(missing)})")


if __name__ == "__main__":
    main()
