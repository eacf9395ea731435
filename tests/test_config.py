"""Config loading, overrides, design checks, schedules and the config hash.

Every bad input must raise a ConfigError whose message names the dotted
field and says how to fix it; expected numbers come from the spec (gains,
polynomials, the paper's schedule) or from closed forms.
"""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest
import yaml

from ailc_cli.config import config_hash, diagnose, load_config
from ailc_cli.config.loader import apply_overrides, parse_override
from ailc_cli.errors import ConfigError
from ailc_cli.schedule import boundary_widths, initial_positions, initial_velocities, reference_at

ROOT = Path(__file__).resolve().parents[1]
CONFIGS = ROOT / "configs"
PAPER = CONFIGS / "paper.yaml"
PAPER_Q0 = [[0.05, 0.3], [0.25, 0.8], [0.14, 0.6], [0.09, 0.4], [-0.1, 0.5]]  # spec 8

# a short horizon so that T / record_dt checks pass with the other overrides
SHORT = ["simulation.T=1.0", "simulation.t_settle=0.5"]


def _error(overrides, path=PAPER) -> ConfigError:
    with pytest.raises(ConfigError) as info:
        load_config(path, overrides)
    return info.value


def _assert_names(err: ConfigError, field: str, *, fix: bool = True) -> None:
    msg = str(err)
    assert field in [i.field for i in err.issues], (field, [i.field for i in err.issues])
    assert f"{field}:" in msg
    if fix:
        issue = next(i for i in err.issues if i.field == field)
        assert issue.fix, f"no fix given for {field}: {msg}"
        assert "Fix:" in msg


# ------------------------------------------------------------- YAML, schema
def test_malformed_yaml_names_line(scratch):
    p = scratch / "bad.yaml"
    # line 4 has an indentation error under a mapping value (line 3 is fine)
    p.write_text("name: x\ncontroller:\n  lam: 10\n   l0: 3\n")
    err = _error([], p)
    msg = str(err)
    assert "malformed YAML" in msg
    assert "line 4" in msg
    assert "Fix:" in msg
    assert str(p) in msg


def test_top_level_must_be_mapping(scratch):
    p = scratch / "list.yaml"
    p.write_text("- 1\n- 2\n")
    assert "mapping" in str(_error([], p))


def test_missing_file(scratch):
    err = _error([], scratch / "nope.yaml")
    assert "nope.yaml" in str(err) and "Fix:" in str(err)


def test_empty_file_is_all_defaults(scratch):
    # an empty YAML document means "the paper's defaults" (schema defaults = spec 8)
    p = scratch / "empty.yaml"
    p.write_text("")
    cfg = load_config(p, check=False)
    assert cfg.controller.observer.Kc == [4.0, 4.0] and cfg.controller.observer.Ko == [16.0, 9.0]
    assert cfg.controller.lam == 10.0 and cfg.controller.l0 == 10.0 and cfg.controller.tau == 1e-4
    assert cfg.initial_conditions.positions == PAPER_Q0


@pytest.mark.parametrize(
    "override,field",
    [
        ("bogus=1", "bogus"),
        ("controller.observer.bogus=1", "controller.observer.bogus"),
        ("simulation.step=1e-5", "simulation.step"),
    ],
)
def test_unknown_key(override, field):
    err = _error([override])
    _assert_names(err, field)
    assert "unknown key" in str(err)


@pytest.mark.parametrize(
    "override,field",
    [
        ("controller.lam=abc", "controller.lam"),
        ("simulation.iterations=2.5", "simulation.iterations"),
        ("controller.observer.Kc=[4]", "controller.observer.Kc"),
        ("controller.adaptation.leakage=-1", "controller.adaptation.leakage"),
        ("controller.adaptation.gamma1=1.5", "controller.adaptation.gamma1"),
    ],
)
def test_wrong_type_or_range_names_field(override, field):
    _assert_names(_error([override]), field, fix=False)


def test_wrong_type_message_has_fix():
    _assert_names(_error(["controller.lam=abc"]), "controller.lam", fix=True)


