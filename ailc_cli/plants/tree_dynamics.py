"""The compiled dynamics of a kinematic tree (:mod:`.tree`): Newton-Euler, composite rigid bodies, LTL (issue 19).

One algorithm for every robot: the tree is data (:func:`~.tree.parameters`,
one flat float64 ``p``), so an arm of any joint count and shape runs the
same machine code (the arguments' types never change). Featherstone's
formulation over a parent array (*Rigid Body Dynamics Algorithms*, 2008),
written in 3-vectors in the body frames, moments about the body origins:

- spatial motion ``(omega, v_O)`` and force ``(n_O, f)``; body ``j``'s frame
  in its parent's at ``q`` is ``R_j = E_j Rot(axis_j, q_j)``, ``r_j``
  (revolute) or ``R_j = E_j``, ``r_j + E_j axis_j q_j`` (prismatic), both kept
  in ``work``; a motion vector moves into body ``j`` as
  ``omega' = R^T omega``, ``v' = R^T (v + omega x r)``, a force back out as
  ``f' = R f``, ``n' = R n + r x f'``;
- **inverse** (``inverse_dynamics``): recursive Newton-Euler (RBDA table
  5.1), gravity as an upward acceleration ``-gravity`` of the base;
- **forward** (``forward_dynamics``): the bias ``C q' + G`` from the same pass
  at ``q'' = 0``, ``M`` by the composite-rigid-body algorithm (table 6.2) and
  the tree's sparse factorisation ``M = L^T L`` with its two solves
  (tables 6.3, 6.4), which touch only the pairs of a body and its ancestors
  (no fill-in: a branch costs nothing in the other branches).

Composite inertias are moved to the parent's origin without dividing by a
mass: with ``g = R h``, ``h' = g + m r`` and
``I' = R I R^T + (2 r.g + m r.r) 1 - (g r^T + r g^T + m r r^T)`` (the
parallel-axis theorem written in the first moment), so massless bodies are
fine while ``M`` stays positive definite.

Both entry points are :data:`ailc_cli.jit.loop_kernel` (no allocation, all
scratch in ``work``, :func:`~.tree.work_size`) and not inlined, as
serial_dh's (:mod:`.serial_dh`). So are the three passes (kinematics,
Newton-Euler, composite inertia): compiled once and called by both entry
points, they took the first use from 26 to 17 s of CPU on the Panda
(forward then inverse dynamics, on the project's loaded 2-core VM) at the
same speed per call (within the 2 % noise), where inlining them into both
compiled the Newton-Euler pass twice. The small vector helpers are
:data:`~ailc_cli.jit.stage_block` (inlined); making them out-of-line too
saved 3 s more of compiling and cost 7 % per call.

Measured on the Panda (7 joints, fingers locked; ``benchmarks/bench_dynamics.py
--tree``, in one run on the loaded VM): forward dynamics in a compiled loop
4.6 us against 12.6 us for ``pin.aba`` called from Python (0.36x; the
issue's target is 0.5x); the articulated-body algorithm over the same
parent array and ``p`` with 6x6 spatial algebra, compiled the same way (in
the benchmark), 13.6 us, 3.0x slower, as for serial_dh: at seven joints the
O(n^2) inertia and the sparse O(n^3) factorisation cost less than the 6x6
products. Layout of ``p``: :data:`~.tree.HEADER`,
:data:`~.tree.BODY_FIELDS`; of ``work``: :data:`~.tree.WORK_STRIDE` per body
(frame 9 + 3, velocity 6, acceleration 6, force 6, composite inertia 10),
then ``M`` (n x n, the lower triangle's ancestor entries are the ones used) and the bias (n).
"""

from __future__ import annotations

import numpy as np

from ..jit import loop_kernel, stage_block
from .tree import HEADER, STRIDE, WORK_STRIDE

# offsets in a body's block of p
_PARENT, _TYPE, _E, _R, _AXIS, _M, _H, _I, _ARM = 0, 1, 2, 11, 14, 17, 18, 21, 27
# offsets in a body's block of work
_WR, _WP, _WV, _WA, _WF, _WC = 0, 9, 12, 18, 24, 30


@stage_block
def _cross(ax: float, ay: float, az: float, bx: float, by: float, bz: float) -> tuple[float, float, float]:
    """``a x b``."""
    return ay * bz - az * by, az * bx - ax * bz, ax * by - ay * bx


