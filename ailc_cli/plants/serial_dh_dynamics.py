"""The compiled dynamics of a standard-DH serial chain (:mod:`.serial_dh`): Newton-Euler, CRBA, Cholesky.

The algorithms, the layout of ``p`` (:data:`~.serial_dh.HEADER`,
:data:`~.serial_dh.LINK_FIELDS`) and of ``work`` (:data:`~.serial_dh.WORK_STRIDE`)
are described in :mod:`.serial_dh`.
"""

from __future__ import annotations

import numpy as np

from ..jit import loop_kernel, stage_block
from .serial_dh import HEADER, STRIDE, WORK_STRIDE

# Link j's rotation R_j = Rz(theta_j) Rx(alpha_j) maps frame-j coordinates to
# frame j-1; the joint axis z_{j-1} in frame j is u_j = (0, sin alpha, cos alpha).


@stage_block
def _rot(ct: float, st: float, ca: float, sa: float, x: float, y: float, z: float) -> tuple[float, float, float]:
    """``R v`` with ``R = Rz(theta) Rx(alpha)``."""
    y1 = ca * y - sa * z
    z1 = sa * y + ca * z
    return ct * x - st * y1, st * x + ct * y1, z1


@stage_block
def _rot_t(ct: float, st: float, ca: float, sa: float, x: float, y: float, z: float) -> tuple[float, float, float]:
    """``R^T v`` with ``R = Rz(theta) Rx(alpha)``."""
    x1 = ct * x + st * y
    y1 = ct * y - st * x
    return x1, ca * y1 + sa * z, ca * z - sa * y1


@stage_block
def _cross(ax: float, ay: float, az: float, bx: float, by: float, bz: float) -> tuple[float, float, float]:
    """``a x b``."""
    return ay * bz - az * by, az * bx - ax * bz, ax * by - ay * bx


@stage_block
def _newton_euler(
    q: np.ndarray, qd: np.ndarray, qdd: np.ndarray, use_qdd: bool, p: np.ndarray, work: np.ndarray, tau: np.ndarray
) -> None:
    """Recursive Newton-Euler: ``tau = M q'' + C q' + G`` (``q'' = 0`` unless ``use_qdd``)."""
    n = tau.shape[0]
    wx = wy = wz = 0.0  # angular velocity and acceleration of the previous link, its frame
    ax = ay = az = 0.0
    vx, vy, vz = -p[1], -p[2], -p[3]  # gravity as an upward acceleration of the base
    for j in range(n):
        b = HEADER + STRIDE * j
        o = WORK_STRIDE * j
        ca, sa = p[b], p[b + 1]
        th = q[j] + p[b + 2]
        ct, st = np.cos(th), np.sin(th)
        work[o], work[o + 1] = ct, st
        qdj = qd[j]
        qddj = qdd[j] if use_qdd else 0.0
        # previous link's motion in frame j
        wx, wy, wz = _rot_t(ct, st, ca, sa, wx, wy, wz)
        ax, ay, az = _rot_t(ct, st, ca, sa, ax, ay, az)
        vx, vy, vz = _rot_t(ct, st, ca, sa, vx, vy, vz)
        # wd_j = R^T wd + u qdd + (R^T w) x u qd, with u = (0, sa, ca)
        ax += wy * ca * qdj - wz * sa * qdj
        ay += sa * qddj - wx * ca * qdj
        az += ca * qddj + wx * sa * qdj
        wy += sa * qdj
        wz += ca * qdj
        # vd_j = R^T vd + wd x p* + w x (w x p*)
        px, py, pz = p[b + 3], p[b + 4], p[b + 5]
        c1x, c1y, c1z = _cross(ax, ay, az, px, py, pz)
        t1x, t1y, t1z = _cross(wx, wy, wz, px, py, pz)
        c2x, c2y, c2z = _cross(wx, wy, wz, t1x, t1y, t1z)
        vx += c1x + c2x
        vy += c1y + c2y
        vz += c1z + c2z
        # F = m vd + wd x h + w x (w x h);  N = I_O wd + w x (I_O w) + h x vd
        m, hx, hy, hz = p[b + 6], p[b + 7], p[b + 8], p[b + 9]
        ixx, iyy, izz, ixy, iyz, ixz = p[b + 10], p[b + 11], p[b + 12], p[b + 13], p[b + 14], p[b + 15]
        c1x, c1y, c1z = _cross(ax, ay, az, hx, hy, hz)
        t1x, t1y, t1z = _cross(wx, wy, wz, hx, hy, hz)
        c2x, c2y, c2z = _cross(wx, wy, wz, t1x, t1y, t1z)
        work[o + 2] = m * vx + c1x + c2x
        work[o + 3] = m * vy + c1y + c2y
        work[o + 4] = m * vz + c1z + c2z
        lx = ixx * wx + ixy * wy + ixz * wz
        ly = ixy * wx + iyy * wy + iyz * wz
        lz = ixz * wx + iyz * wy + izz * wz
        c1x, c1y, c1z = _cross(wx, wy, wz, lx, ly, lz)
        c2x, c2y, c2z = _cross(hx, hy, hz, vx, vy, vz)
        work[o + 5] = ixx * ax + ixy * ay + ixz * az + c1x + c2x
        work[o + 6] = ixy * ax + iyy * ay + iyz * az + c1y + c2y
        work[o + 7] = ixz * ax + iyz * ay + izz * az + c1z + c2z
    # backward: force f and moment mm about O_{j-1} that link j-1 exerts on links j..n, frame j
    fx = fy = fz = 0.0
    mx = my = mz = 0.0
    for j in range(n - 1, -1, -1):
        b = HEADER + STRIDE * j
        o = WORK_STRIDE * j
        if j < n - 1:  # bring link j+1's (about O_j, frame j+1) into frame j
            b1 = b + STRIDE
            ct1, st1 = work[o + WORK_STRIDE], work[o + WORK_STRIDE + 1]
            fx, fy, fz = _rot(ct1, st1, p[b1], p[b1 + 1], fx, fy, fz)
            mx, my, mz = _rot(ct1, st1, p[b1], p[b1 + 1], mx, my, mz)
        fx += work[o + 2]
        fy += work[o + 3]
        fz += work[o + 4]
        cx, cy, cz = _cross(p[b + 3], p[b + 4], p[b + 5], fx, fy, fz)
        mx += work[o + 5] + cx
        my += work[o + 6] + cy
        mz += work[o + 7] + cz
        t = p[b + 1] * my + p[b] * mz
        if use_qdd:
            t += p[b + 16] * qdd[j]
        tau[j] = t