# ------------------------------------------------------------ spec 2 gains
def test_non_hurwitz_Ac():
    err = _error(["controller.observer.Kc=[4.0, -1.0]"])
    _assert_names(err, "controller.observer.Kc")
    assert "Hurwitz" in str(err)


def test_non_hurwitz_Ao():
    # Ao poly s^2 + (k1o + 4) s + (4 k1o + 4 + k2o): k1o = -30 makes it unstable
    err = _error(["controller.observer.Ko=[-30.0, 9.0]"])
    _assert_names(err, "controller.observer.Ko")
    assert "Hurwitz" in str(err)
    assert "[16, 32]" in str(err)  # the fix names the matched gains of spec 2


def test_matching_strict_refuses_printed_gains():
    err = _error(["controller.observer.matching=strict"])
    _assert_names(err, "controller.observer.Ko")
    msg = str(err)
    assert "s^2 + 20 s + 77" in msg and "s^2 + 20 s + 100" in msg  # spec 2
    assert "[16, 32]" in msg


def test_matching_warn_only_warns():
    cfg = load_config(PAPER, ["controller.observer.matching=warn"])
    d = diagnose(cfg)
    assert d.ok and d.matching_holds is False
    assert any(w.field == "controller.observer.Ko" and "matching" in w.message for w in d.warnings)


def test_Ko_auto_resolves_to_matched_gains():
    cfg = load_config(PAPER, ["controller.observer.Ko=auto", "controller.observer.matching=strict"])
    # spec 2: k1o = lam + l0 - k1c = 16, k2o = lam l0 - k1o k1c - k2c = 100 - 64 - 4 = 32
    assert cfg.controller.observer.Ko == pytest.approx([16.0, 32.0], abs=1e-12)
    d = diagnose(cfg)
    assert d.matching_holds and not d.warnings
    np.testing.assert_allclose(d.observer_polynomial, [1.0, 20.0, 100.0])


def test_Ko_auto_general_gains():
    cfg = load_config(
        PAPER,
        [
            "controller.observer.Ko=auto",
            "controller.observer.Kc=[3.0, 7.0]",
            "controller.lam=6.0",
            "controller.l0=9.0",
            "initial_conditions.boundary_layer.width=auto",
        ],
    )
    k2c, k1c, lam, l0 = 3.0, 7.0, 6.0, 9.0
    k1o = lam + l0 - k1c
    assert cfg.controller.observer.Ko == pytest.approx([k1o, lam * l0 - k1o * k1c - k2c], abs=1e-12)


# ------------------------------------------------------ spec 5 boundary layer
def test_boundary_rate_different_from_lam_refused():
    err = _error(["initial_conditions.boundary_layer.rate=5.0"])
    _assert_names(err, "initial_conditions.boundary_layer.rate")


def test_boundary_rate_equal_to_lam_accepted():
    cfg = load_config(PAPER, ["initial_conditions.boundary_layer.rate=10.0"])
    assert cfg.initial_conditions.boundary_layer.rate == 10.0
    cfg = load_config(PAPER, ["controller.lam=7.0", "initial_conditions.boundary_layer.rate=7.0"])
    assert cfg.controller.lam == 7.0


def test_width_below_initial_error_refused():
    # iteration 1 of the paper: |e(0)| = |0 - 0.05| = 0.05 on joint 1
    err = _error(["initial_conditions.boundary_layer.width=[0.01, 0.9]"])
    _assert_names(err, "initial_conditions.boundary_layer.width")
    # iteration 2 (row 2) has |e(0)| = [0.25, 0.8]: a per-iteration row too small is caught
    err = _error(["initial_conditions.boundary_layer.width=[[0.1, 0.9], [0.1, 0.9]]"])
    assert "iteration 2" in str(err)


def test_width_at_least_initial_error_accepted():
    cfg = load_config(PAPER, ["initial_conditions.boundary_layer.width=[0.3, 0.8]"])
    eps = boundary_widths(cfg.initial_conditions, cfg.reference, 2, cfg.simulation.iterations)
    np.testing.assert_array_equal(eps, np.tile([0.3, 0.8], (10, 1)))


