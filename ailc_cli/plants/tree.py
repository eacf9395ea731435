"""A kinematic tree of rigid bodies, one per moving joint: the robot as data (issue 19, spec 1).

This is the border between the URDF front end (:mod:`.urdf`, which reads a
file into a :class:`TreeModel`) and the compiled tree dynamics
(:mod:`.tree_dynamics`, which reads :func:`parameters` of one). Neither side
knows the other: a test builds Pinocchio's model from a :class:`TreeModel`
directly, and another builds it from the URDF file, so each side is checked
on its own.

Conventions (Featherstone's, over a parent array):

- Body ``j`` is carried by moving joint ``j``; ``parent[j] < j`` is the body
  it hangs from, ``-1`` for the fixed base (the URDF's root link, with every
  link fixed to it). Fixed and locked joints are merged into the body they
  hang from, so there are exactly ``n`` bodies for ``n`` moving joints, in
  the state's order (:attr:`TreeModel.joint_names`).
- Body ``j``'s frame is its joint's frame (in a URDF, the joint's child link
  frame). At ``q_j = 0`` a point ``x`` in body ``j``'s frame is at
  ``rotation[j] @ x + translation[j]`` in its parent's frame; the joint then
  moves it to ``rotation[j] @ (R(axis[j], q_j) @ x) + translation[j]``
  (revolute, continuous) or ``rotation[j] @ (x + q_j axis[j]) + translation[j]``
  (prismatic), with ``axis[j]`` a unit vector in body ``j``'s frame.
- Body ``j``'s inertia: ``mass[j]``, its centre of mass ``com[j]`` in body
  ``j``'s frame and ``inertia[j]`` (3x3, about the centre of mass, body
  ``j``'s axes), with everything fixed to it already merged in.
- ``gravity`` is the gravitational acceleration in the base frame.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

#: ``joint_type`` codes.
REVOLUTE = 0
PRISMATIC = 1


@dataclass(frozen=True)
class Frame:
    """Where a link sits: on body ``body`` (``-1``: the base) at ``rotation @ x + translation`` in that body's frame."""

    body: int
    rotation: np.ndarray
    translation: np.ndarray


@dataclass(frozen=True, eq=False)
class TreeModel:
    """A fixed-base tree of ``n`` rigid bodies on ``n`` one-degree-of-freedom joints (conventions: module docstring).

    Attributes
    ----------
    joint_names : tuple of str
        The moving joints, in the state's order (every per-joint value follows it).
    joint_type : ndarray of int, (n,)
        :data:`REVOLUTE` (revolute and continuous joints) or :data:`PRISMATIC`.
    parent : ndarray of int, (n,)
        ``parent[j] < j``, ``-1`` for the base.
    rotation, translation : ndarray, (n, 3, 3) and (n, 3)
        Body ``j``'s frame in its parent's at ``q_j = 0``.
    axis : ndarray, (n, 3)
        Unit joint axes, each in its own body's frame.
    mass, com, inertia : ndarray, (n,), (n, 3) and (n, 3, 3)
        Each body's mass (kg), centre of mass (m, body frame) and inertia about the centre of mass (kg m^2).
    gravity : ndarray, (3,)
        Gravitational acceleration in the base frame, m/s^2.
    frames : dict of str to Frame
        Every link of the source (moving, fixed, merged, massless), by name.
    body_links : tuple of str
        The link each body is named after (joint ``j``'s child link).
    lower, upper, velocity, effort, damping, friction : ndarray, (n,)
        Per joint: position limits (rad or m), velocity and effort limits,
        viscous damping and Coulomb friction as the source states them;
        ``nan`` where it states none (a continuous joint has no position limits).
    continuous : ndarray of bool, (n,)
        Which joints are continuous (their state is the angle, unbounded).
    """

    joint_names: tuple[str, ...]
    joint_type: np.ndarray
    parent: np.ndarray
    rotation: np.ndarray
    translation: np.ndarray
    axis: np.ndarray
    mass: np.ndarray
    com: np.ndarray
    inertia: np.ndarray
    gravity: np.ndarray
    frames: dict[str, Frame] = field(default_factory=dict)
    body_links: tuple[str, ...] = ()
    lower: np.ndarray = field(default_factory=lambda: np.zeros(0))
    upper: np.ndarray = field(default_factory=lambda: np.zeros(0))
    velocity: np.ndarray = field(default_factory=lambda: np.zeros(0))
    effort: np.ndarray = field(default_factory=lambda: np.zeros(0))
    damping: np.ndarray = field(default_factory=lambda: np.zeros(0))
    friction: np.ndarray = field(default_factory=lambda: np.zeros(0))
    continuous: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=bool))

    @property
    def n_joints(self) -> int:
        return len(self.joint_names)


