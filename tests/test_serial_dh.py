"""serial_dh and planar plant kinds, and the numpy verbs of every kind, against independent oracles.

Oracles: robotics-toolbox-python's ``DHRobot`` built from the same table
(B and Tc zero; ``RevoluteDH`` links, or ``RevoluteMDH`` for ``convention:
modified``, and its Panda), the toolbox's Jacobian at the tool for the
payload, the closed form of ``two_link_planar`` (spec 1), and what
rigid-body theory guarantees: M symmetric positive definite, M' - 2C
skew-symmetric, energy conserved without friction or input (scipy DOP853 at
tight tolerance, potential energy from forward kinematics written here).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import yaml
from hypothesis import given, settings, strategies as st
from scipy.integrate import solve_ivp

from ailc_cli.config.loader import config_from_dict
from ailc_cli.errors import AilcUserError, ConfigError
from ailc_cli.plants import PLANTS, build, serial_dh, two_link, two_link_dynamics
from ailc_cli.plants.planar import Planar
from ailc_cli.plants.serial_dh import SerialDH
from ailc_cli.scenarios import trial

rtb = pytest.importorskip("roboticstoolbox")
SE3 = pytest.importorskip("spatialmath").SE3

ROOT = Path(__file__).resolve().parents[1]
PUMA = yaml.safe_load((ROOT / "configs" / "robots" / "puma560.yaml").read_text())["plant"]
HYP = settings(max_examples=20, deadline=None)


def assert_rel(actual, expected, tol, scale=None):
    """``max |actual - expected| <= tol * scale``, by default ``scale = max |expected|`` (relative, max norm)."""
    actual, expected = np.asarray(actual), np.asarray(expected)
    assert actual.shape == expected.shape
    scale = np.max(np.abs(expected)) if scale is None else scale
    assert scale > 0
    err = np.max(np.abs(actual - expected)) / scale
    assert err <= tol, f"relative error {err:.3g} > {tol:g}"


def random_chain(seed: int, n: int | None = None, convention: str = "standard") -> SerialDH:
    """A random revolute chain: every DH parameter, all three forms of I, motors and a random gravity."""
    rng = np.random.default_rng(seed)
    n = int(rng.integers(1, 8)) if n is None else n
    links = []
    for j in range(n):
        a = rng.normal(size=(3, 3))
        inertia = 0.1 * a @ a.T + 0.01 * np.eye(3)
        form = j % 3
        I = (
            np.diag(inertia).tolist()
            if form == 0
            else [inertia[0, 0], inertia[1, 1], inertia[2, 2], inertia[0, 1], inertia[1, 2], inertia[0, 2]]
            if form == 1
            else inertia.tolist()
        )
        links.append(
            dict(
                a=rng.uniform(-1, 1),
                alpha=rng.uniform(-np.pi, np.pi),
                d=rng.uniform(-1, 1),
                offset=rng.uniform(-np.pi, np.pi),
                m=rng.uniform(0.1, 5.0),
                r=rng.uniform(-0.5, 0.5, 3).tolist(),
                I=I,
                Jm=rng.uniform(0.0, 1e-4),
                G=rng.uniform(-50.0, 50.0),
            )
        )
    return SerialDH(links=links, gravity=(9.81 * rng.normal(size=3)).tolist(), convention=convention)


def toolbox(cfg: SerialDH):
    """The toolbox's DHRobot of the same table (RevoluteMDH links if modified), its motor-side friction off.

    The tool, if any, is the toolbox's ``tool``: ``Trans(xyz) RPY(rpy, 'zyx')``, R = Rz(yaw) Ry(pitch) Rx(roll).
    """
    Link = rtb.RevoluteMDH if cfg.convention == "modified" else rtb.RevoluteDH
    links = [
        Link(
            a=lk.a,
            alpha=lk.alpha,
            d=lk.d,
            offset=lk.offset,
            m=lk.m,
            r=lk.r,
            I=lk.I,
            Jm=lk.Jm,
            G=lk.G,
            B=0.0,
            Tc=[0.0, 0.0],
        )
        for lk in cfg.links
    ]
    tool = None if cfg.tool is None else SE3.Trans(cfg.tool.xyz) * SE3.RPY(cfg.tool.rpy, order="zyx")
    robot = rtb.DHRobot(links, tool=tool)
    assert robot.mdh == (cfg.convention == "modified")
    robot.gravity = cfg.gravity
    return robot


def _compare_with_toolbox(cfg: SerialDH, seed: int, states: int = 3):
    ours, theirs = build(cfg), toolbox(cfg)
    rng = np.random.default_rng(seed)
    n = cfg.n_joints
    for _ in range(states):
        q, qd, qdd = rng.uniform(-np.pi, np.pi, (3, n))
        tau = rng.uniform(-20, 20, n)
        assert_rel(ours.rne(q, qd, qdd), theirs.rne(q, qd, qdd), 1e-10)
        assert_rel(ours.inertia(q), theirs.inertia(q), 1e-10)
        C = theirs.coriolis(q, qd)  # zero for one joint: then relative to M q', C's natural size
        c_scale = max(np.abs(C).max(), np.abs(theirs.inertia(q)).max() * np.abs(qd).max())
        assert_rel(ours.coriolis(q, qd), C, 1e-10, scale=c_scale)
        assert_rel(ours.gravload(q), theirs.gravload(q), 1e-10)
        assert_rel(ours.accel(q, qd, tau), _toolbox_accel(theirs, q, qd, tau), 1e-10)


def _toolbox_accel(robot, q, qd, tau):
    """The toolbox's ``accel``; for one joint (its ``accel`` fails on a 1-d inertia) from its inertia and rne."""
    if robot.n > 1:
        return robot.accel(q, qd, tau)
    return (tau - robot.rne(q, qd, 0 * q)) / robot.inertia(q).item()


