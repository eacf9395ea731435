"""A URDF file as a :class:`~.tree.TreeModel`: the front end of the ``urdf`` plant kind (issue 19).

Reading (:func:`read_urdf`):

- the bytes are parsed by lxml with entities off and no network
  (``resolve_entities=False, no_network=True``); a DOCTYPE that declares
  entities (an "entity bomb") is refused, and so is a xacro file (expand it
  first) and XML whose root is not ``<robot>``;
- ``<visual>``, ``<collision>``, ``<material>``, ``<transmission>`` and
  ``<gazebo>`` are removed before the element is handed to ``urdf_parser_py``
  (ROS's own parser, package ``urdfdom-py``): meshes are never opened, and
  ``package://`` names need not exist;
- the structure is checked: one root, every named link present, no cycle,
  no floating or planar joint, masses and inertias physical.

The parse is cached by the file's resolved path and the SHA-256 of its bytes,
so the plant's ``parameters(cfg)``, asked once per iteration, reads and
hashes the file but parses it once.

Building the tree (:func:`build_tree`), the conventions of :mod:`.tree`:

- **State order**: the moving joints (revolute, continuous, prismatic, not
  locked) depth first from the root link, a link's child joints in the order
  the file lists them. So ``parent[j] < j``; for a chain it is the chain's
  order. Pinocchio orders siblings its own way: compare joints by name.
- Fixed joints, and locked joints at their ``locked`` position, are merged
  into the body they hang from: masses add, centres of mass average, the
  inertias are rotated into the body's axes and shifted to the common
  centre of mass (parallel axes). Every link keeps its frame
  (:attr:`~.tree.TreeModel.frames`).
- A joint origin ``xyz rpy`` is ``R = Rz(yaw) Ry(pitch) Rx(roll)``, as the
  URDF specification says; so is an inertial's own origin.
- A mimic joint is accepted when it or the joint it mimics is locked: when
  the mimicked joint is locked, the mimic follows it
  (``q = multiplier q_locked + offset``) and is locked there too.

The numpy functions at the end (:func:`inertia_matrix`, :func:`gravity_torque`)
give ``M(q)`` and ``G(q)`` of a tree without the compiled kernel, for
``ailc validate`` (which must not import numba) and its checks.
"""

from __future__ import annotations

import dataclasses
import hashlib
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from .tree import PRISMATIC, REVOLUTE, Frame, TreeModel

#: Elements removed before parsing: geometry (meshes are never opened) and what simulation does not use.
IGNORED_TAGS = ("visual", "collision", "material", "transmission", "gazebo")
#: The xacro namespace: a file that uses it must be expanded first.
XACRO_NAMESPACE = "http://www.ros.org/wiki/xacro"
#: The largest URDF file read, bytes (a robot's file without meshes has a few hundred KiB).
MAX_BYTES = 64 * 2**20
#: The most links (and so joints) a URDF may have: a dual-arm robot with hands has about 100 (issue 20). Counted
#: on lxml's tree, before urdf_parser_py's much slower reading of each element.
MAX_LINKS = 1000
#: Relative tolerance of the physical checks (inertia eigenvalues, triangle inequality).
INERTIA_TOL = 1e-9


class URDFError(ValueError):
    """A URDF file the ``urdf`` plant kind refuses: ``message`` names the element, ``fix`` the remedy.

    ``str()`` is ``"<message> Fix: <fix>"``, which the config's messages split
    back into the issue's message and fix (:mod:`ailc_cli.config.messages`).
    """

    def __init__(self, message: str, fix: str) -> None:
        self.message = message
        self.fix = fix
        super().__init__(f"{message} Fix: {fix}")


# ----------------------------------------------------------------- the parse
@dataclass(frozen=True)
class URDFJoint:
    """One ``<joint>``: its origin as a rotation and a translation, its unit axis, limits and dynamics."""

    name: str
    type: str  #: revolute, continuous, prismatic or fixed
    parent: str
    child: str
    rotation: np.ndarray
    translation: np.ndarray
    axis: np.ndarray
    lower: float = math.nan
    upper: float = math.nan
    effort: float = math.nan
    velocity: float = math.nan
    damping: float = 0.0
    friction: float = 0.0
    mimic: tuple[str, float, float] | None = None  #: (joint, multiplier, offset)

    @property
    def moves(self) -> bool:
        return self.type != "fixed"