@stage_block
def _composite_inertia(p: np.ndarray, work: np.ndarray, n: int, mat: np.ndarray) -> None:
    """``M(q)`` (with ``G^2 Jm``) into ``mat`` (n x n, lower and upper) by composite rigid bodies.

    Needs cos/sin of the joint angles in ``work`` (left there by :func:`_newton_euler`).
    """
    for j in range(n - 1, -1, -1):
        b = HEADER + STRIDE * j
        o = WORK_STRIDE * j + 8
        m, hx, hy, hz = p[b + 6], p[b + 7], p[b + 8], p[b + 9]
        ixx, iyy, izz, ixy, iyz, ixz = p[b + 10], p[b + 11], p[b + 12], p[b + 13], p[b + 14], p[b + 15]
        if j < n - 1:  # add the composite of links j+1..n, moved from (O_{j+1}, frame j+1) to (O_j, frame j)
            b1 = b + STRIDE
            o1 = o + WORK_STRIDE
            ct, st, ca, sa = work[o1 - 8], work[o1 - 7], p[b1], p[b1 + 1]
            cm = work[o1]
            chx, chy, chz = _rot(ct, st, ca, sa, work[o1 + 1], work[o1 + 2], work[o1 + 3])
            cxx, cyy, czz, cxy, cyz, cxz = (
                work[o1 + 4],
                work[o1 + 5],
                work[o1 + 6],
                work[o1 + 7],
                work[o1 + 8],
                work[o1 + 9],
            )
            # rotate about x by alpha ...
            ca2, sa2, csa = ca * ca, sa * sa, ca * sa
            nxy = ca * cxy - sa * cxz
            nxz = sa * cxy + ca * cxz
            nyy = ca2 * cyy - 2.0 * csa * cyz + sa2 * czz
            nzz = sa2 * cyy + 2.0 * csa * cyz + ca2 * czz
            nyz = csa * (cyy - czz) + (ca2 - sa2) * cyz
            cyy, czz, cxy, cyz, cxz = nyy, nzz, nxy, nyz, nxz
            # ... then about z by theta
            ct2, st2, cst = ct * ct, st * st, ct * st
            nxx = ct2 * cxx - 2.0 * cst * cxy + st2 * cyy
            nyy = st2 * cxx + 2.0 * cst * cxy + ct2 * cyy
            nxy = cst * (cxx - cyy) + (ct2 - st2) * cxy
            nxz = ct * cxz - st * cyz
            nyz = st * cxz + ct * cyz
            cxx, cyy, cxy, cxz, cyz = nxx, nyy, nxy, nxz, nyz
            # shift to O_j: O_{j+1} is at P = R_{j+1} p*_{j+1} in frame j
            qx, qy, qz = _rot(ct, st, ca, sa, p[b1 + 3], p[b1 + 4], p[b1 + 5])
            hp = chx * qx + chy * qy + chz * qz
            pp = qx * qx + qy * qy + qz * qz
            cxx += 2.0 * hp - 2.0 * chx * qx + cm * (pp - qx * qx)
            cyy += 2.0 * hp - 2.0 * chy * qy + cm * (pp - qy * qy)
            czz += 2.0 * hp - 2.0 * chz * qz + cm * (pp - qz * qz)
            cxy += -chx * qy - qx * chy - cm * qx * qy
            cyz += -chy * qz - qy * chz - cm * qy * qz
            cxz += -chx * qz - qx * chz - cm * qx * qz
            chx += cm * qx
            chy += cm * qy
            chz += cm * qz
            m += cm
            hx += chx
            hy += chy
            hz += chz
            ixx += cxx
            iyy += cyy
            izz += czz
            ixy += cxy
            iyz += cyz
            ixz += cxz
        work[o], work[o + 1], work[o + 2], work[o + 3] = m, hx, hy, hz
        work[o + 4], work[o + 5], work[o + 6], work[o + 7], work[o + 8], work[o + 9] = ixx, iyy, izz, ixy, iyz, ixz
        # unit rate of joint j: omega = u, velocity of O_j = u x p*
        ca, sa = p[b], p[b + 1]
        px, py, pz = p[b + 3], p[b + 4], p[b + 5]
        vx, vy, vz = _cross(0.0, sa, ca, px, py, pz)
        c1x, c1y, c1z = _cross(0.0, sa, ca, hx, hy, hz)
        fx, fy, fz = m * vx + c1x, m * vy + c1y, m * vz + c1z
        c2x, c2y, c2z = _cross(hx, hy, hz, vx, vy, vz)
        c3x, c3y, c3z = _cross(px, py, pz, fx, fy, fz)
        mx = ixy * sa + ixz * ca + c2x + c3x
        my = iyy * sa + iyz * ca + c2y + c3y
        mz = iyz * sa + izz * ca + c2z + c3z
        mat[j, j] = sa * my + ca * mz + p[b + 16]
        for i in range(j - 1, -1, -1):  # carry the force to joint i's axis
            bi = HEADER + STRIDE * i
            bn = bi + STRIDE
            ct, st = work[WORK_STRIDE * (i + 1)], work[WORK_STRIDE * (i + 1) + 1]
            fx, fy, fz = _rot(ct, st, p[bn], p[bn + 1], fx, fy, fz)
            mx, my, mz = _rot(ct, st, p[bn], p[bn + 1], mx, my, mz)
            cx, cy, cz = _cross(p[bi + 3], p[bi + 4], p[bi + 5], fx, fy, fz)
            mx += cx
            my += cy
            mz += cz
            v = p[bi + 1] * my + p[bi] * mz
            mat[i, j] = v
            mat[j, i] = v