# ------------------------------------------------------------- spec 4 FNN
@pytest.mark.parametrize("value", ["0", "-0.25", "[0.25, -0.1, 0.2, 0.2, 0.2]", "[[0.25], [0.25], [0.25], [0.0]]"])
def test_sigma_not_positive_refused(value):
    _assert_names(_error([f"controller.fnn.sigmas={value}"]), "controller.fnn.sigmas")


def test_fnn_lists_not_matching_inputs_refused():
    _assert_names(_error(["controller.fnn.centers=[[0.0, 1.0], [0.0, 1.0], [0.0, 1.0]]"]), "controller.fnn")


# ----------------------------------------------------------- spec 9 step
def test_dt_beyond_rk4_stability_refused():
    # RK4's real stability interval is [-2.785, 0]; the filter's pole is -1/tau = -1e4
    err = _error(["simulation.dt=2.8e-4", "simulation.record_dt=2.8e-3", "simulation.T=1.4", "simulation.t_settle=0.5"])
    _assert_names(err, "simulation.dt")


def test_dt_above_half_tau_warns():
    cfg = load_config(
        PAPER, ["simulation.dt=6e-5", "simulation.record_dt=1.2e-3", "simulation.T=1.2", "simulation.t_settle=0.5"]
    )
    d = diagnose(cfg)
    assert d.ok
    assert any(w.field == "simulation.dt" for w in d.warnings)
    # and at tau/2 exactly there is no step warning
    d = diagnose(load_config(PAPER, ["simulation.dt=5e-5"]))
    assert not any(w.field == "simulation.dt" for w in d.warnings)


def test_record_dt_not_multiple_of_dt():
    _assert_names(_error(["simulation.record_dt=1.01e-3"]), "simulation.record_dt")


def test_T_not_multiple_of_record_dt():
    _assert_names(_error(["simulation.T=1.0005", "simulation.t_settle=0.5"]), "simulation.T")


@pytest.mark.parametrize("t_settle", ["1.0", "2.0"])
def test_t_settle_not_below_T(t_settle):
    _assert_names(_error(["simulation.T=1.0", f"simulation.t_settle={t_settle}"]), "simulation.t_settle")


def test_step_counts():
    d = diagnose(load_config(PAPER))
    # T = 15 s: 15 / 2.5e-5 = 600000 RK4 steps, 15 / 1e-3 + 1 = 15001 samples
    assert d.n_steps == 600_000 and d.n_samples == 15_001
    assert d.n_rules == 5 and d.memory_bytes > 0


# ------------------------------------------------- shapes and list lengths
def test_schedule_row_wrong_joint_count():
    _assert_names(_error(["initial_conditions.positions=[[0.1, 0.2], [0.1]]"]), "initial_conditions.positions[1]")


@pytest.mark.parametrize("name", ["amplitude", "frequency", "phase", "offset"])
def test_reference_list_wrong_length(name):
    _assert_names(_error([f"reference.{name}=[1.0, 1.0, 1.0]"]), f"reference.{name}")


@pytest.mark.parametrize(
    "override,field",
    [
        ("plant.friction.viscous=[0.1]", "plant.friction.viscous"),
        ("plant.friction.coulomb=[0.1, 0.2, 0.3]", "plant.friction.coulomb"),
        ("plant.disturbance.amplitude=[1.0]", "plant.disturbance.amplitude"),
        ("initial_conditions.boundary_layer.width=[0.3, 0.8, 0.1]", "initial_conditions.boundary_layer.width"),
    ],
)
def test_per_joint_lists_wrong_length(override, field):
    _assert_names(_error([override]), field)


@pytest.mark.parametrize(
    "overrides",
    [
        ["controller.robust.theta0=[0.1, 0.2, 0.3]"],
        ["controller.robust.theta0=[[0.1, 0.1], [0.1, 0.1]]"],  # matrix without per_joint
        ["controller.robust.per_joint=true", "controller.robust.theta0=[[0.1, 0.1], [0.1]]"],
        ["controller.robust.per_joint=true", "controller.robust.theta0=[[0.1, 0.1], [0.2, 0.2], [1.0, 1.0]]"],
    ],
)
def test_theta0_bad_shapes(overrides):
    _assert_names(_error(overrides), "controller.robust.theta0")


