"""Scenarios of spec B4 and computed torque (B3): off they change nothing; on, each does what B4 says.

Independent references: closed-form error dynamics of computed torque,
scipy's ``solve_ivp`` on the numpy dynamics, closed-form point-mass gravity,
the min-jerk polynomial, numpy's statistics of the drawn noise.
"""

from __future__ import annotations

import copy
import re
import warnings

import numpy as np
import pytest
import yaml
from conftest import CONFIGS
from scipy.integrate import solve_ivp

from ailc_cli.config import diagnose
from ailc_cli.config.loader import config_from_dict, config_hash, load_config
from ailc_cli.errors import ConfigError
from ailc_cli.iterations import iterate
from ailc_cli.plants import build as build_robot, plant_kind
from ailc_cli.scenarios import trial
from ailc_cli.scenarios.references import evaluate, reference_arrays

PAPER = yaml.safe_load((CONFIGS / "paper.yaml").read_text())


def paper(**changes) -> dict:
    """The paper config as plain data, short (T = 0.5 s), with top-level blocks replaced or merged."""
    raw = copy.deepcopy(PAPER)
    raw["simulation"].update(T=0.5, t_settle=0.2, iterations=2)
    for key, value in changes.items():
        if isinstance(value, dict) and isinstance(raw.get(key), dict) and key not in ("controller", "reference"):
            raw[key] = {**raw[key], **value}
        else:
            raw[key] = value
    return raw


def run(raw: dict):
    return list(iterate(config_from_dict(raw)))


def ct(**kw) -> dict:
    return {"kind": "computed_torque", **kw}


def assert_same_run(a, b):
    assert len(a) == len(b)
    for ra, rb in zip(a, b, strict=True):
        assert ra.signals.keys() == rb.signals.keys()
        for k in ra.signals:
            np.testing.assert_array_equal(ra.signals[k], rb.signals[k], err_msg=k)
        for k in ra.metrics:
            np.testing.assert_array_equal(ra.metrics[k], rb.metrics[k], err_msg=k)


@pytest.fixture(scope="module")
def clean():
    return run(paper())


# ----------------------------------------------------------------- off = before
def test_every_scenario_written_out_but_off_is_bit_identical_and_hashes_alike(clean):
    raw = paper(
        measurement={"noise": {"sigma": 0.0}, "quantization": {"counts_per_rev": None}},
        seed=0,
        plant={"payload": {"mass": 0.0, "from_iteration": 1}, "disturbance": {"kind": "none"}},
        reference={**PAPER["reference"], "kind": "sinusoid"},
    )
    assert config_hash(config_from_dict(raw)) == config_hash(config_from_dict(paper()))
    assert_same_run(run(raw), clean)
    assert "q_m" not in clean[0].signals  # recorded only when a measurement scenario is on


# ------------------------------------------------------------------ measurement
NOISY = {"noise": {"sigma": 1.0e-3, "dt": 5.0e-3}, "quantization": {"counts_per_rev": 65536}}


@pytest.fixture(scope="module")
def noisy():
    return run(paper(measurement=NOISY, seed=3))


def test_noise_is_reproducible_by_seed_and_independent_per_iteration(noisy):
    assert_same_run(run(paper(measurement=NOISY, seed=3)), noisy)
    cfg = config_from_dict(paper(measurement=NOISY, seed=3))
    n1, n2 = trial.noise_table(cfg, 1), trial.noise_table(cfg, 2)
    assert not np.allclose(n1, n2)
    other = trial.noise_table(config_from_dict(paper(measurement=NOISY, seed=4)), 1)
    assert not np.allclose(n1, other)
    # trial j's draws do not depend on what ran before it (a resumed run draws the same)
    np.testing.assert_array_equal(trial.noise_table(cfg, 2), n2)
    assert abs(np.corrcoef(n1[:, 0], n2[:, 0])[0, 1]) < 0.5


