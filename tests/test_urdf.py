"""The URDF front end and the ``urdf`` plant kind (issue 19), checked against Pinocchio's parse of the same files.

The reader is checked without the compiled tree dynamics: the tree it reads
is turned into Pinocchio's model (``tree_oracle.to_pinocchio``) and compared
with Pinocchio's own model of the file (locked joints removed by
``pin.buildReducedModel``), joint by joint BY NAME, on ``M``, ``G`` and the
inverse dynamics; the numpy ``M`` and ``G`` of the reader (what ``ailc
validate`` uses, without numba) against Pinocchio too. Then the config:
paths, hashing, ``from_urdf``, payloads, and every refusal and warning of the
issue through ``ailc validate``.
"""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
import yaml
from conftest import CONFIGS, cli_output
from hypothesis import HealthCheck, given, settings
from tree_oracle import to_pinocchio
from typer.testing import CliRunner
from urdf_strategies import pinocchio_model, random_urdfs, to_pinocchio_q, velocity_order

from ailc_cli.cli import app
from ailc_cli.config.loader import config_hash, load_config
from ailc_cli.errors import ConfigError
from ailc_cli.plants import urdf as urdf_kind
from ailc_cli.plants.urdf_reader import (
    URDFError,
    build_tree,
    gravity_torque,
    inertia_matrix,
    read_urdf,
    with_point_mass,
)
from ailc_cli.registry import PLANTS

runner = CliRunner()
PANDA = CONFIGS / "robots" / "panda.urdf"
UR5 = CONFIGS / "robots" / "ur5.urdf"
FINGERS = {"panda_finger_joint1": 0.0, "panda_finger_joint2": 0.0}
G = [0.0, 0.0, -9.81]


def _sym(m: np.ndarray) -> np.ndarray:
    return np.triu(m) + np.triu(m, 1).T


def _close(a: np.ndarray, b: np.ndarray, cond: float = 1.0, tol: float = 1e-10) -> None:
    """The issue's measure: relative to the largest entry, scaled by cond(M) where that exceeds 10.

    The largest entry counts as at least 1e-3 (N m, kg m^2): a gravity load that vanishes (gravity along every
    axis) has no scale of its own, and its rounding is measured against the arm's.
    """
    scale = max(float(np.abs(b).max()), 1e-3) * max(1.0, cond / 10.0)
    assert float(np.abs(a - b).max()) <= tol * scale, (a, b)


def compare_with_pinocchio(tree, model: pin.Model, samples: int = 3, seed: int = 0) -> None:
    """``tree`` (in ailc's order) against Pinocchio's ``model`` of the same file, joints by name."""
    names = tree.joint_names
    assert sorted(model.names[1:]) == sorted(names)
    mine, ref = to_pinocchio(tree), model
    dm, dr = mine.createData(), ref.createData()
    order = velocity_order(ref, names)  # Pinocchio's velocity index -> ailc's joint index
    rng = np.random.default_rng(seed)
    n = tree.n_joints
    for _ in range(samples):
        q, v, a = rng.uniform(-1.5, 1.5, n), rng.normal(size=n), rng.normal(size=n)
        qp, vp, ap = to_pinocchio_q(ref, names, q, v, a)
        m_ref = _sym(pin.crba(ref, dr, qp))
        m_mine = np.empty_like(m_ref)
        m_mine[:, :] = _sym(pin.crba(mine, dm, q))[np.ix_(order, order)]
        cond = float(np.linalg.cond(m_ref))
        _close(m_mine, m_ref, cond)
        _close(pin.computeGeneralizedGravity(mine, dm, q)[order], pin.computeGeneralizedGravity(ref, dr, qp), cond)
        _close(pin.rnea(mine, dm, q, v, a)[order], pin.rnea(ref, dr, qp, vp, ap), cond)
        # the reader's numpy M and G (ailc validate's, no numba) against Pinocchio on the reader's tree
        _close(inertia_matrix(tree, q), _sym(pin.crba(mine, dm, q)), cond)
        _close(gravity_torque(tree, q), pin.computeGeneralizedGravity(mine, dm, q), cond)


# ------------------------------------------------------------ the shipped files
@pytest.mark.parametrize(
    ("path", "locked"),
    [
        (PANDA, FINGERS),
        (PANDA, {"panda_finger_joint1": 0.03, "panda_finger_joint2": 0.01}),
        (UR5, {}),
        (UR5, {"elbow_joint": 0.7}),  # a locked joint in the middle of the chain: merged into its parent body
    ],
    ids=["panda", "panda-fingers-open", "ur5", "ur5-elbow-locked"],
)
def test_the_shipped_files_read_as_pinocchio_reads_them(path, locked):
    tree, _ = build_tree(read_urdf(path), locked, G)
    compare_with_pinocchio(tree, pinocchio_model(path, locked))


def test_the_panda_state_order_and_the_defaults_of_its_robot():
    plant = load_config(
        data={
            "plant": {"kind": "urdf", "path": str(PANDA), "locked": FINGERS},
            "initial_conditions": {"then": "random"},
        }
    ).plant
    assert plant.joint_names == tuple(f"panda_joint{k}" for k in range(1, 8))
    assert plant.n_joints == 7
    assert plant.payload_at == "panda_hand_tcp"  # the deepest link; among equals the first of the file
    tree = plant.tree
    # the hand and both fingers are merged into joint 7's body: its mass is theirs (the flange's is 0)
    masses = read_urdf(PANDA).links
    expected = sum(masses[k].mass for k in ("panda_link7", "panda_hand", "panda_leftfinger", "panda_rightfinger"))
    assert tree.mass[6] == pytest.approx(expected, rel=1e-15)