@pytest.mark.parametrize(
    "overrides,expected",
    [
        (["controller.robust.theta0=0.3"], [[0.3], [0.3]]),
        (["controller.robust.theta0=[0.1, 0.2]"], [[0.1], [0.2]]),
        (
            ["controller.robust.per_joint=true", "controller.robust.theta0=[[0.1, 0.2], [0.3, 0.4]]"],
            [[0.1, 0.2], [0.3, 0.4]],
        ),
        (["controller.robust.per_joint=true", "controller.robust.theta0=[0.1, 0.2]"], [[0.1, 0.1], [0.2, 0.2]]),
    ],
)
def test_theta0_good_shapes(overrides, expected):
    from ailc_cli.controllers.ailc_ffnn.kind import theta0_matrix

    cfg = load_config(PAPER, overrides)
    np.testing.assert_array_equal(theta0_matrix(cfg.controller, cfg.n_joints), expected)


def test_random_bound_wrong_length():
    _assert_names(
        _error(["initial_conditions.then=random", "initial_conditions.random.bound=[0.1, 0.2, 0.3]"]),
        "initial_conditions.random.bound",
    )


def test_random_bound_one_entry_list_accepted():
    load_config(PAPER, ["initial_conditions.then=random", "initial_conditions.random.bound=[0.1]"])


# ------------------------------------------------------------- --set
def test_set_parsing_values_are_yaml():
    assert parse_override("a.b.c=5") == (["a", "b", "c"], 5)
    assert parse_override("a=[1, 2.5]") == (["a"], [1, 2.5])
    assert parse_override("a=auto") == (["a"], "auto")
    assert parse_override("a=x=y") == (["a"], "x=y")  # only the first '=' splits


def test_set_creates_nested_sections_and_lists():
    data = apply_overrides({"name": "x"}, ["controller.observer.Kc=[3, 5]", "simulation.T=2"])
    assert data == {"name": "x", "controller": {"observer": {"Kc": [3, 5]}}, "simulation": {"T": 2}}
    cfg = load_config(PAPER, ["controller.observer.Kc=[3.0, 5.0]", "controller.observer.Ko=auto"])
    assert cfg.controller.observer.Kc == [3.0, 5.0]


def test_set_does_not_modify_input():
    src = {"controller": {"lam": 10.0}}
    apply_overrides(src, ["controller.lam=5"])
    assert src == {"controller": {"lam": 10.0}}


def test_set_into_boundary_layer_short_form():
    # 'boundary_layer: auto' is a scalar short form; setting a key under it opens the section
    cfg = load_config(PAPER, ["initial_conditions.boundary_layer.width=[0.3, 0.8]"])
    assert cfg.initial_conditions.boundary_layer.width == [0.3, 0.8]


@pytest.mark.parametrize(
    "text,field",
    [
        ("controller.lam", "--set"),  # no '='
        ("=3", "--set"),  # empty key
        ("controller.fnn.centers=[1, 2", "controller.fnn.centers"),  # bad YAML value
        ("controller.lam.x=1", "controller.lam"),  # key under a scalar
    ],
)
def test_set_bad_syntax(text, field):
    err = _error([text])
    _assert_names(err, field)


# ------------------------------------------------------------ schedules
def _schedule(overrides):
    cfg = load_config(PAPER, overrides)
    ic, ref, J = cfg.initial_conditions, cfg.reference, cfg.simulation.iterations
    return cfg, initial_positions(ic, ref, 2, J)


def test_schedule_repeat_last():
    _, q0 = _schedule(["simulation.iterations=8"])
    np.testing.assert_array_equal(q0[:5], PAPER_Q0)
    np.testing.assert_array_equal(q0[5:], [PAPER_Q0[-1]] * 3)


def test_schedule_cycle():
    _, q0 = _schedule(["simulation.iterations=12", "initial_conditions.then=cycle"])
    np.testing.assert_array_equal(q0, [PAPER_Q0[j % 5] for j in range(12)])


