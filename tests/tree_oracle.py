"""Pinocchio's model of a :class:`~ailc_cli.plants.tree.TreeModel`, and back: the tree dynamics' oracle (issue 19).

``to_pinocchio`` builds Pinocchio's model joint by joint from the tree's
arrays, so the compiled tree dynamics can be checked without the URDF front
end; ``from_pinocchio`` reads a model Pinocchio built from a URDF file (one
degree of freedom per joint), so the URDF front end can be checked without
the compiled dynamics. Test code: imported only by tests and benchmarks.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from ailc_cli.plants.tree import PRISMATIC, REVOLUTE, TreeModel


def is_depth_first(parent: np.ndarray) -> bool:
    """Whether bodies are numbered depth first: each body's parent is the previous body or one of its ancestors.

    Pinocchio's algorithms (``crba``, ``aba``) need this order (a joint's
    subtree is a contiguous block of velocity indices) and give wrong answers
    without an error otherwise; ``parent[j] < j`` alone allows any order.
    """
    for j in range(1, len(parent)):
        i = j - 1
        while i >= 0 and i != parent[j]:
            i = int(parent[i])
        if i != parent[j]:
            return False
    return True


def depth_first(tree: TreeModel) -> TreeModel:
    """The same tree with its bodies renumbered depth first (children in their order), for :func:`to_pinocchio`.

    Joints keep their names: compare by name.
    """
    n = tree.n_joints
    order: list[int] = []
    stack = [j for j in range(n) if tree.parent[j] < 0][::-1]
    while stack:
        j = stack.pop()
        order.append(j)
        stack.extend([k for k in range(n) if tree.parent[k] == j][::-1])
    new = {old: i for i, old in enumerate(order)}
    idx = np.array(order, dtype=np.int64)
    per_body = ("joint_type", "rotation", "translation", "axis", "mass", "com", "inertia")
    return TreeModel(
        **{
            **tree.__dict__,
            **{name: np.asarray(getattr(tree, name))[idx] for name in per_body},
            "joint_names": tuple(tree.joint_names[j] for j in order),
            "parent": np.array([new[int(tree.parent[j])] if tree.parent[j] >= 0 else -1 for j in order]),
            "body_links": tuple(tree.body_links[j] for j in order) if tree.body_links else (),
            "frames": {},
            **{
                name: np.asarray(getattr(tree, name))[idx]
                for name in ("lower", "upper", "velocity", "effort", "damping", "friction", "continuous")
                if len(getattr(tree, name)) == n
            },
        }
    )


def to_pinocchio(tree: TreeModel) -> pin.Model:
    """Pinocchio's model of ``tree``: joint ``j`` is Pinocchio's joint ``j + 1``, named ``tree.joint_names[j]``.

    Raises
    ------
    ValueError
        If the bodies are not numbered depth first (:func:`is_depth_first`;
        renumber with :func:`depth_first`), where Pinocchio would be wrong.
    """
    if not is_depth_first(np.asarray(tree.parent)):
        raise ValueError(f"parents {list(tree.parent)} are not depth first: Pinocchio needs depth_first(tree)")
    model = pin.Model()
    model.gravity = pin.Motion(np.concatenate([tree.gravity, np.zeros(3)]))
    for j in range(tree.n_joints):
        axis = np.asarray(tree.axis[j], dtype=float)
        if tree.joint_type[j] == REVOLUTE:
            joint = pin.JointModelRevoluteUnaligned(axis)
        elif tree.joint_type[j] == PRISMATIC:
            joint = pin.JointModelPrismaticUnaligned(axis)
        else:
            raise ValueError(f"joint type {tree.joint_type[j]}")
        placement = pin.SE3(np.asarray(tree.rotation[j], dtype=float), np.asarray(tree.translation[j], dtype=float))
        jid = model.addJoint(int(tree.parent[j]) + 1, joint, placement, tree.joint_names[j])
        inertia = pin.Inertia(float(tree.mass[j]), np.asarray(tree.com[j], dtype=float), np.asarray(tree.inertia[j]))
        model.appendBodyToJoint(jid, inertia, pin.SE3.Identity())
    return model


def _axis(joint: pin.JointModel) -> tuple[int, np.ndarray]:
    name = joint.shortname()
    for prefix, code in (("JointModelR", REVOLUTE), ("JointModelP", PRISMATIC)):
        if name in (f"{prefix}X", f"{prefix}Y", f"{prefix}Z"):
            return code, np.eye(3)["XYZ".index(name[-1])]
    if name == "JointModelRevoluteUnaligned":
        return REVOLUTE, np.asarray(joint.extract().axis, dtype=float)
    if name == "JointModelPrismaticUnaligned":
        return PRISMATIC, np.asarray(joint.extract().axis, dtype=float)
    raise ValueError(f"{name}: only one-degree-of-freedom revolute and prismatic joints")


def from_pinocchio(model: pin.Model) -> TreeModel:
    """The tree of a Pinocchio model whose joints are all revolute or prismatic (e.g. a reduced URDF model)."""
    n = model.njoints - 1
    types, axes = zip(*(_axis(model.joints[j + 1]) for j in range(n)), strict=True) if n else ((), ())
    inertias = [model.inertias[j + 1] for j in range(n)]
    return TreeModel(
        joint_names=tuple(model.names[j + 1] for j in range(n)),
        joint_type=np.array(types, dtype=np.int64),
        parent=np.array([model.parents[j + 1] - 1 for j in range(n)], dtype=np.int64),
        rotation=np.array([model.jointPlacements[j + 1].rotation for j in range(n)]).reshape(n, 3, 3),
        translation=np.array([model.jointPlacements[j + 1].translation for j in range(n)]).reshape(n, 3),
        axis=np.array(axes, dtype=float).reshape(n, 3),
        mass=np.array([i.mass for i in inertias], dtype=float),
        com=np.array([i.lever for i in inertias], dtype=float).reshape(n, 3),
        inertia=np.array([i.inertia for i in inertias], dtype=float).reshape(n, 3, 3),
        gravity=np.asarray(model.gravity.linear, dtype=float).copy(),
    )


def reduced_urdf_model(path: str, locked: dict[str, float] | None = None) -> pin.Model:
    """Pinocchio's model of a URDF file, with the ``locked`` joints held at their positions and removed."""
    model = pin.buildModelFromUrdf(str(path))
    locked = locked or {}
    if not locked:
        return model
    q = pin.neutral(model)
    ids = []
    for name, value in locked.items():
        jid = model.getJointId(name)
        q[model.joints[jid].idx_q] = value
        ids.append(jid)
    return pin.buildReducedModel(model, ids, q)
