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
   Also the alternative that was measured for serial_dh and not chosen, an
   articulated-body pass with the same flags (defined in this file);
2. the same for the paper's two-link arm: the closed form
   (``two_link_planar``) against ``serial_dh`` in the compiled loop;
3. the numpy verbs (:mod:`ailc_cli.plants.robot`) against the toolbox's
   ``DHRobot`` methods of the same name on the Puma 560, one state each;
4. the compiled tree dynamics (:mod:`ailc_cli.plants.tree_dynamics`, issue 19)
   on the Franka Panda (``configs/robots/panda.urdf``, fingers locked, 7
   joints; its tree read from Pinocchio's model of the file by
   ``tests/tree_oracle.py``): forward dynamics per call inside a compiled
   loop against ``pin.aba`` from Python on the same model (the issue's
   target: at most 0.5x), the articulated-body alternative over the same
   parent array (defined in this file, not chosen), the Puma's serial_dh in
   the same loop for scale, and the first-use compile time of the tree
   kernels in a fresh process (target: at most 30 s). ``--tree`` runs only
   this section.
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

from ailc_cli.jit import stage_block  # noqa: E402
from ailc_cli.plants import PLANTS, build, serial_dh, serial_dh_dynamics, two_link, two_link_dynamics  # noqa: E402
from ailc_cli.plants.serial_dh import HEADER, STRIDE  # noqa: E402
from ailc_cli.plants.tree import HEADER as T_HEADER, STRIDE as T_STRIDE  # noqa: E402

# --- the articulated-body variant ------------------------------------------------------------------------
# The alternative that was measured for serial_dh's forward dynamics, and not chosen (serial_dh's
# composite-rigid-body path measured faster on the Puma 560; benchmarks/README.md): Featherstone's
# articulated-body algorithm. Same parameter array ``p`` as :mod:`ailc_cli.plants.serial_dh`, same compile
# flags (:data:`ailc_cli.jit.stage_block`), 6x6 spatial algebra in link frames (Featherstone, *Rigid Body
# Dynamics Algorithms*, 2008, table 7.1): motion vectors ``(omega, v_O)``, force vectors ``(n_O, f)``,
# both about the link frame's origin. Joint j's motion subspace in frame j is constant:
# ``S_j = (u_j, u_j x p*_j)`` with ``u_j = (0, sin alpha, cos alpha)``. It lives here, not in the
# package: nothing but this benchmark uses it, and the robot work needs the comparison kept.

#: per-link scratch of the variant: X (36), IA (36), v (6), c (6), pA (6), U (6), D, u
W = 36 + 36 + 6 + 6 + 6 + 6 + 2
X_, IA_, V_, C_, P_, U_, D_ = 0, 36, 72, 78, 84, 90, 96


def aba_work_size(n: int) -> int:
    """Scratch entries for n links (plus two 6-vectors and a 6x6)."""
    return W * n + 12 + 36


@stage_block
def _spatial_inertia(p, b, out, o):
    """The link's 6x6 spatial inertia about its frame origin into ``out[o:o+36]`` (row-major)."""
    m, hx, hy, hz = p[b + 6], p[b + 7], p[b + 8], p[b + 9]
    ixx, iyy, izz, ixy, iyz, ixz = p[b + 10], p[b + 11], p[b + 12], p[b + 13], p[b + 14], p[b + 15]
    for k in range(36):
        out[o + k] = 0.0
    out[o + 0], out[o + 1], out[o + 2] = ixx, ixy, ixz
    out[o + 6], out[o + 7], out[o + 8] = ixy, iyy, iyz
    out[o + 12], out[o + 13], out[o + 14] = ixz, iyz, izz
    # [[I, [h x]], [[h x]^T, m 1]]
    hxm = ((0.0, -hz, hy), (hz, 0.0, -hx), (-hy, hx, 0.0))
    for i in range(3):
        for j in range(3):
            out[o + 6 * i + 3 + j] = hxm[i][j]
            out[o + 6 * (3 + i) + j] = hxm[j][i]
        out[o + 6 * (3 + i) + 3 + i] = m


