"""Torque limits (issue 19, ``plant.torque_limit``): the engine clips the law's torque before the plant.

What is checked, each against something other than the engine itself:

- the config: ``none``, one number or one per joint; a wrong length or a
  non-positive value refused; an unset limit hashes as before the option existed;
- pointwise, through the plain ``f(t, x)``: the applied torque is exactly
  ``clip(commanded, -limit, limit)``, and the disturbance and friction act on
  the clipped torque, not before it;
- a saturated run's record: ``|u| <= limit`` (up to the quadrature's rounding),
  ``u(0) = clip(u_cmd(0))`` exactly, and the metrics ``sup_abs_u``, ``l2_u``
  measure the applied ``u``, recomputed here from the record;
- with a limit too large to act, every signal, metric and carried profile equals
  the unlimited run bit for bit (paper controller, grid rules, PD, PD-ILC,
  computed torque), and ``u_cmd`` equals ``u``;
- the closed loop under saturation against an independent integration: the
  two-link arm in closed form (spec 1) with a clipped PD law, integrated by
  scipy's ``solve_ivp`` (DOP853) at tight tolerance;
- the results file: schema 2 with ``u_cmd`` beside ``u``, exported both, drawn
  both; the schema-1 fixture still reads, exports and draws.
"""

from __future__ import annotations

import shutil
from pathlib import Path

import h5py
import numpy as np
import pytest
from scipy.integrate import solve_ivp

from ailc_cli import load_config, simulate_experiment
from ailc_cli.closed_loop import ClosedLoop
from ailc_cli.config.loader import config_differences, config_hash
from ailc_cli.errors import ConfigError
from ailc_cli.experiment import run_experiment
from ailc_cli.export import export_results
from ailc_cli.storage import SCHEMA_VERSION, load_results

ROOT = Path(__file__).resolve().parents[1]
CONFIGS = ROOT / "configs"
FIXTURE = Path(__file__).parent / "fixtures" / "schema1-interrupted.h5"
FIXTURE_SETS = ["simulation.T=0.3", "simulation.t_settle=0.1", "simulation.iterations=3"]  # make_schema1.py

SHORT = ["simulation.T=0.3", "simulation.t_settle=0.1", "simulation.iterations=2"]
#: PD with measured velocity on the paper's arm, lifted by a little gravity, with viscous friction and a
#: sinusoidal disturbance: the law has no state, so f(t, x) at a recorded sample needs only q and q'.
PD_MEASURED = [
    "controller.velocity=measured",
    "plant.gravity=1.0",
    "plant.friction.viscous=[0.5, 0.2]",
    "plant.disturbance.kind=sinusoid",
    "plant.disturbance.amplitude=[3.0, 1.0]",
    "plant.disturbance.frequency=[2.0, 3.0]",
]
LIMIT = [30.0, 8.0]  # joint 1 peaks near 50 N m and joint 2 near 80 N m without it (PD on this reference)
HUGE = "plant.torque_limit=1e300"


def _pd(*sets: str):
    return load_config(CONFIGS / "pd.yaml", [*SHORT, *PD_MEASURED, *sets])


# ------------------------------------------------------------------ config
@pytest.mark.parametrize(
    ("value", "expected"),
    [("none", None), ("null", None), ("87", 87.0), ("[87, 12]", [87.0, 12.0])],
)
def test_config_takes_none_one_value_or_one_per_joint(value, expected):
    cfg = load_config(CONFIGS / "pd.yaml", [f"plant.torque_limit={value}"])
    assert cfg.plant.torque_limit == expected


@pytest.mark.parametrize(
    ("value", "says"),
    [("[1, 2, 3]", "3 entries"), ("0", "greater than 0"), ("-5", "greater than 0"), ("true", "true and false")],
)
def test_config_refuses_a_wrong_length_or_a_non_positive_limit(value, says):
    with pytest.raises(ConfigError) as err:
        load_config(CONFIGS / "pd.yaml", [f"plant.torque_limit={value}"])
    assert "plant.torque_limit" in str(err.value) and says in str(err.value)


