"""Any serial chain of revolute joints from a standard or modified DH table (spec 1; issues "Open the engine", 19).

The parameters and their meanings are robotics-toolbox-python's
(``roboticstoolbox.RevoluteDH``, and ``RevoluteMDH`` with ``convention:
modified``), so that a toolbox robot can be pasted in (``docs/robots.md``):
per link ``a``, ``alpha``, ``d``, ``offset``, ``m``, ``r`` (centre of mass in
the link frame), ``I`` (inertia about the centre of mass, axes of the link
frame), ``Jm`` (motor inertia) and ``G`` (gear ratio, ``G^2 Jm`` is added to
the diagonal of the inertia matrix); ``gravity`` is a vector in the base
frame. With ``convention: standard`` (the default) link ``j``'s frame is at
the far end of the link, ``A_j = Rz(q_j + offset_j) Tz(d_j) Tx(a_j)
Rx(alpha_j)``, and joint ``j`` turns about ``z_{j-1}``. With ``convention:
modified`` (Craig's) it is on joint ``j``'s axis, ``A_j = Rx(alpha_{j-1})
Tx(a_{j-1}) Rz(q_j + offset_j) Tz(d_j)`` (link ``j`` holds ``a_{j-1}`` and
``alpha_{j-1}``, as ``RevoluteMDH``), and joint ``j`` turns about ``z_j``.
An optional ``tool`` (a fixed transform after the last frame) says where
:func:`with_payload` puts its point mass; without a payload it changes
nothing. Friction is joint-side (``plant.friction``, applied by the engine);
the toolbox's motor-side ``B`` and ``Tc`` are not used.

Dynamics (all in the link frames, moments about the link origins):

- **inverse**: the recursive Newton-Euler algorithm (Luh, Walker and Paul
  1980, in the form of Corke's toolbox), with gravity as an upward
  acceleration ``-gravity`` of the base;
- **forward**: ``M(q) q'' = tau - h(q, q')`` with the bias ``h`` from the same
  Newton-Euler pass at ``q'' = 0``, ``M`` by the composite-rigid-body
  algorithm (Walker and Orin 1982, method 3) and a Cholesky solve. On the
  Puma 560 this measured about 3x faster than an articulated-body pass of
  6x6 spatial algebra compiled the same way (the variant and its timing
  are in ``benchmarks/bench_dynamics.py``); for chains this short the
  O(n^2) inertia and O(n^3) solve cost less than the 6x6 products.

The compiled functions are in :mod:`.serial_dh_dynamics` (imported when
first used, so that the config block loads without numba). Both are :data:`ailc_cli.jit.loop_kernel` (no allocation,
all scratch in ``work``) and not inlined: the stepper calls them from its two
RK4 call sites and ``f(t, x)``, and inlining a function this long into all
three tripled the stepper's compile time for a call that is a small part of
a 2.5 us evaluation. Their helpers are inlined into them. The table travels in the flat ``p``
(:func:`parameters`): a header of :data:`HEADER` entries (``n``, gravity)
then :data:`STRIDE` entries per link (:data:`LINK_FIELDS`), with the link's
inertia already moved to the link origin (``h = m r`` and
``I_O = I + m (r.r 1 - r r^T)``).

The kernels know one row shape, the standard one: a rotation ``Rz(theta_j)``
followed by a fixed transform ``X_j`` (rotation ``Rx(alpha)``, origin
``p*`` given in the new frame). A modified chain is the same product
regrouped: ``F_1 Rz(theta_1) F_2 Rz(theta_2) ... F_n Rz(theta_n)`` with
``F_j = Rx(alpha_{j-1}) Tx(a_{j-1}) Tz(d_j)`` is ``F_1 [Rz(theta_1) F_2]
... [Rz(theta_n) 1]``. So :func:`parameters` writes a modified table as
standard-shaped rows: row ``j`` has link ``j+1``'s twist and ``p* = (a, 0,
d)`` of link ``j+1`` (none for the last row), the base transform ``F_1``
turns the gravity (only its rotation matters to a fixed base), and link
``j``'s centre of mass and inertia are moved from frame ``j`` into frame
``j`` times ``F_{j+1}``. The compiled code, and so the standard path, are
unchanged by the convention.
"""