@stage_block
def aba_forward_dynamics(q, qd, tau, p, work, qdd):
    """``q'' = M^-1 (tau - C q' - G)`` by the articulated-body algorithm (section comment above)."""
    n = qdd.shape[0]
    tmp = W * n  # a 6-vector
    tmp2 = tmp + 6  # a 6-vector
    tm = tmp2 + 6  # a 6x6
    # pass 1: velocities, velocity-product accelerations, bias forces
    for j in range(n):
        b, o = HEADER + STRIDE * j, W * j
        ca, sa = p[b], p[b + 1]
        th = q[j] + p[b + 2]
        ct, st = np.cos(th), np.sin(th)
        px, py, pz = p[b + 3], p[b + 4], p[b + 5]
        # E = R^T, R = Rz(th) Rx(alpha)
        e = ((ct, st, 0.0), (-st * ca, ct * ca, sa), (st * sa, -ct * sa, ca))
        for k in range(36):
            work[o + X_ + k] = 0.0
        for i in range(3):
            for k in range(3):
                work[o + X_ + 6 * i + k] = e[i][k]
                work[o + X_ + 6 * (3 + i) + 3 + k] = e[i][k]
                # -[p* x] E
                pxe = ((0.0, -pz, py), (pz, 0.0, -px), (-py, px, 0.0))
                s = 0.0
                for l in range(3):
                    s -= pxe[i][l] * e[l][k]
                work[o + X_ + 6 * (3 + i) + k] = s
        sx, sy, sz = 0.0, sa, ca
        svx, svy, svz = sy * pz - sz * py, sz * px - sx * pz, sx * py - sy * px
        s6 = (sx, sy, sz, svx, svy, svz)
        # v_j = X v_{j-1} + S qd
        for i in range(6):
            acc = s6[i] * qd[j]
            if j > 0:
                for k in range(6):
                    acc += work[o + X_ + 6 * i + k] * work[o - W + V_ + k]
            work[o + V_ + i] = acc
        wx, wy, wz = work[o + V_], work[o + V_ + 1], work[o + V_ + 2]
        vx, vy, vz = work[o + V_ + 3], work[o + V_ + 4], work[o + V_ + 5]
        # c = v x_m (S qd)
        a0, a1, a2, a3, a4, a5 = (
            s6[0] * qd[j],
            s6[1] * qd[j],
            s6[2] * qd[j],
            s6[3] * qd[j],
            s6[4] * qd[j],
            s6[5] * qd[j],
        )
        work[o + C_ + 0] = wy * a2 - wz * a1
        work[o + C_ + 1] = wz * a0 - wx * a2
        work[o + C_ + 2] = wx * a1 - wy * a0
        work[o + C_ + 3] = wy * a5 - wz * a4 + vy * a2 - vz * a1
        work[o + C_ + 4] = wz * a3 - wx * a5 + vz * a0 - vx * a2
        work[o + C_ + 5] = wx * a4 - wy * a3 + vx * a1 - vy * a0
        _spatial_inertia(p, b, work, o + IA_)
        # pA = v x_f (I v)
        for i in range(6):
            acc = 0.0
            for k in range(6):
                acc += work[o + IA_ + 6 * i + k] * work[o + V_ + k]
            work[tmp + i] = acc
        n0, n1, n2, f0, f1, f2 = work[tmp], work[tmp + 1], work[tmp + 2], work[tmp + 3], work[tmp + 4], work[tmp + 5]
        work[o + P_ + 0] = wy * n2 - wz * n1 + vy * f2 - vz * f1
        work[o + P_ + 1] = wz * n0 - wx * n2 + vz * f0 - vx * f2
        work[o + P_ + 2] = wx * n1 - wy * n0 + vx * f1 - vy * f0
        work[o + P_ + 3] = wy * f2 - wz * f1
        work[o + P_ + 4] = wz * f0 - wx * f2
        work[o + P_ + 5] = wx * f1 - wy * f0
    # pass 2: articulated inertias, tip to base
    for j in range(n - 1, -1, -1):
        b, o = HEADER + STRIDE * j, W * j
        ca, sa = p[b], p[b + 1]
        px, py, pz = p[b + 3], p[b + 4], p[b + 5]
        s6 = (0.0, sa, ca, sa * pz - ca * py, ca * px, -sa * px)
        for i in range(6):
            acc = 0.0
            for k in range(6):
                acc += work[o + IA_ + 6 * i + k] * s6[k]
            work[o + U_ + i] = acc
        d = p[b + 16]
        uu = tau[j]
        for i in range(6):
            d += s6[i] * work[o + U_ + i]
            uu -= s6[i] * work[o + P_ + i]
        work[o + D_], work[o + D_ + 1] = d, uu
        if j == 0:
            continue
        # Ia = IA - U U^T / D;  pa = pA + Ia c + U u / D
        for i in range(6):
            for k in range(6):
                work[o + IA_ + 6 * i + k] -= work[o + U_ + i] * work[o + U_ + k] / d
        for i in range(6):
            acc = work[o + P_ + i] + work[o + U_ + i] * uu / d
            for k in range(6):
                acc += work[o + IA_ + 6 * i + k] * work[o + C_ + k]
            work[tmp + i] = acc
        # parent += X^T Ia X, X^T pa
        for i in range(6):
            for k in range(6):
                acc = 0.0
                for l in range(6):
                    acc += work[o + IA_ + 6 * i + l] * work[o + X_ + 6 * l + k]
                work[tm + 6 * i + k] = acc
        op = o - W
        for i in range(6):
            for k in range(6):
                acc = 0.0
                for l in range(6):
                    acc += work[o + X_ + 6 * l + i] * work[tm + 6 * l + k]
                work[op + IA_ + 6 * i + k] += acc
            acc = 0.0
            for l in range(6):
                acc += work[o + X_ + 6 * l + i] * work[tmp + l]
            work[op + P_ + i] += acc
    # pass 3: accelerations, base to tip (the base accelerates up at -gravity)
    work[tmp2], work[tmp2 + 1], work[tmp2 + 2] = 0.0, 0.0, 0.0
    work[tmp2 + 3], work[tmp2 + 4], work[tmp2 + 5] = -p[1], -p[2], -p[3]
    for j in range(n):
        b, o = HEADER + STRIDE * j, W * j
        ca, sa = p[b], p[b + 1]
        px, py, pz = p[b + 3], p[b + 4], p[b + 5]
        s6 = (0.0, sa, ca, sa * pz - ca * py, ca * px, -sa * px)
        for i in range(6):
            acc = work[o + C_ + i]
            for k in range(6):
                acc += work[o + X_ + 6 * i + k] * work[tmp2 + k]
            work[tmp + i] = acc
        uu = work[o + D_ + 1]
        for i in range(6):
            uu -= work[o + U_ + i] * work[tmp + i]
        a = uu / work[o + D_]
        qdd[j] = a
        for i in range(6):
            work[tmp2 + i] = work[tmp + i] + s6[i] * a


