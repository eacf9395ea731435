"""Any serial chain of revolute joints from a standard Denavit-Hartenberg table (spec 1; issue "Open the engine").

The parameters and their meanings are robotics-toolbox-python's
(``roboticstoolbox.RevoluteDH``), so that a toolbox robot can be pasted in
(``docs/robots.md``): per link ``a``, ``alpha``, ``d``, ``offset``, ``m``,
``r`` (centre of mass in the link frame), ``I`` (inertia about the centre of
mass, axes of the link frame), ``Jm`` (motor inertia) and ``G`` (gear ratio,
``G^2 Jm`` is added to the diagonal of the inertia matrix); ``gravity`` is a
vector in the base frame. Link ``j``'s frame is at the far end of the link:
``A_j = Rz(q_j + offset_j) Tz(d_j) Tx(a_j) Rx(alpha_j)``, joint ``j`` turns
about ``z_{j-1}``. Friction is joint-side (``plant.friction``, applied by the
engine); the toolbox's motor-side ``B`` and ``Tc`` are not used.

Dynamics (all in the link frames, moments about the link origins):

- **inverse**: the recursive Newton-Euler algorithm (Luh, Walker and Paul
  1980, in the form of Corke's toolbox), with gravity as an upward
  acceleration ``-gravity`` of the base;
- **forward**: ``M(q) q'' = tau - h(q, q')`` with the bias ``h`` from the same
  Newton-Euler pass at ``q'' = 0``, ``M`` by the composite-rigid-body
  algorithm (Walker and Orin 1982, method 3) and a Cholesky solve. On the
  Puma 560 this measured about 3x faster than an articulated-body pass of
  6x6 spatial algebra compiled the same way (``benchmarks/aba_variant.py``,
  timed by ``benchmarks/bench_dynamics.py``); for chains this short the
  O(n^2) inertia and O(n^3) solve cost less than the 6x6 products.

Both compiled functions are :data:`ailc_cli.jit.loop_kernel` (no allocation,
all scratch in ``work``) and not inlined: the stepper calls them from its two
RK4 call sites and ``f(t, x)``, and inlining a function this long into all
three tripled the stepper's compile time for a call that is a small part of
a 2.5 us evaluation. Their helpers are inlined into them. The table travels in the flat ``p``
(:func:`parameters`): a header of :data:`HEADER` entries (``n``, gravity)
then :data:`STRIDE` entries per link (:data:`LINK_FIELDS`), with the link's
inertia already moved to the link origin (``h = m r`` and
``I_O = I + m (r.r 1 - r r^T)``).
"""

from __future__ import annotations

from typing import Annotated, Any, Literal

import numpy as np
from pydantic import Field, NonNegativeFloat, field_validator, model_validator

from ..config.schema import PlantConfig, Strict
from ..jit import loop_kernel, stage_block
from .base import PlantKind

#: Entries of ``p`` before the first link: ``n``, ``gravity`` (3).
HEADER = 4
#: Per-link entries of ``p``, in this order.
LINK_FIELDS = (
    "cos_alpha",
    "sin_alpha",
    "offset",
    "px",
    "py",
    "pz",
    "m",
    "hx",
    "hy",
    "hz",
    "Ixx",
    "Iyy",
    "Izz",
    "Ixy",
    "Iyz",
    "Ixz",
    "G2Jm",
)
STRIDE = len(LINK_FIELDS)
#: Per-link scratch entries of ``work``: cos/sin of the joint angle, the link's
#: Newton-Euler force and moment (6), and its composite inertia (10).
WORK_STRIDE = 18

Vector3 = Annotated[list[float], Field(min_length=3, max_length=3)]


