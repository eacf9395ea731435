"""Any fixed-base URDF arm: the ``urdf`` plant kind (issue 19; ``docs/urdf.md``).

.. code-block:: yaml

    plant:
      kind: urdf
      path: robots/panda.urdf          # relative to the file it is written in
      locked: {panda_finger_joint1: 0.0, panda_finger_joint2: 0.0}
      gravity: [0.0, 0.0, -9.81]

The file is read by :mod:`.urdf_reader` into a :class:`~.tree.TreeModel`
(joint order, merging of fixed and locked joints, what is refused); the
compiled dynamics are the tree's (``ailc_cli.plants.tree_dynamics``, imported when the
engine first needs them), the same for every URDF arm: a second arm compiles
nothing new.

``path`` is made absolute by the loader (relative to the robot file for
``plant: {from: ...}``, to the experiment config when inline); the config
hash holds the SHA-256 of the file's bytes instead of its path
(:func:`ailc_cli.config.loader.config_hash`), so an edited URDF never reuses
old results.

What a URDF states is taken on request, resolved to numbers while the block
is validated (so that the dump and the hash hold numbers):
``friction: {viscous: from_urdf, coulomb: from_urdf}`` (each joint's
``<dynamics damping>`` and ``<dynamics friction>``, 0 where absent) and
``torque_limit: from_urdf`` (each joint's ``<limit effort>``).

Payloads (B4) and computed torque's model error (B3) act on the tree:
``with_payload`` adds a point mass at the origin of ``payload_link`` (default:
the last link of the longest chain, :func:`~.urdf_reader.build_tree`),
``scale_inertia`` scales every mass and inertia; neither is a config key
(they are private to the block copy the scenario makes). ``link_scale``
is one: a factor per link on its mass and inertia, applied before the links
are merged into bodies, for model and robustness variations a sweep can
sample (``plant.link_scale.panda_link3: {normal: [1.0, 0.05]}``, issue 22).
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import TYPE_CHECKING, Annotated, Any, Literal

import numpy as np
from pydantic import (
    BeforeValidator,
    Field,
    PositiveFloat,
    PrivateAttr,
    ValidationInfo,
    WithJsonSchema,
    field_validator,
    model_validator,
)

from ..config.schema import Friction, PlantConfig
from ..errors import ConfigIssue
from ..schedule import initial_positions, reference_at
from . import tree as tree_module
from .base import PlantKind
from .tree import TreeModel
from .urdf_reader import (
    TreeInfo,
    URDFError,
    URDFRobot,
    build_tree,
    inertia_matrix,
    read_urdf,
    resolve_locked,
    scaled,
    with_point_mass,
)

if TYPE_CHECKING:
    from ..config.diagnostics import Diagnostics
    from ..config.schema import ExperimentConfig

Vector3 = Annotated[list[float], Field(min_length=3, max_length=3)]
#: The word that takes a value from the URDF file.
FROM_URDF = "from_urdf"
#: ``cond(M)`` above this at the reference's first point is a singular inertia matrix (refused).
SINGULAR_CONDITION = 1e12


def _none_word(value: Any) -> Any:
    """The word ``none`` (YAML's and ``--set``'s) for ``None``: no torque limit."""
    return None if isinstance(value, str) and value.strip().lower() == "none" else value


_PER_JOINT_OR_WORD: dict[str, Any] = {
    "anyOf": [{"type": "number"}, {"type": "array", "items": {"type": "number"}}, {"const": FROM_URDF}]
}
#: The editors' schema of ``friction`` here: the common block's, with the word from_urdf (resolved when validated).
_FRICTION_SCHEMA: dict[str, Any] = {
    "type": "object",
    "additionalProperties": False,
    "properties": {
        "viscous": {**_PER_JOINT_OR_WORD, "default": 0.0, "description": "Fv, N m s/rad, or from_urdf"},
        "coulomb": {**_PER_JOINT_OR_WORD, "default": 0.0, "description": "Fc, N m, or from_urdf"},
    },
}
_TORQUE_SCHEMA: dict[str, Any] = {
    "anyOf": [
        {"type": "number", "exclusiveMinimum": 0},
        {"type": "array", "items": {"type": "number", "exclusiveMinimum": 0}},
        {"type": "null"},
        {"enum": ["none", FROM_URDF]},
    ]
}

_TreeKey = tuple[str, str, tuple[tuple[str, float], ...], tuple[float, ...], tuple[tuple[str, float], ...]]
_TREES: dict[_TreeKey, tuple[TreeModel, TreeInfo]] = {}


def _tree_of(
    robot: URDFRobot, locked: dict[str, float], gravity: list[float], link_scale: dict[str, float] | None = None
) -> tuple[TreeModel, TreeInfo]:
    """:func:`~.urdf_reader.build_tree`, cached by the file's path and digest, the locked joints, gravity and scales."""
    scale = tuple(sorted((link_scale or {}).items()))
    key = (robot.path, robot.sha256, tuple(sorted(locked.items())), tuple(float(g) for g in gravity), scale)
    hit = _TREES.get(key)
    if hit is None:
        if len(_TREES) >= 64:
            _TREES.pop(next(iter(_TREES)))
        hit = _TREES[key] = build_tree(robot, locked, gravity, link_scale=dict(scale))
    return hit