@loop_kernel
def forward_dynamics(
    q: np.ndarray, qd: np.ndarray, tau: np.ndarray, p: np.ndarray, work: np.ndarray, qdd: np.ndarray
) -> None:
    """Write ``q'' = M(q)^-1 (tau - C(q, q') q' - G(q))`` into ``qdd`` (contract: :mod:`.base`).

    Parameters
    ----------
    q, qd : ndarray, shape (n,)
        Joint positions (rad) and velocities (rad/s).
    tau : ndarray, shape (n,)
        Net joint torque ``u + d - F(q')``, N m.
    p : ndarray
        :func:`~.serial_dh.parameters`.
    work : ndarray, shape (:func:`~.serial_dh.work_size`,)
        Scratch.
    qdd : ndarray, shape (n,)
        Receives the joint accelerations, rad/s^2.
    """
    n = qdd.shape[0]
    base = WORK_STRIDE * n
    mat = work[base : base + n * n].reshape((n, n))
    bias = work[base + n * n : base + n * n + n]
    _newton_euler(q, qd, qd, False, p, work, bias)
    _composite_inertia(p, work, n, mat)
    # Cholesky M = L L^T in the lower triangle, then two triangular solves
    for j in range(n):
        s = mat[j, j]
        for k in range(j):
            s -= mat[j, k] * mat[j, k]
        d = np.sqrt(s)
        mat[j, j] = d
        inv = 1.0 / d
        for i in range(j + 1, n):
            s = mat[i, j]
            for k in range(j):
                s -= mat[i, k] * mat[j, k]
            mat[i, j] = s * inv
    for i in range(n):
        s = tau[i] - bias[i]
        for k in range(i):
            s -= mat[i, k] * qdd[k]
        qdd[i] = s / mat[i, i]
    for i in range(n - 1, -1, -1):
        s = qdd[i]
        for k in range(i + 1, n):
            s -= mat[k, i] * qdd[k]
        qdd[i] = s / mat[i, i]


@loop_kernel
def inverse_dynamics(
    q: np.ndarray, qd: np.ndarray, qdd: np.ndarray, p: np.ndarray, work: np.ndarray, tau: np.ndarray
) -> None:
    """Write ``tau = M(q) q'' + C(q, q') q' + G(q)`` into ``tau`` by Newton-Euler (contract: :mod:`.base`)."""
    _newton_euler(q, qd, qdd, True, p, work, tau)