# --- the articulated-body variant of the tree dynamics ---------------------------------------------------
# The alternative measured for ailc_cli.plants.tree_dynamics and not chosen (section 4 prints both):
# Featherstone's articulated-body algorithm over the parent array (RBDA table 7.1), same ``p``
# (ailc_cli.plants.tree.parameters), same flags, 6x6 spatial algebra in body frames about the body origins.
# Body j's motion transform from its parent is X = [[R^T, 0], [-R^T [r x], R^T]] (R, r: its frame in the
# parent's at q); S = (u, 0) for a revolute joint, (0, u) for a prismatic one.

#: per-body scratch of the tree variant: X (36), IA (36), v (6), c then a (6), pA (6), U (6), D, u
TW = 36 + 36 + 6 + 6 + 6 + 6 + 2
# offsets of the tree's p (ailc_cli.plants.tree.BODY_FIELDS)
_TP, _TT, _TE, _TR, _TA, _TM, _TARM = 0, 1, 2, 11, 14, 17, 27


def tree_aba_work_size(n: int) -> int:
    """Scratch entries of the tree variant for n bodies (plus two 6-vectors and a 6x6)."""
    return TW * n + 12 + 36


@stage_block
def _tree_s6(p, b):
    """Body ``b``'s motion subspace as a 6-tuple."""
    ux, uy, uz = p[b + _TA], p[b + _TA + 1], p[b + _TA + 2]
    if p[b + _TT] == 0.0:
        return ux, uy, uz, 0.0, 0.0, 0.0
    return 0.0, 0.0, 0.0, ux, uy, uz