from __future__ import annotations

from typing import Annotated, Any, Literal

import numpy as np
from pydantic import Field, NonNegativeFloat, field_validator, model_validator

from ..config.schema import PlantConfig, Strict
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
    """One revolute link of a DH table, robotics-toolbox-python's names and meanings, SI units.

    ``RevoluteDH``'s with ``convention: standard``, ``RevoluteMDH``'s with
    ``convention: modified`` (where ``a`` and ``alpha`` are Craig's
    ``a_{j-1}`` and ``alpha_{j-1}``).
    """

    a: float = Field(
        0.0,
        description="link length, m: standard, along x_j from z_{j-1} to z_j; "
        "modified (a_{j-1}), along x_{j-1} from z_{j-1} to z_j",
    )
    alpha: float = Field(
        0.0,
        description="link twist, rad: standard, about x_j from z_{j-1} to z_j; "
        "modified (alpha_{j-1}), about x_{j-1} from z_{j-1} to z_j",
    )
    d: float = Field(0.0, description="link offset, m: standard, along z_{j-1}; modified, along z_j")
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


class Tool(Strict):
    """A fixed transform after the last link frame (issue 19): the tool frame, as a URDF joint origin.

    Its origin is where :func:`with_payload` puts the payload; a point mass
    does not depend on the orientation, which is kept so that a tool can be
    copied from a URDF or the toolbox's ``tool`` whole.
    """

    xyz: Vector3 = Field(
        default_factory=lambda: [0.0, 0.0, 0.0], description="origin of the tool frame in the last link frame, m"
    )
    rpy: Vector3 = Field(
        default_factory=lambda: [0.0, 0.0, 0.0],
        description="orientation of the tool frame, rad: R = Rz(yaw) Ry(pitch) Rx(roll), as a URDF origin",
    )