BOX = '<inertial><mass value="1"/><inertia ixx="0.1" iyy="0.1" izz="0.1" ixy="0" ixz="0" iyz="0"/></inertial>'


def test_siblings_follow_the_file_depth_first(tmp_path):
    """State order: depth first from the root, a link's child joints in the order the file lists them."""
    text = _robot(
        """
        <link name="base"/>
        <link name="a">{BOX}</link>
        <link name="b">{BOX}</link>
        <link name="a2">{BOX}</link>
        <joint name="to_b" type="continuous"><parent link="base"/><child link="b"/><axis xyz="0 0 1"/></joint>
        <joint name="a_to_a2" type="continuous"><parent link="a"/><child link="a2"/><origin xyz="0.3 0 0"/></joint>
        <joint name="to_a" type="continuous"><parent link="base"/><child link="a"/><axis xyz="0 1 0"/></joint>
        """.replace("{BOX}", BOX)
    )
    path = tmp_path / "two_branches.urdf"
    path.write_text(text)
    tree, _ = build_tree(read_urdf(path), {}, G)
    assert tree.joint_names == ("to_b", "to_a", "a_to_a2")
    assert tree.parent.tolist() == [-1, -1, 1]
    compare_with_pinocchio(tree, pinocchio_model(path, {}))


# ---------------------------------------------------------- random URDF files
@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(robot=random_urdfs())
def test_random_urdf_files_read_as_pinocchio_reads_them(robot, tmp_path):
    """Every joint type, branches, fixed joints with mass, any axes and rpy, inertial frames, mimics of locked ones."""
    path = tmp_path / "random.urdf"
    path.write_text(robot.text)
    tree, info = build_tree(read_urdf(path), robot.locked, [0.3, -2.0, -9.81])
    assert sorted(tree.joint_names) == sorted(robot.moving)
    assert info.locked == pytest.approx(robot.pinocchio_locked)
    assert all(tree.parent[j] < j for j in range(tree.n_joints))
    model = pinocchio_model(path, robot.pinocchio_locked)
    model.gravity = pin.Motion(np.array([0.3, -2.0, -9.81, 0.0, 0.0, 0.0]))
    compare_with_pinocchio(tree, model, samples=2)


# ----------------------------------------------------------------- the config
def _robot(body: str, name: str = "r") -> str:
    return f'<?xml version="1.0"?>\n<robot name="{name}">\n{textwrap.dedent(body)}\n</robot>\n'


def _experiment(plant: dict, **extra) -> dict:
    data = {
        "name": "urdf_test",
        "plant": plant,
        "reference": {"amplitude": 0.2},
        "initial_conditions": {"then": "random", "random": {"bound": 0.0}},
        "simulation": {"T": 0.2, "t_settle": 0.1, "record_dt": 0.001, "iterations": 1},
    }
    data.update(extra)
    return data


def _write(path: Path, data: dict) -> Path:
    path.write_text(yaml.safe_dump(data))
    return path


def test_path_is_relative_to_the_file_it_is_written_in(tmp_path):
    robots = tmp_path / "robots"
    robots.mkdir()
    shutil.copy(UR5, robots / "ur5.urdf")
    _write(robots / "ur5.yaml", {"plant": {"kind": "urdf", "path": "ur5.urdf"}})  # beside the robot file
    exp = tmp_path / "exps"
    exp.mkdir()
    via_from = load_config(_write(exp / "a.yaml", _experiment({"from": "../robots/ur5.yaml"})))
    inline = load_config(_write(exp / "b.yaml", _experiment({"kind": "urdf", "path": "../robots/ur5.urdf"})))
    beside = load_config(
        _write(exp / "c.yaml", _experiment({"from": "../robots/ur5.yaml", "path": "../robots/ur5.urdf"}))
    )
    target = str((robots / "ur5.urdf").resolve())
    assert via_from.plant.path == inline.plant.path == beside.plant.path == target
    assert config_hash(via_from) == config_hash(inline) == config_hash(beside)


def test_the_config_hash_follows_the_file_bytes_not_its_name(tmp_path):
    one, two = tmp_path / "one", tmp_path / "two"
    one.mkdir()
    two.mkdir()
    shutil.copy(UR5, one / "arm.urdf")
    shutil.copy(UR5, two / "arm.urdf")
    a = load_config(_write(one / "e.yaml", _experiment({"kind": "urdf", "path": "arm.urdf"})))
    b = load_config(_write(two / "e.yaml", _experiment({"kind": "urdf", "path": "arm.urdf"})))
    assert config_hash(a) == config_hash(b)  # the same bytes elsewhere: the same experiment
    edited = (two / "arm.urdf").read_text().replace('<mass value="3.7"/>', '<mass value="3.8"/>', 1)
    assert edited != (two / "arm.urdf").read_text()
    (two / "arm.urdf").write_text(edited)
    c = load_config(_write(two / "e.yaml", _experiment({"kind": "urdf", "path": "arm.urdf"})))
    assert config_hash(c) != config_hash(a)
    assert c.plant.tree.mass[0] == pytest.approx(a.plant.tree.mass[0] + 0.1)  # the cache keys on the bytes


def test_the_parse_is_cached_by_path_and_content():
    assert read_urdf(PANDA) is read_urdf(str(PANDA))
    cfg = load_config(data=_experiment({"kind": "urdf", "path": str(PANDA), "locked": FINGERS}))
    assert cfg.plant.robot is read_urdf(PANDA)