@loop_kernel
def _kinematics(q: np.ndarray, p: np.ndarray, work: np.ndarray, n: int) -> None:
    """Each body's frame in its parent's at ``q`` into ``work``: rotation (row-major) and origin."""
    for j in range(n):
        b = HEADER + STRIDE * j
        o = WORK_STRIDE * j
        ux, uy, uz = p[b + _AXIS], p[b + _AXIS + 1], p[b + _AXIS + 2]
        if p[b + _TYPE] == 0.0:  # revolute: R = E Rot(u, q), Rot = c 1 + s [u x] + (1 - c) u u^T
            c, s = np.cos(q[j]), np.sin(q[j])
            t = 1.0 - c
            r00, r01, r02 = c + t * ux * ux, t * ux * uy - s * uz, t * ux * uz + s * uy
            r10, r11, r12 = t * ux * uy + s * uz, c + t * uy * uy, t * uy * uz - s * ux
            r20, r21, r22 = t * ux * uz - s * uy, t * uy * uz + s * ux, c + t * uz * uz
            for i in range(3):
                e0, e1, e2 = p[b + _E + 3 * i], p[b + _E + 3 * i + 1], p[b + _E + 3 * i + 2]
                work[o + _WR + 3 * i] = e0 * r00 + e1 * r10 + e2 * r20
                work[o + _WR + 3 * i + 1] = e0 * r01 + e1 * r11 + e2 * r21
                work[o + _WR + 3 * i + 2] = e0 * r02 + e1 * r12 + e2 * r22
                work[o + _WP + i] = p[b + _R + i]
        else:  # prismatic: R = E, origin r + E u q
            qj = q[j]
            for i in range(3):
                e0, e1, e2 = p[b + _E + 3 * i], p[b + _E + 3 * i + 1], p[b + _E + 3 * i + 2]
                work[o + _WR + 3 * i] = e0
                work[o + _WR + 3 * i + 1] = e1
                work[o + _WR + 3 * i + 2] = e2
                work[o + _WP + i] = p[b + _R + i] + (e0 * ux + e1 * uy + e2 * uz) * qj


@stage_block
def _to_child(work: np.ndarray, o: int, x: float, y: float, z: float) -> tuple[float, float, float]:
    """``R^T x`` with body ``o``'s rotation (parent coordinates to the body's)."""
    r = o + _WR
    return (
        work[r] * x + work[r + 3] * y + work[r + 6] * z,
        work[r + 1] * x + work[r + 4] * y + work[r + 7] * z,
        work[r + 2] * x + work[r + 5] * y + work[r + 8] * z,
    )


@stage_block
def _to_parent(work: np.ndarray, o: int, x: float, y: float, z: float) -> tuple[float, float, float]:
    """``R x`` with body ``o``'s rotation (the body's coordinates to its parent's)."""
    r = o + _WR
    return (
        work[r] * x + work[r + 1] * y + work[r + 2] * z,
        work[r + 3] * x + work[r + 4] * y + work[r + 5] * z,
        work[r + 6] * x + work[r + 7] * y + work[r + 8] * z,
    )