class URDFPlant(PlantConfig):
    """A fixed-base arm read from a URDF file (module docstring; ``docs/urdf.md``).

    The state's joints are :attr:`joint_names`: the moving joints that are
    not locked, depth first from the root link, each link's child joints in
    the order the file lists them. Every per-joint value (friction, gains,
    positions, amplitudes, limits) follows that order.
    """

    kind: Literal["urdf"] = "urdf"
    path: str = Field(
        ...,
        description="the URDF file, relative to the file this is written in (the robot file for plant.from, "
        "else the experiment config); xacro must be expanded first",
    )
    sha256: str | None = Field(
        None,
        validate_default=True,
        description="the SHA-256 of the file's bytes: filled in when validated (the resolved config and the results "
        "file record it); a config that gives one is refused when the file's bytes differ",
    )
    locked: dict[str, float] = Field(
        default_factory=dict,
        validate_default=True,
        description="joints held fixed, name: position (rad or m); they leave the state",
    )
    gravity: Vector3 = Field(
        default_factory=lambda: [0.0, 0.0, -9.81], description="gravitational acceleration in the base frame, m/s^2"
    )
    payload_link: str | None = Field(
        None,
        validate_default=True,
        description="where plant.payload's point mass sits (the link frame's origin); default: the last link of "
        "the longest chain (ailc validate names it)",
    )
    link_scale: dict[str, PositiveFloat] = Field(
        default_factory=dict,
        validate_default=True,
        description="link name: factor on that link's mass and inertia (about its own centre of mass, which stays): "
        "a model or robustness variation, e.g. sampled in a sweep as plant.link_scale.<link>; default: the file's",
    )
    friction: Annotated[Friction, WithJsonSchema(_FRICTION_SCHEMA)] = Field(
        default_factory=Friction,
        description="joint friction (spec 1), off by default; viscous and coulomb may each be from_urdf "
        "(<dynamics damping> and <dynamics friction>, resolved to numbers)",
    )
    # the generic plant.torque_limit (issue 19) is another change's; this kind adds the word from_urdf, resolved to
    # numbers before validation (_from_urdf), so the field's type is the generic one
    torque_limit: Annotated[
        PositiveFloat | list[PositiveFloat] | None, BeforeValidator(_none_word), WithJsonSchema(_TORQUE_SCHEMA)
    ] = Field(
        None,
        description="N m (N for a prismatic joint): clip the torque to [-limit, limit] after the law, before the "
        "plant and its friction; none (no limit), one value for all joints, one per joint, or from_urdf (each "
        "joint's <limit effort>, resolved to numbers)",
    )

    _added_mass: float = PrivateAttr(0.0)
    _inertia_factor: float = PrivateAttr(1.0)

    @model_validator(mode="before")
    @classmethod
    def _from_urdf(cls, data: Any) -> Any:
        """``from_urdf`` values replaced by the file's numbers (before hashing; docs/urdf.md)."""
        if not isinstance(data, dict):
            return data
        friction = data.get("friction")
        friction = friction if isinstance(friction, dict) else {}
        wants = [k for k in ("viscous", "coulomb") if friction.get(k) == FROM_URDF]
        torque = data.get("torque_limit") == FROM_URDF
        if not wants and not torque:
            return data
        data = dict(data)
        try:
            robot = read_urdf(str(data.get("path")))
            tree, _ = _tree_of(robot, dict(data.get("locked") or {}), list(data.get("gravity") or [0.0, 0.0, -9.81]))
        except (URDFError, TypeError, ValueError):
            # the path's or locked's own validator reports the problem; stand-ins keep it the only one
            if wants:
                data["friction"] = {**friction, **dict.fromkeys(wants, 0.0)}
            if torque:
                data["torque_limit"] = None
            return data
        if wants:
            values = {"viscous": tree.damping, "coulomb": tree.friction}
            data["friction"] = {**friction, **{k: [float(v) for v in values[k]] for k in wants}}
        if torque:
            effort = tree.effort
            bad = [name for name, e in zip(tree.joint_names, effort, strict=True) if not (math.isfinite(e) and e > 0)]
            if bad:
                raise URDFError(
                    f"torque_limit: from_urdf, but the joints {', '.join(repr(b) for b in bad)} state no positive "
                    "<limit effort=...>.",
                    "give plant.torque_limit as numbers, one per joint, or add the effort limits to the file.",
                )
            data["torque_limit"] = [float(e) for e in effort]
        return data

    @field_validator("path")
    @classmethod
    def _readable(cls, value: str) -> str:
        read_urdf(value)  # raises URDFError (a ValueError) naming the element and the fix
        return value

    @field_validator("sha256")
    @classmethod
    def _same_bytes(cls, value: str | None, info: ValidationInfo) -> str | None:
        path = info.data.get("path")
        if not isinstance(path, str):
            return value
        digest = read_urdf(path).sha256
        if value is not None and value != digest:
            raise URDFError(
                f"the URDF file '{path}' is not the one this config was made with: its bytes hash to "
                f"{digest[:12]}..., the config records {value[:12]}... (an edited file is another experiment).",
                "restore the file, or remove plant.sha256 to take the file as it is now (a new experiment).",
            )
        return digest

    @field_validator("locked")
    @classmethod
    def _locked_are_joints(cls, value: dict[str, float], info: ValidationInfo) -> dict[str, float]:
        path = info.data.get("path")
        if isinstance(path, str):
            resolve_locked(read_urdf(path), value)
        return value

    @field_validator("payload_link")
    @classmethod
    def _payload_link_is_a_link(cls, value: str | None, info: ValidationInfo) -> str | None:
        path, locked = info.data.get("path"), info.data.get("locked")
        if isinstance(path, str) and isinstance(locked, dict):
            tree, inf = build_tree(read_urdf(path), locked, [0.0, 0.0, 0.0], value)
            link = value if value is not None else inf.default_payload_link
            if tree.frames[link].body < 0:
                raise URDFError(
                    f"payload_link {link!r} is fixed to the base, so a payload there would move nothing.",
                    "name a link carried by a moving joint, e.g. the last link of the arm.",
                )
        return value

    @field_validator("link_scale")
    @classmethod
    def _scaled_links_move(cls, value: dict[str, float], info: ValidationInfo) -> dict[str, float]:
        path, locked, gravity = info.data.get("path"), info.data.get("locked"), info.data.get("gravity")
        if value and isinstance(path, str) and isinstance(locked, dict) and isinstance(gravity, list):
            tree, _ = _tree_of(read_urdf(path), locked, gravity, value)  # the tree the plant then uses (cached)
            fixed = [name for name in value if tree.frames[name].body < 0]
            if fixed:
                raise URDFError(
                    f"link_scale scales {', '.join(repr(f) for f in fixed[:5])}, fixed to the base (or held there "
                    "by locked joints), so the scale would change nothing.",
                    "scale links carried by a moving joint, or drop these keys.",
                )
        return value

    # ------------------------------------------------------------ the tree
    @property
    def robot(self) -> URDFRobot:
        """The parsed file (cached by path and content)."""
        return read_urdf(self.path)

    @property
    def info(self) -> TreeInfo:
        """What building the tree found: locked joints with their positions, types, masses, default payload link."""
        return _tree_of(self.robot, self.locked, self.gravity, self.link_scale)[1]

    @property
    def tree(self) -> TreeModel:
        """The tree the dynamics simulate: with this copy's payload and inertia scale, if any."""
        tree = _tree_of(self.robot, self.locked, self.gravity, self.link_scale)[0]
        if self._inertia_factor != 1.0:
            tree = scaled(tree, self._inertia_factor)
        if self._added_mass != 0.0:
            tree = with_point_mass(tree, self.payload_at, self._added_mass)
        return tree

    @property
    def payload_at(self) -> str:
        """The payload link: ``payload_link``, or the last link of the longest chain."""
        return self.payload_link if self.payload_link is not None else self.info.default_payload_link

    @property
    def joint_names(self) -> tuple[str, ...]:
        """The moving joints in the state's order (class docstring)."""
        return self.tree.joint_names

    @property
    def n_joints(self) -> int:
        return len(_tree_of(self.robot, self.locked, self.gravity)[0].joint_names)