def test_friction_and_torque_limits_from_urdf_resolve_to_numbers():
    plant = {
        "kind": "urdf",
        "path": str(PANDA),
        "locked": FINGERS,
        "friction": {"viscous": "from_urdf", "coulomb": 0.2},
        "torque_limit": "from_urdf",
    }
    cfg = load_config(data=_experiment(plant))
    assert cfg.plant.friction.viscous == [0.003] * 7  # each joint's <dynamics damping>
    assert cfg.plant.friction.coulomb == 0.2
    assert cfg.plant.torque_limit == [87.0, 87.0, 87.0, 87.0, 12.0, 12.0, 12.0]  # <limit effort>
    dumped = cfg.model_dump(mode="json")["plant"]
    assert dumped["friction"]["viscous"] == [0.003] * 7 and dumped["torque_limit"][4] == 12.0
    # an override still works: the resolved value is a number like any other
    over = load_config(data=_experiment(plant), overrides=["plant.friction.viscous=0.5"])
    assert over.plant.friction.viscous == 0.5
    coulomb = load_config(data=_experiment({**plant, "friction": {"coulomb": "from_urdf"}}))
    assert coulomb.plant.friction.coulomb == [0.0] * 7  # the Panda states friction="0.0"


def test_payload_and_inertia_scale_act_at_the_payload_link():
    cfg = load_config(data=_experiment({"kind": "urdf", "path": str(UR5), "payload_link": "tool0"}))
    kind = PLANTS.get("urdf")
    loaded = kind.with_payload(cfg.plant, 1.5)
    assert loaded.tree.mass.sum() == pytest.approx(cfg.plant.tree.mass.sum() + 1.5)
    assert cfg.plant.tree.mass.sum() == pytest.approx(
        sum(read_urdf(UR5).links[k].mass for k in read_urdf(UR5).links) - read_urdf(UR5).links["base_link"].mass
    )
    assert loaded.model_dump() == cfg.plant.model_dump()  # the payload is private to the copy: not a config key
    # Pinocchio: the same point mass appended to the joint that carries tool0, at tool0's placement
    model = pinocchio_model(UR5, {})
    frame = model.frames[model.getFrameId("tool0")]
    model.appendBodyToJoint(
        frame.parentJoint, pin.Inertia(1.5, frame.placement.translation, np.zeros((3, 3))), pin.SE3.Identity()
    )
    compare_with_pinocchio(loaded.tree, model)
    scaled = kind.scale_inertia(cfg.plant, 1.2)
    q = np.linspace(-1.0, 1.0, 6)
    _close(inertia_matrix(scaled.tree, q), 1.2 * inertia_matrix(cfg.plant.tree, q), tol=1e-13)
    _close(gravity_torque(scaled.tree, q), 1.2 * gravity_torque(cfg.plant.tree, q), tol=1e-13)


def test_a_payload_on_the_base_is_refused():
    tree, _ = build_tree(read_urdf(UR5), {}, G)
    with pytest.raises(URDFError, match="fixed to the base"):
        with_point_mass(tree, "base_link", 1.0)


# ------------------------------------------------------------ ailc validate
def _validate(tmp_path: Path, urdf_text: str | None = None, plant: dict | None = None, **extra):
    if urdf_text is not None:
        (tmp_path / "robot.urdf").write_text(urdf_text)
    plant = {"kind": "urdf", "path": "robot.urdf", **(plant or {})}
    cfg = _write(tmp_path / "exp.yaml", _experiment(plant, **extra))
    return runner.invoke(app, ["validate", str(cfg)])


def _refused(result, *words: str) -> str:
    out = cli_output(result, collapse=True)
    assert result.exit_code == 2, out
    assert "Traceback" not in out and "error:" in out
    for w in words:
        assert w in out, (w, out)
    return out


def _arm(extra_links: str = "", extra_joints: str = "", mass: str = "1.0", inertia: str = "0.01 0.01 0.01") -> str:
    ixx, iyy, izz = inertia.split()
    inertial = (
        f'<inertial><mass value="{mass}"/><inertia ixx="{ixx}" iyy="{iyy}" izz="{izz}" ixy="0" ixz="0" iyz="0"/>'
        "</inertial>"
    )
    return _robot(
        f"""
        <link name="base"/>
        <link name="l1">{inertial}</link>
        <joint name="j1" type="revolute"><parent link="base"/><child link="l1"/><axis xyz="0 0 1"/>
          <origin xyz="0 0 0.1"/><limit effort="10" velocity="1" lower="-1" upper="1"/></joint>
        {extra_links}
        {extra_joints}
        """
    )


ARM2 = """
<link name="l2"><inertial><origin xyz="0.2 0 0"/><mass value="1"/>
  <inertia ixx="0.01" iyy="0.01" izz="0.01" ixy="0" ixz="0" iyz="0"/></inertial></link>
"""
J2 = """<joint name="j2" type="revolute"><parent link="l1"/><child link="l2"/><axis xyz="0 1 0"/>
  <origin xyz="0.3 0 0"/><limit effort="10" velocity="1" lower="-1" upper="1"/></joint>"""


