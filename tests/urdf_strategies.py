"""Random URDF files (hypothesis), written as text, for checking the URDF reader against Pinocchio (issue 19).

The generator is the project's own: a tree of 2 to 8 links, each joint's
parent any earlier link (so branches), joints revolute, continuous,
prismatic or fixed, axes in any direction and of any length (aligned ones
too, negative included), origins with rpy, inertials with their own origin
and rpy, fixed links with mass or without, links listed in a shuffled order,
locked joints, and mimic joints of locked joints. Its conditioning is
bounded: every body on a moving joint has a mass of 0.5 to 2 kg and the
inertia of a box of 5 to 30 cm, offsets are 5 to 40 cm.

Also :func:`pinocchio_model`: Pinocchio's model of a file with joints held
fixed (continuous ones as cos and sin), and :func:`to_pinocchio_q` to map
a state in ailc's order onto it by joint name.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import pinocchio as pin
from hypothesis import strategies as st

MOVING = ("revolute", "continuous", "prismatic")


@dataclass
class RandomURDF:
    """A generated file's text and what the test needs to know of it."""

    text: str
    locked: dict[str, float]  #: what the config gives as plant.locked
    pinocchio_locked: dict[str, float]  #: every joint held fixed (mimics of locked joints included)
    moving: list[str] = field(default_factory=list)  #: the joints that stay in the state


def _num(x: float) -> str:
    return repr(float(x))


def _vec(v) -> str:
    return " ".join(_num(x) for x in v)


finite = st.floats(-1.0, 1.0, allow_nan=False)
angles = st.floats(-np.pi, np.pi, allow_nan=False)


@st.composite
def axes(draw) -> list[float]:
    """A non-zero axis: aligned (with sign and length) or any direction, of any length."""
    if draw(st.booleans()):
        k = draw(st.integers(0, 2))
        v = [0.0, 0.0, 0.0]
        v[k] = draw(st.sampled_from([1.0, -1.0, 2.5, -0.3]))
        return v
    while True:
        v = [draw(finite) for _ in range(3)]
        if np.linalg.norm(v) > 0.2:
            return [x * draw(st.sampled_from([1.0, 3.0, 0.5])) for x in v]


@st.composite
def inertials(draw, massive: bool) -> str:
    if not massive and draw(st.booleans()):
        return ""  # a link without <inertial> (massless)
    m = draw(st.floats(0.5, 2.0)) if massive or draw(st.booleans()) else 0.0
    dims = [draw(st.floats(0.05, 0.3)) for _ in range(3)]
    ixx, iyy, izz = (m / 12.0 * (dims[(k + 1) % 3] ** 2 + dims[(k + 2) % 3] ** 2) for k in range(3))
    # the box's principal axes turned by a random rotation: products of inertia appear
    rot = pin.rpy.rpyToMatrix(*[draw(angles) for _ in range(3)])
    inertia = rot @ np.diag([ixx, iyy, izz]) @ rot.T
    xyz = [0.2 * draw(finite) for _ in range(3)]
    rpy = [draw(angles) for _ in range(3)]
    return (
        f'<inertial><origin xyz="{_vec(xyz)}" rpy="{_vec(rpy)}"/><mass value="{_num(m)}"/>'
        f'<inertia ixx="{_num(inertia[0, 0])}" ixy="{_num(inertia[0, 1])}" ixz="{_num(inertia[0, 2])}" '
        f'iyy="{_num(inertia[1, 1])}" iyz="{_num(inertia[1, 2])}" izz="{_num(inertia[2, 2])}"/></inertial>'
    )