def parameters(plant: URDFPlant) -> np.ndarray:
    """The tree as the flat ``p`` of the tree dynamics (``ailc_cli.plants.tree.parameters``)."""
    return np.asarray(tree_module.parameters(plant.tree), dtype=np.float64)


def work_size(plant: URDFPlant) -> int:
    """Scratch of the tree dynamics for the block's joint count (``ailc_cli.plants.tree.work_size``)."""
    return int(tree_module.work_size(plant.n_joints))


def with_payload(plant: URDFPlant, mass: float) -> URDFPlant:
    """The arm with a point mass ``mass`` (kg) at the origin of its payload link's frame (B4).

    A copy of the block: the mass is private to it (no config key, not hashed).
    The payload is not scaled by a later :func:`scale_inertia`.
    """
    out = plant.model_copy(deep=True)
    out._added_mass = plant._added_mass + float(mass)
    return out


def scale_inertia(plant: URDFPlant, factor: float) -> URDFPlant:
    """Every link's mass and inertia times ``factor`` (B3's model error); a copy of the block."""
    out = plant.model_copy(deep=True)
    out._inertia_factor = plant._inertia_factor * float(factor)
    return out


# -------------------------------------------------------------- the checks
def _fmt(v: float) -> str:
    return "-" if not math.isfinite(v) else f"{v:.4g}"