def test_validate_shows_the_robot(tmp_path):
    r = _validate(tmp_path, plant={"path": str(PANDA), "locked": FINGERS})
    out = cli_output(r, collapse=True)
    assert r.exit_code == 0, out
    for text in (
        "robot: panda (panda.urdf",
        "total mass 17.45 kg",
        "joint 4: panda_joint4: revolute, axis [0, 0, 1], [-3.072, -0.0698] rad, effort 87 N m",
        "locked: panda_finger_joint1 = 0, panda_finger_joint2 = 0",
        "panda_hand 0.73",
        "payload link: panda_hand_tcp (default: the last link of the longest chain)",
        "cond(M) at qd(0):",
    ):
        assert text in out, text
    # the reference through 0 leaves joint 4's limits: a warning, not a refusal; the flange's zero mass is silent
    assert "joint 4 (panda_joint4) leaves its limits" in out
    assert "zero mass" not in out and "triangle" not in out
    tree = load_config(data=_experiment({"kind": "urdf", "path": str(PANDA), "locked": FINGERS})).plant.tree
    cond = np.linalg.cond(inertia_matrix(tree, np.zeros(7)))
    assert f"cond(M) at qd(0): {cond:.4g}" in out


def test_validate_does_not_import_numba(tmp_path):
    cfg = _write(tmp_path / "exp.yaml", _experiment({"kind": "urdf", "path": str(UR5)}))
    probe = (
        "import sys\nfrom ailc_cli.cli import entry\nsys.argv = ['ailc', 'validate', sys.argv[1]]\n"
        "try:\n    entry()\nexcept SystemExit as exc:\n    print('code', exc.code, file=sys.stderr)\n"
        "print('heavy', sorted(m for m in sys.modules if m == 'numba' or m.startswith('ailc_cli.engine')), "
        "file=sys.stderr)\n"
    )
    proc = subprocess.run([sys.executable, "-c", probe, str(cfg)], capture_output=True, text=True, timeout=300)
    assert "code 0" in proc.stderr or "code None" in proc.stderr, proc.stderr
    assert "heavy []" in proc.stderr, proc.stderr


@pytest.mark.parametrize(
    ("case", "words"),
    [
        ("floating", ['<joint name="free"> is of type="floating"', "make it fixed"]),
        ("planar", ['<joint name="free"> is of type="planar"', "make it fixed"]),
        ("xacro", ["xacro file", "expand it first", "xacrodoc"]),
        ("cycle", ["child of two joints", "'l1'"]),
        ("two_roots", ["2 root links", "'island'", "connect every link"]),
        ("missing_link", ['<joint name="j2">', "'nowhere'", "does not define"]),
        ("negative_mass", ['<link name="l1">', "mass -1 kg"]),
        ("not_psd", ['<link name="l1">', "not positive semi-definite"]),
        ("not_xml", ["not well-formed XML"]),
        ("not_urdf", ["XML whose root element is <model>", "not a URDF"]),
        ("sdf", ["an SDF file"]),
        ("entity_bomb", ["declares XML entities", "lol"]),
        ("missing_file", ["does not exist"]),
        ("nothing_moves", ["has no moving joint"]),
    ],
)
def test_clean_refusals(tmp_path, case, words):
    texts = {
        "floating": _arm(
            '<link name="world"/>',
            '<joint name="free" type="floating"><parent link="world"/><child link="base"/></joint>',
        ),
        "planar": _arm(
            '<link name="world"/>',
            '<joint name="free" type="planar"><parent link="world"/><child link="base"/></joint>',
        ),
        "xacro": _robot('<xacro:macro xmlns:xacro="http://www.ros.org/wiki/xacro" name="m"/><link name="base"/>'),
        "cycle": _arm(ARM2, J2 + '<joint name="back" type="fixed"><parent link="l2"/><child link="l1"/></joint>'),
        "two_roots": _arm('<link name="island"/>'),
        "missing_link": _arm("", J2.replace('child link="l2"', 'child link="nowhere"')),
        "negative_mass": _arm(mass="-1"),
        "not_psd": _arm(inertia="0.01 0.01 -0.02"),
        "not_xml": "plant: {kind: urdf}\n",
        "not_urdf": "<model><link name='a'/></model>",
        "sdf": "<sdf version='1.6'><model name='m'/></sdf>",
        "entity_bomb": (
            '<?xml version="1.0"?>\n<!DOCTYPE robot [<!ENTITY lol "lol"><!ENTITY lol2 "&lol;&lol;&lol;&lol;">]>\n'
            '<robot name="&lol2;"><link name="base"/></robot>\n'
        ),
        "missing_file": None,
        "nothing_moves": _robot(
            '<link name="a"/><link name="b"/><joint name="f" type="fixed"><parent link="a"/><child link="b"/></joint>'
        ),
    }
    r = _validate(tmp_path, texts[case])
    out = _refused(r, *words)
    assert "plant.path" in out and "Fix:" in out


