"""Arm dynamics speed: serial_dh against Pinocchio and robotics-toolbox-python, in one run.

Run from the repository root (needs the ``bench`` extra: ``pip install -e '.[bench]'``)::

    .venv/bin/python benchmarks/bench_dynamics.py            # a few minutes, mostly compiling
    .venv/bin/python benchmarks/bench_dynamics.py --quick    # fewer repeats

Prints, each measured in this same run (best of several repeats, so the
numbers are ratios on this machine, not absolute targets):

1. the Puma 560's forward dynamics (``configs/robots/puma560.yaml``):
   ``serial_dh.forward_dynamics`` called from Python (the numba dispatcher,
   as a test or notebook calls it) and inside a compiled loop (as the
   engine calls it at every RK4 stage, inlined), against Pinocchio's
   ``pin.aba`` called from Python on the same robot (built here from the DH
   table, motor inertia as ``model.armature``; the two are checked to agree
   first). The issue's target: serial_dh from Python at most 1.5x ``pin.aba``.
   Also the alternative that was measured for serial_dh, an articulated-body
   pass with the same flags (``benchmarks/aba_variant.py``);
2. the same for the paper's two-link arm: the closed form
   (``two_link_planar``) against ``serial_dh`` in the compiled loop;
3. the numpy verbs (:mod:`ailc_cli.plants.robot`) against the toolbox's
   ``DHRobot`` methods of the same name on the Puma 560, one state each.
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

os.environ.setdefault("OMP_NUM_THREADS", "1")

import numpy as np
import yaml
from numba import njit

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from ailc_cli.plants import PLANTS, build, serial_dh, serial_dh_dynamics, two_link, two_link_dynamics  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parent))
import aba_variant  # noqa: E402


def best_time(fn, calls: int, repeats: int) -> float:
    """Best over ``repeats`` of the mean wall time of ``calls`` calls of ``fn()``, seconds."""
    best = np.inf
    for _ in range(repeats):
        t0 = time.perf_counter()
        for _ in range(calls):
            fn()
        best = min(best, (time.perf_counter() - t0) / calls)
    return best


def compiled_loop(fwd):
    """A compiled loop calling ``fwd`` (a stage_block, inlined here as in the engine) ``reps`` times.

    Each call's result feeds the next call's position, so that nothing can be hoisted out of the loop.
    """

    @njit(error_model="numpy", _nrt=False)
    def loop(q, qd, tau, p, work, qdd, reps):
        for _ in range(reps):
            fwd(q, qd, tau, p, work, qdd)
            q[0] += 1e-300 * qdd[0]

    return loop


def time_compiled(loop, q, qd, tau, p, work, qdd, reps: int, repeats: int) -> float:
    """Per-call seconds of ``loop`` (best of ``repeats``)."""
    loop(q.copy(), qd, tau, p, work, qdd, 10)
    best = np.inf
    for _ in range(repeats):
        qq = q.copy()
        t0 = time.perf_counter()
        loop(qq, qd, tau, p, work, qdd, reps)
        best = min(best, (time.perf_counter() - t0) / reps)
    return best


def pinocchio_model(cfg: serial_dh.SerialDH):
    """A Pinocchio model of a serial_dh table: joint j turns about z_{j-1}, its body is DH frame j."""
    import pinocchio as pin

    model = pin.Model()
    parent, placement = 0, pin.SE3.Identity()
    armature = []
    for j, lk in enumerate(cfg.links):
        jid = model.addJoint(parent, pin.JointModelRZ(), placement, f"joint{j + 1}")
        # joint frame -> DH frame j: Rz(offset) Tz(d) Tx(a) Rx(alpha)
        ct, st, ca, sa = np.cos(lk.offset), np.sin(lk.offset), np.cos(lk.alpha), np.sin(lk.alpha)
        rz = np.array([[ct, -st, 0.0], [st, ct, 0.0], [0.0, 0.0, 1.0]])
        rx = np.array([[1.0, 0.0, 0.0], [0.0, ca, -sa], [0.0, sa, ca]])
        rot = rz @ rx
        trans = rz @ np.array([lk.a, 0.0, lk.d])
        com = rot @ np.asarray(lk.r) + trans
        inertia = rot @ lk.inertia @ rot.T
        model.appendBodyToJoint(jid, pin.Inertia(lk.m, com, inertia), pin.SE3.Identity())
        parent, placement = jid, pin.SE3(rot, trans)
        armature.append(lk.G**2 * lk.Jm)
    model.armature = np.array(armature)
    model.gravity.linear = np.asarray(cfg.gravity, dtype=float)
    return model


def toolbox_robot(cfg: serial_dh.SerialDH):
    """robotics-toolbox-python's DHRobot of a serial_dh table, motor friction off."""
    import roboticstoolbox as rtb

    links = [
        rtb.RevoluteDH(
            a=lk.a,
            alpha=lk.alpha,
            d=lk.d,
            offset=lk.offset,
            m=lk.m,
            r=lk.r,
            I=lk.I,
            Jm=lk.Jm,
            G=lk.G,
            B=0.0,
            Tc=[0.0, 0.0],
        )
        for lk in cfg.links
    ]
    robot = rtb.DHRobot(links, name="puma560")
    robot.gravity = cfg.gravity
    return robot