def test_puma560_matches_the_toolbox():
    _compare_with_toolbox(SerialDH.model_validate(PUMA), seed=1)


@pytest.mark.parametrize("seed", range(5))
def test_random_chains_match_the_toolbox(seed):
    _compare_with_toolbox(random_chain(seed), seed=100 + seed, states=2)


def test_batches_are_rows_like_the_toolbox():
    cfg = random_chain(11, n=4)
    ours, theirs = build(cfg), toolbox(cfg)
    rng = np.random.default_rng(2)
    q, qd, qdd = rng.uniform(-2, 2, (3, 5, 4))
    assert ours.inertia(q).shape == (5, 4, 4) and ours.coriolis(q, qd).shape == (5, 4, 4)
    assert_rel(ours.rne(q, qd, qdd), theirs.rne(q, qd, qdd), 1e-10)
    assert_rel(ours.inertia(q), theirs.inertia(q), 1e-10)
    assert_rel(ours.coriolis(q, qd), theirs.coriolis(q, qd), 1e-10)
    assert_rel(ours.gravload(q), theirs.gravload(q), 1e-10)
    assert_rel(ours.accel(q, qd, qdd), theirs.accel(q, qd, qdd), 1e-10)


# --------------------------------------- modified DH and the tool (issue 19)
def _with_tool(cfg: SerialDH, seed: int) -> SerialDH:
    rng = np.random.default_rng(seed)
    tool = {"xyz": rng.uniform(-0.5, 0.5, 3).tolist(), "rpy": rng.uniform(-np.pi, np.pi, 3).tolist()}
    return cfg.model_copy(update={"tool": serial_dh.Tool(**tool)})