@loop_kernel
def _newton_euler(
    q: np.ndarray, qd: np.ndarray, qdd: np.ndarray, use_qdd: bool, p: np.ndarray, work: np.ndarray, tau: np.ndarray
) -> None:
    """Recursive Newton-Euler: ``tau = M q'' + C q' + G`` (``q'' = 0`` unless ``use_qdd``), frames left in work."""
    n = tau.shape[0]
    _kinematics(q, p, work, n)
    for j in range(n):
        b = HEADER + STRIDE * j
        o = WORK_STRIDE * j
        parent = int(p[b + _PARENT])
        if parent < 0:
            wx = wy = wz = 0.0
            vx = vy = vz = 0.0
            bx = by = bz = 0.0
            ax, ay, az = -p[1], -p[2], -p[3]  # gravity as an upward acceleration of the base
        else:
            op = WORK_STRIDE * parent
            wx, wy, wz = work[op + _WV], work[op + _WV + 1], work[op + _WV + 2]
            vx, vy, vz = work[op + _WV + 3], work[op + _WV + 4], work[op + _WV + 5]
            bx, by, bz = work[op + _WA], work[op + _WA + 1], work[op + _WA + 2]
            ax, ay, az = work[op + _WA + 3], work[op + _WA + 4], work[op + _WA + 5]
        # into body j: v' = R^T (v + w x r), w' = R^T w (the same for the acceleration)
        rx, ry, rz = work[o + _WP], work[o + _WP + 1], work[o + _WP + 2]
        cx, cy, cz = _cross(wx, wy, wz, rx, ry, rz)
        vx, vy, vz = _to_child(work, o, vx + cx, vy + cy, vz + cz)
        wx, wy, wz = _to_child(work, o, wx, wy, wz)
        cx, cy, cz = _cross(bx, by, bz, rx, ry, rz)
        ax, ay, az = _to_child(work, o, ax + cx, ay + cy, az + cz)
        bx, by, bz = _to_child(work, o, bx, by, bz)
        # the joint: v += S qd, a += S qdd + v x (S qd)
        ux, uy, uz = p[b + _AXIS], p[b + _AXIS + 1], p[b + _AXIS + 2]
        qdj = qd[j]
        qddj = qdd[j] if use_qdd else 0.0
        sx, sy, sz = ux * qdj, uy * qdj, uz * qdj
        if p[b + _TYPE] == 0.0:  # revolute, S = (u, 0)
            wx += sx
            wy += sy
            wz += sz
            c1x, c1y, c1z = _cross(wx, wy, wz, sx, sy, sz)
            c2x, c2y, c2z = _cross(vx, vy, vz, sx, sy, sz)
            bx += ux * qddj + c1x
            by += uy * qddj + c1y
            bz += uz * qddj + c1z
            ax += c2x
            ay += c2y
            az += c2z
        else:  # prismatic, S = (0, u)
            vx += sx
            vy += sy
            vz += sz
            c1x, c1y, c1z = _cross(wx, wy, wz, sx, sy, sz)
            ax += ux * qddj + c1x
            ay += uy * qddj + c1y
            az += uz * qddj + c1z
        work[o + _WV], work[o + _WV + 1], work[o + _WV + 2] = wx, wy, wz
        work[o + _WV + 3], work[o + _WV + 4], work[o + _WV + 5] = vx, vy, vz
        work[o + _WA], work[o + _WA + 1], work[o + _WA + 2] = bx, by, bz
        work[o + _WA + 3], work[o + _WA + 4], work[o + _WA + 5] = ax, ay, az
        # f = I a + v x* (I v), with I v = (I_O w + h x v, m v + w x h)
        m, hx, hy, hz = p[b + _M], p[b + _H], p[b + _H + 1], p[b + _H + 2]
        ixx, iyy, izz = p[b + _I], p[b + _I + 1], p[b + _I + 2]
        ixy, iyz, ixz = p[b + _I + 3], p[b + _I + 4], p[b + _I + 5]
        c1x, c1y, c1z = _cross(hx, hy, hz, vx, vy, vz)
        lx = ixx * wx + ixy * wy + ixz * wz + c1x
        ly = ixy * wx + iyy * wy + iyz * wz + c1y
        lz = ixz * wx + iyz * wy + izz * wz + c1z
        c1x, c1y, c1z = _cross(wx, wy, wz, hx, hy, hz)
        kx, ky, kz = m * vx + c1x, m * vy + c1y, m * vz + c1z
        c1x, c1y, c1z = _cross(hx, hy, hz, ax, ay, az)
        c2x, c2y, c2z = _cross(wx, wy, wz, lx, ly, lz)
        c3x, c3y, c3z = _cross(vx, vy, vz, kx, ky, kz)
        work[o + _WF] = ixx * bx + ixy * by + ixz * bz + c1x + c2x + c3x
        work[o + _WF + 1] = ixy * bx + iyy * by + iyz * bz + c1y + c2y + c3y
        work[o + _WF + 2] = ixz * bx + iyz * by + izz * bz + c1z + c2z + c3z
        c1x, c1y, c1z = _cross(bx, by, bz, hx, hy, hz)
        c2x, c2y, c2z = _cross(wx, wy, wz, kx, ky, kz)
        work[o + _WF + 3] = m * ax + c1x + c2x
        work[o + _WF + 4] = m * ay + c1y + c2y
        work[o + _WF + 5] = m * az + c1z + c2z
    # backward: tau_j = S^T f_j, then f_parent += X^T f_j
    for j in range(n - 1, -1, -1):
        b = HEADER + STRIDE * j
        o = WORK_STRIDE * j
        nx, ny, nz = work[o + _WF], work[o + _WF + 1], work[o + _WF + 2]
        fx, fy, fz = work[o + _WF + 3], work[o + _WF + 4], work[o + _WF + 5]
        ux, uy, uz = p[b + _AXIS], p[b + _AXIS + 1], p[b + _AXIS + 2]
        if p[b + _TYPE] == 0.0:
            t = ux * nx + uy * ny + uz * nz
        else:
            t = ux * fx + uy * fy + uz * fz
        if use_qdd:
            t += p[b + _ARM] * qdd[j]
        tau[j] = t
        parent = int(p[b + _PARENT])
        if parent >= 0:
            op = WORK_STRIDE * parent
            fx, fy, fz = _to_parent(work, o, fx, fy, fz)
            nx, ny, nz = _to_parent(work, o, nx, ny, nz)
            cx, cy, cz = _cross(work[o + _WP], work[o + _WP + 1], work[o + _WP + 2], fx, fy, fz)
            work[op + _WF] += nx + cx
            work[op + _WF + 1] += ny + cy
            work[op + _WF + 2] += nz + cz
            work[op + _WF + 3] += fx
            work[op + _WF + 4] += fy
            work[op + _WF + 5] += fz


