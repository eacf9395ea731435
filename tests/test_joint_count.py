"""Defaults follow the joint count: per-joint values once or per joint, clear errors naming the field and n."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import CONFIGS, small_config

from ailc_cli import load_config, simulate_experiment
from ailc_cli.config import diagnose
from ailc_cli.errors import ConfigError

# A one-link planar arm (a pendulum in the vertical plane): its stepper is serial_dh's, which the robot
# tests compile anyway, so this file adds no compile of its own.
ONE_LINK = {"kind": "planar", "links": [{"l": 0.5, "m": 1.0, "lc": 0.25, "I": 0.02}]}
ONE_JOINT = {"plant": ONE_LINK, "simulation": {"T": 0.5, "t_settle": 0.2, "iterations": 2}}


def _fields(exc: ConfigError) -> list[str]:
    return [i.field for i in exc.issues]


def test_a_one_joint_arm_runs_the_paper_controller_with_values_given_once():
    cfg = load_config(
        None,
        data={
            **ONE_JOINT,
            "initial_conditions": {"positions": [[0.1]]},
            "reference": {"amplitude": 0.5},
            "plant": {**ONE_LINK, "friction": {"viscous": 0.1}},
        },
    )
    out = simulate_experiment(cfg)
    assert out.status == "complete"
    assert out.iterations[0].signals["q"].shape[1] == 1 and out.iterations[0].carry_T["W"].shape == (5, 1)


def test_the_paper_positions_are_the_default_for_two_joints_only():
    with pytest.raises(ConfigError) as info:
        load_config(None, data=ONE_JOINT)
    assert "initial_conditions.positions" in _fields(info.value)
    assert "1" in str(info.value) and "then: random" in str(info.value)
    cfg = load_config(None, data={**ONE_JOINT, "initial_conditions": {"then": "random", "random": {"bound": 0.1}}})
    assert cfg.initial_conditions.positions == [] and simulate_experiment(cfg).status == "complete"


@pytest.mark.parametrize(
    "override,field",
    [
        ("reference.amplitude=[1, 1]", "reference.amplitude"),
        ("plant.friction.coulomb=[0.1, 0.2]", "plant.friction.coulomb"),
        ("initial_conditions.positions=[[0.1, 0.2]]", "initial_conditions.positions[0]"),
        ("controller.observer.Kc=[[4, 4], [4, 4]]", "controller.observer.Kc"),
    ],
)
def test_a_wrong_length_names_the_field_and_the_joint_count(override, field):
    data = {**ONE_JOINT, "initial_conditions": {"positions": [[0.1]]}}
    with pytest.raises(ConfigError) as info:
        load_config(None, [override], data=data)
    assert field in _fields(info.value)
    assert "the arm has 1" in str(info.value)


def test_one_gain_pair_per_joint_equals_the_shared_pair_bit_for_bit():
    shared = simulate_experiment(small_config("simulation.iterations=1"))
    per_joint = simulate_experiment(
        small_config(
            "simulation.iterations=1",
            "controller.observer.Kc=[[4, 4], [4, 4]]",
            "controller.observer.Ko=[[16, 9], [16, 9]]",
        )
    )
    for name, sig in shared.iterations[0].signals.items():
        np.testing.assert_array_equal(sig, per_joint.iterations[0].signals[name], err_msg=name)


def test_per_joint_gains_are_used_per_joint_and_checked_per_joint():
    # joint 2 gets the matched Ko: matching holds there and fails on joint 1 only
    d = diagnose(load_config(CONFIGS / "paper.yaml", ["controller.observer.Ko=[[16, 9], [16, 32]]"], check=False))
    assert d.ok and not d.matching_holds
    assert any("joint 1" in w.message for w in d.warnings) and not any("joint 2" in w.message for w in d.warnings)
    auto = load_config(
        CONFIGS / "paper.yaml", ["controller.observer.Kc=[[4, 4], [9, 6]]", "controller.observer.Ko=auto"]
    )
    assert np.asarray(auto.controller.observer.Ko).shape == (2, 2)
    assert diagnose(auto).matching_holds
    a = simulate_experiment(small_config("simulation.iterations=1", "controller.observer.Kc=[[4, 4], [9, 6]]"))
    b = simulate_experiment(small_config("simulation.iterations=1"))
    assert not np.array_equal(a.iterations[0].signals["e_hat"][:, 1], b.iterations[0].signals["e_hat"][:, 1])
    np.testing.assert_array_equal(a.iterations[0].signals["e_hat"][:5, 0], b.iterations[0].signals["e_hat"][:5, 0])


def test_grid_rules_that_cannot_fit_in_memory_are_refused_with_the_estimate():
    centers = np.linspace(-1, 1, 40).round(4).tolist()
    with pytest.raises(ConfigError) as info:
        load_config(CONFIGS / "paper.yaml", ["controller.fnn.rules=grid", f"controller.fnn.centers={centers}"])
    assert "controller.fnn.rules" in _fields(info.value)
    assert "GiB" in str(info.value) and "2.56e+06 rules" in str(info.value)


def test_an_input_without_memberships_is_refused():
    with pytest.raises(ConfigError) as info:
        load_config(CONFIGS / "paper.yaml", ["controller.fnn.centers=[[], [], [], []]"])
    assert "controller.fnn.centers" in _fields(info.value)