class Link(Strict):
    """One revolute link of a standard DH table, robotics-toolbox-python's names and meanings, SI units."""

    a: float = Field(0.0, description="link length: distance along x_j from z_{j-1} to z_j, m")
    alpha: float = Field(0.0, description="link twist: angle about x_j from z_{j-1} to z_j, rad")
    d: float = Field(0.0, description="link offset: distance along z_{j-1}, m")
    offset: float = Field(0.0, description="joint angle offset: theta_j = q_j + offset, rad")
    m: NonNegativeFloat = Field(0.0, description="link mass, kg")
    r: Vector3 = Field(default_factory=lambda: [0.0, 0.0, 0.0], description="centre of mass in the link frame j, m")
    I: list[float] | list[list[float]] = Field(
        default_factory=lambda: [0.0, 0.0, 0.0],
        description="inertia about the centre of mass, link-frame axes, kg m^2: [Ixx, Iyy, Izz], "
        "[Ixx, Iyy, Izz, Ixy, Iyz, Ixz] (the toolbox's order) or a symmetric 3x3",
    )
    Jm: NonNegativeFloat = Field(0.0, description="motor (armature) inertia, kg m^2, motor side")
    G: float = Field(1.0, description="gear ratio; G^2 Jm is added to the diagonal of the inertia matrix")

    @model_validator(mode="before")
    @classmethod
    def _no_motor_friction(cls, data: Any) -> Any:
        if isinstance(data, dict):
            unused = [k for k in ("B", "Tc") if k in data]
            if unused:
                names, verb = (unused[0], "is") if len(unused) == 1 else ("B and Tc", "are")
                raise ValueError(
                    f"{names} (the toolbox's motor-side friction) {verb} not used here; friction is joint-side: "
                    "remove it and give plant.friction.viscous (Fv = G^2 B) and plant.friction.coulomb "
                    "(Fc = |G| Tc) instead (docs/robots.md)"
                )
            if "qlim" in data:
                raise ValueError("qlim (joint limits) is not part of the dynamics; remove it")
        return data

    @field_validator("I")
    @classmethod
    def _inertia_shape(cls, value: Any) -> Any:
        inertia_matrix(value)  # raises ValueError naming the problem
        return value

    @property
    def inertia(self) -> np.ndarray:
        """``I`` as a symmetric 3x3 array, kg m^2."""
        return inertia_matrix(self.I)


def inertia_matrix(value: Any) -> np.ndarray:
    """A link inertia given as 3, 6 (toolbox order ``Ixx Iyy Izz Ixy Iyz Ixz``) or 3x3 values, as a 3x3 array.

    Raises
    ------
    ValueError
        For another shape, an asymmetric 3x3, or a matrix that is not positive semi-definite.
    """
    a = np.asarray(value, dtype=float)
    if a.shape == (3,):
        mat = np.diag(a)
    elif a.shape == (6,):
        xx, yy, zz, xy, yz, xz = a
        mat = np.array([[xx, xy, xz], [xy, yy, yz], [xz, yz, zz]])
    elif a.shape == (3, 3):
        mat = a
        if not np.allclose(mat, mat.T, rtol=1e-12, atol=1e-12):
            raise ValueError(f"the 3x3 inertia {a.tolist()} is not symmetric; give a symmetric matrix")
    else:
        raise ValueError(
            f"I has shape {a.shape}; give 3 values [Ixx, Iyy, Izz], 6 values [Ixx, Iyy, Izz, Ixy, Iyz, Ixz] "
            "or a symmetric 3x3 (kg m^2, about the centre of mass)"
        )
    if not np.all(np.isfinite(mat)):
        raise ValueError("I must be finite")
    eig = np.linalg.eigvalsh(mat)
    if eig[0] < -1e-12 * max(1.0, float(np.abs(eig).max())):
        raise ValueError(
            f"the inertia {mat.tolist()} has a negative principal moment ({eig[0]:.3g}); "
            "an inertia about the centre of mass is positive semi-definite"
        )
    return mat


def _paper_arm() -> list[Link]:
    """The paper's two-link arm (spec 8) as a DH table: it moves in the base x-y plane."""
    return [
        Link(a=1.0, m=10.0, r=[-0.5, 0.0, 0.0], I=[0.0, 0.0, 0.83]),
        Link(a=0.5, m=5.0, r=[-0.25, 0.0, 0.0], I=[0.0, 0.0, 0.3]),
    ]