def test_an_unset_limit_hashes_as_before_the_option_and_one_value_as_its_list():
    paper = load_config(CONFIGS / "paper.yaml")
    assert config_hash(load_config(CONFIGS / "paper.yaml", ["plant.torque_limit=none"])) == config_hash(paper)
    # a file written before the option existed (its /config has no torque_limit) is the same experiment
    with h5py.File(FIXTURE, "r", locking=False) as f:
        stored, sha = f["config"][()].decode(), str(f.attrs["config_sha256"])
    assert "torque_limit" not in stored
    assert config_differences(stored, sha, load_config(CONFIGS / "paper.yaml", FIXTURE_SETS)) == []
    one = load_config(CONFIGS / "paper.yaml", ["plant.torque_limit=50"])
    both = load_config(CONFIGS / "paper.yaml", ["plant.torque_limit=[50, 50]"])
    other = load_config(CONFIGS / "paper.yaml", ["plant.torque_limit=[50, 40]"])
    assert config_hash(one) == config_hash(both) != config_hash(paper)
    assert config_hash(other) != config_hash(one)


# -------------------------------------------------------- pointwise, f(t, x)
@pytest.fixture(scope="module")
def saturated():
    """A saturated PD run (measured velocity) and its closed loop."""
    cfg = _pd(f"plant.torque_limit={LIMIT}")
    return cfg, simulate_experiment(cfg), ClosedLoop(cfg)


def test_f_applies_exactly_the_clipped_torque_and_adds_friction_and_disturbance_after(saturated):
    cfg, res, loop = saturated
    off, n = loop.offsets, 2
    assert loop.params.limited and off["iIu_cmd"] == 3 * n
    carry = loop.initial_carry()
    it = res.iterations[0]
    lim = np.array(LIMIT)
    t = res.setup.time
    clipped = 0
    plant = loop.plant_p
    for k in range(0, len(t), 7):
        x = np.zeros(loop.params.size)
        x[:n], x[n : 2 * n] = it.signals["q"][k], it.signals["q_dot"][k]
        dx = loop.f(t[k], x, carry)
        u, u_cmd = dx[off["iIu"] : off["iIu"] + n], dx[off["iIu_cmd"] : off["iIu_cmd"] + n]
        np.testing.assert_array_equal(u, np.clip(u_cmd, -lim, lim))
        assert np.all(np.abs(u) <= lim)
        clipped += int(np.sum(np.abs(u_cmd) > lim))
        # the plant saw u - Fv q' + d: recompute q'' from the closed form of spec 1
        fv, amp, w = np.array([0.5, 0.2]), np.array([3.0, 1.0]), np.array([2.0, 3.0])
        tau = u - fv * x[n : 2 * n] + amp * np.sin(w * t[k])
        np.testing.assert_allclose(
            dx[n : 2 * n], two_link_accel(x[:n], x[n : 2 * n], tau, plant), rtol=1e-12, atol=1e-12
        )
    assert clipped > 10  # the limit acted on many of the samples checked


# ------------------------------------------------------------ the record
@pytest.mark.parametrize("case", ["pd_measured", "pd_dirty", "computed_torque"])
def test_a_saturated_record_stays_within_the_limit_and_the_metrics_read_it(case, saturated):
    if case == "pd_measured":
        cfg, res = saturated[0], saturated[1]
    elif case == "pd_dirty":
        cfg = load_config(CONFIGS / "pd.yaml", [*SHORT, f"plant.torque_limit={LIMIT}"])
        res = simulate_experiment(cfg)
    else:
        cfg = load_config(
            CONFIGS / "paper.yaml",
            [*SHORT, "controller={kind: computed_torque, model_error: 0.1}", "plant.torque_limit=[40, 4]"],
        )
        res = simulate_experiment(cfg)
    lim = np.asarray(cfg.plant.torque_limit)
    dt = cfg.simulation.record_dt
    for it in res.iterations:
        u, u_cmd = it.signals["u"], it.signals["u_cmd"]
        # interval averages of a torque within [-lim, lim], computed from a quadrature state: the bound
        # holds up to the rounding of that difference (the pointwise bound is exact, test above)
        assert np.all(np.abs(u) <= lim * (1 + 1e-9))
        np.testing.assert_array_equal(u[0], np.clip(u_cmd[0], -lim, lim))  # sample 0 is u(0), not an average
        assert np.any(np.abs(u_cmd) > 1.5 * lim)  # it did saturate
        np.testing.assert_array_equal(it.metrics["sup_abs_u"], np.max(np.abs(u[1:]), axis=0))
        np.testing.assert_array_equal(it.metrics["l2_u"], np.sqrt(np.sum(u[1:] ** 2, axis=0) * dt))
        assert np.all(it.metrics["sup_abs_u"] <= lim * (1 + 1e-9))