def main() -> None:
    """Measure and print (module docstring)."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="fewer calls and repeats")
    args = ap.parse_args()
    repeats = 3 if args.quick else 7
    calls = 20_000 if args.quick else 100_000

    import pinocchio as pin

    data = yaml.safe_load((ROOT / "configs" / "robots" / "puma560.yaml").read_text())["plant"]
    cfg = serial_dh.SerialDH.model_validate(data)
    kind = PLANTS["serial_dh"]
    p = kind.parameters(cfg)
    work = np.zeros(kind.work_size(cfg))
    rng = np.random.default_rng(0)
    q, qd, tau = rng.uniform(-1, 1, 6), rng.uniform(-1, 1, 6), rng.uniform(-10, 10, 6)
    qdd = np.zeros(6)

    model = pinocchio_model(cfg)
    pdata = model.createData()
    ref = pin.aba(model, pdata, q, qd, tau)
    kind.forward_dynamics(q, qd, tau, p, work, qdd)
    agree = np.max(np.abs(ref - qdd)) / np.max(np.abs(ref))
    print(f"Puma 560: serial_dh and pin.aba agree to {agree:.1e} (relative, max norm)")
    if agree > 1e-9:
        raise SystemExit("the Pinocchio model is not the same robot; refusing to compare speeds")

    work_aba, qdd_aba = np.zeros(aba_variant.work_size(6)), np.zeros(6)
    aba_variant.forward_dynamics(q, qd, tau, p, work_aba, qdd_aba)
    agree_aba = np.max(np.abs(qdd_aba - qdd)) / np.max(np.abs(qdd))
    print(f"Puma 560: serial_dh and the articulated-body variant agree to {agree_aba:.1e}")
    if agree_aba > 1e-9:
        raise SystemExit("the articulated-body variant disagrees; refusing to compare speeds")

    fwd = kind.forward_dynamics
    # interleave the candidates so that a change of load on a shared machine hits all of them
    t_py = t_loop = t_pin = t_aba = t_aba_py = np.inf
    loop, loop_aba = compiled_loop(fwd), compiled_loop(aba_variant.forward_dynamics)
    for _ in range(repeats):
        t_py = min(t_py, best_time(lambda: fwd(q, qd, tau, p, work, qdd), calls, 1))
        t_pin = min(t_pin, best_time(lambda: pin.aba(model, pdata, q, qd, tau), calls, 1))
        t_aba_py = min(
            t_aba_py, best_time(lambda: aba_variant.forward_dynamics(q, qd, tau, p, work_aba, qdd_aba), calls, 1)
        )
        t_loop = min(t_loop, time_compiled(loop, q, qd, tau, p, work, qdd, 10 * calls, 1))
        t_aba = min(t_aba, time_compiled(loop_aba, q, qd, tau, p, work_aba, qdd_aba, 10 * calls, 1))
    print("\n1. Puma 560 forward dynamics, per call")
    print(f"   serial_dh from Python                 {t_py * 1e6:8.3f} us")
    print(f"   pin.aba from Python                   {t_pin * 1e6:8.3f} us")
    print(f"   ratio serial_dh (Python) / pin.aba    {t_py / t_pin:8.2f}   (the issue's target: <= 1.5)")
    print(f"   serial_dh in a compiled loop          {t_loop * 1e6:8.3f} us   (as the engine calls it)")
    print(f"   articulated-body variant, loop        {t_aba * 1e6:8.3f} us   ratio to serial_dh {t_aba / t_loop:5.2f}")
    print(f"   articulated-body variant, Python      {t_aba_py * 1e6:8.3f} us")

    two = PLANTS["two_link_planar"].config()
    p2 = two_link.parameters(two)
    dh2 = serial_dh.SerialDH()  # the paper's arm as a DH table
    pd2, wd2 = serial_dh.parameters(dh2), np.zeros(serial_dh.work_size(dh2))
    q2, qd2, tau2, out2 = q[:2].copy(), qd[:2].copy(), tau[:2].copy(), np.zeros(2)
    t_closed = time_compiled(
        compiled_loop(two_link_dynamics.forward_dynamics), q2, qd2, tau2, p2, np.zeros(0), out2, 10 * calls, repeats
    )
    t_dh2 = time_compiled(
        compiled_loop(serial_dh_dynamics.forward_dynamics), q2, qd2, tau2, pd2, wd2, out2, 10 * calls, repeats
    )
    print("\n2. paper's two-link arm, forward dynamics in a compiled loop, per call")
    print(f"   two_link_planar (closed form) {t_closed * 1e9:8.1f} ns")
    print(f"   serial_dh                     {t_dh2 * 1e9:8.1f} ns   ratio {t_dh2 / t_closed:5.2f}")

    robot = build(cfg)
    tb = toolbox_robot(cfg)
    qdd_in = rng.uniform(-1, 1, 6)
    verbs = {
        "rne": (lambda: robot.rne(q, qd, qdd_in), lambda: tb.rne(q, qd, qdd_in)),
        "inertia": (lambda: robot.inertia(q), lambda: tb.inertia(q)),
        "gravload": (lambda: robot.gravload(q), lambda: tb.gravload(q)),
        "coriolis": (lambda: robot.coriolis(q, qd), lambda: tb.coriolis(q, qd)),
        "accel": (lambda: robot.accel(q, qd, tau), lambda: tb.accel(q, qd, tau)),
    }
    print("\n3. numpy verbs on the Puma 560, one state, per call (ailc vs robotics-toolbox-python)")
    for name, (ours, theirs) in verbs.items():
        ours(), theirs()
        n_calls = max(200, calls // (50 if name == "coriolis" else 10))
        t_ours = best_time(ours, n_calls, repeats)
        t_theirs = best_time(theirs, max(50, n_calls // 10), repeats)
        print(
            f"   {name:9s} ailc {t_ours * 1e6:9.2f} us   toolbox {t_theirs * 1e6:9.2f} us   "
            f"toolbox / ailc {t_theirs / t_ours:7.1f}"
        )
    print("\n(the machine may be shared: compare ratios within one run, not across runs)")


if __name__ == "__main__":
    main()