def test_schedule_shorter_than_list():
    _, q0 = _schedule(["simulation.iterations=3"])
    np.testing.assert_array_equal(q0, PAPER_Q0[:3])


@pytest.mark.parametrize("bound", [0.2, [0.05, 0.3], [0.1]])
def test_schedule_random_seeded_and_bounded(bound):
    ov = [
        "simulation.iterations=30",
        "initial_conditions.then=random",
        f"initial_conditions.random.bound={bound}",
        "reference.offset=[0.4, -0.2]",
        "initial_conditions.boundary_layer=auto",
    ]
    _, a = _schedule([*ov, "initial_conditions.random.seed=7"])
    _, b = _schedule([*ov, "initial_conditions.random.seed=7"])
    _, c = _schedule([*ov, "initial_conditions.random.seed=8"])
    np.testing.assert_array_equal(a, b)
    assert not np.array_equal(a[5:], c[5:])
    np.testing.assert_array_equal(a[:5], PAPER_Q0)
    # qd(0) = offset + amplitude sin(0) = offset; draws within qd(0) +- bound
    lim = np.broadcast_to(np.asarray(bound, dtype=float), (2,))
    dev = np.abs(a[5:] - np.array([0.4, -0.2]))
    assert np.all(dev <= lim) and np.all(dev > 0)
    assert len({tuple(r) for r in a[5:].tolist()}) == 25  # really random, not repeated


def test_velocity_schedule():
    cfg = load_config(
        PAPER,
        [
            "reference.frequency=[2.0, 0.5]",
            "reference.phase=[0.0, 1.0]",
            "initial_conditions.velocity=match_reference",
            "initial_conditions.boundary_layer=auto",
        ],
    )
    v = initial_velocities(cfg.initial_conditions, cfg.reference, 2, 4)
    # qd'(0) = amplitude * frequency * cos(phase)
    np.testing.assert_allclose(v, np.tile([2.0, 0.5 * np.cos(1.0)], (4, 1)), rtol=1e-14)
    cfg0 = load_config(PAPER)
    np.testing.assert_array_equal(initial_velocities(cfg0.initial_conditions, cfg0.reference, 2, 4), 0.0)


def test_boundary_widths_auto_is_initial_error():
    cfg = load_config(PAPER, ["reference.offset=[0.1, -0.2]", "simulation.iterations=7"])
    eps = boundary_widths(cfg.initial_conditions, cfg.reference, 2, 7)
    q0 = np.array(PAPER_Q0 + [PAPER_Q0[-1]] * 2)
    np.testing.assert_allclose(eps, np.abs(np.array([0.1, -0.2]) - q0), rtol=0, atol=1e-15)
    # the paper: qd(0) = 0, so eps = |q0|
    cfg = load_config(PAPER)
    np.testing.assert_allclose(boundary_widths(cfg.initial_conditions, cfg.reference, 2, 5), np.abs(PAPER_Q0))


def test_reference_analytic():
    cfg = load_config(
        PAPER,
        [
            "reference.amplitude=[1.0, 0.5]",
            "reference.frequency=[1.0, 3.0]",
            "reference.phase=[0.0, 0.2]",
            "reference.offset=[0.0, 0.1]",
        ],
    )
    t = np.array([0.0, 0.7, 2.0])
    qd, qdd, qddd = reference_at(cfg.reference, t)
    np.testing.assert_allclose(qd[:, 1], 0.1 + 0.5 * np.sin(3 * t + 0.2), rtol=1e-14)
    np.testing.assert_allclose(qdd[:, 1], 1.5 * np.cos(3 * t + 0.2), rtol=1e-14)
    np.testing.assert_allclose(qddd[:, 1], -4.5 * np.sin(3 * t + 0.2), rtol=1e-14)
    np.testing.assert_allclose(qd[:, 0], np.sin(t), rtol=1e-14)


# ------------------------------------------------------------ hashing
def _raw():
    return yaml.safe_load(PAPER.read_text())