@st.composite
def random_urdfs(draw, max_links: int = 8) -> RandomURDF:
    """A random URDF file (module docstring)."""
    n_links = draw(st.integers(2, max_links))
    types = ["root"] + [draw(st.sampled_from([*MOVING, "fixed"])) for _ in range(1, n_links)]
    if all(t not in MOVING for t in types[1:]):
        types[-1] = "revolute"
    parents = [-1] + [draw(st.integers(0, i - 1)) for i in range(1, n_links)]
    links = []
    for i in range(n_links):
        massive = types[i] in MOVING
        links.append(
            f'<link name="link{i}">{draw(inertials(massive))}<visual><geometry><mesh filename='
            f'"package://nowhere/meshes/link{i}.dae"/></geometry></visual></link>'
        )
    joints, moving = [], []
    for i in range(1, n_links):
        t = types[i]
        xyz = [0.05 + 0.35 * abs(draw(finite)) * s for s in (1, 1, 1)] if draw(st.booleans()) else [0.0, 0.0, 0.3]
        xyz = [x * draw(st.sampled_from([1.0, -1.0])) for x in xyz]
        rpy = [draw(angles) for _ in range(3)] if draw(st.booleans()) else [0.0, 0.0, 0.0]
        body = [f'<origin xyz="{_vec(xyz)}" rpy="{_vec(rpy)}"/>']
        body.append(f'<parent link="link{parents[i]}"/><child link="link{i}"/>')
        if t in MOVING:
            if draw(st.booleans()) or t == "prismatic":
                body.append(f'<axis xyz="{_vec(draw(axes()))}"/>')  # else the default axis 1 0 0
            if t in ("revolute", "prismatic"):
                body.append('<limit effort="50" velocity="2" lower="-1.5" upper="1.5"/>')
            elif draw(st.booleans()):
                body.append('<limit effort="20" velocity="3"/>')
            body.append(f'<dynamics damping="{_num(draw(st.floats(0, 1)))}" friction="{_num(draw(st.floats(0, 1)))}"/>')
            moving.append(f"joint{i}")
        joints.append([f"joint{i}", t, body])
    locked: dict[str, float] = {}
    for name in moving:
        if len(locked) < len(moving) - 1 and draw(st.integers(0, 3)) == 0:
            locked[name] = draw(st.floats(-1.0, 1.0))
    pin_locked = dict(locked)
    # a mimic joint of a locked joint (it follows), or a locked mimic of a moving joint
    free = [m for m in moving if m not in locked]
    if locked and len(free) >= 2 and draw(st.booleans()):
        target = draw(st.sampled_from(sorted(locked)))
        follower = draw(st.sampled_from(free))
        mult, offset = draw(st.floats(-2, 2)), draw(st.floats(-0.5, 0.5))
        for j in joints:
            if j[0] == follower:
                j[2].append(f'<mimic joint="{target}" multiplier="{_num(mult)}" offset="{_num(offset)}"/>')
        pin_locked[follower] = mult * locked[target] + offset
    elif len(free) >= 2 and draw(st.booleans()):
        target, follower = draw(st.permutations(free))[:2]
        for j in joints:
            if j[0] == follower:
                j[2].append(f'<mimic joint="{target}"/>')
        locked[follower] = pin_locked[follower] = draw(st.floats(-1.0, 1.0))
    elements = links + [f'<joint name="{n}" type="{t}">{"".join(b)}</joint>' for n, t, b in joints]
    elements = draw(st.permutations(elements))
    text = '<?xml version="1.0"?>\n<robot name="random">\n  ' + "\n  ".join(elements) + "\n</robot>\n"
    return RandomURDF(text, locked, pin_locked, [m for m in moving if m not in pin_locked])


def pinocchio_model(path, locked: dict[str, float]) -> pin.Model:
    """Pinocchio's model of the file with the ``locked`` joints held at their positions (continuous: cos, sin)."""
    model = pin.buildModelFromUrdf(str(path))
    if not locked:
        return model
    q = pin.neutral(model)
    ids = []
    for name, value in locked.items():
        jid = model.getJointId(name)
        joint = model.joints[jid]
        if joint.nq == 2:
            q[joint.idx_q : joint.idx_q + 2] = [np.cos(value), np.sin(value)]
        else:
            q[joint.idx_q] = value
        ids.append(jid)
    return pin.buildReducedModel(model, ids, q)


def to_pinocchio_q(model: pin.Model, names, q, v=None, a=None):
    """A state in ailc's order (``names``) as Pinocchio's q (continuous joints as cos, sin), v and a."""
    index = {name: k for k, name in enumerate(names)}
    qp = pin.neutral(model)
    vp, ap = np.zeros(model.nv), np.zeros(model.nv)
    for jid in range(1, model.njoints):
        joint, k = model.joints[jid], index[model.names[jid]]
        if joint.nq == 2:
            qp[joint.idx_q : joint.idx_q + 2] = [np.cos(q[k]), np.sin(q[k])]
        else:
            qp[joint.idx_q] = q[k]
        if v is not None:
            vp[joint.idx_v] = v[k]
        if a is not None:
            ap[joint.idx_v] = a[k]
    return qp, vp, ap


def velocity_order(model: pin.Model, names) -> list[int]:
    """For each of Pinocchio's velocity entries, the index of its joint in ailc's order ``names``."""
    out = [0] * model.nv
    for jid in range(1, model.njoints):
        out[model.joints[jid].idx_v] = list(names).index(model.names[jid])
    return out