@stage_block
def tree_aba_forward_dynamics(q, qd, tau, p, work, qdd):
    """``q'' = M^-1 (tau - C q' - G)`` over a parent array by the articulated-body algorithm (comment above)."""
    n = qdd.shape[0]
    tmp = TW * n
    tmp2 = tmp + 6
    tm = tmp2 + 6
    for j in range(n):
        b, o = T_HEADER + T_STRIDE * j, TW * j
        ux, uy, uz = p[b + _TA], p[b + _TA + 1], p[b + _TA + 2]
        rx, ry, rz = p[b + _TR], p[b + _TR + 1], p[b + _TR + 2]
        if p[b + _TT] == 0.0:
            c, s = np.cos(q[j]), np.sin(q[j])
            t = 1.0 - c
            rot = (
                (c + t * ux * ux, t * ux * uy - s * uz, t * ux * uz + s * uy),
                (t * ux * uy + s * uz, c + t * uy * uy, t * uy * uz - s * ux),
                (t * ux * uz - s * uy, t * uy * uz + s * ux, c + t * uz * uz),
            )
        else:
            rot = ((1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0))
            rx += (p[b + _TE] * ux + p[b + _TE + 1] * uy + p[b + _TE + 2] * uz) * q[j]
            ry += (p[b + _TE + 3] * ux + p[b + _TE + 4] * uy + p[b + _TE + 5] * uz) * q[j]
            rz += (p[b + _TE + 6] * ux + p[b + _TE + 7] * uy + p[b + _TE + 8] * uz) * q[j]
        for k in range(36):
            work[o + k] = 0.0
        rxm = ((0.0, -rz, ry), (rz, 0.0, -rx), (-ry, rx, 0.0))
        for i in range(3):  # R = E rot; X's blocks hold R^T
            for k in range(3):
                acc = 0.0
                for l in range(3):
                    acc += p[b + _TE + 3 * i + l] * rot[l][k]
                work[o + 6 * k + i] = acc
                work[o + 6 * (3 + k) + 3 + i] = acc
        for i in range(3):  # -R^T [r x]
            for k in range(3):
                acc = 0.0
                for l in range(3):
                    acc -= work[o + 6 * i + l] * rxm[l][k]
                work[o + 6 * (3 + i) + k] = acc
        s6 = _tree_s6(p, b)
        parent = int(p[b + _TP])
        for i in range(6):
            acc = s6[i] * qd[j]
            if parent >= 0:
                for k in range(6):
                    acc += work[o + 6 * i + k] * work[TW * parent + 72 + k]
            work[o + 72 + i] = acc
        wx, wy, wz = work[o + 72], work[o + 73], work[o + 74]
        vx, vy, vz = work[o + 75], work[o + 76], work[o + 77]
        a0, a1, a2, a3, a4, a5 = (
            s6[0] * qd[j],
            s6[1] * qd[j],
            s6[2] * qd[j],
            s6[3] * qd[j],
            s6[4] * qd[j],
            s6[5] * qd[j],
        )
        work[o + 78] = wy * a2 - wz * a1
        work[o + 79] = wz * a0 - wx * a2
        work[o + 80] = wx * a1 - wy * a0
        work[o + 81] = wy * a5 - wz * a4 + vy * a2 - vz * a1
        work[o + 82] = wz * a3 - wx * a5 + vz * a0 - vx * a2
        work[o + 83] = wx * a4 - wy * a3 + vx * a1 - vy * a0
        m, hx, hy, hz = p[b + _TM], p[b + _TM + 1], p[b + _TM + 2], p[b + _TM + 3]
        ixx, iyy, izz = p[b + _TM + 4], p[b + _TM + 5], p[b + _TM + 6]
        ixy, iyz, ixz = p[b + _TM + 7], p[b + _TM + 8], p[b + _TM + 9]
        ia = o + 36
        for k in range(36):
            work[ia + k] = 0.0
        work[ia + 0], work[ia + 1], work[ia + 2] = ixx, ixy, ixz
        work[ia + 6], work[ia + 7], work[ia + 8] = ixy, iyy, iyz
        work[ia + 12], work[ia + 13], work[ia + 14] = ixz, iyz, izz
        hxm = ((0.0, -hz, hy), (hz, 0.0, -hx), (-hy, hx, 0.0))
        for i in range(3):
            for k in range(3):
                work[ia + 6 * i + 3 + k] = hxm[i][k]
                work[ia + 6 * (3 + i) + k] = hxm[k][i]
            work[ia + 6 * (3 + i) + 3 + i] = m
        for i in range(6):
            acc = 0.0
            for k in range(6):
                acc += work[ia + 6 * i + k] * work[o + 72 + k]
            work[tmp + i] = acc
        n0, n1, n2, f0, f1, f2 = work[tmp], work[tmp + 1], work[tmp + 2], work[tmp + 3], work[tmp + 4], work[tmp + 5]
        work[o + 84] = wy * n2 - wz * n1 + vy * f2 - vz * f1
        work[o + 85] = wz * n0 - wx * n2 + vz * f0 - vx * f2
        work[o + 86] = wx * n1 - wy * n0 + vx * f1 - vy * f0
        work[o + 87] = wy * f2 - wz * f1
        work[o + 88] = wz * f0 - wx * f2
        work[o + 89] = wx * f1 - wy * f0
    for j in range(n - 1, -1, -1):
        b, o = T_HEADER + T_STRIDE * j, TW * j
        ia = o + 36
        s6 = _tree_s6(p, b)
        for i in range(6):
            acc = 0.0
            for k in range(6):
                acc += work[ia + 6 * i + k] * s6[k]
            work[o + 90 + i] = acc
        d = p[b + _TARM]
        uu = tau[j]
        for i in range(6):
            d += s6[i] * work[o + 90 + i]
            uu -= s6[i] * work[o + 84 + i]
        work[o + 96], work[o + 97] = d, uu
        parent = int(p[b + _TP])
        if parent < 0:
            continue
        for i in range(6):
            for k in range(6):
                work[ia + 6 * i + k] -= work[o + 90 + i] * work[o + 90 + k] / d
        for i in range(6):
            acc = work[o + 84 + i] + work[o + 90 + i] * uu / d
            for k in range(6):
                acc += work[ia + 6 * i + k] * work[o + 78 + k]
            work[tmp + i] = acc
        for i in range(6):
            for k in range(6):
                acc = 0.0
                for l in range(6):
                    acc += work[ia + 6 * i + l] * work[o + 6 * l + k]
                work[tm + 6 * i + k] = acc
        op = TW * parent
        for i in range(6):
            for k in range(6):
                acc = 0.0
                for l in range(6):
                    acc += work[o + 6 * l + i] * work[tm + 6 * l + k]
                work[op + 36 + 6 * i + k] += acc
            acc = 0.0
            for l in range(6):
                acc += work[o + 6 * l + i] * work[tmp + l]
            work[op + 84 + i] += acc
    for j in range(n):
        b, o = T_HEADER + T_STRIDE * j, TW * j
        parent = int(p[b + _TP])
        if parent < 0:
            work[tmp2], work[tmp2 + 1], work[tmp2 + 2] = 0.0, 0.0, 0.0
            work[tmp2 + 3], work[tmp2 + 4], work[tmp2 + 5] = -p[1], -p[2], -p[3]
        else:
            for i in range(6):
                work[tmp2 + i] = work[TW * parent + 78 + i]
        s6 = _tree_s6(p, b)
        for i in range(6):
            acc = work[o + 78 + i]
            for k in range(6):
                acc += work[o + 6 * i + k] * work[tmp2 + k]
            work[tmp + i] = acc
        uu = work[o + 97]
        for i in range(6):
            uu -= work[o + 90 + i] * work[tmp + i]
        a = uu / work[o + 96]
        qdd[j] = a
        for i in range(6):
            work[o + 78 + i] = work[tmp + i] + s6[i] * a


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