def test_config_hash_stable_under_key_order():
    raw = _raw()
    reordered = {k: raw[k] for k in reversed(list(raw))}
    reordered["controller"] = {k: raw["controller"][k] for k in reversed(list(raw["controller"]))}
    assert list(reordered) != list(raw)
    assert config_hash(load_config(data=raw)) == config_hash(load_config(data=reordered))


def test_config_hash_ignores_output_and_name():
    raw = _raw()
    other = apply_overrides(raw, ["name=other", "output.path=/somewhere/else.h5"])
    assert config_hash(load_config(data=raw)) == config_hash(load_config(data=other))


@pytest.mark.parametrize(
    "override", ["controller.observer.Kc=[4.0, 4.5]", "controller.adaptation.beta1=499", "simulation.dt=1.25e-5"]
)
def test_config_hash_changes_with_content(override):
    raw = _raw()
    assert config_hash(load_config(data=raw)) != config_hash(load_config(data=apply_overrides(raw, [override])))


def test_config_hash_same_for_auto_and_explicit_matched_gains():
    # the hash is of the resolved config: Ko: auto and Ko: [16, 32] simulate the same experiment
    a = load_config(PAPER, ["controller.observer.Ko=auto"])
    b = load_config(PAPER, ["controller.observer.Ko=[16.0, 32.0]"])
    assert config_hash(a) == config_hash(b)


# ------------------------------------------------------- shipped configs
@pytest.mark.parametrize("path", sorted(CONFIGS.glob("*.yaml")), ids=lambda p: p.name)
def test_shipped_configs_load(path):
    cfg = load_config(path)
    assert diagnose(cfg).ok


def test_paper_matched_satisfies_matching_and_paper_warns():
    m = diagnose(load_config(CONFIGS / "paper-matched.yaml"))
    assert m.matching_holds and not any(w.field == "controller.observer.Ko" for w in m.warnings)
    p = diagnose(load_config(CONFIGS / "paper.yaml"))
    assert p.matching_holds is False
    assert [w.field for w in p.warnings] == ["controller.observer.Ko"]
    np.testing.assert_allclose(p.observer_polynomial, [1.0, 20.0, 77.0])  # spec 2
    np.testing.assert_allclose(np.sort(p.ao_poles.real), [-14.796, -5.204], atol=5e-4)
    # spec 10: double pole at -2; a defective eigenvalue is computed to ~sqrt(eps) = 1.5e-8
    np.testing.assert_allclose(p.ac_poles, [-2.0, -2.0], atol=1e-6)


def test_a_bad_assignment_from_python_is_a_config_error_naming_the_field():
    """The library's other entry: a notebook changing a gain in place (examples/paper.ipynb does)."""
    cfg = load_config(CONFIGS / "paper.yaml")
    cfg.controller.adaptation.beta1 = 50.0  # a valid one is kept
    assert cfg.controller.adaptation.beta1 == 50.0
    with pytest.raises(ConfigError, match=r"Adaptation\.beta1: Input should be greater than or equal to 0 \(got -5\)"):
        cfg.controller.adaptation.beta1 = -5
    with pytest.raises(ConfigError, match=r"Simulation\.T: .*\(got 'abc'\)\. Fix: write a value of that type") as exc:
        cfg.simulation.T = "abc"
    assert "pydantic" not in str(exc.value) and "\n" not in str(exc.value)
    assert cfg.controller.adaptation.beta1 == 50.0 and cfg.simulation.T == 15.0  # refused values are not kept


