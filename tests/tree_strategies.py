"""The project's hypothesis strategy of kinematic trees (issue 19): random :class:`~ailc_cli.plants.tree.TreeModel` s.

``trees()`` draws fixed-base trees of revolute and prismatic joints with
branches (each body's parent is any earlier body or the base), axes in any
direction, joint frames with any roll-pitch-yaw, centres of mass off the
joint and inertias with their own principal axes. Conditioning is bounded
so that a comparison at 1e-10 is meaningful: masses in [0.5, 5] kg,
principal moments in [0.005, 0.2] kg m^2 built from a mass distribution (so
they satisfy the triangle inequality), offsets of 0.1-0.6 m and centres of
mass within 0.3 m of the joint.

Test code, shared by the tree dynamics' tests and the URDF reader's (which
may write a drawn tree out as a URDF file and read it back).
"""

from __future__ import annotations

import numpy as np
from hypothesis import strategies as st

from ailc_cli.plants.tree import PRISMATIC, REVOLUTE, Frame, TreeModel


def rpy_matrix(roll: float, pitch: float, yaw: float) -> np.ndarray:
    """URDF's ``R = Rz(yaw) Ry(pitch) Rx(roll)``."""
    cr, sr, cp, sp, cy, sy = np.cos(roll), np.sin(roll), np.cos(pitch), np.sin(pitch), np.cos(yaw), np.sin(yaw)
    rz = np.array([[cy, -sy, 0.0], [sy, cy, 0.0], [0.0, 0.0, 1.0]])
    ry = np.array([[cp, 0.0, sp], [0.0, 1.0, 0.0], [-sp, 0.0, cp]])
    rx = np.array([[1.0, 0.0, 0.0], [0.0, cr, -sr], [0.0, sr, cr]])
    return rz @ ry @ rx


_angle = st.floats(-np.pi, np.pi, allow_nan=False)
_rpy = st.tuples(_angle, _angle, _angle)


@st.composite
def unit_vectors(draw: st.DrawFn) -> np.ndarray:
    """A unit 3-vector: a coordinate axis (either sign) half the time, else any direction."""
    if draw(st.booleans()):
        return np.eye(3)[draw(st.integers(0, 2))] * draw(st.sampled_from([1.0, -1.0]))
    lat = draw(st.floats(-np.pi / 2, np.pi / 2))
    lon = draw(_angle)
    return np.array([np.cos(lat) * np.cos(lon), np.cos(lat) * np.sin(lon), np.sin(lat)])


@st.composite
def offsets(draw: st.DrawFn, low: float = 0.1, high: float = 0.6) -> np.ndarray:
    """A vector of length in ``[low, high]`` in any direction."""
    return draw(unit_vectors()) * draw(st.floats(low, high))


@st.composite
def inertias(draw: st.DrawFn) -> np.ndarray:
    """An inertia about the centre of mass: principal moments ``b+c, a+c, a+b`` (a, b, c >= 0.0025), any axes."""
    a, b, c = (draw(st.floats(0.0025, 0.1)) for _ in range(3))
    rot = rpy_matrix(*draw(_rpy))
    return rot @ np.diag([b + c, a + c, a + b]) @ rot.T


@st.composite
def trees(
    draw: st.DrawFn, min_joints: int = 1, max_joints: int = 7, prismatic: bool = True, gravity: bool = True
) -> TreeModel:
    """A random fixed-base tree (module docstring); ``prismatic=False`` draws revolute joints only."""
    n = draw(st.integers(min_joints, max_joints))
    parent = np.array([-1] + [draw(st.integers(-1, j - 1)) for j in range(1, n)], dtype=np.int64)
    joint_type = np.array(
        [draw(st.sampled_from([REVOLUTE, REVOLUTE, PRISMATIC])) if prismatic else REVOLUTE for _ in range(n)],
        dtype=np.int64,
    )
    rotation = np.array([rpy_matrix(*draw(_rpy)) for _ in range(n)])
    translation = np.array([draw(offsets()) for _ in range(n)])
    axis = np.array([draw(unit_vectors()) for _ in range(n)])
    mass = np.array([draw(st.floats(0.5, 5.0)) for _ in range(n)])
    com = np.array([draw(offsets(0.0, 0.3)) for _ in range(n)])
    inertia = np.array([draw(inertias()) for _ in range(n)])
    g = draw(unit_vectors()) * 9.81 if gravity else np.zeros(3)
    names = tuple(f"joint{j + 1}" for j in range(n))
    links = tuple(f"link{j + 1}" for j in range(n))
    frames = {"base": Frame(-1, np.eye(3), np.zeros(3))}
    frames.update({links[j]: Frame(j, np.eye(3), np.zeros(3)) for j in range(n)})
    nan = np.full(n, np.nan)
    return TreeModel(
        joint_names=names,
        joint_type=joint_type,
        parent=parent,
        rotation=rotation,
        translation=translation,
        axis=axis,
        mass=mass,
        com=com,
        inertia=inertia,
        gravity=g,
        frames=frames,
        body_links=links,
        lower=nan.copy(),
        upper=nan.copy(),
        velocity=nan.copy(),
        effort=nan.copy(),
        damping=nan.copy(),
        friction=nan.copy(),
        continuous=np.zeros(n, dtype=bool),
    )