class SerialDH(PlantConfig):
    """A serial chain of revolute joints from a standard DH table (``docs/robots.md``).

    The default table is the paper's two-link arm (spec 8), whose plane is
    the base x-y plane: the default gravity (along -z) does not act on it, as
    in ``two_link_planar``'s default horizontal plane.
    """

    kind: Literal["serial_dh"] = "serial_dh"
    links: list[Link] = Field(
        default_factory=_paper_arm, min_length=1, description="the DH table, base to tip, one block per revolute joint"
    )
    gravity: Vector3 = Field(
        default_factory=lambda: [0.0, 0.0, -9.81], description="gravitational acceleration in the base frame, m/s^2"
    )

    @property
    def n_joints(self) -> int:
        return len(self.links)

    @model_validator(mode="after")
    def _invertible(self) -> SerialDH:
        # A joint that moves nothing (no mass, inertia or motor beyond it) makes
        # M singular and the loop would produce NaN: say which one.
        n = len(self.links)
        for j in range(n):
            tail = self.links[j:]
            if (
                all(lk.m == 0.0 and not np.any(lk.inertia) for lk in tail)
                and self.links[j].G ** 2 * self.links[j].Jm == 0.0
            ):
                which = f"links {j + 1}..{n} have" if j + 1 < n else f"link {j + 1} has"
                raise ValueError(
                    f"joint {j + 1} moves nothing: {which} no mass or inertia and link {j + 1} no motor inertia "
                    "(G^2 Jm), so the inertia matrix is singular; give them m, I or Jm"
                )
        return self


def parameters(plant: SerialDH) -> np.ndarray:
    """The table as the flat ``p``: :data:`HEADER` entries then :data:`LINK_FIELDS` per link."""
    n = plant.n_joints
    p = np.zeros(HEADER + STRIDE * n)
    p[0] = n
    p[1:4] = plant.gravity
    for j, lk in enumerate(plant.links):
        r = np.asarray(lk.r, dtype=float)
        i_o = lk.inertia + lk.m * (r @ r * np.eye(3) - np.outer(r, r))  # parallel axes: about the link origin
        ca, sa = np.cos(lk.alpha), np.sin(lk.alpha)
        p[HEADER + STRIDE * j : HEADER + STRIDE * (j + 1)] = [
            ca,
            sa,
            lk.offset,
            lk.a,
            lk.d * sa,
            lk.d * ca,
            lk.m,
            *(lk.m * r),
            i_o[0, 0],
            i_o[1, 1],
            i_o[2, 2],
            i_o[0, 1],
            i_o[1, 2],
            i_o[0, 2],
            lk.G**2 * lk.Jm,
        ]
    return p


def work_size(plant: SerialDH) -> int:
    """Scratch: :data:`WORK_STRIDE` per link, the inertia matrix (n^2) and the bias (n)."""
    n = plant.n_joints
    return WORK_STRIDE * n + n * n + n


# ------------------------------------------------------------------ compiled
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
        :func:`parameters`.
    work : ndarray, shape (:func:`work_size`,)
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


#: The registry entry of this kind (:func:`ailc_cli.plants.register_plant`).
def with_payload(plant: SerialDH, mass: float) -> SerialDH:
    """The chain with a point mass ``mass`` (kg) at the origin of the last DH frame (B4).

    The last link's mass, centre of mass and inertia about the new centre
    (parallel axes), as robotics-toolbox-python's ``payload`` does.
    """
    last = plant.links[-1]
    m = last.m + mass
    r = np.asarray(last.r, dtype=float)
    r_new = last.m * r / m
    d = r - r_new
    inertia = (
        last.inertia
        + last.m * (d @ d * np.eye(3) - np.outer(d, d))
        + mass * (r_new @ r_new * np.eye(3) - np.outer(r_new, r_new))
    )
    link = last.model_copy(update={"m": m, "r": [float(v) for v in r_new], "I": inertia.tolist()})
    return plant.model_copy(update={"links": [*plant.links[:-1], link]})


def scale_inertia(plant: SerialDH, factor: float) -> SerialDH:
    """Every link's mass, inertia and motor inertia scaled by ``factor`` (B3's model error)."""
    links = [
        lk.model_copy(update={"m": lk.m * factor, "I": (lk.inertia * factor).tolist(), "Jm": lk.Jm * factor})
        for lk in plant.links
    ]
    return plant.model_copy(update={"links": links})


KIND = PlantKind(
    name="serial_dh",
    config=SerialDH,
    parameters=parameters,
    work_size=work_size,
    forward_dynamics=forward_dynamics,
    inverse_dynamics=inverse_dynamics,
    description="serial chain of revolute joints from a standard DH table, robotics-toolbox names (docs/robots.md)",
    with_payload=with_payload,
    scale_inertia=scale_inertia,
)