def _compare_payload_with_toolbox(cfg: SerialDH, mass: float, seed: int, states: int = 2):
    """``with_payload`` at the tool against the toolbox's ``payload`` at the same point and its tool Jacobian.

    The toolbox's ``payload(m, p)`` takes ``p`` in the last link frame (it ignores the tool), so it is given
    the tool's origin. Independently of how the point mass is merged into the last link, ``M`` must grow by
    ``m Jv^T Jv`` and ``G`` by ``-m Jv^T g``, ``Jv`` being the toolbox's base-frame Jacobian of the tool origin
    (its ``jacob0`` with ``tool``).
    """
    ours, bare = build(serial_dh.with_payload(cfg, mass)), build(cfg)
    theirs = toolbox(cfg)
    n = cfg.n_joints
    xyz = [0.0, 0.0, 0.0] if cfg.tool is None else cfg.tool.xyz
    rng = np.random.default_rng(seed)
    for _ in range(states):
        q, qd, qdd = rng.uniform(-np.pi, np.pi, (3, n))
        Jv = theirs.jacob0(q)[:3]
        assert_rel(ours.inertia(q), bare.inertia(q) + mass * Jv.T @ Jv, 1e-10)
        assert_rel(ours.gravload(q), bare.gravload(q) - mass * Jv.T @ np.asarray(cfg.gravity), 1e-10)
    theirs.payload(mass, xyz)
    for _ in range(states):
        q, qd, qdd = rng.uniform(-np.pi, np.pi, (3, n))
        tau = rng.uniform(-20, 20, n)
        assert_rel(ours.rne(q, qd, qdd), theirs.rne(q, qd, qdd), 1e-10)
        C = theirs.coriolis(q, qd)
        c_scale = max(np.abs(C).max(), np.abs(theirs.inertia(q)).max() * np.abs(qd).max())
        assert_rel(ours.coriolis(q, qd), C, 1e-10, scale=c_scale)
        assert_rel(ours.accel(q, qd, tau), _toolbox_accel(theirs, q, qd, tau), 1e-10)


@settings(max_examples=8, deadline=None)
@given(st.integers(0, 2**32 - 1))
def test_random_modified_chains_match_the_toolbox(seed):
    cfg = random_chain(seed, convention="modified")
    _compare_with_toolbox(cfg, seed=seed + 1, states=2)


@settings(max_examples=6, deadline=None)
@given(st.integers(0, 2**32 - 1), st.sampled_from(["standard", "modified"]))
def test_a_payload_sits_at_the_tool_origin(seed, convention):
    cfg = _with_tool(random_chain(seed, convention=convention), seed + 7)
    _compare_payload_with_toolbox(cfg, mass=float(np.random.default_rng(seed).uniform(0.5, 5.0)), seed=seed + 2)


def test_the_tool_changes_nothing_without_a_payload_and_its_orientation_nothing_with_one():
    for convention in ("standard", "modified"):
        cfg = random_chain(21, n=5, convention=convention)
        tooled = _with_tool(cfg, 3)
        np.testing.assert_array_equal(serial_dh.parameters(tooled), serial_dh.parameters(cfg))
        turned = tooled.model_copy(update={"tool": serial_dh.Tool(xyz=tooled.tool.xyz, rpy=[0.4, -1.0, 2.0])})
        np.testing.assert_array_equal(
            serial_dh.parameters(serial_dh.with_payload(turned, 2.0)),
            serial_dh.parameters(serial_dh.with_payload(tooled, 2.0)),
        )
        # a tool at the last frame's origin is the payload of a chain without a tool, bit for bit
        zero = cfg.model_copy(update={"tool": serial_dh.Tool(rpy=[0.1, 0.2, 0.3])})
        np.testing.assert_array_equal(
            serial_dh.parameters(serial_dh.with_payload(zero, 2.0)),
            serial_dh.parameters(serial_dh.with_payload(cfg, 2.0)),
        )


def _panda_links(robot) -> list[dict]:
    """The toolbox Panda's MDH table as serial_dh links (B, Tc and qlim left out, as docs/robots.md says)."""
    return [
        {
            "a": float(L.a),
            "alpha": float(L.alpha),
            "d": float(L.d),
            "offset": float(L.offset),
            "m": float(L.m),
            "r": [float(x) for x in L.r],
            "I": np.asarray(L.I).tolist(),
            "Jm": float(L.Jm),
            "G": float(L.G),
        }
        for L in robot.links
    ]


@pytest.fixture(scope="module")
def panda():
    robot = rtb.models.DH.Panda()
    assert robot.mdh and robot.n == 7
    assert all(L.B == 0.0 and not np.any(L.Tc) for L in robot.links)  # no motor friction to leave out
    return robot