def test_refusals_of_locked_and_mimic_joints(tmp_path):
    out = _refused(_validate(tmp_path, _arm(ARM2, J2), plant={"locked": {"j3": 0.0}}), "plant.locked", "'j3'", "j1, j2")
    assert "Fix:" in out
    mimic = _arm(ARM2, J2.replace("</joint>", '<mimic joint="j1" multiplier="2"/></joint>'))
    _refused(_validate(tmp_path, mimic), "<joint name=\"j2\"> mimics 'j1'", "neither is locked", "plant.locked")
    # a mimic of a locked joint follows it (and leaves the state); every joint held is refused
    robot = read_urdf(tmp_path / "robot.urdf")
    _, info = build_tree(robot, {"j2": 0.3}, G)  # a locked mimic of a moving joint: held where locked
    assert info.locked == {"j2": 0.3}
    _refused(_validate(tmp_path, plant={"locked": {"j1": 0.5}}), "plant.locked", "no joint of 'robot.urdf' moves")
    with pytest.raises(URDFError, match="every moving joint is locked"):
        build_tree(robot, {"j1": 0.5}, G)
    three = _arm(
        ARM2 + '<link name="l3"><inertial><mass value="1"/><inertia ixx="0.01" iyy="0.01" izz="0.01" '
        'ixy="0" ixz="0" iyz="0"/></inertial></link>',
        J2.replace("</joint>", '<mimic joint="j1" multiplier="2" offset="0.1"/></joint>')
        + '<joint name="j3" type="prismatic"><parent link="l2"/><child link="l3"/><axis xyz="1 1 0"/>'
        '<limit effort="5" velocity="1" lower="0" upper="1"/></joint>',
    )
    (tmp_path / "three.urdf").write_text(three)
    tree, info = build_tree(read_urdf(tmp_path / "three.urdf"), {"j1": 0.5}, G)
    assert tree.joint_names == ("j3",) and info.locked == {"j1": 0.5, "j2": 1.1}
    compare_with_pinocchio(tree, pinocchio_model(tmp_path / "three.urdf", {"j1": 0.5, "j2": 1.1}))


def test_a_singular_inertia_matrix_at_the_first_point_is_refused(tmp_path):
    leaf = _arm(
        '<link name="tip"/>',
        '<joint name="spin" type="continuous"><parent link="l1"/><child link="tip"/><axis xyz="1 0 0"/></joint>',
    )
    _refused(_validate(tmp_path, leaf), "inertia matrix is singular", "'spin'", "massless moving leaf")


def test_warnings_not_refusals(tmp_path):
    # a link whose moments break the triangle inequality; a moving body without mass (but with inertia)
    triangle = _arm(inertia="0.01 0.01 0.05")
    out = cli_output(_validate(tmp_path, triangle), collapse=True)
    assert "runnable" in out and "triangle inequality" in out and "'l1'" in out
    massless = _arm(mass="0", inertia="0.01 0.01 0.01")
    out = cli_output(_validate(tmp_path, massless), collapse=True)
    assert "runnable" in out and "joint 'j1' has zero mass" in out
    # a start outside the limits [-1, 1]
    out = cli_output(
        _validate(tmp_path, _arm(), initial_conditions={"positions": [[1.5]]}, reference={"amplitude": 0.2}),
        collapse=True,
    )
    assert "runnable" in out and "starts outside its limits" in out


def test_meshes_transmissions_and_gazebo_are_never_read(tmp_path):
    text = _arm(
        '<gazebo reference="l1"><material>Gazebo/Grey</material></gazebo>'
        '<transmission name="t"><type>x</type></transmission>',
    ).replace(
        "<inertial>",
        '<visual><geometry><mesh filename="package://nowhere/l1.stl"/></geometry></visual>'
        '<collision><geometry><mesh filename="file:///does/not/exist.dae"/></geometry></collision><inertial>',
    )
    r = _validate(tmp_path, text)
    assert r.exit_code == 0, cli_output(r)


def test_a_sweep_records_the_urdf_file(tmp_path):
    from ailc_cli.sweep.plan import point_inputs
    from ailc_cli.sweep.spec import PATH_KEYS, rooted

    assert "plant.path" in PATH_KEYS
    assert rooted("plant.path", "robot.urdf", tmp_path) == str((tmp_path / "robot.urdf").resolve())
    shutil.copy(UR5, tmp_path / "robot.urdf")
    _write(tmp_path / "arm.yaml", {"plant": {"kind": "urdf", "path": "robot.urdf"}})
    inputs = point_inputs({"plant": {"kind": "urdf", "path": str(tmp_path / "robot.urdf")}}, {})
    assert list(inputs) == [str(tmp_path / "robot.urdf")]
    via = point_inputs({}, {"plant.from": str(tmp_path / "arm.yaml")})
    assert set(via) == {str(tmp_path / "arm.yaml"), str((tmp_path / "robot.urdf").resolve())}


def test_the_kind_is_declared():
    assert "urdf" in PLANTS
    assert PLANTS.get("urdf") is urdf_kind.KIND
    assert json.dumps(urdf_kind.URDFPlant.model_json_schema())  # the editors' schema builds


# ---------------------------------------- through the compiled tree dynamics
def _kernel():
    """The tree dynamics (another change of issue 19): these tests run once it is in."""
    return pytest.importorskip("ailc_cli.plants.tree_dynamics")


def compare_build_with_pinocchio(plant, model: pin.Model, seed: int = 0) -> None:
    """``build(plant)``'s numpy verbs against Pinocchio on the same file: M, G, C q', inverse and forward dynamics."""
    from ailc_cli.plants import build

    robot = build(plant)
    names = plant.joint_names
    order = velocity_order(model, names)
    data = model.createData()
    rng = np.random.default_rng(seed)
    for _ in range(3):
        q, v, a = rng.uniform(-1.5, 1.5, robot.n), rng.normal(size=robot.n), rng.normal(size=robot.n)
        qp, vp, ap = to_pinocchio_q(model, names, q, v, a)
        m_ref = _sym(pin.crba(model, data, qp))
        cond = float(np.linalg.cond(m_ref))
        g_ref = pin.computeGeneralizedGravity(model, data, qp)
        _close(robot.inertia(q)[np.ix_(order, order)], m_ref, cond)
        _close(robot.gravload(q)[order], g_ref, cond)
        _close((robot.coriolis(q, v) @ v)[order], pin.rnea(model, data, qp, vp, np.zeros(model.nv)) - g_ref, cond)
        _close(robot.rne(q, v, a)[order], pin.rnea(model, data, qp, vp, ap), cond)
        _close(robot.accel(q, v, a)[order], pin.aba(model, data, qp, vp, ap), cond)