@loop_kernel
def _composite_inertia(p: np.ndarray, work: np.ndarray, n: int, mat: np.ndarray) -> None:
    """``M(q)`` (with the armature) into ``mat``: the diagonal and ``mat[j, i]`` for each ancestor ``i`` of ``j``.

    Needs the frames in ``work`` (left there by :func:`_newton_euler`).
    """
    for j in range(n):
        b = HEADER + STRIDE * j
        o = WORK_STRIDE * j + _WC
        for k in range(10):
            work[o + k] = p[b + _M + k]
    for j in range(n - 1, -1, -1):
        b = HEADER + STRIDE * j
        oj = WORK_STRIDE * j
        o = oj + _WC
        m, hx, hy, hz = work[o], work[o + 1], work[o + 2], work[o + 3]
        ixx, iyy, izz, ixy, iyz, ixz = work[o + 4], work[o + 5], work[o + 6], work[o + 7], work[o + 8], work[o + 9]
        parent = int(p[b + _PARENT])
        if parent >= 0:  # add the composite of j's subtree to its parent's, moved to the parent's frame
            oc = WORK_STRIDE * parent + _WC
            rx, ry, rz = work[oj + _WP], work[oj + _WP + 1], work[oj + _WP + 2]
            gx, gy, gz = _to_parent(work, oj, hx, hy, hz)
            # R I R^T, column by column (symmetric: six entries kept)
            t0x, t0y, t0z = _to_parent(work, oj, ixx, ixy, ixz)
            t1x, t1y, t1z = _to_parent(work, oj, ixy, iyy, iyz)
            t2x, t2y, t2z = _to_parent(work, oj, ixz, iyz, izz)
            # rows of (R I) R^T: (R I)_row . R_row
            r = oj + _WR
            a00 = t0x * work[r] + t1x * work[r + 1] + t2x * work[r + 2]
            a11 = t0y * work[r + 3] + t1y * work[r + 4] + t2y * work[r + 5]
            a22 = t0z * work[r + 6] + t1z * work[r + 7] + t2z * work[r + 8]
            a01 = t0x * work[r + 3] + t1x * work[r + 4] + t2x * work[r + 5]
            a12 = t0y * work[r + 6] + t1y * work[r + 7] + t2y * work[r + 8]
            a02 = t0x * work[r + 6] + t1x * work[r + 7] + t2x * work[r + 8]
            # shift to the parent's origin: + (2 r.g + m r.r) 1 - (g r^T + r g^T + m r r^T)
            s = 2.0 * (rx * gx + ry * gy + rz * gz) + m * (rx * rx + ry * ry + rz * rz)
            work[oc] += m
            work[oc + 1] += gx + m * rx
            work[oc + 2] += gy + m * ry
            work[oc + 3] += gz + m * rz
            work[oc + 4] += a00 + s - 2.0 * gx * rx - m * rx * rx
            work[oc + 5] += a11 + s - 2.0 * gy * ry - m * ry * ry
            work[oc + 6] += a22 + s - 2.0 * gz * rz - m * rz * rz
            work[oc + 7] += a01 - gx * ry - rx * gy - m * rx * ry
            work[oc + 8] += a12 - gy * rz - ry * gz - m * ry * rz
            work[oc + 9] += a02 - gx * rz - rx * gz - m * rx * rz
        # F = I^c S_j: revolute (I u, u x h), prismatic (h x u, m u)
        ux, uy, uz = p[b + _AXIS], p[b + _AXIS + 1], p[b + _AXIS + 2]
        revolute = p[b + _TYPE] == 0.0
        if revolute:
            nx = ixx * ux + ixy * uy + ixz * uz
            ny = ixy * ux + iyy * uy + iyz * uz
            nz = ixz * ux + iyz * uy + izz * uz
            fx, fy, fz = _cross(ux, uy, uz, hx, hy, hz)
            d = ux * nx + uy * ny + uz * nz
        else:
            nx, ny, nz = _cross(hx, hy, hz, ux, uy, uz)
            fx, fy, fz = m * ux, m * uy, m * uz
            d = ux * fx + uy * fy + uz * fz
        mat[j, j] = d + p[b + _ARM]
        i = j
        while True:
            bi = HEADER + STRIDE * i
            k = int(p[bi + _PARENT])
            if k < 0:
                break
            oi = WORK_STRIDE * i
            fx, fy, fz = _to_parent(work, oi, fx, fy, fz)
            nx, ny, nz = _to_parent(work, oi, nx, ny, nz)
            cx, cy, cz = _cross(work[oi + _WP], work[oi + _WP + 1], work[oi + _WP + 2], fx, fy, fz)
            nx += cx
            ny += cy
            nz += cz
            i = k
            bk = HEADER + STRIDE * k
            if p[bk + _TYPE] == 0.0:
                v = p[bk + _AXIS] * nx + p[bk + _AXIS + 1] * ny + p[bk + _AXIS + 2] * nz
            else:
                v = p[bk + _AXIS] * fx + p[bk + _AXIS + 1] * fy + p[bk + _AXIS + 2] * fz
            mat[j, k] = v