def _moves_nothing(tree: TreeModel) -> list[str]:
    """Joints whose subtree (their body and every body beyond) has no mass and no inertia."""
    n = tree.n_joints
    empty = [tree.mass[j] == 0.0 and not np.any(tree.inertia[j]) for j in range(n)]
    for j in range(n - 1, -1, -1):  # children come after their parent
        if not empty[j]:
            k = int(tree.parent[j])
            while k >= 0 and empty[k]:
                empty[k] = False
                k = int(tree.parent[k])
    return [tree.joint_names[j] for j in range(n) if empty[j]]


def check(cfg: ExperimentConfig, d: Diagnostics) -> None:
    """``ailc validate``'s lines for the robot, its warnings, and the refusal of a singular ``M`` at ``qd(0)``."""
    plant = cfg.plant
    assert isinstance(plant, URDFPlant)
    robot, info = plant.robot, plant.info
    tree = _tree_of(robot, plant.locked, plant.gravity, plant.link_scale)[0]
    n = tree.n_joints
    lines = d.plant_lines
    total = sum(info.link_masses.values())
    moving_mass = float(tree.mass.sum())
    lines.append(
        (
            "robot",
            f"{robot.name} ({Path(robot.path).name}, sha256 {robot.sha256[:12]}): {n} moving joints, "
            f"{len(robot.links)} links, total mass {total:.4g} kg ({moving_mass:.4g} kg moving)",
        )
    )
    unit = {"revolute": "rad", "continuous": "rad", "prismatic": "m"}
    for j, name in enumerate(tree.joint_names):
        kind = info.moving_types[j]
        limits = (
            "no position limits"
            if not math.isfinite(tree.lower[j])
            else f"[{_fmt(tree.lower[j])}, {_fmt(tree.upper[j])}] {unit[kind]}"
        )
        force = "N" if kind == "prismatic" else "N m"
        lines.append(
            (
                f"joint {j + 1}",
                f"{name}: {kind}, axis [{', '.join(f'{a:.4g}' for a in tree.axis[j])}], {limits}, "
                f"effort {_fmt(tree.effort[j])} {force}, velocity {_fmt(tree.velocity[j])} {unit[kind]}/s",
            )
        )
    if info.locked:
        lines.append(("locked", ", ".join(f"{k} = {v:g}" for k, v in info.locked.items())))
    lines.append(("link masses (kg)", ", ".join(f"{k} {v:.4g}" for k, v in info.link_masses.items())))
    if plant.link_scale:
        lines.append(
            (
                "link scale",
                ", ".join(f"{k} x{v:g} ({info.link_masses[k] * v:.4g} kg)" for k, v in plant.link_scale.items()),
            )
        )
    default = " (default: the last link of the longest chain)" if plant.payload_link is None else ""
    lines.append(("payload link", f"{plant.payload_at}{default}"))

    for link in info.triangle:
        d.warnings.append(
            ConfigIssue(
                "plant.path",
                f"the link {link!r} has principal moments that break the triangle inequality "
                "(the largest exceeds the sum of the other two): no rigid body has them.",
                "check its <inertia> (often a typo or moments about another point); the run goes ahead.",
            )
        )
    if d.errors:  # a per-joint value of the wrong length, say: the reference may not evaluate; its check says so
        return
    qd0 = np.asarray(reference_at(cfg.reference, 0.0, n)[0], dtype=float)
    m = inertia_matrix(tree, qd0)
    eig = np.linalg.eigvalsh(m) if n else np.ones(1)
    cond = float(eig[-1] / eig[0]) if eig[0] > 0 else math.inf
    if not (cond < SINGULAR_CONDITION):
        nothing = _moves_nothing(tree)
        why = (
            f"the joints {', '.join(repr(x) for x in nothing)} move no mass and no inertia (a massless moving leaf)"
            if nothing
            else "some combination of joint rates moves no mass there"
        )
        d.errors.append(
            ConfigIssue(
                "plant.path",
                f"the joint-space inertia matrix is singular at the reference's first point qd(0) "
                f"(cond(M) = {cond:.3g}): {why}, so the accelerations are undefined.",
                "give those links mass and inertia in the URDF, or lock the joints (plant.locked).",
            )
        )
        return
    lines.append(("cond(M) at qd(0)", f"{cond:.4g}"))
    for name in info.massless_bodies:
        d.warnings.append(
            ConfigIssue(
                "plant.path",
                f"the moving body of joint {name!r} has zero mass (as the Puma's first link); fine while M stays "
                "positive definite.",
                "",
            )
        )
    _check_limits(cfg, tree, d)