@pytest.mark.parametrize(("path", "locked"), [(PANDA, FINGERS), (UR5, {"wrist_2_joint": 0.4})], ids=["panda", "ur5"])
def test_build_agrees_with_pinocchio_on_the_shipped_files(path, locked):
    _kernel()
    plant = load_config(data=_experiment({"kind": "urdf", "path": str(path), "locked": locked})).plant
    compare_build_with_pinocchio(plant, pinocchio_model(path, locked))


@settings(max_examples=8, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(robot=random_urdfs(max_links=6))
def test_build_agrees_with_pinocchio_on_random_urdf_files(robot, tmp_path):
    _kernel()
    path = tmp_path / "random.urdf"
    path.write_text(robot.text)
    plant = load_config(data=_experiment({"kind": "urdf", "path": str(path), "locked": robot.locked})).plant
    compare_build_with_pinocchio(plant, pinocchio_model(path, robot.pinocchio_locked))


def test_a_tiny_run_with_a_payload_on_the_ur5():
    """The payload scenario through the engine: iteration 2 carries 2 kg at tool0, which its tracking shows."""
    _kernel()
    from ailc_cli.experiment import simulate_experiment

    plant = {
        "kind": "urdf",
        "path": str(UR5),
        "payload_link": "tool0",
        "friction": {"viscous": "from_urdf"},
        "payload": {"mass": 2.0, "from_iteration": 2},
        "torque_limit": [150.0, 150.0, 150.0, 28.0, 28.0, 5.0],  # the wrist's last joint saturates
    }
    data = _experiment(plant, controller={"kind": "pd", "Kp": 400.0, "Kd": 40.0, "tau_d": 0.002})
    data["simulation"].update(T=0.02, t_settle=0.01, record_dt=0.001, dt=1e-4, iterations=2)
    data["initial_conditions"] = {"positions": [[0.0, -1.0, 1.0, 0.0, 0.5, 0.0]]}
    data["reference"] = {"amplitude": 0.1, "offset": [0.0, -1.0, 1.0, 0.0, 0.5, 0.0]}
    cfg = load_config(data=data)
    out = simulate_experiment(cfg)
    assert out.status == "complete" and len(out.iterations) == 2
    first, second = (it.metrics["sup_abs_e"] for it in out.iterations)
    assert np.all(np.isfinite(first)) and not np.allclose(first, second)  # the payload changed the motion
    for it in out.iterations:  # the engine clips to the limits (the urdf block's torque_limit is the generic one)
        assert np.all(np.abs(it.signals["u"]) <= np.array(cfg.plant.torque_limit) + 1e-12)


def test_a_second_urdf_arm_compiles_nothing(tmp_path):
    """Issue 19: the robot is data. After the UR5 ran, the Panda (another joint count and shape) and a branched
    random tree run from the same compiled stepper: the cache of compiled steppers is unchanged in size, and the
    kernels gain no signature."""
    _kernel()
    from ailc_cli.engine.compose import cache_dir
    from ailc_cli.experiment import simulate_experiment
    from ailc_cli.plants import tree_dynamics

    def run(plant: dict, q0: list[float]) -> None:
        data = _experiment(plant, controller={"kind": "pd", "Kp": 400.0, "Kd": 40.0, "tau_d": 0.002})
        data["simulation"].update(T=0.01, t_settle=0.005, record_dt=0.001, dt=1e-4, iterations=1)
        data["initial_conditions"] = {"positions": [q0]}
        data["reference"] = {"amplitude": 0.05, "offset": q0}
        assert simulate_experiment(load_config(data=data)).status == "complete"

    def cache() -> dict[str, int]:  # this pair's files (the suite's other worker may compile other pairs meanwhile)
        files = (p for p in cache_dir().rglob("*ailc_stepper_urdf__*") if p.is_file())
        return {str(p.relative_to(cache_dir())): p.stat().st_size for p in files}

    run({"kind": "urdf", "path": str(UR5)}, [0.0, -1.0, 1.0, 0.0, 0.5, 0.0])  # compiles the pair if it is cold
    before = cache()
    signatures = (len(tree_dynamics.forward_dynamics.signatures), len(tree_dynamics.inverse_dynamics.signatures))
    q_panda = [0.0, 0.0, 0.0, -1.5, 0.0, 1.5, 0.8]  # inside the Panda's limits (its fourth joint cannot reach 0)
    run({"kind": "urdf", "path": str(PANDA), "locked": FINGERS}, q_panda)
    assert before and cache() == before
    assert (len(tree_dynamics.forward_dynamics.signatures), len(tree_dynamics.inverse_dynamics.signatures)) == (
        signatures
    )


def test_locking_the_first_panda_finger_holds_the_second_that_mimics_it():
    plant = load_config(
        data=_experiment({"kind": "urdf", "path": str(PANDA), "locked": {"panda_finger_joint1": 0.02}})
    ).plant
    assert plant.n_joints == 7
    assert plant.info.locked == {"panda_finger_joint1": 0.02, "panda_finger_joint2": 0.02}
    compare_with_pinocchio(plant.tree, pinocchio_model(PANDA, plant.info.locked))


def test_the_ur5_payload_link_defaults_to_its_end_effector_link():
    plant = load_config(data=_experiment({"kind": "urdf", "path": str(UR5)})).plant
    assert plant.payload_at == "ee_link"  # as deep as tool0, and first in the file
    assert plant.joint_names[0] == "shoulder_pan_joint" and plant.joint_names[-1] == "wrist_3_joint"


def test_set_plant_path_and_a_robot_file_through_validate(tmp_path):
    (tmp_path / "robots").mkdir()
    shutil.copy(UR5, tmp_path / "robots" / "arm.urdf")
    _write(tmp_path / "robots" / "arm.yaml", {"plant": {"kind": "urdf", "path": "arm.urdf"}})
    cfg = _write(tmp_path / "exp.yaml", _experiment({"from": "robots/arm.yaml"}))
    r = runner.invoke(app, ["validate", str(cfg)])
    assert r.exit_code == 0 and "robot: ur5 (arm.urdf" in cli_output(r, collapse=True)
    # --set plant.path is relative to the experiment config, as reference.path is
    r = runner.invoke(app, ["validate", str(cfg), "--set", f"plant.path=../{tmp_path.name}/robots/arm.urdf"])
    assert r.exit_code == 0, cli_output(r)
    r = runner.invoke(app, ["validate", str(cfg), "--set", "plant.path=arm.urdf"])  # not beside the config
    _refused(r, "plant.path", "does not exist")


def test_a_file_beyond_the_size_budget_is_refused_before_it_is_read(tmp_path, monkeypatch):
    from ailc_cli.plants import urdf_reader

    shutil.copy(UR5, tmp_path / "big.urdf")
    monkeypatch.setattr(urdf_reader, "MAX_BYTES", 1000)
    with pytest.raises(URDFError, match="reads at most"):
        read_urdf(tmp_path / "big.urdf")


def test_a_file_of_more_links_than_the_limit_is_refused_before_urdf_parser_py_reads_it(tmp_path):
    """Issue 20: a URDF of many links costs urdf_parser_py seconds per thousand; the count is taken on lxml's tree."""
    from ailc_cli.plants import urdf_reader

    n = urdf_reader.MAX_LINKS + 1
    links = "".join(f'<link name="l{i}"/>' for i in range(n))
    joints = "".join(
        f'<joint name="j{i}" type="fixed"><parent link="l{i - 1}"/><child link="l{i}"/></joint>' for i in range(1, n)
    )
    (tmp_path / "many.urdf").write_text(f'<robot name="many">{links}{joints}</robot>')
    with pytest.raises(URDFError, match=f"{n} links .* at most {urdf_reader.MAX_LINKS}"):
        read_urdf(tmp_path / "many.urdf")


def test_a_results_file_made_with_an_edited_urdf_is_another_experiment(tmp_path):
    """Resume compares the stored config with today's (config_differences): the file's digest is part of it."""
    from ailc_cli.config.loader import config_differences, config_to_yaml

    shutil.copy(UR5, tmp_path / "arm.urdf")
    exp = _write(tmp_path / "e.yaml", _experiment({"kind": "urdf", "path": "arm.urdf"}))
    cfg = load_config(exp)
    stored, stored_hash = config_to_yaml(cfg), config_hash(cfg)
    assert cfg.plant.sha256 == read_urdf(tmp_path / "arm.urdf").sha256
    assert config_differences(stored, stored_hash, load_config(exp)) == []  # the same file: the same experiment
    assert load_config(data=yaml.safe_load(stored)).plant == cfg.plant  # the resolved config validates again
    text = (tmp_path / "arm.urdf").read_text()
    (tmp_path / "arm.urdf").write_text(text.replace('<mass value="3.7"/>', '<mass value="3.9"/>', 1))
    diffs = config_differences(stored, stored_hash, load_config(exp))
    assert any(d.startswith("plant.sha256:") for d in diffs), diffs
    with pytest.raises(ConfigError, match="not the one this config was made with"):
        load_config(data=yaml.safe_load(stored))


def test_torque_limit_from_urdf_needs_every_effort(tmp_path):
    spin = _arm(
        '<link name="tip"><inertial><mass value="1"/><inertia ixx="0.1" iyy="0.1" izz="0.1" ixy="0" ixz="0" '
        'iyz="0"/></inertial></link>',
        '<joint name="spin" type="continuous"><parent link="l1"/><child link="tip"/><origin xyz="0.2 0 0"/></joint>',
    )
    _refused(_validate(tmp_path, spin, plant={"torque_limit": "from_urdf"}), "'spin'", "state no positive")
    ok = cli_output(_validate(tmp_path, spin, plant={"torque_limit": [10.0, 2.0]}), collapse=True)
    assert "runnable" in ok and "spin: continuous, axis [1, 0, 0], no position limits" in ok


def test_an_edited_urdf_stops_a_sweep_resume_naming_the_file(tmp_path):
    """The sweep records the URDF (points[].inputs) and its bytes enter every point's hash."""
    from ailc_cli.sweep import load_manifest, prepare_sweep
    from ailc_cli.sweep.spec import SweepError, load_sweep_file

    shutil.copy(UR5, tmp_path / "arm.urdf")
    _write(tmp_path / "base.yaml", _experiment({"kind": "urdf", "path": "arm.urdf"}))
    sweep = _write(tmp_path / "sweep.yaml", {"base": "base.yaml", "grid": {"controller.lam": [5.0, 10.0]}})
    out = tmp_path / "out"
    out.mkdir()
    prepared = prepare_sweep(load_sweep_file(sweep), out)
    prepared.manifest.save(out)
    entries = load_manifest(out).points
    assert len(entries) == 2 and all(set(e["inputs"]) == {str(tmp_path / "arm.urdf")} for e in entries)
    text = (tmp_path / "arm.urdf").read_text()
    (tmp_path / "arm.urdf").write_text(text.replace('<mass value="3.7"/>', '<mass value="3.9"/>', 1))
    with pytest.raises(SweepError, match=r"arm\.urdf' changed since"):
        prepare_sweep(None, out)


# ------------------------------------------------------------ link scales (issue 22: a URDF's masses, sampled)
def _scaled_file(src: Path, dst: Path, scale: dict[str, float]) -> Path:
    """``src`` with each named link's <mass> and <inertia> times its factor: the oracle's own edit of the file."""
    from lxml import etree

    tree = etree.parse(str(src))
    for link in tree.getroot().iter("link"):
        k = scale.get(link.get("name"))
        inertial = link.find("inertial")
        if k is None or inertial is None:
            continue
        mass = inertial.find("mass")
        mass.set("value", repr(float(mass.get("value")) * k))
        inertia = inertial.find("inertia")
        for key in ("ixx", "ixy", "ixz", "iyy", "iyz", "izz"):
            if inertia.get(key) is not None:
                inertia.set(key, repr(float(inertia.get(key)) * k))
    tree.write(str(dst))
    return dst


def test_link_scale_is_the_file_with_those_links_scaled(tmp_path):
    # panda_hand is merged with panda_link8 (fixed joints) into joint 7's body: the scale acts before the merge
    scale = {"panda_link4": 1.3, "panda_hand": 0.7, "panda_link2": 0.9}
    cfg = load_config(data=_experiment({"kind": "urdf", "path": str(PANDA), "locked": FINGERS, "link_scale": scale}))
    edited = _scaled_file(PANDA, tmp_path / "panda-scaled.urdf", scale)
    compare_with_pinocchio(cfg.plant.tree, pinocchio_model(edited, FINGERS))
    nominal = load_config(data=_experiment({"kind": "urdf", "path": str(PANDA), "locked": FINGERS}))
    assert cfg.plant.tree.mass[3] == pytest.approx(1.3 * nominal.plant.tree.mass[3], rel=1e-15)
    np.testing.assert_allclose(cfg.plant.tree.com[3], nominal.plant.tree.com[3], rtol=1e-14)  # the centre stays
    assert config_hash(cfg) != config_hash(nominal)


def test_no_link_scale_hashes_as_before_the_key_existed():
    plant = {"kind": "urdf", "path": str(UR5)}
    before = load_config(data=_experiment(plant))
    empty = load_config(data=_experiment({**plant, "link_scale": {}}))
    assert config_hash(empty) == config_hash(before)


def test_a_link_scale_by_dotted_key_and_its_refusals(tmp_path):
    plant = {"from": str(CONFIGS / "robots" / "ur5.yaml")}
    cfg = load_config(data=_experiment(plant), overrides=["plant.link_scale.forearm_link=1.5"])
    nominal = load_config(data=_experiment(plant))
    assert cfg.plant.tree.mass.sum() == pytest.approx(
        nominal.plant.tree.mass.sum() + 0.5 * read_urdf(UR5).links["forearm_link"].mass
    )
    for override, words in [
        ("plant.link_scale.no_such_link=1.1", ("plant.link_scale", "'no_such_link'", "not a link", "Fix:")),
        ("plant.link_scale.base_link=1.1", ("plant.link_scale", "'base_link'", "fixed to the base", "Fix:")),
        ("plant.link_scale.forearm_link=-0.2", ("plant.link_scale.forearm_link", "greater than 0")),
    ]:
        with pytest.raises(ConfigError) as caught:
            load_config(data=_experiment(plant), overrides=[override])
        text = str(caught.value)
        assert all(w in text for w in words), (override, text)
    shown = _validate(tmp_path, plant={"path": str(UR5), "link_scale": {"forearm_link": 2.0}})
    assert shown.exit_code == 0, shown.output
    assert "link scale" in shown.output and "forearm_link x2" in shown.output


def test_a_sweep_samples_a_urdf_links_mass_and_refuses_a_negative_draw(tmp_path):
    from ailc_cli.sweep import prepare_sweep
    from ailc_cli.sweep.spec import spec_from_dict

    base = _write(tmp_path / "ur5-exp.yaml", _experiment({"from": str(CONFIGS / "robots" / "ur5.yaml")}))
    key = "plant.link_scale.forearm_link"
    sample = {"n": 16, "seed": 3, "params": {key: {"normal": [0.2, 0.3]}}}
    s = spec_from_dict({"base": str(base), "sample": sample}, "t")
    prepared = prepare_sweep(s, tmp_path / "sweep")
    refused, ran = prepared.manifest.skipped_invalid, prepared.to_run
    assert refused and ran and len(refused) + len(ran) == 16  # a normal draw that is not positive is refused
    assert all(r["values"][key] <= 0 and "greater than 0" in r["error"] for r in refused)
    forearm = read_urdf(UR5).links["forearm_link"].mass
    for p in ran:  # each drawn factor is the point's forearm mass
        k = p.values[key]
        assert p.cfg.plant.link_scale == {"forearm_link": k}
        assert p.cfg.plant.tree.mass.sum() == pytest.approx(
            load_config(base).plant.tree.mass.sum() + (k - 1.0) * forearm, rel=1e-12
        )
    assert key in prepared.manifest.keys