# ------------------------------------------------- a limit that never acts
HUGE_CASES = {
    "paper": (CONFIGS / "paper.yaml", SHORT),
    "grid": (CONFIGS / "paper.yaml", ["simulation.T=0.05", "simulation.t_settle=0.02", "controller.fnn.rules=grid"]),
    "pd": (CONFIGS / "pd.yaml", SHORT),
    "pd_ilc": (CONFIGS / "pd_ilc.yaml", SHORT),
    "computed_torque": (CONFIGS / "paper.yaml", [*SHORT, "controller={kind: computed_torque, model_error: 0.1}"]),
}


@pytest.mark.parametrize("case", sorted(HUGE_CASES))
def test_a_limit_that_never_acts_changes_no_bit(case):
    path, sets = HUGE_CASES[case]
    free = simulate_experiment(load_config(path, sets))
    capped = simulate_experiment(load_config(path, [*sets, HUGE]))
    assert len(free.iterations) == len(capped.iterations)
    for a, b in zip(free.iterations, capped.iterations, strict=True):
        assert a.status == b.status
        assert set(b.signals) == set(a.signals) | {"u_cmd"} and "u_cmd" not in a.signals
        for name, value in a.signals.items():
            np.testing.assert_array_equal(b.signals[name], value, err_msg=name)
        np.testing.assert_array_equal(b.signals["u_cmd"], a.signals["u"])
        for name, value in a.metrics.items():
            if name != "wall_time":
                np.testing.assert_array_equal(b.metrics[name], value, err_msg=name)
        for group in ("carry_T", "carry_profile"):
            for name, value in (getattr(a, group) or {}).items():
                np.testing.assert_array_equal(getattr(b, group)[name], value, err_msg=name)


# --------------------------------------------- an independent integration
def two_link_accel(q, qd, tau, p):
    """``q''`` of the paper's arm from spec 1's closed form (D, C, G written out), for ``tau`` at the joints."""
    m1, m2, l1, _l2, lc1, lc2, I1, I2, g = p
    c2, s2 = np.cos(q[1]), np.sin(q[1])
    D11 = m1 * lc1**2 + m2 * (l1**2 + lc2**2 + 2 * l1 * lc2 * c2) + I1 + I2
    D12 = m2 * (lc2**2 + l1 * lc2 * c2) + I2
    D22 = m2 * lc2**2 + I2
    h = m2 * l1 * lc2 * s2
    Cqd = np.array([-h * qd[1] * qd[0] - h * (qd[0] + qd[1]) * qd[1], h * qd[0] * qd[0]])
    g12 = m2 * lc2 * g * np.cos(q[0] + q[1])
    G = np.array([(m1 * lc1 + m2 * l1) * g * np.cos(q[0]) + g12, g12])
    return np.linalg.solve(np.array([[D11, D12], [D12, D22]]), tau - Cqd - G)


def test_the_saturated_closed_loop_matches_solve_ivp_of_a_clipped_pd_law(saturated):
    cfg, res, _ = saturated
    pl = cfg.plant
    p = (pl.m1, pl.m2, pl.l1, pl.l2, pl.lc1, pl.lc2, pl.I1, pl.I2, pl.gravity)
    Kp, Kd = np.array([100.0, 100.0]), np.array([60.0, 20.0])  # configs/pd.yaml
    fv, amp, w, lim = np.array([0.5, 0.2]), np.array([3.0, 1.0]), np.array([2.0, 3.0]), np.array(LIMIT)

    def f(t, z):
        q, qd = z[:2], z[2:4]
        u_cmd = Kp * (np.sin(t) - q) + Kd * (np.cos(t) - qd)  # qd = sin t, the paper's reference
        u = np.clip(u_cmd, -lim, lim)
        tau = u - fv * qd + amp * np.sin(w * t)
        return np.concatenate([qd, two_link_accel(q, qd, tau, p), u, u_cmd])

    t = res.setup.time
    dt = cfg.simulation.record_dt
    for j, it in enumerate(res.iterations):
        z0 = np.concatenate([it.signals["q"][0], it.signals["q_dot"][0], np.zeros(4)])
        assert np.array_equal(z0[:2], np.array(cfg.initial_conditions.positions[j]))
        sol = solve_ivp(f, (t[0], t[-1]), z0, method="DOP853", t_eval=t, rtol=1e-12, atol=1e-12)
        assert sol.success
        z = sol.y.T
        # RK4 at dt = 2.5e-5 against DOP853 at 1e-12. The clip puts kinks in u(t), where RK4 is no longer of
        # fourth order (the step across a switch errs by about dt^2 times the jump of u'); measured here:
        # q 1.3e-10 rad, q' 9e-9 rad/s, the interval average of u 2.9e-6 N m (in the interval of a switch),
        # u_cmd 1.7e-7 N m. The tolerances are about ten times those; clipping u - Fv q' + d instead (the
        # limit after the friction and the disturbance) is off by 2e-3 rad in q and 0.4 N m in u.
        np.testing.assert_allclose(it.signals["q"], z[:, :2], rtol=0, atol=2e-9)
        np.testing.assert_allclose(it.signals["q_dot"], z[:, 2:4], rtol=0, atol=1e-7)
        avg = np.diff(z[:, 4:8], axis=0) / dt  # the interval averages the engine records
        np.testing.assert_allclose(it.signals["u"][1:], avg[:, :2], rtol=0, atol=3e-5)
        np.testing.assert_allclose(it.signals["u_cmd"][1:], avg[:, 2:], rtol=0, atol=2e-6)
        assert np.max(np.abs(avg[:, 2:]) - lim) > 1.0  # the law asked for more than the limit