def test_the_toolbox_panda_with_its_tool_matches_the_toolbox(panda):
    # its table as published there (the 0.107 m flange folded into d7) and its tool: the hand's 0.103 m,
    # turned -pi/4 about z
    T = np.asarray(panda.tool.A)
    np.testing.assert_allclose(T, (SE3.Trans(0, 0, 0.103) * SE3.Rz(-np.pi / 4)).A, atol=1e-15)
    cfg = SerialDH(
        convention="modified",
        links=_panda_links(panda),
        gravity=[float(g) for g in panda.gravity],
        tool={"xyz": T[:3, 3].tolist(), "rpy": [0.0, 0.0, -np.pi / 4]},
    )
    assert cfg.links[6].d == 0.107 and cfg.links[3].a == 0.0825
    _compare_with_toolbox(cfg, seed=4)
    np.testing.assert_allclose(toolbox(cfg).tool.A, T, atol=1e-15)  # the tool block is the toolbox's tool
    _compare_payload_with_toolbox(cfg, mass=2.0, seed=5)


def _docs_panda() -> dict:
    """The Panda block of docs/robots.md ("Example: the Franka Panda in modified DH")."""
    text = (ROOT / "docs" / "robots.md").read_text()
    section = text[text.index("### Example: the Franka Panda in modified DH") :]
    block = section[section.index("```yaml\n") + len("```yaml\n") : section.index("```\n", section.index("```yaml"))]
    return yaml.safe_load(block)["plant"]


def test_the_docs_panda_is_the_toolbox_panda_with_its_flange_as_the_tool(panda):
    # Franka's own table ends on joint 7's axis (d7 = 0) with the flange 0.107 m further along z7; the toolbox
    # folds the flange into d7. The docs' block: the toolbox's values, d7 = 0, link 7's centre of mass seen
    # from frame 7, and the flange as the tool, so that the payload sits at the flange
    data = _docs_panda()
    cfg = SerialDH.model_validate(data)
    assert cfg.convention == "modified" and cfg.tool.xyz == [0.0, 0.0, 0.107]
    expected = _panda_links(panda)
    flange = expected[6]["d"]
    assert flange == 0.107
    expected[6] = {**expected[6], "d": 0.0, "r": [*expected[6]["r"][:2], expected[6]["r"][2] + flange]}
    for ours, theirs in zip(cfg.links, expected, strict=True):
        for key, value in theirs.items():
            actual = ours.inertia if key == "I" else getattr(ours, key)  # I: the 3x3, whatever form was written
            np.testing.assert_allclose(actual, value, rtol=1e-12, atol=1e-15, err_msg=key)
    rng = np.random.default_rng(6)
    q, qd, qdd = rng.uniform(-2, 2, (3, 7))
    theirs = rtb.models.DH.Panda()
    assert_rel(build(cfg).rne(q, qd, qdd), theirs.rne(q, qd, qdd), 1e-10)
    assert_rel(build(cfg).inertia(q), theirs.inertia(q), 1e-10)
    loaded = build(serial_dh.with_payload(cfg, 1.5))
    theirs.payload(1.5, [0.0, 0.0, 0.0])  # the toolbox's frame 7 is at the flange
    assert_rel(loaded.rne(q, qd, qdd), theirs.rne(q, qd, qdd), 1e-10)
    assert_rel(loaded.inertia(q), theirs.inertia(q), 1e-10)
    assert_rel(loaded.gravload(q), theirs.gravload(q), 1e-10)
    assert_rel(loaded.accel(q, qd, qdd), theirs.accel(q, qd, qdd), 1e-10)
    # and through a whole config, the payload scenario's way: plant.payload on the docs' block
    exp = config_from_dict({"plant": {**data, "payload": {"mass": 1.5}}})
    np.testing.assert_array_equal(
        trial.plant_parameters(exp, 1), serial_dh.parameters(serial_dh.with_payload(cfg, 1.5))
    )