class SerialDH(PlantConfig):
    """A serial chain of revolute joints from a standard or modified DH table (``docs/robots.md``).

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
    convention: Literal["standard", "modified"] = Field(
        "standard",
        description="standard DH (robotics-toolbox RevoluteDH: A_j = Rz(theta_j) Tz(d_j) Tx(a_j) Rx(alpha_j)) or "
        "modified, Craig's (RevoluteMDH: A_j = Rx(alpha_{j-1}) Tx(a_{j-1}) Rz(theta_j) Tz(d_j))",
    )
    tool: Tool | None = Field(
        None,
        description="a fixed transform after the last link frame; the payload (plant.payload) sits at its origin. "
        "Default none: the payload sits at the last frame's origin",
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
    """The table as the flat ``p``: :data:`HEADER` entries then :data:`LINK_FIELDS` per link.

    A modified table is written as the standard-shaped rows the kernels
    know (module docstring; issue 19). The tool does not enter: it only
    places the payload (:func:`with_payload`).
    """
    n = plant.n_joints
    p = np.zeros(HEADER + STRIDE * n)
    p[0] = n
    if plant.convention == "modified":
        _modified_rows(plant, p)
        return p
    p[1:4] = plant.gravity
    for j, lk in enumerate(plant.links):
        ca, sa = np.cos(lk.alpha), np.sin(lk.alpha)
        _row(p, j, ca, sa, lk.offset, (lk.a, lk.d * sa, lk.d * ca), lk.m, np.asarray(lk.r, dtype=float), lk.inertia)
        p[HEADER + STRIDE * j + STRIDE - 1] = lk.G**2 * lk.Jm
    return p


def _row(
    p: np.ndarray,
    j: int,
    ca: float,
    sa: float,
    offset: float,
    pstar: tuple[float, float, float],
    m: float,
    r: np.ndarray,
    inertia: np.ndarray,
) -> None:
    """Kernel row ``j`` but its ``G2Jm``: ``Rz(q_j + offset)`` then ``Rx(alpha)`` with origin ``pstar`` (new frame).

    ``r`` and ``inertia`` (about the centre of mass) are in the row's frame.
    """
    i_o = inertia + m * (r @ r * np.eye(3) - np.outer(r, r))  # parallel axes: about the link origin
    p[HEADER + STRIDE * j : HEADER + STRIDE * (j + 1) - 1] = [
        ca,
        sa,
        offset,
        *pstar,
        m,
        *(m * r),
        i_o[0, 0],
        i_o[1, 1],
        i_o[2, 2],
        i_o[0, 1],
        i_o[1, 2],
        i_o[0, 2],
    ]


def _modified_rows(plant: SerialDH, p: np.ndarray) -> None:
    """Craig's table as standard-shaped rows (module docstring): ``F_1`` into the gravity, ``F_{j+1}`` into row ``j``.

    Kernel frame ``j`` is Craig's frame ``j`` times ``F_{j+1} = Rx(alpha_j)
    Tx(a_j) Tz(d_{j+1})`` (link ``j+1``'s ``alpha``, ``a`` and ``d``; the
    identity after the last link), whose rotation is ``R = Rx(alpha_j)`` and
    origin ``t = (a_j, -sin(alpha_j) d_{j+1}, cos(alpha_j) d_{j+1})`` in
    Craig's frame ``j``: the centre of mass becomes ``R^T (r - t)``, the
    inertia ``R^T I R``, and the next origin, seen from the new frame, is
    ``R^T t = (a_j, 0, d_{j+1})``.
    """
    links = plant.links
    c0, s0 = np.cos(links[0].alpha), np.sin(links[0].alpha)
    gx, gy, gz = plant.gravity
    p[1:4] = [gx, c0 * gy + s0 * gz, c0 * gz - s0 * gy]  # Rx(alpha_0)^T g: the base frame F_1's rotation
    for j, lk in enumerate(links):
        if j + 1 < len(links):
            nxt = links[j + 1]
            alpha, a, d = nxt.alpha, nxt.a, nxt.d
        else:
            alpha, a, d = 0.0, 0.0, 0.0
        ca, sa = np.cos(alpha), np.sin(alpha)
        rot = np.array([[1.0, 0.0, 0.0], [0.0, ca, -sa], [0.0, sa, ca]])
        t = np.array([a, -sa * d, ca * d])
        r = rot.T @ (np.asarray(lk.r, dtype=float) - t)
        _row(p, j, ca, sa, lk.offset, (a, 0.0, d), lk.m, r, rot.T @ lk.inertia @ rot)
        p[HEADER + STRIDE * j + STRIDE - 1] = lk.G**2 * lk.Jm


def work_size(plant: SerialDH) -> int:
    """Scratch: :data:`WORK_STRIDE` per link, the inertia matrix (n^2) and the bias (n)."""
    n = plant.n_joints
    return WORK_STRIDE * n + n * n + n


def with_payload(plant: SerialDH, mass: float) -> SerialDH:
    """The chain with a point mass ``mass`` (kg) at the tool's origin, or the last DH frame's without a tool (B4).

    The last link's mass, centre of mass and inertia about the new centre
    (parallel axes), as robotics-toolbox-python's ``payload(mass, xyz)``
    does with the point ``xyz`` (the tool's origin) in the last link frame.
    """
    last = plant.links[-1]
    m = last.m + mass
    r = np.asarray(last.r, dtype=float)
    if plant.tool is None:
        r_new = last.m * r / m
        at = -r_new  # the point mass, from the new centre of mass
    else:
        xyz = np.asarray(plant.tool.xyz, dtype=float)
        r_new = (last.m * r + mass * xyz) / m
        at = xyz - r_new
    d = r - r_new
    inertia = (
        last.inertia + last.m * (d @ d * np.eye(3) - np.outer(d, d)) + mass * (at @ at * np.eye(3) - np.outer(at, at))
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


#: The registry entry of this kind (:data:`ailc_cli.registry.PLANTS`).
KIND = PlantKind(
    name="serial_dh",
    config=SerialDH,
    parameters=parameters,
    work_size=work_size,
    kernels="ailc_cli.plants.serial_dh_dynamics",
    description="serial chain of revolute joints from a standard or modified DH table, robotics-toolbox names "
    "(docs/robots.md)",
    with_payload=with_payload,
    scale_inertia=scale_inertia,
)
