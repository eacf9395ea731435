"""The shipped robot files (configs/robots/*.yaml) hold what their comments say they hold."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import yaml

from ailc_cli.config.loader import resolve_references
from ailc_cli.plants import PLANTS, build
from ailc_cli.plants.two_link import TwoLinkPlanar

ROBOTS = Path(__file__).resolve().parents[1] / "configs" / "robots"


def _plant(name: str):
    data = yaml.safe_load((ROBOTS / name).read_text())
    assert set(data) == {"plant"}, "a robot file holds one plant: block"
    # as plant: {from: ...} reads it: a file the block names (a URDF) is relative to the robot file
    block = resolve_references({"plant": {"from": str(ROBOTS / name)}}, ROBOTS)["plant"]
    return PLANTS[data["plant"]["kind"]].config.model_validate(block)


@pytest.mark.parametrize("name", sorted(p.name for p in ROBOTS.glob("*.yaml")))
def test_every_robot_file_is_a_valid_plant_block(name):
    robot = build(_plant(name))
    q = np.linspace(-1.0, 1.0, robot.n)
    assert np.linalg.eigvalsh(robot.inertia(q))[0] > 0


def test_puma560_is_the_toolbox_model():
    rtb = pytest.importorskip("roboticstoolbox")
    ref = rtb.models.DH.Puma560()
    cfg = _plant("puma560.yaml")
    assert cfg.kind == "serial_dh" and len(cfg.links) == ref.n == 6
    np.testing.assert_array_equal(cfg.gravity, ref.gravity)
    for ours, theirs in zip(cfg.links, ref.links, strict=True):
        for name in ("a", "alpha", "d", "offset", "m", "Jm", "G"):
            np.testing.assert_allclose(getattr(ours, name), getattr(theirs, name), rtol=1e-15, atol=0, err_msg=name)
        np.testing.assert_allclose(ours.r, theirs.r, rtol=1e-15, atol=0)
        np.testing.assert_allclose(ours.inertia, theirs.I, rtol=1e-15, atol=0)


def test_paper_two_link_is_spec_8():
    assert _plant("paper_two_link.yaml") == TwoLinkPlanar()  # the defaults are spec 8's values


def test_planar3_links_are_the_uniform_rods_its_comment_says():
    cfg = _plant("planar3.yaml")
    assert cfg.kind == "planar" and cfg.n_joints == 3 and cfg.gravity == 9.81
    for lk in cfg.links:
        assert lk.lc == pytest.approx(lk.l / 2, rel=1e-15)
        assert lk.I == pytest.approx(lk.m * lk.l**2 / 12, rel=1e-15)


def test_the_panda_and_ur5_files_are_the_urdfs_their_comments_describe():
    """Issue 23's robot files: the example-robot-data URDFs, the Panda's fingers locked, the limits as stated."""
    panda, ur5 = _plant("panda.yaml"), _plant("ur5.yaml")
    assert panda.kind == ur5.kind == "urdf"
    assert panda.joint_names == tuple(f"panda_joint{j}" for j in range(1, 8))
    assert panda.info.locked == {"panda_finger_joint1": 0.0, "panda_finger_joint2": 0.0}
    np.testing.assert_array_equal(panda.tree.effort, [87.0] * 4 + [12.0] * 3)
    assert panda.tree.upper[3] < 0.0  # joint 4 cannot reach 0
    assert panda.payload_at == "panda_hand_tcp" and ur5.payload_at == "ee_link"
    assert ur5.n_joints == 6
    np.testing.assert_array_equal(ur5.tree.effort, [150.0] * 3 + [28.0] * 3)
    np.testing.assert_array_equal(ur5.tree.damping, np.zeros(6))
    np.testing.assert_array_equal(ur5.tree.friction, np.zeros(6))
    for cfg in (panda, ur5):
        np.testing.assert_array_equal(cfg.gravity, [0.0, 0.0, -9.81])