@pytest.mark.parametrize(
    ("override", "message"),
    [
        # a union's member tag ('constrained-float') is not part of the field's path, and every member's
        # expectation is given
        (
            "controller={kind: pd_ilc, q_cutoff: -1}",
            "controller.q_cutoff: Input should be greater than 0, or 'none' (got -1).",
        ),
        # a validator's own message already says what it got: said once, without pydantic's 'Value error, '
        ("controller={kind: pd, Kp: -1}", "controller.Kp: must be > 0 (got -1.0). Fix:"),
        # a typo with a hyphen is still named (the tags dropped above are pydantic's own names only)
        ("simulation.t-settle=1", "simulation.t-settle: unknown key."),
        # a mapping for 'auto' | {width, rate}: what is wrong inside it, not "should be 'auto'", and no class name
        ("initial_conditions.boundary_layer={widht: 1}", "initial_conditions.boundary_layer.widht: unknown key."),
        # a union's members are said together
        ("controller={kind: pd_ilc, q_cutoff: abc}", "controller.q_cutoff: Input should be a valid number"),
    ],
)
def test_messages_name_the_field_as_written_and_say_the_value_once(override, message):
    with pytest.raises(ConfigError) as exc:
        load_config(CONFIGS / "paper.yaml", [override])
    text = str(exc.value)
    assert message in text and "constrained" not in text and "Value error" not in text
    assert "BoundaryLayer" not in text and "should be 'auto'" not in text
    if "q_cutoff: Input should be a valid number" in message:
        assert "or 'none' (got 'abc')" in text
    assert text.count("(got ") == (0 if "unknown key" in message else 1), text


def test_set_of_another_kind_replaces_the_block_in_any_order():
    """--set controller.kind=pd keeps none of the paper controller's keys (they gave 'unknown key' errors), as
    a sweep's set and variants do; the kind applies first, so a gain set before it is kept."""
    cfg = load_config(CONFIGS / "paper.yaml", ["controller.kind=computed_torque"])
    assert cfg.controller.kind == "computed_torque" and cfg.controller.Kp == 400.0
    cfg = load_config(CONFIGS / "paper.yaml", ["controller.Kp=50", "controller.kind=pd"])
    assert cfg.controller.kind == "pd" and cfg.controller.Kp == 50.0
    same = load_config(CONFIGS / "paper.yaml", ["controller.kind=ailc_ffnn", "controller.lam=12"])
    assert same.controller.lam == 12.0 and same.controller.observer.Kc == [4.0, 4.0]  # same kind: merged


def test_set_of_a_robot_file_replaces_the_plant_block():
    cfg = load_config(CONFIGS / "paper.yaml", ["plant.from=robots/planar3.yaml"], check=False)
    assert cfg.plant.kind == "planar" and cfg.n_joints == 3


@pytest.mark.parametrize(
    ("override", "field", "got"),
    [
        ("plant.m1=true", "plant.m1", "true"),  # a float
        ("simulation.iterations=true", "simulation.iterations", "true"),  # an int: it ran 1 iteration
        ("reference.amplitude=[1.0, false]", "reference.amplitude", "[1.0, false]"),  # inside a per-joint list
        ("controller.lam=false", "controller.lam", "false"),
        ("controller={kind: pd, Kp: true, Kd: 20.0}", "controller.Kp", "true"),  # a controller kind's own block
        ("seed=true", "seed", "true"),
        ("measurement.quantization.counts_per_rev=true", "measurement.quantization.counts_per_rev", "true"),
    ],
)
def test_true_or_false_for_a_number_is_refused_not_taken_as_one_or_zero(override, field, got):
    """pydantic's lax mode reads true as 1 and false as 0: 'iterations: true' ran one iteration, 'Kp: true' a
    gain of 1. A YAML boolean where a number belongs is a typo, and the JSON schema already refuses it."""
    err = _error([override, *SHORT])
    _assert_names(err, field)
    assert f"{field}: must be a number" in str(err)  # ' or none' where none is a value too
    assert f"true and false are not taken as 1 and 0 (got {got})." in str(err)


def test_true_or_false_still_set_the_switches_and_a_python_assignment_is_refused_too():
    cfg = load_config(PAPER, ["controller.robust.per_joint=true", "controller.normalization.per_joint=false"])
    assert cfg.controller.robust.per_joint is True
    with pytest.raises(ConfigError, match=r"Simulation\.iterations: must be a number: .* \(got true\)\. Fix:"):
        cfg.simulation.iterations = True
    assert cfg.simulation.iterations == 10