@pytest.mark.parametrize("key,seed", [("seed", -5), ("seed", 2**32 + 7), ("initial_conditions.random.seed", -5)])
def test_a_seed_outside_its_range_is_refused(tmp_path, key, seed):
    """``seed`` -5 drew the noise of 4294967291 (masked to 32 bits) under another hash; a negative
    ``initial_conditions.random.seed`` was a numpy traceback. Both are refused at load, exit 2."""
    from typer.testing import CliRunner

    from ailc_cli.cli import app

    path = tmp_path / "seed.yaml"
    path.write_text(yaml.safe_dump(paper(measurement=NOISY, initial_conditions={"then": "random"})))
    with pytest.raises(ConfigError, match=rf"{re.escape(key)}: "):
        load_config(path, [f"{key}={seed}"])
    r = CliRunner().invoke(app, ["validate", str(path), "--set", f"{key}={seed}"])
    assert r.exit_code == 2 and isinstance(r.exception, SystemExit) and key in r.output, r.output
    assert load_config(path, ["seed=4294967295"]).seed == 2**32 - 1  # the largest


@pytest.mark.parametrize(
    "counts,words",
    [
        (True, "must be a number.*got true"),
        (False, "must be a number.*got false"),
        (1, "whole turns.*none to switch"),
        (0, "at least 2.*none to switch"),
    ],
)
def test_an_encoder_of_fewer_than_two_counts_or_a_bool_is_refused(counts, words):
    """``counts_per_rev: true`` was taken as 1, which gives q_m only in {0, 2 pi}: both refused, naming the field."""
    raw = paper(measurement={"quantization": {"counts_per_rev": counts}})
    with pytest.raises(ConfigError, match=rf"measurement\.quantization\.counts_per_rev: .*{words}"):
        config_from_dict(raw)
    raw["measurement"]["quantization"]["counts_per_rev"] = 2
    assert config_from_dict(raw).measurement.quantization.counts_per_rev == 2


def test_noise_statistics_and_zero_order_hold():
    cfg = config_from_dict(
        paper(
            measurement={"noise": {"sigma": [1e-3, 2e-3]}},
            simulation={**PAPER["simulation"], "T": 200.0, "t_settle": 1.0},
        )
    )
    table = trial.noise_table(cfg, 1)
    N = table.shape[0]
    assert N == 200001
    np.testing.assert_allclose(table.std(axis=0), [1e-3, 2e-3], rtol=4 / np.sqrt(2 * N))
    assert np.all(np.abs(table.mean(axis=0)) < 4 * np.array([1e-3, 2e-3]) / np.sqrt(N))