def test_a_modified_chain_is_a_rigid_body_system():
    # theory's checks, on the modified path: M symmetric positive definite, M' - 2C skew
    cfg = random_chain(33, n=6, convention="modified")
    robot = build(cfg)
    rng = np.random.default_rng(1)
    q, qd = rng.uniform(-np.pi, np.pi, (2, 6))
    M = robot.inertia(q)
    np.testing.assert_allclose(M, M.T, rtol=0, atol=1e-12 * np.abs(M).max())
    assert np.linalg.eigvalsh(M)[0] > 0
    h = 5e-4
    Mdot = (robot.inertia(q + h * qd) - robot.inertia(q - h * qd)) / (2 * h)
    N = Mdot - 2 * robot.coriolis(q, qd)
    assert np.abs(N + N.T).max() < 1e-5 * np.abs(M).max() * np.abs(qd).max()


def test_convention_and_tool_at_their_defaults_leave_the_config_hash_alone():
    from ailc_cli.config.loader import config_hash

    raw = {"plant": dict(PUMA)}
    explicit = {"plant": {**PUMA, "convention": "standard", "tool": None}}
    assert config_hash(config_from_dict(raw)) == config_hash(config_from_dict(explicit))
    for other in ({"convention": "modified"}, {"tool": {"xyz": [0.0, 0.0, 0.1]}}):
        assert config_hash(config_from_dict({"plant": {**PUMA, **other}})) != config_hash(config_from_dict(raw))


def test_six_value_inertia_uses_the_toolbox_order():
    six = [1.0, 2.0, 3.0, 0.1, 0.2, 0.3]  # Ixx Iyy Izz Ixy Iyz Ixz
    link = rtb.RevoluteDH(I=six)
    np.testing.assert_array_equal(serial_dh.inertia_matrix(six), link.I)
    assert serial_dh.Link(I=six).inertia[1, 2] == 0.2  # Iyz


# ------------------------------------------------------- closed form (spec 1)
arm = st.fixed_dictionaries(
    {
        "m1": st.floats(0.5, 20),
        "m2": st.floats(0.5, 20),
        "l1": st.floats(0.2, 2),
        "l2": st.floats(0.2, 2),
        "lc1": st.floats(0.05, 1),
        "lc2": st.floats(0.05, 1),
        "I1": st.floats(0.01, 2),
        "I2": st.floats(0.01, 2),
        "gravity": st.sampled_from([0.0, 9.81]),
    }
)


@HYP
@given(arm, st.integers(0, 2**32 - 1))
def test_two_link_planar_equals_planar_and_serial_dh(params, seed):
    closed = two_link.TwoLinkPlanar(**params)
    planar = Planar(
        gravity=params["gravity"],
        links=[
            {"l": params["l1"], "m": params["m1"], "lc": params["lc1"], "I": params["I1"]},
            {"l": params["l2"], "m": params["m2"], "lc": params["lc2"], "I": params["I2"]},
        ],
    )
    dh = planar.to_serial_dh()
    kinds = [(PLANTS["two_link_planar"], closed), (PLANTS["planar"], planar), (PLANTS["serial_dh"], dh)]
    rng = np.random.default_rng(seed)
    q, qd, qdd = rng.uniform(-np.pi, np.pi, 2), rng.uniform(-3, 3, 2), rng.uniform(-5, 5, 2)
    taus, accs = [], []
    for kind, cfg in kinds:
        p, work = kind.parameters(cfg), np.zeros(kind.work_size(cfg))
        tau, acc = np.zeros(2), np.zeros(2)
        kind.inverse_dynamics(q, qd, qdd, p, work, tau)
        kind.forward_dynamics(q, qd, qdd, p, work, acc)  # qdd used as a torque
        taus.append(tau)
        accs.append(acc)
    for other in (1, 2):
        assert_rel(taus[other], taus[0], 1e-12)
        assert_rel(accs[other], accs[0], 1e-12)