@pytest.mark.parametrize("name", ["../../escaped", "runs/a", "a\\b", "..", "."])
def test_a_name_that_is_a_path_is_refused_since_it_would_write_outside_outputs(name):
    """name is the stem of the default outputs/<name>.h5: 'ailc run --set name=../../x' wrote two folders up."""
    err = _error([f"name={name!r}"])
    _assert_names(err, "name")
    assert "must be a plain file name" in str(err) and "give output.path (or -o)" in str(err)
    assert load_config(PAPER, ["name=paper-γ_2.run"]).name == "paper-γ_2.run"  # any plain file name is fine


@pytest.mark.parametrize(
    ("override", "message"),
    [
        # a field of words keeps pydantic's list of words (YAML reads off/no/yes/on as booleans)
        ("plant.disturbance.kind=off", "plant.disturbance.kind: Input should be 'none', 'sinusoid', 'step' or"),
        ("initial_conditions.then=no", "initial_conditions.then: Input should be"),
        ("name=no", "name: Input should be a valid string (got false)."),
        # a number or a word: both are offered
        ("controller={kind: pd_ilc, q_cutoff: on}", "controller.q_cutoff: must be a number or 'none': true and false"),
        # fixed at 0, and false is not 0
        ("controller={kind: p_ilc, Ld: false}", "controller.Ld: is fixed at 0 for p_ilc"),
    ],
)
def test_true_or_false_is_refused_with_the_fields_own_words(override, message):
    """Found by review: a kind given 'off' said 'must be a number'; p_ilc's Ld: false was taken as 0."""
    err = _error([override, *SHORT])
    assert message in str(err), str(err)


def test_numpy_booleans_from_python_are_refused_too():
    cfg = load_config(PAPER)
    with pytest.raises(ConfigError, match=r"iterations: must be a number: .* \(got true\)"):
        cfg.simulation.iterations = np.bool_(True)
    with pytest.raises(ConfigError, match=r"Kc: must be a number: .* \(got \[true, false\]\)"):
        cfg.controller.observer.Kc = np.array([True, False])
    assert cfg.simulation.iterations == 10 and cfg.controller.observer.Kc == [4.0, 4.0]


@pytest.mark.parametrize(
    ("value", "got"),
    [(np.False_, "false"), (np.array(False), "false"), ([False], "[false]"), (np.array([0.0]), "[0.0]")],
)
def test_p_ilc_ld_refuses_numpy_false_and_lists_as_it_refuses_false(value, got):
    """Found by review: Ld's own check saw only Python's bool, so np.False_ (== 0) was taken as Ld = 0; a
    one-element array passed 'v in (0, 0.0)'. The message shows the value as YAML writes it."""
    with pytest.raises(ConfigError, match=rf"controller\.Ld: is fixed at 0 for p_ilc.*\(got {re.escape(got)}\)"):
        load_config(data={"controller": {"kind": "p_ilc", "Ld": value}})
    cfg = load_config(data={"controller": {"kind": "p_ilc"}})
    with pytest.raises(ConfigError, match=r"Ld: is fixed at 0"):
        cfg.controller.Ld = value
    for zero in (0, 0.0, np.float64(0.0), np.int64(0), np.array(0.0)):
        assert load_config(data={"controller": {"kind": "p_ilc", "Ld": zero}}).controller.Ld == 0


def test_booleans_inside_object_arrays_and_tuples_are_refused_and_shown_as_yaml():
    """Found by review: an object array [True, 1.0] was taken as [1.0, 1.0] (only a bool dtype was looked at),
    and a tuple's np.False_ was shown as 'np.False_'."""
    cfg = load_config(PAPER)
    with pytest.raises(ConfigError, match=r"Kc: must be a number: .* \(got \[true, 1\.0\]\)"):
        cfg.controller.observer.Kc = np.array([True, 1.0], dtype=object)
    assert cfg.controller.observer.Kc == [4.0, 4.0]
    with pytest.raises(ConfigError, match=r"positions: must be a number: .* \(got \[\[false, 0\.3\]\]\)"):
        load_config(data={"initial_conditions": {"positions": [(np.False_, 0.3)]}})
    ok = np.array([4.0, 5.0], dtype=object)
    cfg.controller.observer.Kc = ok
    assert cfg.controller.observer.Kc == [4.0, 5.0]