@loop_kernel
def forward_dynamics(
    q: np.ndarray, qd: np.ndarray, tau: np.ndarray, p: np.ndarray, work: np.ndarray, qdd: np.ndarray
) -> None:
    """Write ``q'' = M(q)^-1 (tau - C(q, q') q' - G(q))`` into ``qdd`` (contract: :mod:`.base`).

    Parameters
    ----------
    q, qd : ndarray, shape (n,)
        Joint positions (rad or m) and velocities.
    tau : ndarray, shape (n,)
        Net joint torque or force ``u + d - F(q')``.
    p : ndarray
        :func:`~.tree.parameters`.
    work : ndarray, shape (:func:`~.tree.work_size`,)
        Scratch.
    qdd : ndarray, shape (n,)
        Receives the joint accelerations.
    """
    n = qdd.shape[0]
    base = WORK_STRIDE * n
    mat = work[base : base + n * n].reshape((n, n))
    bias = work[base + n * n : base + n * n + n]
    _newton_euler(q, qd, qd, False, p, work, bias)
    _composite_inertia(p, work, n, mat)
    # M = L^T L over the parent array (RBDA table 6.3): only a body's ancestors are touched
    for k in range(n - 1, -1, -1):
        d = np.sqrt(mat[k, k])
        mat[k, k] = d
        inv = 1.0 / d
        i = int(p[HEADER + STRIDE * k + _PARENT])
        while i >= 0:
            mat[k, i] *= inv
            i = int(p[HEADER + STRIDE * i + _PARENT])
        i = int(p[HEADER + STRIDE * k + _PARENT])
        while i >= 0:
            lki = mat[k, i]
            jj = i
            while jj >= 0:
                mat[i, jj] -= lki * mat[k, jj]
                jj = int(p[HEADER + STRIDE * jj + _PARENT])
            i = int(p[HEADER + STRIDE * i + _PARENT])
    # L^T y = tau - bias, then L qdd = y (table 6.4)
    for i in range(n):
        qdd[i] = tau[i] - bias[i]
    for i in range(n - 1, -1, -1):
        x = qdd[i] / mat[i, i]
        qdd[i] = x
        jj = int(p[HEADER + STRIDE * i + _PARENT])
        while jj >= 0:
            qdd[jj] -= mat[i, jj] * x
            jj = int(p[HEADER + STRIDE * jj + _PARENT])
    for i in range(n):
        x = qdd[i]
        jj = int(p[HEADER + STRIDE * i + _PARENT])
        while jj >= 0:
            x -= mat[i, jj] * qdd[jj]
            jj = int(p[HEADER + STRIDE * jj + _PARENT])
        qdd[i] = x / mat[i, i]


@loop_kernel
def inverse_dynamics(
    q: np.ndarray, qd: np.ndarray, qdd: np.ndarray, p: np.ndarray, work: np.ndarray, tau: np.ndarray
) -> None:
    """Write ``tau = M(q) q'' + C(q, q') q' + G(q)`` into ``tau`` by Newton-Euler (contract: :mod:`.base`)."""
    _newton_euler(q, qd, qdd, True, p, work, tau)