def test_default_serial_dh_is_the_paper_arm_in_its_horizontal_plane():
    # The default table is the paper's arm in the base x-y plane: gravity along -z does not act on it.
    closed, dh = build(two_link.TwoLinkPlanar()), build(SerialDH())
    q, qd, qdd = np.array([0.4, -1.1]), np.array([0.7, 2.0]), np.array([-1.0, 3.0])
    assert_rel(dh.rne(q, qd, qdd), closed.rne(q, qd, qdd), 1e-12)
    assert np.max(np.abs(dh.gravload(q))) < 1e-14


def test_numpy_verbs_of_two_link_planar_are_its_closed_forms():
    cfg = two_link.TwoLinkPlanar(gravity=9.81)
    robot, p = build(cfg), two_link.parameters(cfg)
    q, qd = np.array([0.3, 1.2]), np.array([-0.8, 1.5])
    assert robot.n == 2
    assert_rel(robot.inertia(q), two_link_dynamics.inertia(q, p), 1e-13)
    assert_rel(robot.coriolis(q, qd), two_link_dynamics.coriolis(q, qd, p), 1e-12)
    assert_rel(robot.gravload(q), two_link_dynamics.gravity(q, p), 1e-13)


# ----------------------------------------------------------- theory's checks
chains = st.integers(0, 2**32 - 1)


@HYP
@given(chains)
def test_inertia_is_symmetric_positive_definite(seed):
    cfg = random_chain(seed)
    robot = build(cfg)
    q = np.random.default_rng(seed).uniform(-np.pi, np.pi, cfg.n_joints)
    M = robot.inertia(q)
    np.testing.assert_allclose(M, M.T, rtol=0, atol=1e-12 * np.abs(M).max())
    assert np.linalg.eigvalsh(M)[0] > 0
    # the motors are on the diagonal: G^2 Jm is part of M
    no_motor = build(cfg.model_copy(update={"links": [lk.model_copy(update={"Jm": 0.0}) for lk in cfg.links]}))
    np.testing.assert_allclose(
        np.diag(M - no_motor.inertia(q)), [lk.G**2 * lk.Jm for lk in cfg.links], rtol=1e-9, atol=1e-12 * np.abs(M).max()
    )


@HYP
@given(chains)
def test_Mdot_minus_2C_is_skew_symmetric(seed):
    cfg = random_chain(seed)
    robot = build(cfg)
    rng = np.random.default_rng(seed)
    q, qd = rng.uniform(-np.pi, np.pi, cfg.n_joints), rng.uniform(-2, 2, cfg.n_joints)

    def dM(h):  # central difference of M along qd
        return (robot.inertia(q + h * qd) - robot.inertia(q - h * qd)) / (2 * h)

    Mdot = (4 * dM(5e-4) - dM(1e-3)) / 3  # Richardson: O(h^4)
    N = Mdot - 2 * robot.coriolis(q, qd)
    scale = np.abs(robot.inertia(q)).max() * np.abs(qd).max()  # the size of M' (which may vanish: n = 1)
    assert np.abs(N + N.T).max() < 1e-7 * scale
    # and C q' is the velocity term of rne
    assert_rel(
        robot.coriolis(q, qd) @ qd, robot.rne(q, qd, 0 * q) - robot.gravload(q), 1e-10, scale=scale * np.abs(qd).max()
    )


def _potential(cfg: SerialDH, q) -> float:
    """``-sum m_j g . c_j`` with the centres of mass c_j from the DH forward kinematics."""
    T = np.eye(4)
    g = np.asarray(cfg.gravity)
    P = 0.0
    for lk, qj in zip(cfg.links, q, strict=True):
        th = qj + lk.offset
        ct, st, ca, sa = np.cos(th), np.sin(th), np.cos(lk.alpha), np.sin(lk.alpha)
        A = np.array(
            [
                [ct, -st * ca, st * sa, lk.a * ct],
                [st, ct * ca, -ct * sa, lk.a * st],
                [0.0, sa, ca, lk.d],
                [0.0, 0.0, 0.0, 1.0],
            ]
        )
        T = T @ A
        P -= lk.m * g @ (T[:3, :3] @ np.asarray(lk.r) + T[:3, 3])
    return P