@dataclass(frozen=True)
class URDFLink:
    """One ``<link>``'s inertial: mass, centre of mass and inertia about it, both in the link's frame."""

    name: str
    mass: float
    com: np.ndarray
    inertia: np.ndarray


@dataclass(frozen=True)
class URDFRobot:
    """A parsed, structurally checked URDF file (no locked joints applied yet)."""

    name: str
    path: str
    sha256: str
    links: dict[str, URDFLink]  #: in the file's order
    joints: dict[str, URDFJoint]  #: in the file's order
    root: str
    children: dict[str, tuple[str, ...]]  #: link -> its child joints, in the file's order
    notes: tuple[str, ...] = ()  #: what urdf_parser_py reported and ailc ignores (unknown tags, attributes)


def rpy_matrix(rpy: Sequence[float]) -> np.ndarray:
    """``Rz(yaw) Ry(pitch) Rx(roll)`` of a URDF ``rpy="roll pitch yaw"``."""
    r, p, y = (float(v) for v in rpy)
    cr, sr, cp, sp, cy, sy = math.cos(r), math.sin(r), math.cos(p), math.sin(p), math.cos(y), math.sin(y)
    return np.array(
        [
            [cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
            [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
            [-sp, cp * sr, cp * cr],
        ]
    )


def axis_rotation(axis: np.ndarray, angle: float) -> np.ndarray:
    """Rotation by ``angle`` about the unit ``axis`` (Rodrigues)."""
    x, y, z = axis
    c, s = math.cos(angle), math.sin(angle)
    k = np.array([[0.0, -z, y], [z, 0.0, -x], [-y, x, 0.0]])
    out: np.ndarray = np.eye(3) + s * k + (1.0 - c) * (k @ k)
    return out


def _element(tag: str, name: str | None) -> str:
    return f'<{tag} name="{name}">' if name is not None else f"<{tag}>"


def _xml_root(data: bytes, shown: str) -> Any:
    """The root element of the file's XML, entities off; refuses entity declarations, xacro and non-URDF XML."""
    from lxml import etree  # urdf_parser_py's own dependency; only a URDF plant needs it

    parser = etree.XMLParser(resolve_entities=False, no_network=True, load_dtd=False, huge_tree=False)
    try:
        root = etree.fromstring(data, parser)
    except etree.XMLSyntaxError as exc:
        raise URDFError(
            f"'{shown}' is not well-formed XML ({exc.msg}, line {exc.lineno}), so it is not a URDF file.",
            "give the path of a URDF file (XML with a <robot> root); a xacro file must be expanded first.",
        ) from None
    if root is None:
        raise URDFError(f"'{shown}' holds no XML element.", "give the path of a URDF file (XML with a <robot> root).")
    dtd = root.getroottree().docinfo.internalDTD
    if dtd is not None and any(True for _ in dtd.iterentities()):
        raise URDFError(
            f"'{shown}' declares XML entities in its DOCTYPE ({', '.join(e.name for e in dtd.iterentities())}); "
            "ailc never expands entities (a file of nested entities can fill the memory).",
            "remove the <!DOCTYPE ...> declaration and write the values out; URDF files need no DOCTYPE.",
        )
    # before any walk of every element in Python: a file of many links costs urdf_parser_py seconds per thousand
    counts = {tag: sum(1 for _ in root.iterchildren(tag)) for tag in ("link", "joint")}
    if max(counts.values()) > MAX_LINKS or len(root) > 4 * MAX_LINKS:
        raise URDFError(
            f"'{shown}' has {counts['link']} links and {counts['joint']} joints ({len(root)} elements); ailc reads "
            f"at most {MAX_LINKS} links (a dual-arm robot with hands has about 100).",
            "give the robot's own URDF; split a scene of many robots into one file per robot.",
        )
    # a declared xacro namespace alone is common in expanded files (the Panda's): its elements or ${...} are not
    uses_xacro = any(
        isinstance(el.tag, str)
        and (el.tag.startswith("{" + XACRO_NAMESPACE + "}") or any("${" in v for v in el.attrib.values()))
        for el in root.iter()
    )
    if uses_xacro or shown.endswith(".xacro"):
        raise URDFError(
            f"'{shown}' is a xacro file (it uses xacro macros), not a plain URDF.",
            "expand it first, e.g. `xacro robot.urdf.xacro > robot.urdf` (ROS) or with the Python package "
            "xacrodoc, and give the expanded file.",
        )
    if root.tag != "robot":
        what = "an SDF file" if root.tag == "sdf" else f"XML whose root element is <{root.tag}>"
        raise URDFError(
            f"'{shown}' is {what}, not a URDF (whose root element is <robot>).",
            "give the path of a URDF file; convert other formats to URDF first.",
        )
    return root


def _vector(values: Any, default: Sequence[float]) -> np.ndarray:
    return np.array([float(v) for v in (values if values is not None else default)], dtype=float)


def _parse(data: bytes, path: str, shown: str) -> URDFRobot:
    from urdf_parser_py import urdf as urdf_model, xml_reflection  # light, but only a URDF plant needs it

    root = _xml_root(data, shown)
    for tag in IGNORED_TAGS:
        for el in list(root.iter(tag)):
            parent = el.getparent()
            if parent is not None:
                parent.remove(el)
    notes: list[str] = []
    core = xml_reflection.core
    saved = core.on_error
    core.on_error = notes.append  # unknown tags and attributes (e.g. Gazebo's <dynamics K=...>): ignored, noted
    try:
        path_obj = core.Path(urdf_model.Robot.XML_REFL.tag, tree=root.getroottree())
        robot = urdf_model.Robot.from_xml(root, path_obj)
    except Exception as exc:  # urdf_parser_py raises ParseError, ValueError, AssertionError and bare Exception
        text = " ".join(str(exc).split())
        raise URDFError(
            f"'{shown}' is not a valid URDF: urdf_parser_py says {text!r}.",
            "correct the element it names (the URDF specification: http://wiki.ros.org/urdf/XML).",
        ) from None
    finally:
        core.on_error = saved

    links: dict[str, URDFLink] = {}
    for lk in robot.links:
        if lk.name in links:
            raise URDFError(f"'{shown}' has two links named {lk.name!r}.", "give every <link> its own name.")
        links[lk.name] = _link(lk, shown)
    joints: dict[str, URDFJoint] = {}
    for jt in robot.joints:
        if jt.name in joints:
            raise URDFError(f"'{shown}' has two joints named {jt.name!r}.", "give every <joint> its own name.")
        joints[jt.name] = _joint(jt, shown)
    if not links:
        raise URDFError(f"'{shown}' has no <link>.", "give a URDF file that describes a robot.")

    if not any(j.moves for j in joints.values()):
        raise URDFError(
            f"'{shown}' has no moving joint (revolute, continuous or prismatic): nothing to simulate.",
            "give the URDF of an arm; a fixed joint holds two links together, it does not move.",
        )
    children: dict[str, list[str]] = {name: [] for name in links}
    parent_of: dict[str, str] = {}
    for jt in joints.values():
        for end in (jt.parent, jt.child):
            if end not in links:
                raise URDFError(
                    f"{_element('joint', jt.name)} names the link {end!r}, which the file does not define.",
                    f'add <link name="{end}"> or correct the joint\'s <parent>/<child>.',
                )
        if jt.child in parent_of:
            raise URDFError(
                f"the link {jt.child!r} is the child of two joints, {parent_of[jt.child]!r} and {jt.name!r} "
                "(a closed chain).",
                "ailc simulates trees: keep one of the joints, or make the loop's closure a separate constraint.",
            )
        parent_of[jt.child] = jt.name
        children[jt.parent].append(jt.name)
    roots = [name for name in links if name not in parent_of]
    if not roots:
        raise URDFError(
            f"'{shown}' has no root link: every link is some joint's child, so the joints form a cycle.",
            "remove the joint that closes the cycle; a URDF is a tree from one root link.",
        )
    if len(roots) > 1:
        raise URDFError(
            f"'{shown}' has {len(roots)} root links ({', '.join(repr(r) for r in roots[:5])}): links that no "
            "joint connects to the rest.",
            "connect every link to the tree by a joint (a fixed one will do), or remove the unconnected links.",
        )
    reached = set()
    todo = [roots[0]]
    while todo:
        name = todo.pop()
        reached.add(name)
        todo.extend(joints[j].child for j in children[name])
    cut = [name for name in links if name not in reached]
    if cut:
        raise URDFError(
            f"the links {', '.join(repr(c) for c in cut[:5])} form a cycle of joints apart from the root {roots[0]!r}.",
            "remove the joint that closes the cycle; a URDF is a tree from one root link.",
        )
    return URDFRobot(
        name=str(robot.name),
        path=path,
        sha256=hashlib.sha256(data).hexdigest(),
        links=links,
        joints=joints,
        root=roots[0],
        children={k: tuple(v) for k, v in children.items()},
        notes=tuple(notes),
    )


def _link(lk: Any, shown: str) -> URDFLink:
    where = _element("link", lk.name)
    inertial = lk.inertial
    if inertial is None:
        return URDFLink(lk.name, 0.0, np.zeros(3), np.zeros((3, 3)))
    mass = float(inertial.mass)
    if not math.isfinite(mass) or mass < 0.0:
        raise URDFError(
            f"{where} has the mass {mass:g} kg; a mass is a finite number >= 0.",
            "correct its <inertial><mass value=...>.",
        )
    origin = inertial.origin
    xyz = _vector(origin.xyz if origin is not None else None, (0.0, 0.0, 0.0))
    rot = rpy_matrix(origin.rpy if origin is not None and origin.rpy is not None else (0.0, 0.0, 0.0))
    if inertial.inertia is None:
        local = np.zeros((3, 3))
    else:
        local = np.array(inertial.inertia.to_matrix(), dtype=float)
    if not np.all(np.isfinite(local)) or not np.all(np.isfinite(xyz)):
        raise URDFError(f"{where} has an inertial that is not finite.", "give finite numbers in its <inertial>.")
    eig = np.linalg.eigvalsh(local)
    if eig[0] < -INERTIA_TOL * max(1e-12, float(np.abs(eig).max())):
        raise URDFError(
            f"{where} has an inertia that is not positive semi-definite (principal moments "
            f"{', '.join(f'{e:.4g}' for e in eig)} kg m^2): no body has it.",
            "correct its <inertia ixx=... ixy=...> (about the centre of mass); check the signs of the products.",
        )
    return URDFLink(lk.name, mass, xyz, rot @ local @ rot.T)


def _joint(jt: Any, shown: str) -> URDFJoint:
    where = _element("joint", jt.name)
    kind = str(jt.type)
    if kind in ("floating", "planar"):
        dof = "six" if kind == "floating" else "three"
        raise URDFError(
            f'{where} is of type="{kind}" ({dof} degrees of freedom): ailc simulates fixed-base arms of '
            "one-degree-of-freedom joints.",
            "make it fixed (the arm bolted to its base) or remove it, so that the arm's base link is the root.",
        )
    if kind not in ("revolute", "continuous", "prismatic", "fixed"):
        raise URDFError(
            f'{where} has the type "{kind}".', "use revolute, continuous, prismatic or fixed (the URDF joint types)."
        )
    origin = jt.origin
    xyz = _vector(origin.xyz if origin is not None else None, (0.0, 0.0, 0.0))
    rot = rpy_matrix(origin.rpy if origin is not None and origin.rpy is not None else (0.0, 0.0, 0.0))
    axis = _vector(jt.axis, (1.0, 0.0, 0.0))  # the URDF default axis
    norm = float(np.linalg.norm(axis))
    if kind != "fixed" and not (math.isfinite(norm) and norm > 1e-12):
        raise URDFError(f"{where} has the axis {axis.tolist()}, of length 0.", "give its <axis xyz=...> a direction.")
    if not (np.all(np.isfinite(xyz)) and np.all(np.isfinite(rot))):
        raise URDFError(f"{where} has an origin that is not finite.", "give finite numbers in its <origin>.")
    lim, dyn, mimic = jt.limit, jt.dynamics, jt.mimic

    def num(v: Any, default: float = math.nan) -> float:
        return float(v) if v is not None else default

    lower = upper = math.nan
    if lim is not None and kind in ("revolute", "prismatic"):
        lower, upper = num(lim.lower, 0.0), num(lim.upper, 0.0)
    return URDFJoint(
        name=str(jt.name),
        type=kind,
        parent=str(jt.parent),
        child=str(jt.child),
        rotation=rot,
        translation=xyz,
        axis=axis / norm if kind != "fixed" else np.array([1.0, 0.0, 0.0]),
        lower=lower,
        upper=upper,
        effort=num(lim.effort) if lim is not None else math.nan,
        velocity=num(lim.velocity) if lim is not None else math.nan,
        damping=num(dyn.damping, 0.0) if dyn is not None else 0.0,
        friction=num(dyn.friction, 0.0) if dyn is not None else 0.0,
        mimic=((str(mimic.joint), num(mimic.multiplier, 1.0), num(mimic.offset, 0.0)) if mimic is not None else None),
    )


_CACHE: dict[tuple[str, str], URDFRobot] = {}
_CACHE_SIZE = 32


def read_bytes(path: str | Path) -> tuple[str, bytes]:
    """The resolved path of a URDF file and its bytes; a :class:`URDFError` when it cannot be read."""
    p = Path(path)
    try:
        resolved = p.resolve()
        if resolved.is_dir():
            raise URDFError(f"'{path}' is a folder, not a URDF file.", "give the path of a .urdf file.")
        size = resolved.stat().st_size
        if size > MAX_BYTES:  # read within a budget, as every YAML and table is (issue 20)
            raise URDFError(
                f"the URDF file '{path}' has {size / 2**20:.0f} MiB; ailc reads at most {MAX_BYTES // 2**20} MiB "
                "(a robot's URDF without meshes has a few hundred KiB).",
                "give the URDF itself, without embedded data; meshes stay in their own files.",
            )
        data = resolved.read_bytes()
    except FileNotFoundError:
        raise URDFError(
            f"the URDF file '{path}' does not exist.",
            "give a path relative to the file that names it (the robot file, or the experiment config).",
        ) from None
    except OSError as exc:
        raise URDFError(f"cannot read the URDF file '{path}' ({exc.strerror or exc}).", "check the path.") from None
    return str(resolved), data


def read_urdf(path: str | Path) -> URDFRobot:
    """The parsed and checked URDF file at ``path``, cached by its resolved path and the SHA-256 of its bytes.

    Raises
    ------
    URDFError
        For a file that cannot be read, is not XML, declares entities, is
        xacro, is not a URDF, or describes no fixed-base tree of physical
        bodies (the message names the element and the fix).
    """
    resolved, data = read_bytes(path)
    key = (resolved, hashlib.sha256(data).hexdigest())
    robot = _CACHE.get(key)
    if robot is None:
        robot = _parse(data, resolved, str(path))
        if len(_CACHE) >= _CACHE_SIZE:
            _CACHE.pop(next(iter(_CACHE)))
        _CACHE[key] = robot
    return robot


# ---------------------------------------------------------------- the tree
@dataclass(frozen=True)
class TreeInfo:
    """What building the tree found beside the tree: for ``ailc validate`` and the checks."""

    locked: dict[str, float]  #: every joint held fixed, with its position (mimics of locked joints included)
    moving_types: tuple[str, ...]  #: URDF type of each moving joint, state order
    link_masses: dict[str, float]  #: every link's own mass, file order
    default_payload_link: str
    triangle: tuple[str, ...] = ()  #: links whose principal moments break the triangle inequality
    massless_bodies: tuple[str, ...] = ()  #: moving joints whose body has no mass


def resolve_locked(robot: URDFRobot, locked: Mapping[str, float]) -> dict[str, float]:
    """The joints held fixed: ``locked``, and mimic joints of locked joints at the mimicked position.

    Raises
    ------
    URDFError
        For a name that is not a joint of the file, a fixed joint, or a mimic
        joint that would move (neither it nor the joint it mimics is locked).
    """
    out: dict[str, float] = {}
    for name, value in locked.items():
        jt = robot.joints.get(name)
        if jt is None:
            moving = [j.name for j in robot.joints.values() if j.moves]
            raise URDFError(
                f"locked names {name!r}, which is not a joint of '{Path(robot.path).name}'.",
                f"name one of its moving joints ({', '.join(moving[:12])}{', ...' if len(moving) > 12 else ''}).",
            )
        if not jt.moves:
            raise URDFError(
                f"locked names {name!r}, which is a fixed joint already.", f"remove {name!r} from plant.locked."
            )
        if not math.isfinite(float(value)):
            raise URDFError(f"locked gives {name!r} the position {value!r}.", "give a finite position (rad or m).")
        out[name] = float(value)
    for jt in robot.joints.values():
        if jt.mimic is None or jt.name in out:
            continue
        target, mult, offset = jt.mimic
        if target not in robot.joints:
            raise URDFError(
                f"{_element('joint', jt.name)} mimics {target!r}, which is not a joint of the file.",
                "correct its <mimic joint=...>, or remove the <mimic>.",
            )
        if target in out:
            out[jt.name] = mult * out[target] + offset
            continue
        raise URDFError(
            f"{_element('joint', jt.name)} mimics {target!r} (q = {mult:g} q_{target} + {offset:g}), and neither "
            "is locked: ailc does not simulate coupled joints.",
            f"hold one of them fixed, e.g. plant.locked: {{{target}: 0.0}} (the mimic then follows it), or "
            "remove the <mimic> to let both move independently.",
        )
    if all(j.name in out for j in robot.joints.values() if j.moves):
        raise URDFError(
            f"no joint of '{Path(robot.path).name}' moves: every moving joint is locked (mimics included).",
            "leave at least one revolute, continuous or prismatic joint out of plant.locked.",
        )
    return out


def _merged(parts: list[tuple[float, np.ndarray, np.ndarray]]) -> tuple[float, np.ndarray, np.ndarray]:
    """Mass, centre of mass and inertia about it of bodies (mass, com, inertia about com) in one frame."""
    m = sum(p[0] for p in parts)
    if m <= 0.0:
        return 0.0, np.zeros(3), sum((p[2] for p in parts), np.zeros((3, 3)))
    c = sum((p[0] * p[1] for p in parts), np.zeros(3)) / m
    inertia = np.zeros((3, 3))
    for mk, ck, ik in parts:
        d = ck - c
        inertia += ik + mk * (d @ d * np.eye(3) - np.outer(d, d))
    return m, c, 0.5 * (inertia + inertia.T)


def _triangle_broken(inertia: np.ndarray) -> bool:
    eig = np.linalg.eigvalsh(inertia)
    if eig[-1] <= 0.0:
        return False
    return bool(eig[2] > eig[0] + eig[1] + INERTIA_TOL * eig[-1])


def build_tree(
    robot: URDFRobot,
    locked: Mapping[str, float],
    gravity: Sequence[float],
    payload_link: str | None = None,
    link_scale: Mapping[str, float] | None = None,
) -> tuple[TreeModel, TreeInfo]:
    """The tree of ``robot`` with the ``locked`` joints held fixed (order and merging: module docstring).

    ``link_scale`` multiplies the named links' mass and inertia (about the
    link's own centre of mass, which stays where it is) before the links are
    merged into bodies: a uniform change of the link's density (issue 22,
    sampling a URDF's masses). :attr:`TreeInfo.link_masses` keeps the file's
    masses.

    Raises
    ------
    URDFError
        From :func:`resolve_locked`, or for a ``payload_link`` or a ``link_scale`` key that is not a link of the
        file.
    """
    scale = dict(link_scale or {})
    unknown = [name for name in scale if name not in robot.links]
    if unknown:
        raise URDFError(
            f"link_scale names {', '.join(repr(u) for u in unknown[:5])}, which "
            f"{'is' if len(unknown) == 1 else 'are'} not a link of '{Path(robot.path).name}'.",
            f"name links of the file, e.g. {next(reversed(robot.links))!r}; 'ailc validate' lists the masses.",
        )
    held = resolve_locked(robot, locked)
    order: list[str] = []  # moving joints, state order
    frames: dict[str, Frame] = {}
    body_parts: dict[int, list[tuple[float, np.ndarray, np.ndarray]]] = {}
    rot: list[np.ndarray] = []
    trans: list[np.ndarray] = []
    parent: list[int] = []
    depth: dict[str, tuple[int, int]] = {robot.root: (0, 0)}  # link -> (moving joints, joints) from the root

    frames[robot.root] = Frame(-1, np.eye(3), np.zeros(3))
    # depth first (preorder), a link's child joints in the file's order: each subtree is contiguous in the state
    stack = list(reversed(robot.children[robot.root]))
    while stack:
        jname = stack.pop()
        jt = robot.joints[jname]
        here = frames[jt.parent]
        r = here.rotation @ jt.rotation
        t = here.rotation @ jt.translation + here.translation
        moving, total = depth[jt.parent]
        if jt.moves and jname not in held:
            order.append(jname)
            parent.append(here.body)
            rot.append(r)
            trans.append(t)
            frames[jt.child] = Frame(len(order) - 1, np.eye(3), np.zeros(3))
            depth[jt.child] = (moving + 1, total + 1)
        else:
            if jt.moves:  # locked at its position
                q = held[jname]
                if jt.type == "prismatic":
                    t = t + r @ (q * jt.axis)
                else:
                    r = r @ axis_rotation(jt.axis, q)
            frames[jt.child] = Frame(here.body, r, t)
            depth[jt.child] = (moving, total + 1)
        stack.extend(reversed(robot.children[jt.child]))
    # each link's inertial into its body's frame
    for name, lk in robot.links.items():
        fr = frames[name]
        if fr.body < 0 or lk.mass == 0.0 and not np.any(lk.inertia):
            continue
        k = float(scale.get(name, 1.0))
        body_parts.setdefault(fr.body, []).append(
            (k * lk.mass, fr.rotation @ lk.com + fr.translation, k * (fr.rotation @ lk.inertia @ fr.rotation.T))
        )
    n = len(order)
    mass, com, inertia = np.zeros(n), np.zeros((n, 3)), np.zeros((n, 3, 3))
    for b in range(n):
        if b in body_parts:
            mass[b], com[b], inertia[b] = _merged(body_parts[b])
    joints = [robot.joints[j] for j in order]
    deepest = max(robot.links, key=lambda name: depth[name])  # max keeps the first of equals: the file's order
    tree = TreeModel(
        joint_names=tuple(order),
        joint_type=np.array([PRISMATIC if j.type == "prismatic" else REVOLUTE for j in joints], dtype=np.int64),
        parent=np.array(parent, dtype=np.int64),
        rotation=np.array(rot, dtype=float).reshape(n, 3, 3),
        translation=np.array(trans, dtype=float).reshape(n, 3),
        axis=np.array([j.axis for j in joints], dtype=float).reshape(n, 3),
        mass=mass,
        com=com,
        inertia=inertia,
        gravity=np.array([float(g) for g in gravity], dtype=float),
        frames=frames,
        body_links=tuple(j.child for j in joints),
        lower=np.array([j.lower for j in joints], dtype=float),
        upper=np.array([j.upper for j in joints], dtype=float),
        velocity=np.array([j.velocity for j in joints], dtype=float),
        effort=np.array([j.effort for j in joints], dtype=float),
        damping=np.array([j.damping for j in joints], dtype=float),
        friction=np.array([j.friction for j in joints], dtype=float),
        continuous=np.array([j.type == "continuous" for j in joints], dtype=bool),
    )
    info = TreeInfo(
        locked=held,
        moving_types=tuple(j.type for j in joints),
        link_masses={name: lk.mass for name, lk in robot.links.items()},
        default_payload_link=deepest,
        triangle=tuple(name for name, lk in robot.links.items() if lk.mass > 0 and _triangle_broken(lk.inertia)),
        massless_bodies=tuple(order[b] for b in range(n) if mass[b] == 0.0),
    )
    if payload_link is not None and payload_link not in frames:
        raise URDFError(
            f"payload_link names {payload_link!r}, which is not a link of '{Path(robot.path).name}'.",
            f"name one of its links, e.g. {deepest!r} (the default: the last link of the longest chain).",
        )
    return tree, info


def with_point_mass(tree: TreeModel, link: str, mass: float) -> TreeModel:
    """``tree`` with a point mass (kg) at the origin of ``link``'s frame, merged into the link's body.

    Raises
    ------
    URDFError
        When ``link`` is fixed to the base (a payload there moves nothing).
    """
    fr = tree.frames[link]
    if fr.body < 0:
        raise URDFError(
            f"payload_link {link!r} is fixed to the base, so a payload there would move nothing.",
            "name a link carried by a moving joint, e.g. the last link of the arm.",
        )
    b = fr.body
    m, c, i = _merged(
        [
            (float(tree.mass[b]), tree.com[b], tree.inertia[b]),
            (float(mass), np.asarray(fr.translation), np.zeros((3, 3))),
        ]
    )
    new_mass, new_com, new_inertia = tree.mass.copy(), tree.com.copy(), tree.inertia.copy()
    new_mass[b], new_com[b], new_inertia[b] = m, c, i
    return _replace(tree, mass=new_mass, com=new_com, inertia=new_inertia)


def scaled(tree: TreeModel, factor: float) -> TreeModel:
    """``tree`` with every mass and inertia times ``factor`` (centres of mass unchanged)."""
    return _replace(tree, mass=tree.mass * factor, inertia=tree.inertia * factor)


def _replace(tree: TreeModel, **changes: Any) -> TreeModel:
    return dataclasses.replace(tree, **changes)


# ------------------------------------------------- numpy dynamics (no numba)
def body_poses(tree: TreeModel, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Each body's frame in the base at ``q``: rotations (n, 3, 3) and origins (n, 3)."""
    n = tree.n_joints
    rw, pw = np.zeros((n, 3, 3)), np.zeros((n, 3))
    for j in range(n):
        if tree.joint_type[j] == PRISMATIC:
            r_local, p_local = tree.rotation[j], tree.translation[j] + tree.rotation[j] @ (q[j] * tree.axis[j])
        else:
            r_local, p_local = tree.rotation[j] @ axis_rotation(tree.axis[j], float(q[j])), tree.translation[j]
        i = int(tree.parent[j])
        if i < 0:
            rw[j], pw[j] = r_local, p_local
        else:
            rw[j], pw[j] = rw[i] @ r_local, rw[i] @ p_local + pw[i]
    return rw, pw


def _jacobians(tree: TreeModel, q: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Per body: the linear Jacobian of its centre of mass and its angular Jacobian (n, 3, n), and its pose."""
    n = tree.n_joints
    rw, pw = body_poses(tree, q)
    jv, jw = np.zeros((n, 3, n)), np.zeros((n, 3, n))
    for b in range(n):
        c = rw[b] @ tree.com[b] + pw[b]
        k = b
        while k >= 0:
            z = rw[k] @ tree.axis[k]
            if tree.joint_type[k] == PRISMATIC:
                jv[b, :, k] = z
            else:
                jw[b, :, k] = z
                jv[b, :, k] = np.cross(z, c - pw[k])
            k = int(tree.parent[k])
    return jv, jw, rw, pw


def inertia_matrix(tree: TreeModel, q: Sequence[float] | np.ndarray) -> np.ndarray:
    """``M(q) = sum_b m_b Jv_b^T Jv_b + Jw_b^T R_b I_b R_b^T Jw_b`` in numpy (no numba; for checks)."""
    qa = np.asarray(q, dtype=float)
    jv, jw, rw, _ = _jacobians(tree, qa)
    n = tree.n_joints
    m = np.zeros((n, n))
    for b in range(n):
        iw = rw[b] @ tree.inertia[b] @ rw[b].T
        m += tree.mass[b] * jv[b].T @ jv[b] + jw[b].T @ iw @ jw[b]
    return 0.5 * (m + m.T)


def gravity_torque(tree: TreeModel, q: Sequence[float] | np.ndarray) -> np.ndarray:
    """``G(q) = -sum_b m_b Jv_b^T g`` in numpy (no numba; for checks)."""
    qa = np.asarray(q, dtype=float)
    jv, _, _, _ = _jacobians(tree, qa)
    return -sum((tree.mass[b] * jv[b].T @ tree.gravity for b in range(tree.n_joints)), np.zeros(tree.n_joints))