#: Run in a fresh process: the first use of the tree kernels (import, then one call of each), seconds.
COMPILE_PROBE = """
import time
t0 = time.perf_counter()
import numba
t1 = time.perf_counter()
import numpy as np
from ailc_cli.plants import tree, tree_dynamics
from tests.tree_oracle import from_pinocchio, reduced_urdf_model
model = from_pinocchio(reduced_urdf_model({path!r}, {locked!r}))
p, work, x = tree.parameters(model), np.zeros(tree.work_size(model.n_joints)), np.zeros(model.n_joints)
t2, c2 = time.perf_counter(), time.process_time()
tree_dynamics.forward_dynamics(x, x, x, p, work, x.copy())
t3, c3 = time.perf_counter(), time.process_time()
tree_dynamics.inverse_dynamics(x, x, x, p, work, x.copy())
t4, c4 = time.perf_counter(), time.process_time()
print(t1 - t0, t3 - t2, t4 - t3, c3 - c2, c4 - c3)
"""

PANDA_LOCKED = {"panda_finger_joint1": 0.0, "panda_finger_joint2": 0.0}


def tree_section(calls: int, repeats: int) -> None:
    """Section 4 of the module docstring: the Panda's tree dynamics against ``pin.aba``."""
    import subprocess

    import pinocchio as pin

    from ailc_cli.plants import tree, tree_dynamics
    from tests.tree_oracle import from_pinocchio, reduced_urdf_model

    panda = ROOT / "configs" / "robots" / "panda.urdf"
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    out = subprocess.run(
        [sys.executable, "-c", COMPILE_PROBE.format(path=str(panda), locked=PANDA_LOCKED)],
        capture_output=True,
        text=True,
        check=True,
        env=env,
        cwd=ROOT,
    ).stdout.split()
    t_numba, t_fwd_compile, t_inv_compile, c_fwd_compile, c_inv_compile = (float(v) for v in out)

    model = reduced_urdf_model(panda, PANDA_LOCKED)
    pdata = model.createData()
    panda_tree = from_pinocchio(model)
    n = panda_tree.n_joints
    p = tree.parameters(panda_tree)
    work = np.zeros(tree.work_size(n))
    rng = np.random.default_rng(0)
    q, qd, tau = rng.uniform(-1, 1, n), rng.uniform(-1, 1, n), rng.uniform(-10, 10, n)
    qdd = np.zeros(n)
    fwd = tree_dynamics.forward_dynamics
    fwd(q, qd, tau, p, work, qdd)
    ref = pin.aba(model, pdata, q, qd, tau)
    agree = np.max(np.abs(ref - qdd)) / np.max(np.abs(ref))
    print(f"\n4. Panda (7 joints, fingers locked): tree_dynamics and pin.aba agree to {agree:.1e}")
    if agree > 1e-9:
        raise SystemExit("the tree dynamics disagree with pin.aba; refusing to compare speeds")
    work_aba, qdd_aba = np.zeros(tree_aba_work_size(n)), np.zeros(n)
    tree_aba_forward_dynamics(q, qd, tau, p, work_aba, qdd_aba)
    agree_aba = np.max(np.abs(ref - qdd_aba)) / np.max(np.abs(ref))
    print(f"   the articulated-body variant and pin.aba agree to {agree_aba:.1e}")
    if agree_aba > 1e-9:
        raise SystemExit("the articulated-body tree variant disagrees; refusing to compare speeds")

    puma = serial_dh.SerialDH.model_validate(
        yaml.safe_load((ROOT / "configs" / "robots" / "puma560.yaml").read_text())["plant"]
    )
    pp, wp = serial_dh.parameters(puma), np.zeros(serial_dh.work_size(puma))
    q6, qd6, tau6, out6 = q[:6].copy(), qd[:6].copy(), tau[:6].copy(), np.zeros(6)
    loop, loop_aba, loop_dh = (
        compiled_loop(fwd),
        compiled_loop(tree_aba_forward_dynamics),
        compiled_loop(serial_dh_dynamics.forward_dynamics),
    )
    # the Puma as a tree (issue 19: could serial_dh be a front end to the tree dynamics?); the tree model has no
    # motor inertia, so this times the same chain without G^2 Jm, checked against Pinocchio's without it
    puma_model = pinocchio_model(puma)
    puma_model.armature = np.zeros(6)
    puma_tree = from_pinocchio(puma_model)
    pt, wt, out_t = tree.parameters(puma_tree), np.zeros(tree.work_size(6)), np.zeros(6)
    fwd(q6, qd6, tau6, pt, wt, out_t)
    ref6 = pin.aba(puma_model, puma_model.createData(), q6, qd6, tau6)
    if np.max(np.abs(ref6 - out_t)) > 1e-9 * np.max(np.abs(ref6)):
        raise SystemExit("the Puma as a tree disagrees with pin.aba; refusing to compare speeds")
    t_puma_tree = np.inf
    t_loop = t_aba = t_pin = t_py = t_dh = np.inf
    for _ in range(repeats):  # interleaved, so that a change of load hits all of them
        t_pin = min(t_pin, best_time(lambda: pin.aba(model, pdata, q, qd, tau), calls, 1))
        t_py = min(t_py, best_time(lambda: fwd(q, qd, tau, p, work, qdd), calls, 1))
        t_loop = min(t_loop, time_compiled(loop, q, qd, tau, p, work, qdd, 10 * calls, 1))
        t_aba = min(t_aba, time_compiled(loop_aba, q, qd, tau, p, work_aba, qdd_aba, 10 * calls, 1))
        t_dh = min(t_dh, time_compiled(loop_dh, q6, qd6, tau6, pp, wp, out6, 10 * calls, 1))
        t_puma_tree = min(t_puma_tree, time_compiled(loop, q6, qd6, tau6, pt, wt, out_t, 10 * calls, 1))
    print("   forward dynamics, per call")
    print(f"   tree_dynamics in a compiled loop      {t_loop * 1e6:8.3f} us   (as the engine calls it)")
    print(f"   pin.aba from Python                   {t_pin * 1e6:8.3f} us")
    print(f"   ratio tree_dynamics (loop) / pin.aba  {t_loop / t_pin:8.2f}   (the issue's target: <= 0.5)")
    print(f"   tree_dynamics from Python             {t_py * 1e6:8.3f} us")
    print(
        f"   articulated-body variant, loop        {t_aba * 1e6:8.3f} us   ratio to tree_dynamics {t_aba / t_loop:5.2f}"
    )
    print(f"   Puma 560 serial_dh, loop (for scale)  {t_dh * 1e6:8.3f} us")
    print(
        f"   Puma 560 as a tree, loop              {t_puma_tree * 1e6:8.3f} us   ratio to serial_dh "
        f"{t_puma_tree / t_dh:5.2f}   (serial_dh stays its own path unless this is <= 1)"
    )
    print("   first use in a fresh process (numba imported first), wall clock and CPU time of that process")
    print(f"   import numba                          {t_numba:8.1f} s")
    print(f"   compile forward_dynamics              {t_fwd_compile:8.1f} s   CPU {c_fwd_compile:6.1f} s")
    print(f"   compile inverse_dynamics, then        {t_inv_compile:8.1f} s   CPU {c_inv_compile:6.1f} s")
    total, cpu = t_fwd_compile + t_inv_compile, c_fwd_compile + c_inv_compile
    print(f"   both kernels                          {total:8.1f} s   CPU {cpu:6.1f} s   (the issue's target: <= 30 s)")