@pytest.mark.parametrize("which", ["puma560", "random", "planar3"])
def test_energy_is_conserved_without_friction_or_input(which):
    if which == "puma560":
        cfg = SerialDH.model_validate(PUMA)
    elif which == "random":
        cfg = random_chain(5, n=4)
    else:
        cfg = Planar.model_validate(yaml.safe_load((ROOT / "configs/robots/planar3.yaml").read_text())["plant"])
    kind = PLANTS[cfg.kind]
    dh = cfg.to_serial_dh() if cfg.kind == "planar" else cfg
    robot = build(cfg)
    n = cfg.n_joints
    p, work, zero, out = kind.parameters(cfg), np.zeros(kind.work_size(cfg)), np.zeros(n), np.zeros(n)

    def f(t, s):
        kind.forward_dynamics(s[:n], s[n:], zero, p, work, out)
        return np.concatenate([s[n:], out])

    def energy(s):
        return 0.5 * s[n:] @ robot.inertia(s[:n]) @ s[n:] + _potential(dh, s[:n])

    rng = np.random.default_rng(3)
    s0 = np.concatenate([rng.uniform(-1, 1, n), rng.uniform(-1.5, 1.5, n)])
    sol = solve_ivp(f, (0.0, 1.5), s0, method="DOP853", rtol=1e-11, atol=1e-12, t_eval=np.linspace(0, 1.5, 16))
    assert sol.success
    E = np.array([energy(sol.y[:, k]) for k in range(sol.y.shape[1])])
    kinetic = np.array([0.5 * y[n:] @ robot.inertia(y[:n]) @ y[n:] for y in sol.y.T])
    assert np.ptp(kinetic) > 0.05 * kinetic.max()  # energy is really exchanged
    assert np.max(np.abs(E - E[0])) < 1e-8 * max(np.abs(kinetic).max(), np.ptp(E - kinetic))


def test_forward_and_inverse_dynamics_write_only_their_output_and_keep_no_state():
    cfg = random_chain(8, n=5)
    kind = PLANTS["serial_dh"]
    p = kind.parameters(cfg)
    work = np.full(kind.work_size(cfg), np.nan)  # scratch may hold anything
    rng = np.random.default_rng(0)
    q, qd, qdd = rng.uniform(-2, 2, (3, 5))
    buf = np.full(7, 99.0)
    kind.inverse_dynamics(q, qd, qdd, p, work, buf[1:6])
    assert buf[0] == buf[6] == 99.0
    first = buf[1:6].copy()
    kind.forward_dynamics(q[::-1].copy(), qd, qd, p, work, np.zeros(5))  # something else in between
    kind.inverse_dynamics(q, qd, qdd, p, work, buf[1:6])
    np.testing.assert_array_equal(buf[1:6], first)


# --------------------------------------------------------------- bad input
def _plant_error(plant: dict) -> str:
    with pytest.raises(ConfigError) as info:
        config_from_dict({"plant": plant})
    return str(info.value)


@pytest.mark.parametrize(
    "link, words",
    [
        ({"I": [1.0, 2.0]}, ["plant.links", "I", "3 values", "6 values", "3x3"]),
        ({"I": [[1, 0, 0], [0.5, 1, 0], [0, 0, 1]]}, ["plant.links", "not symmetric"]),
        ({"I": [1.0, -2.0, 1.0]}, ["plant.links", "negative principal moment"]),
        ({"m": -1.0}, ["plant.links", "m", "greater than or equal to 0"]),
        ({"m": 1.0, "B": 1e-3}, ["B", "not used", "plant.friction"]),
        ({"m": 1.0, "Tc": [0.1, -0.1]}, ["Tc", "not used", "plant.friction"]),
        ({"m": 1.0, "r": [0.0, 0.0]}, ["plant.links", "r"]),
        ({"m": 1.0, "speed": 3}, ["speed", "unknown key"]),
    ],
)
def test_bad_links_get_clear_errors(link, words):
    message = _plant_error({"kind": "serial_dh", "links": [{"a": 1.0, "m": 1.0}, link]})
    for w in words:
        assert w in message, message