def test_the_controller_sees_held_quantized_noise_and_the_metrics_the_true_positions(noisy, clean):
    r = noisy[0]
    q, qm, e = r.signals["q"], r.signals["q_m"], r.signals["e"]
    step = 2 * np.pi / 65536
    np.testing.assert_allclose(qm, np.rint(qm / step) * step, rtol=0, atol=1e-15)  # on the encoder's grid
    cfg = config_from_dict(paper(measurement=NOISY, seed=3))
    table = trial.noise_table(cfg, 1)
    k = np.arange(q.shape[0])
    expected = trial.measure(q, table[k // 5], step)  # held for 5 record intervals (noise.dt = 5 record_dt)
    np.testing.assert_allclose(qm, expected, rtol=0, atol=1e-15)
    qd = clean[0].signals["e"] + clean[0].signals["q"]  # the reference at the samples
    np.testing.assert_allclose(e, qd - q, rtol=0, atol=1e-15)  # the metrics' error uses the true q
    assert not np.array_equal(r.signals["u"], clean[0].signals["u"])


def test_chunks_continue_the_noise_exactly(noisy, monkeypatch):
    import ailc_cli.iterations as iterations

    # chunks of at most 0.0123 s: ending between record and noise samples
    monkeypatch.setattr(iterations, "CHUNK_SECONDS", 0.0123)
    assert_same_run(run(paper(measurement=NOISY, seed=3)), noisy)


# ------------------------------------------------------------ computed torque
@pytest.fixture(scope="module")
def ct_clean():
    return run(paper(controller=ct(Kp=400.0, Kd=40.0), plant={"gravity": 9.81}))


def test_computed_torque_with_the_exact_model_obeys_its_error_polynomial(ct_clean):
    """e'' + 40 e' + 400 e = 0 exactly: e(t) = (e0 + (e0' + 20 e0) t) exp(-20 t), to RK4's accuracy."""
    for r in ct_clean:
        e = r.signals["e"]
        t = np.arange(e.shape[0])[:, None] * 1e-3
        e0, ed0 = e[0], 1.0 - r.signals["q_dot"][0]  # qd'(0) = amplitude x frequency = 1
        np.testing.assert_allclose(e, (e0 + (ed0 + 20 * e0) * t) * np.exp(-20 * t), rtol=0, atol=1e-9)


def test_computed_torque_is_an_oracle_that_noise_does_not_reach(ct_clean):
    noisy = run(paper(controller=ct(Kp=400.0, Kd=40.0), plant={"gravity": 9.81}, measurement=NOISY, seed=3))
    for a, b in zip(ct_clean, noisy, strict=True):
        np.testing.assert_array_equal(a.signals["u"], b.signals["u"])
        np.testing.assert_array_equal(a.signals["e"], b.signals["e"])


def test_computed_torque_with_a_model_error_against_solve_ivp():
    """Masses and inertias x 1.3: tau = 1.3 (M a + C q' + G), integrated independently by scipy."""
    raw = paper(controller=ct(Kp=[100.0, 150.0], Kd=[20.0, 25.0], model_error=0.3), plant={"gravity": 9.81})
    r = run(raw)[0]
    cfg = config_from_dict(raw)
    robot = build_robot(cfg.plant)
    kp, kd = np.array([100.0, 150.0]), np.array([20.0, 25.0])

    def f(t, s):
        q, qd = s[:2], s[2:]
        ref = np.array([np.sin(t), np.sin(t)]), np.array([np.cos(t), np.cos(t)]), -np.array([np.sin(t), np.sin(t)])
        a = ref[2] + kd * (ref[1] - qd) + kp * (ref[0] - q)
        tau = 1.3 * robot.rne(q, qd, a)
        return np.concatenate([qd, robot.accel(q, qd, tau)])

    t = np.arange(501) * 1e-3
    sol = solve_ivp(
        f, (0, 0.5), np.concatenate([r.signals["q"][0], [0.0, 0.0]]), t_eval=t, method="DOP853", rtol=1e-12, atol=1e-12
    )
    np.testing.assert_allclose(r.signals["q"], sol.y[:2].T, rtol=0, atol=1e-9)


def test_computed_torque_on_another_arm_needs_its_gains(tmp_path):
    (tmp_path / "robots").mkdir()
    (tmp_path / "robots" / "planar3.yaml").write_text((CONFIGS / "robots" / "planar3.yaml").read_text())
    raw = paper(controller=ct())
    raw["plant"] = {"from": "robots/planar3.yaml"}
    raw["reference"] = {"amplitude": 0.5}
    raw["initial_conditions"] = {"then": "random"}
    path = tmp_path / "ct.yaml"
    path.write_text(yaml.safe_dump(raw))
    with pytest.raises(ConfigError, match=r"controller\.Kp.*paper's arm"):
        load_config(path)
    raw["controller"] = ct(Kp=400.0, Kd=40.0)
    path.write_text(yaml.safe_dump(raw))
    assert load_config(path).controller.Kp == 400.0


def test_computed_torque_on_a_two_link_arm_that_is_not_the_papers_needs_its_gains_as_the_baselines_do():
    """The paper's arm is two_link_planar with the paper's parameters, for B3's defaults as for B1-B2's."""
    for name in ("computed_torque", "pd", "pd_ilc"):
        with pytest.raises(ConfigError, match=r"controller\.Kp.*m2 = 6, not 5"):
            load_config(data=paper(controller={"kind": name}, plant={"m2": 6.0}))
    assert load_config(data=paper(controller=ct())).controller.Kp == 400.0  # the paper's arm: the defaults


def test_computed_torque_gains_beyond_rk4s_stability_are_refused_and_do_diverge(monkeypatch):
    """B3's error polynomial is exact with the exact model, so RK4's stability of its poles decides the run."""
    from ailc_cli.config.diagnostics import max_stable_step, rk4_growth

    # the known bounds: -2.785 on the real axis, 2 sqrt(2) on the imaginary one
    assert rk4_growth(-2.78) < 1.0 < rk4_growth(-2.79) and rk4_growth(2.82j) < 1.0 < rk4_growth(2.84j)
    stiff = paper(controller=ct(Kp=400.0, Kd=2.0e5))
    stiff["simulation"].update(T=0.01, t_settle=0.005, iterations=1)
    with pytest.raises(
        ConfigError, match=r"controller\.Kd: joint 1: .*outside RK4's stability region.*dt <= 1\.39e-05"
    ):
        load_config(data=stiff)
    import ailc_cli.controllers.computed_torque.kind as ct_module

    with monkeypatch.context() as m:  # without the check, the run: the refusal was right
        m.setattr(ct_module, "_check_step", lambda *args: None)
        assert run(stiff)[0].status == "diverged"
    dt_max = max_stable_step(np.roots([1.0, 2.0e5, 400.0]))
    assert dt_max == pytest.approx(2.785 / 2.0e5, rel=1e-3)  # the fast pole on RK4's real-axis bound
    ok = copy.deepcopy(stiff)
    ok["simulation"].update(dt=1.0e-5, record_dt=1.0e-4)
    load_config(data=ok)
    assert run(ok)[0].status == "ok"
    # the suggested step is itself stable, also right at the bound (Kd dt = 2.7852 at dt = 2.5e-5)
    edge = copy.deepcopy(stiff)
    edge["controller"]["Kd"] = 111412.0
    with pytest.raises(ConfigError) as exc:
        load_config(data=edge)
    suggested = float(re.search(r"dt <= ([0-9.e+-]+) s", str(exc.value)).group(1))
    assert suggested < 2.5e-5
    edge["simulation"].update(dt=suggested, record_dt=suggested * 40, T=suggested * 400, t_settle=suggested * 200)
    load_config(data=edge)
    warned = copy.deepcopy(stiff)
    warned["controller"]["model_error"] = 0.1  # not the exact polynomial any more: a warning, not a refusal
    assert any("RK4" in str(w) for w in diagnose(config_from_dict(warned)).warnings)


# ------------------------------------------------------------------ references
def test_min_jerk_is_the_quintic_and_rests_at_both_ends():
    cfg = config_from_dict(
        paper(reference={"kind": "min_jerk", "start": [0.1, -0.2], "goal": [0.6, 0.3], "duration": 0.4})
    )
    arr = reference_arrays(cfg.reference, 2, 0.5)
    t = np.linspace(0, 0.5, 101)
    q, v, a = evaluate(arr, t)
    s = np.clip(t / 0.4, 0, 1)[:, None]
    np.testing.assert_allclose(
        q, [0.1, -0.2] + np.array([0.5, 0.5]) * (10 * s**3 - 15 * s**4 + 6 * s**5), rtol=0, atol=1e-14
    )
    np.testing.assert_allclose(v[[0, 80, -1]], 0.0, atol=1e-12)
    np.testing.assert_allclose(a[[0, 80, -1]], 0.0, atol=1e-9)
    h = 1e-6  # the derivatives are the value's
    qp, _, _ = evaluate(arr, t[1:-1] + h)
    qm, _, _ = evaluate(arr, t[1:-1] - h)
    np.testing.assert_allclose(v[1:-1], (qp - qm) / (2 * h), atol=1e-7)


@pytest.mark.parametrize("duration", [1e-300, 1e-5])
def test_a_min_jerk_shorter_than_the_step_is_refused(duration):
    """A move inside one step of dt = 2.5e-5 s: its coefficients overflow (divide-by-zero warnings, divergence)."""
    raw = paper(reference={"kind": "min_jerk", "goal": 1.0, "duration": duration})
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # no numpy warning on the way to the error
        with pytest.raises(ConfigError, match=r"reference\.duration: .* shorter than the step simulation\.dt.*Fix:"):
            load_config(None, data=raw)
    raw["reference"]["duration"] = 2.5e-5  # one step: a steep move, but computable
    load_config(None, data=raw)


@pytest.mark.parametrize(
    "reference",
    [
        {"kind": "min_jerk", "start": [0.1, -0.2], "goal": [0.6, 0.3], "duration": 0.3},
        {
            "kind": "multisine",
            "amplitude": [0.3, [0.1, 0.2]],
            "frequency": [2.0, 7.0],
            "phase": [0.5, 0.0],
            "offset": [0.1, 0.0],
        },
    ],
    ids=["min_jerk", "multisine"],
)
def test_the_compiled_reference_is_consistent_with_its_derivatives(reference):
    """Computed torque from q(0) = qd(0), q'(0) = qd'(0) tracks exactly only if qd, qd', qd'' agree in the loop."""
    cfg0 = config_from_dict(paper(reference=reference))
    q0, v0, _ = evaluate(reference_arrays(cfg0.reference, 2, 0.5), 0.0)
    raw = paper(
        controller=ct(Kp=400.0, Kd=40.0),
        plant={"gravity": 9.81},
        reference=reference,
        initial_conditions={"positions": [list(q0)], "velocity": "match_reference"},
    )
    r = run(raw)[0]
    assert np.max(np.abs(r.signals["e"])) < 1e-10


def test_a_table_equal_to_the_sinusoid_reproduces_the_sinusoid_run(clean, tmp_path):
    t = np.arange(0, 0.6 + 1e-12, 1e-3)
    np.save(tmp_path / "sine.npy", np.column_stack([t, np.sin(t), np.sin(t)]))
    raw = paper(reference={"kind": "table", "path": str(tmp_path / "sine.npy")})
    table = run(raw)
    for a, b in zip(clean, table, strict=True):
        np.testing.assert_allclose(b.signals["e"], a.signals["e"], rtol=0, atol=1e-9)
        np.testing.assert_allclose(b.metrics["sup_abs_e"], a.metrics["sup_abs_e"], rtol=1e-8)


def test_a_table_must_cover_the_trial_and_be_well_formed(tmp_path):
    t = np.arange(0, 0.3, 1e-3)
    np.save(tmp_path / "short.npy", np.column_stack([t, t, t]))
    (tmp_path / "bad.csv").write_text("t,q1,q2\n0,0,0\n0.1,1,x\n")
    (tmp_path / "cols.csv").write_text("t,q1\n0,0\n0.2,1\n0.4,1\n0.6,2\n")
    cases = {"short.npy": "covers", "bad.csv": "cannot read", "cols.csv": "position columns", "nope.csv": "exist"}
    for name, words in cases.items():
        raw = paper(reference={"kind": "table", "path": str(tmp_path / name)})
        raw["name"] = "t"
        path = tmp_path / f"{name}.yaml"
        path.write_text(yaml.safe_dump(raw))
        with pytest.raises(ConfigError, match=rf"reference\.path.*{words}"):
            load_config(path)


def _table_file(tmp_path, name: str) -> None:
    """The reviewer's tables that gave a traceback, a warning, or were read wrongly."""
    t = np.arange(0, 0.61, 0.01)
    good = np.column_stack([t, t, t])
    if name == "text.npy":
        np.save(tmp_path / name, np.array([["a", "b", "c"]] * 10))
    elif name == "records.npy":
        np.save(tmp_path / name, np.zeros(10, dtype=[("t", "f8"), ("q1", "f8"), ("q2", "f8")]))
    elif name == "complex.npy":
        np.save(tmp_path / name, good.astype(complex))
    elif name == "folder.npy":
        (tmp_path / name).mkdir()
    elif name == "empty.csv":
        (tmp_path / name).write_text("")
    elif name == "nan_first.csv":  # before t = 0: it was taken for a header and dropped, and the rest covers [0, T]
        (tmp_path / name).write_text("-0.01,nan,0.3\n" + "".join(f"{x:g},0,0\n" for x in t))
    elif name == "inf_at_0.csv":  # at t = 0: dropped too, then refused as not covering [0, T]
        (tmp_path / name).write_text("0,inf,0.3\n" + "".join(f"{x:g},0,0\n" for x in t[1:]))


@pytest.mark.parametrize(
    "name,words",
    [
        ("text.npy", "holds text"),
        ("records.npy", "structured array"),
        ("complex.npy", "complex numbers"),
        ("folder.npy", "is a folder"),
        ("empty.csv", "has shape"),
        ("nan_first.csv", "not a finite number: nan in sample row 1, column 2"),
        ("inf_at_0.csv", "not a finite number: inf in sample row 1, column 2"),
    ],
)
def test_a_bad_table_is_refused_naming_reference_path_without_a_traceback_or_warning(tmp_path, name, words):
    from typer.testing import CliRunner

    from ailc_cli.cli import app

    _table_file(tmp_path, name)
    raw = paper(reference={"kind": "table", "path": str(tmp_path / name)})
    path = tmp_path / "table.yaml"
    path.write_text(yaml.safe_dump(raw))
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # numpy's ComplexWarning, loadtxt's "input contained no data"
        with pytest.raises(ConfigError, match=rf"reference\.path: .*{re.escape(words)}"):
            load_config(path)
    r = CliRunner().invoke(app, ["validate", str(path)])
    assert r.exit_code == 2 and isinstance(r.exception, SystemExit), r.output
    assert words in " ".join(r.output.split()) and "Traceback" not in r.output


def test_a_header_and_a_header_less_table_read_alike(tmp_path):
    """The header rule changed only for rows of numbers: a header row is still skipped, a number row kept."""
    from ailc_cli.config.tables import read_table

    body = "".join(f"{x:g},{2 * x:g},1e-3\n" for x in np.arange(0, 0.61, 0.01))
    (tmp_path / "head.csv").write_text("t,q1,q2\n" + body)
    (tmp_path / "bare.csv").write_text(body)
    np.testing.assert_array_equal(read_table(tmp_path / "head.csv"), read_table(tmp_path / "bare.csv"))
    assert read_table(tmp_path / "bare.csv").shape == (61, 3)


# ------------------------------------------------------------ disturbance, payload
def test_a_step_disturbance_changes_nothing_before_it_starts(clean):
    r = run(paper(plant={"disturbance": {"kind": "step", "amplitude": [5.0, -2.0], "t0": 0.25}}))
    k = 250  # samples before t0 are the clean run's, bit for bit
    np.testing.assert_array_equal(r[0].signals["q"][:k], clean[0].signals["q"][:k])
    assert np.max(np.abs(r[0].signals["q"][k + 5 :] - clean[0].signals["q"][k + 5 :])) > 1e-6


def test_iteration_varying_disturbance_draws_within_its_spread():
    cfg = config_from_dict(
        paper(
            plant={
                "disturbance": {
                    "kind": "iteration_varying",
                    "amplitude": [2.0, 1.0],
                    "phase": [0.5, 0.0],
                    "spread": 0.25,
                }
            },
            seed=11,
        )
    )
    draws = [trial.disturbance(cfg, j) for j in range(1, 41)]
    amp = np.array([a for a, _ in draws])
    ph = np.array([p for _, p in draws])
    assert np.all(np.abs(amp / [2.0, 1.0] - 1) <= 0.25) and np.all(np.abs(ph - [0.5, 0.0]) <= 0.25 * np.pi)
    assert np.std(amp[:, 0]) > 0.05 and len({round(a, 12) for a in amp[:, 0]}) == 40
    np.testing.assert_array_equal(trial.disturbance(cfg, 7)[0], amp[6])  # reproducible per iteration


def test_a_drifting_payload_needs_two_iterations():
    """B4's drift ``mass (j - 1) / (J - 1)`` is 0 (or 0/0) in every iteration of a one-iteration run: refused."""
    raw = paper(plant={"payload": {"mass": 2.0, "mode": "drift"}})
    raw["simulation"]["iterations"] = 1
    with pytest.raises(
        ConfigError, match=r"plant\.payload\.mode: drift .*simulation\.iterations is 1.*Fix: run at least 2"
    ):
        load_config(None, data=raw)
    raw["simulation"]["iterations"] = 2
    assert trial.payload_mass(load_config(None, data=raw), 2) == 2.0


def test_payload_gravity_is_a_point_mass_at_the_tip_for_every_planar_kind():
    q = np.array([0.3, -0.7])
    l1, l2, g, mp = 1.0, 0.5, 9.81, 2.0
    tip = mp * g * np.array([l1 * np.cos(q[0]) + l2 * np.cos(q.sum()), l2 * np.cos(q.sum())])
    two = config_from_dict(paper(plant={"gravity": g})).plant
    planar = plant_kind("planar").config()  # the paper's arm, vertical, g = 9.81
    for plant in (two, planar):
        kind = plant_kind(plant.kind)
        base, loaded = build_robot(plant), build_robot(kind.with_payload(plant, mp))
        np.testing.assert_allclose(loaded.gravload(q) - base.gravload(q), tip, rtol=1e-12)
    np.testing.assert_allclose(
        build_robot(plant_kind("two_link_planar").with_payload(two, mp)).inertia(q),
        build_robot(plant_kind("planar").with_payload(planar, mp)).inertia(q),
        rtol=1e-12,
    )


def test_payload_schedules_and_the_controller_is_not_told(clean):
    step = config_from_dict(paper(plant={"payload": {"mass": 2.0, "from_iteration": 2}}))
    drift = config_from_dict(
        paper(
            plant={"payload": {"mass": 2.0, "mode": "drift"}},
            simulation={**PAPER["simulation"], "T": 0.5, "t_settle": 0.2, "iterations": 5},
        )
    )
    assert [trial.payload_mass(step, j) for j in (1, 2, 3)] == [0.0, 2.0, 2.0]
    assert [trial.payload_mass(drift, j) for j in range(1, 6)] == [0.0, 0.5, 1.0, 1.5, 2.0]
    r = run(paper(plant={"payload": {"mass": 2.0, "from_iteration": 2}}))
    np.testing.assert_array_equal(r[0].signals["q"], clean[0].signals["q"])  # iteration 1 carries nothing
    assert not np.array_equal(r[1].signals["q"], clean[1].signals["q"])


def test_an_edited_table_never_resumes_a_run_made_with_the_old_one(tmp_path):
    """The stored config records the table's digest; resuming after an edit is refused, naming reference.sha256."""
    from ailc_cli.config.loader import config_differences, config_to_yaml
    from ailc_cli.errors import AilcUserError
    from ailc_cli.experiment import run_experiment

    t = np.arange(0, 0.6 + 1e-12, 1e-3)
    table = tmp_path / "ref.npy"
    np.save(table, np.column_stack([t, np.sin(t), np.sin(t)]))
    cfg = config_from_dict(paper(reference={"kind": "table", "path": str(table)}))
    assert cfg.reference.sha256 is not None and cfg.reference.sha256 in config_to_yaml(cfg)
    stored_yaml, stored_hash = config_to_yaml(cfg), config_hash(cfg)  # what the results file records

    def stop(it):
        raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        run_experiment(cfg, tmp_path / "cut.h5", on_iteration=stop)
    np.save(table, np.column_stack([t, np.sin(t), 1.01 * np.sin(t)]))  # the table is edited between the runs
    edited = config_from_dict(paper(reference={"kind": "table", "path": str(table)}))
    with pytest.raises(AilcUserError, match=r"different config \(reference\.sha256: '"):
        run_experiment(edited, tmp_path / "cut.h5", resume=True)
    # the stored config read again is refused by its own digest, so it cannot hash like today's
    with pytest.raises(ConfigError, match="reference.sha256: the table .* is not the one this config was made with"):
        load_config(data=yaml.safe_load(stored_yaml))
    # a file from before the digest was recorded: the table cannot be told the same, so it is a difference
    old = yaml.safe_load(stored_yaml)
    del old["reference"]["sha256"]
    diffs = config_differences(yaml.safe_dump(old), stored_hash, edited)
    assert diffs and "records no digest of its table" in diffs[0]
    # restored, the run resumes (and an old file's config matches by its hash alone)
    np.save(table, np.column_stack([t, np.sin(t), np.sin(t)]))
    assert config_differences(yaml.safe_dump(old), stored_hash, cfg) == []
    summary = run_experiment(
        config_from_dict(paper(reference={"kind": "table", "path": str(table)})), tmp_path / "cut.h5", resume=True
    )
    assert summary.status == "complete"
