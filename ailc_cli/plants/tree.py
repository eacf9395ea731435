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