def test_bad_conventions_and_tools_get_clear_errors():
    message = _plant_error({"kind": "serial_dh", "convention": "craig"})
    assert "plant.convention" in message and "standard" in message and "modified" in message, message
    message = _plant_error({"kind": "serial_dh", "tool": {"xyz": [0.0, 0.1]}})
    assert "plant.tool.xyz" in message, message
    message = _plant_error({"kind": "serial_dh", "tool": {"xyz": [0.0, 0.0, 0.1], "quat": [1, 0, 0, 0]}})
    assert "quat" in message and "unknown key" in message, message


def test_a_joint_that_moves_nothing_is_refused():
    message = _plant_error({"kind": "serial_dh", "links": [{"a": 1.0, "m": 1.0}, {"a": 1.0}]})
    assert "joint 2 moves nothing" in message and "singular" in message


def test_bad_planar_and_empty_tables_are_refused():
    assert "plant.links" in _plant_error({"kind": "serial_dh", "links": []})
    assert "plant.gravity" in _plant_error({"kind": "serial_dh", "gravity": 9.81})
    assert "plant.links" in _plant_error({"kind": "planar", "links": [{"l": 1.0, "m": 1.0, "lc": 0.5}]})
    assert "plant.gravity" in _plant_error({"kind": "planar", "gravity": -9.81})


def test_build_takes_a_block_its_data_or_a_whole_config():
    cfg = config_from_dict({"plant": {"kind": "planar", "gravity": 0.0}})
    q, qd, qdd = np.array([0.2, 0.9]), np.array([1.0, -1.0]), np.array([0.5, 2.0])
    expected = build(two_link.TwoLinkPlanar()).rne(q, qd, qdd)  # the paper's arm, horizontal
    for given_ in (cfg, cfg.plant, {"kind": "planar", "gravity": 0.0}):
        assert_rel(build(given_).rne(q, qd, qdd), expected, 1e-12)


def test_numpy_verbs_refuse_wrong_shapes_with_one_paragraph():
    robot = build({"kind": "planar"})
    with pytest.raises(AilcUserError, match=r"q has shape \(3,\).*n = 2 joints"):
        robot.inertia(np.zeros(3))
    with pytest.raises(AilcUserError, match="qd has 2 states but q has 3"):
        robot.coriolis(np.zeros((3, 2)), np.zeros((2, 2)))
    with pytest.raises(AilcUserError, match=r"plant\.links"):
        build({"kind": "serial_dh", "links": [{"I": [1.0]}]})
    with pytest.raises(AilcUserError, match="known kinds"):
        build({"kind": "scara"})
    with pytest.raises(AilcUserError, match="plant config block"):
        build([1.0, 2.0])


junk = st.one_of(
    st.none(),
    st.booleans(),
    st.text(max_size=3),
    st.floats(allow_nan=True, allow_infinity=True),
    st.lists(st.floats(-2, 2), max_size=10),
    st.lists(st.lists(st.floats(-2, 2), max_size=4), max_size=4),
)
link_data = st.dictionaries(
    st.sampled_from(["a", "alpha", "d", "offset", "m", "r", "I", "Jm", "G", "B", "Tc", "x"]), junk, max_size=6
)


@settings(max_examples=60, deadline=None)
@given(st.lists(link_data, max_size=4), junk)
def test_fuzzed_tables_are_either_refused_clearly_or_give_finite_dynamics(links, gravity):
    data = {"kind": "serial_dh", "links": links}
    if gravity is not None:
        data["gravity"] = gravity
    try:
        cfg = config_from_dict({"plant": data})
    except ConfigError as exc:
        assert str(exc).startswith("Invalid config: plant")
        return
    robot = build(cfg.plant)
    q = np.linspace(-1.0, 1.0, robot.n)
    M = robot.inertia(q)
    assert np.all(np.isfinite(M)) and np.all(np.isfinite(robot.rne(q, q, q)))