def _check_limits(cfg: ExperimentConfig, tree: TreeModel, d: Diagnostics) -> None:
    """Warn where the reference or an initial position leaves a joint's position limits."""
    n, sim = tree.n_joints, cfg.simulation
    lo, hi = tree.lower, tree.upper
    bounded = np.isfinite(lo) & np.isfinite(hi)
    if not bounded.any():
        return
    t = np.linspace(0.0, sim.T, 2001)
    qd = np.asarray(reference_at(cfg.reference, t, n)[0], dtype=float).reshape(len(t), n)
    for j in np.flatnonzero(bounded):
        out = (qd[:, j] < lo[j]) | (qd[:, j] > hi[j])
        if out.any():
            k = int(np.argmax(out))
            d.warnings.append(
                ConfigIssue(
                    "reference",
                    f"joint {j + 1} ({tree.joint_names[j]}) leaves its limits [{lo[j]:.4g}, {hi[j]:.4g}]: "
                    f"qd = {qd[k, j]:.4g} at t = {t[k]:.4g} s.",
                    "the simulation does not enforce limits; move the reference inside them for a realistic task.",
                )
            )
    try:
        q0 = initial_positions(cfg.initial_conditions, cfg.reference, n, sim.iterations)
    except (ValueError, IndexError):  # a schedule of the wrong shape: its own check reports it
        return
    for j in np.flatnonzero(bounded):
        bad = np.flatnonzero((q0[:, j] < lo[j]) | (q0[:, j] > hi[j]))
        if bad.size:
            d.warnings.append(
                ConfigIssue(
                    "initial_conditions",
                    f"joint {j + 1} ({tree.joint_names[j]}) starts outside its limits [{lo[j]:.4g}, {hi[j]:.4g}] "
                    f"in iteration {int(bad[0]) + 1} (q = {q0[bad[0], j]:.4g}).",
                    "start inside the limits for a realistic task (the simulation does not enforce them).",
                )
            )


#: The registry entry of this kind (:data:`ailc_cli.registry.PLANTS`).
KIND = PlantKind(
    name="urdf",
    config=URDFPlant,
    parameters=parameters,
    work_size=work_size,
    kernels="ailc_cli.plants.tree_dynamics",
    description="any fixed-base arm from a URDF file: revolute, continuous, prismatic, fixed joints (docs/urdf.md)",
    with_payload=with_payload,
    scale_inertia=scale_inertia,
    check=check,
)