# --- the flat parameters of the compiled tree dynamics (:mod:`.tree_dynamics`) -----------------------------

#: Entries of ``p`` before the first body: ``n``, ``gravity`` (3).
HEADER = 4
#: Per-body entries of ``p``, in this order: the parent's index (``-1``: the base) and the joint type
#: (:data:`REVOLUTE`, :data:`PRISMATIC`) as floats; the body's frame in its parent's at ``q = 0``,
#: ``rotation`` row-major (``E``, 9) and ``translation`` (``r``, 3); the unit axis (3); the inertia about the
#: body's origin in its axes: mass, first moment ``h = m c`` (3) and ``I_O = I_c + m (c.c 1 - c c^T)``
#: (6, in the order xx, yy, zz, xy, yz, xz); and an armature added to ``M``'s diagonal (0 for a URDF,
#: room for a motor's ``G^2 J_m``).
BODY_FIELDS = (
    "parent",
    "joint_type",
    *(f"E{i}{k}" for i in range(3) for k in range(3)),
    "rx",
    "ry",
    "rz",
    "ax",
    "ay",
    "az",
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
    "armature",
)
STRIDE = len(BODY_FIELDS)
#: Per-body scratch entries of ``work``: the body's frame in its parent's at ``q`` (rotation 9, origin 3),
#: its spatial velocity and acceleration (6 + 6), its Newton-Euler force (6) and its composite inertia (10).
WORK_STRIDE = 40


def parameters(tree: TreeModel) -> np.ndarray:
    """The tree as the flat ``p`` of :mod:`.tree_dynamics`: :data:`HEADER` entries, then :data:`BODY_FIELDS` per body.

    The inertia is moved to the body's origin here (``h = m c``,
    ``I_O = I_c + m (c.c 1 - c c^T)``), so that the compiled code never
    divides by a mass (a massless moving body is allowed while ``M`` stays
    positive definite), and the axis is normalised.

    Raises
    ------
    ValueError
        If a parent does not come before its child, a joint type is unknown, or an axis is zero.
    """
    n = tree.n_joints
    p = np.zeros(HEADER + STRIDE * n)
    p[0] = n
    p[1:4] = np.asarray(tree.gravity, dtype=float)
    for j in range(n):
        parent, jtype = int(tree.parent[j]), int(tree.joint_type[j])
        if not -1 <= parent < j:
            raise ValueError(f"body {j} ({tree.joint_names[j]}): parent {parent} is not in -1..{j - 1}")
        if jtype not in (REVOLUTE, PRISMATIC):
            raise ValueError(f"body {j} ({tree.joint_names[j]}): joint type {jtype} is not revolute or prismatic")
        axis = np.asarray(tree.axis[j], dtype=float)
        norm = float(np.linalg.norm(axis))
        if not norm > 0.0:
            raise ValueError(f"body {j} ({tree.joint_names[j]}): the joint axis is zero")
        m = float(tree.mass[j])
        c = np.asarray(tree.com[j], dtype=float)
        i_o = np.asarray(tree.inertia[j], dtype=float) + m * (c @ c * np.eye(3) - np.outer(c, c))
        p[HEADER + STRIDE * j : HEADER + STRIDE * (j + 1)] = [
            parent,
            jtype,
            *np.asarray(tree.rotation[j], dtype=float).reshape(9),
            *np.asarray(tree.translation[j], dtype=float),
            *(axis / norm),
            m,
            *(m * c),
            i_o[0, 0],
            i_o[1, 1],
            i_o[2, 2],
            0.5 * (i_o[0, 1] + i_o[1, 0]),
            0.5 * (i_o[1, 2] + i_o[2, 1]),
            0.5 * (i_o[0, 2] + i_o[2, 0]),
            0.0,
        ]
    return p


def work_size(n: int) -> int:
    """Scratch of :mod:`.tree_dynamics` for ``n`` bodies: :data:`WORK_STRIDE` per body, ``M`` (n^2) and the bias (n)."""
    return WORK_STRIDE * n + n * n + n