def main() -> None:
    """Measure and print (module docstring)."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="fewer calls and repeats")
    ap.add_argument("--tree", action="store_true", help="only section 4, the tree dynamics on the Panda")
    args = ap.parse_args()
    repeats = 3 if args.quick else 7
    calls = 20_000 if args.quick else 100_000
    if args.tree:
        tree_section(calls, repeats)
        return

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

    work_aba, qdd_aba = np.zeros(aba_work_size(6)), np.zeros(6)
    aba_forward_dynamics(q, qd, tau, p, work_aba, qdd_aba)
    agree_aba = np.max(np.abs(qdd_aba - qdd)) / np.max(np.abs(qdd))
    print(f"Puma 560: serial_dh and the articulated-body variant agree to {agree_aba:.1e}")
    if agree_aba > 1e-9:
        raise SystemExit("the articulated-body variant disagrees; refusing to compare speeds")

    fwd = kind.forward_dynamics
    # interleave the candidates so that a change of load on a shared machine hits all of them
    t_py = t_loop = t_pin = t_aba = t_aba_py = np.inf
    loop, loop_aba = compiled_loop(fwd), compiled_loop(aba_forward_dynamics)
    for _ in range(repeats):
        t_py = min(t_py, best_time(lambda: fwd(q, qd, tau, p, work, qdd), calls, 1))
        t_pin = min(t_pin, best_time(lambda: pin.aba(model, pdata, q, qd, tau), calls, 1))
        t_aba_py = min(t_aba_py, best_time(lambda: aba_forward_dynamics(q, qd, tau, p, work_aba, qdd_aba), calls, 1))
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
    tree_section(calls, repeats)
    print("\n(the machine may be shared: compare ratios within one run, not across runs)")


if __name__ == "__main__":
    main()