# ------------------------------------------------------- the results file
@pytest.fixture(scope="module")
def limited_file(tmp_path_factory):
    path = tmp_path_factory.mktemp("torque") / "limited.h5"
    run_experiment(_pd(f"plant.torque_limit={LIMIT}"), path)
    return path


def test_the_file_is_schema_2_with_the_commanded_and_the_applied_torque(limited_file, saturated):
    data = load_results(limited_file)
    assert data.attrs["schema_version"] == SCHEMA_VERSION == 2
    assert {"u", "u_cmd"} <= set(data.signals) and data.signals["u_cmd"].shape == data.signals["u"].shape
    assert "torque limit 30, 8 N m" in data.attrs["scenarios"]
    res = saturated[1]
    for j, it in enumerate(res.iterations):
        for name in ("u", "u_cmd"):
            np.testing.assert_array_equal(data.signals[name][j], it.signals[name])
        np.testing.assert_array_equal(data.metrics["sup_abs_u"][j], it.metrics["sup_abs_u"])
    with h5py.File(limited_file, "r", locking=False) as f:
        assert "applied" in f["signals/u"].attrs["description"]
        assert "commanded" in f["signals/u_cmd"].attrs["description"]


def test_the_export_holds_both_torques(limited_file, tmp_path):
    export_results(limited_file, "npz", out=tmp_path / "x.npz")
    data = load_results(limited_file)
    with np.load(tmp_path / "x.npz") as z:
        for name in ("u", "u_cmd"):
            np.testing.assert_array_equal(z[f"iter_1/signals/{name}"], data.signals[name][0])
            assert str(z[f"units/signals/{name}"]) == "N m"
    r = export_results(limited_file, "csv", out=tmp_path / "csv")
    assert any("u_cmd" in p.read_text().splitlines()[0] for p in r.paths if p.suffix == ".csv")


def test_the_torque_figure_draws_the_commanded_torque_dashed_behind_the_applied(limited_file):
    from ailc_cli.report.figures import fig_control

    data = load_results(limited_file)
    fig = fig_control(data)
    lines = fig.axes[0].get_lines()
    labels = [ln.get_label() for ln in lines]
    assert any(lab.startswith("commanded") for lab in labels) and any(lab.startswith("applied") for lab in labels)
    dashed = next(ln for ln in lines if ln.get_label().startswith("commanded"))
    np.testing.assert_array_equal(dashed.get_ydata(), data.signals["u_cmd"][-1][:, 0])


def test_a_schema_1_file_still_reads_exports_and_draws(tmp_path):
    from ailc_cli.report.figures import fig_control

    path = tmp_path / "old.h5"
    shutil.copy(FIXTURE, path)
    old = load_results(path)
    assert old.attrs["schema_version"] == 1 and "u_cmd" not in old.signals
    export_results(path, "npz", out=tmp_path / "old.npz")
    with np.load(tmp_path / "old.npz") as z:
        np.testing.assert_array_equal(z["iter_1/signals/u"], old.signals["u"][0])
    labels = [ln.get_label() for ln in fig_control(old).axes[0].get_lines()]
    assert labels and not any(lab.startswith(("commanded", "applied")) for lab in labels)
