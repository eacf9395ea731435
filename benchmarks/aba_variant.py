"""The alternative measured for serial_dh's forward dynamics: Featherstone's articulated-body algorithm.

Same parameter array ``p`` as :mod:`ailc_cli.plants.serial_dh`, same compile
flags (:data:`ailc_cli.jit.stage_block`), 6x6 spatial algebra in link frames
(Featherstone, *Rigid Body Dynamics Algorithms*, 2008, table 7.1): motion
vectors ``(omega, v_O)``, force vectors ``(n_O, f)``, both about the link
frame's origin. Joint j's motion subspace in frame j is constant:
``S_j = (u_j, u_j x p*_j)`` with ``u_j = (0, sin alpha, cos alpha)``.

``benchmarks/bench_dynamics.py`` checks it against serial_dh and times it;
it is not used by the package (serial_dh's composite-rigid-body version
measured faster for the Puma 560, see the README).
"""

from __future__ import annotations

import numpy as np

from ailc_cli.jit import stage_block
from ailc_cli.plants.serial_dh import HEADER, STRIDE

#: per-link scratch: X (36), IA (36), v (6), c (6), pA (6), U (6), D, u
W = 36 + 36 + 6 + 6 + 6 + 6 + 2
X_, IA_, V_, C_, P_, U_, D_ = 0, 36, 72, 78, 84, 90, 96


def work_size(n: int) -> int:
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
def forward_dynamics(q, qd, tau, p, work, qdd):
    """``q'' = M^-1 (tau - C q' - G)`` by the articulated-body algorithm (module docstring)."""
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
