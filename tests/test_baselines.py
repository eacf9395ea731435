"""The baseline kinds pd (B1), pd_ilc and p_ilc (B2) against independent computations.

- the closed loop of each law against the same equations integrated by
  scipy's DOP853 at tight tolerance, with the two-link dynamics written out
  here from the closed form (Spong & Vidyasagar), not the package's;
- the between-trial update against scipy.signal directly, and Q's zero
  phase and gain against the closed form of the bilinear Butterworth;
- the criterion rho against a closed form and a polynomial evaluation;
- what the theory and B2's independent implementation say about
  convergence (pd_ilc at the defaults) and divergence (p_ilc, Lp > 2 Kp).

Compiled pairs are shared: one short pd run (dirty derivative and measured
velocity use the same stepper), one short pd_ilc run, the paper-horizon
pd_ilc and p_ilc runs.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from conftest import cli_output
from scipy import signal
from scipy.integrate import solve_ivp
from typer.testing import CliRunner

from ailc_cli import load_config, simulate_experiment
from ailc_cli.cli import app
from ailc_cli.config import diagnose
from ailc_cli.controllers import is_oracle
from ailc_cli.controllers.baselines import criterion as crit
from ailc_cli.controllers.baselines.config import is_paper_arm
from ailc_cli.controllers.baselines.kind import criterion, hand_over
from ailc_cli.controllers.baselines.learning import Q_GAIN_TOLERANCE, q_coefficients, q_magnitude
from ailc_cli.errors import ConfigError
from ailc_cli.iterations import Resume, iterate, prepare

T_SHORT = 0.5
KP, KD, TAU_D = 100.0, np.array([60.0, 20.0]), 0.005
LP, LD = np.array([60.0, 30.0]), np.array([3.0, 0.15])


def _short(kind: str, **ctl):
    return load_config(
        None,
        data={
            "name": f"short-{kind}",
            "controller": {"kind": kind, **ctl},
            "simulation": {"T": T_SHORT, "t_settle": 0.25, "iterations": 2},
        },
    )


# ----------------------------------------------------------- an independent arm
P_ARM = dict(m1=10.0, m2=5.0, l1=1.0, lc1=0.5, lc2=0.25, I1=0.83, I2=0.3)  # the paper's (spec 8), gravity 0


def arm_inertia(q):
    m1, m2, l1, lc1, lc2, I1, I2 = (P_ARM[k] for k in ("m1", "m2", "l1", "lc1", "lc2", "I1", "I2"))
    c2 = np.cos(q[1])
    d11 = m1 * lc1**2 + m2 * (l1**2 + lc2**2 + 2 * l1 * lc2 * c2) + I1 + I2
    d12 = m2 * (lc2**2 + l1 * lc2 * c2) + I2
    d22 = m2 * lc2**2 + I2
    return np.array([[d11, d12], [d12, d22]])


def arm_accel(q, qd, tau):
    h = P_ARM["m2"] * P_ARM["l1"] * P_ARM["lc2"] * np.sin(q[1])
    C = np.array([[-h * qd[1], -h * (qd[0] + qd[1])], [h * qd[0], 0.0]])
    return np.linalg.solve(arm_inertia(q), tau - C @ qd)


def reference(t):
    return np.array([np.sin(t), np.sin(t)]), np.array([np.cos(t), np.cos(t)])


def scipy_trial(q0, time, *, measured=False, uff=None, grid=None):
    """One trial of B1/B2's closed loop by DOP853: q, ed and the interval-average torque on ``time``."""

    def tau_of(t, q, qd, w):
        r, rd = reference(t)
        em = r - q
        ed = rd - qd if measured else (em - w) / TAU_D
        ff = np.zeros(2) if uff is None else np.array([np.interp(t, grid, uff[:, i]) for i in range(2)])
        return ff + KP * em + KD * ed, ed, em

    def f(t, s):
        q, qd, w = s[0:2], s[2:4], s[4:6]
        tau, ed, _ = tau_of(t, q, qd, w)
        return np.concatenate([qd, arm_accel(q, qd, tau), ed if not measured else np.zeros(2), tau])

    r0, _ = reference(0.0)
    s0 = np.concatenate([q0, [0.0, 0.0], r0 - q0, [0.0, 0.0]])  # w(0) = e_m(0): no kick
    sol = solve_ivp(
        f,
        (0.0, time[-1]),
        s0,
        method="DOP853",
        rtol=1e-12,
        atol=1e-12,
        t_eval=time,
        max_step=np.inf if uff is None else grid[1] - grid[0],
    )
    assert sol.success
    q, qd, w = sol.y[0:2].T, sol.y[2:4].T, sol.y[4:6].T
    ed = np.array([tau_of(t, q[k], qd[k], w[k])[1] for k, t in enumerate(time)])
    u_avg = np.diff(sol.y[6:8].T, axis=0) / np.diff(time)[:, None]
    return q, ed, u_avg


# ---------------------------------------------------------------- compiled runs
@pytest.fixture(scope="module")
def pd_runs():
    return {v: simulate_experiment(_short("pd", velocity=v)) for v in ("dirty_derivative", "measured")}


@pytest.fixture(scope="module")
def pd_ilc_run():
    return simulate_experiment(_short("pd_ilc"))


@pytest.mark.parametrize("velocity", ["dirty_derivative", "measured"])
def test_pd_law_matches_scipy(pd_runs, velocity):
    out = pd_runs[velocity]
    assert out.status == "complete"
    time = out.setup.time
    for it in out.iterations:
        q0 = out.setup.q0[it.j - 1]
        q, ed, u_avg = scipy_trial(q0, time, measured=velocity == "measured")
        assert np.ptp(it.signals["q"][:, 0]) > 0.1  # it moved
        np.testing.assert_allclose(it.signals["q"], q, rtol=0, atol=1e-9)
        np.testing.assert_allclose(it.signals["ed"], ed, rtol=0, atol=1e-7)
        np.testing.assert_allclose(it.signals["u"][1:], u_avg, rtol=0, atol=1e-6)
        # u(0): Kp e(0), plus Kd qd'(0) = Kd for measured velocity (q'(0) = 0); no derivative kick otherwise
        r0 = np.array([0.0, 0.0])
        kick = KD * 1.0 if velocity == "measured" else 0.0
        np.testing.assert_allclose(it.signals["u"][0], KP * (r0 - q0) + kick, rtol=1e-13)
        assert "uff" not in it.signals and it.carry_T == {}


def test_pd_ilc_first_trial_is_pd_and_second_applies_the_update(pd_runs, pd_ilc_run):
    pd, ilc = pd_runs["dirty_derivative"], pd_ilc_run
    first = ilc.iterations[0]
    # uff_1 = 0: the first trial is the PD trial, bit for bit
    np.testing.assert_array_equal(first.signals["uff"], 0.0)
    np.testing.assert_array_equal(first.signals["q"], pd.iterations[0].signals["q"])
    # the carry holds e_m and ed sampled on the profile grid (= the record grid here)
    np.testing.assert_array_equal(first.carry_profile["e_m"], first.signals["e"])
    np.testing.assert_array_equal(first.carry_profile["ed"], first.signals["ed"])
    # uff_2 by hand: scipy's butter + filtfilt of Lp e_m + Ld ed, no shift
    time = ilc.setup.time
    b, a = signal.butter(2, 20.0, fs=1.0 / 1e-3)
    uff2 = signal.filtfilt(b, a, LP * first.signals["e"] + LD * first.signals["ed"], axis=0)
    second = ilc.iterations[1]
    np.testing.assert_allclose(second.carry_profile["uff"], uff2, rtol=0, atol=1e-9 * np.max(np.abs(uff2)))
    assert np.max(np.abs(uff2)) > 1.0  # a real feedforward
    # and trial 2's closed loop with that feedforward, read by linear interpolation, against scipy
    q, ed, u_avg = scipy_trial(ilc.setup.q0[1], time, uff=uff2, grid=time)
    np.testing.assert_allclose(second.signals["q"], q, rtol=0, atol=1e-8)
    np.testing.assert_allclose(second.signals["u"][1:], u_avg, rtol=0, atol=1e-5)
    # metrics of the learned feedforward
    np.testing.assert_allclose(second.metrics["sup_abs_uff"], np.max(np.abs(second.signals["uff"]), axis=0))
    assert set(second.metrics) >= {"sup_abs_e_settled", "l2_u", "sup_abs_uff", "l2_uff"}


def test_pd_ilc_resume_is_bit_identical(pd_ilc_run, tmp_path):
    """Interrupted after trial 1 and resumed from the file, pd_ilc's file equals an unbroken run's, bit for bit.

    The file keeps trial 1's own uff, e_m, ed profiles; the resumed run must apply the update to
    them (hand_over) before trial 2, as the unbroken run did.
    """
    import h5py

    from ailc_cli import run_experiment

    cfg = _short("pd_ilc")
    run_experiment(cfg, tmp_path / "whole.h5")

    def stop(it):
        raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        run_experiment(cfg, tmp_path / "cut.h5", on_iteration=stop)
    assert run_experiment(cfg, tmp_path / "cut.h5", resume=True).status == "complete"
    with h5py.File(tmp_path / "whole.h5", "r") as a, h5py.File(tmp_path / "cut.h5", "r") as b:
        assert "uff_profile" in a["parameters"] and np.any(a["signals/uff"][1] != 0)
        for group in ("signals", "metrics", "parameters"):
            for name in a[group]:
                if name != "wall_time":
                    np.testing.assert_array_equal(a[group][name][...], b[group][name][...], err_msg=name)
    # and the library's Resume from trial 1's profiles gives trial 2 of the fixture's run
    resumed = list(iterate(cfg, resume=Resume(2, pd_ilc_run.iterations[0].carry_profile)))
    np.testing.assert_array_equal(resumed[0].signals["uff"], pd_ilc_run.iterations[1].signals["uff"])


# ---------------------------------------------------------------- the update (no loop)
def _setup(**ctl):
    cfg = load_config(
        None, data={"controller": {"kind": "pd_ilc", **ctl}, "simulation": {"T": 4.0, "t_settle": 1.0, "iterations": 2}}
    )
    return prepare(cfg).engine.controller


def _stored_profile(rng, n_p=4001):
    return rng.standard_normal((n_p, 6))  # uff | e_m | ed, 2 joints


def test_update_identity_q_and_lead_by_hand():
    rng = np.random.default_rng(1)
    rows = _stored_profile(rng)
    uff, em, ed = rows[:, :2], rows[:, 2:4], rows[:, 4:]
    out = hand_over(_setup(q_cutoff="none"), rows)
    np.testing.assert_allclose(out[:, :2], uff + LP * em + LD * ed, rtol=1e-15, atol=1e-15)
    np.testing.assert_array_equal(out[:, 2:], 0.0)
    lead = 3
    out = hand_over(_setup(q_cutoff="none", lead=lead), rows)
    for k in (0, 1, 2000, 3997):  # advanced by 3 samples
        np.testing.assert_allclose(out[k, :2], uff[k] + LP * em[k + lead] + LD * ed[k + lead], rtol=1e-14)
    for k in (3998, 3999, 4000):  # the last value held
        np.testing.assert_allclose(out[k, :2], uff[k] + LP * em[-1] + LD * ed[-1], rtol=1e-14)


def _bilinear_butterworth_gain(f, fc, fs, order):
    """filtfilt's gain |H|^2 of a bilinear-transformed Butterworth low-pass, in closed form."""
    return 1.0 / (1.0 + (np.tan(np.pi * f / fs) / np.tan(np.pi * fc / fs)) ** (2 * order))


def _amplitude_phase(x, t, f):
    """Least-squares amplitude and phase of a sinusoid of frequency f in x(t)."""
    A = np.column_stack([np.sin(2 * np.pi * f * t), np.cos(2 * np.pi * f * t)])
    (s, c), *_ = np.linalg.lstsq(A, x, rcond=None)
    return np.hypot(s, c), np.arctan2(c, s)


@pytest.mark.parametrize("f_hz", [1.0, 45.0])
def test_q_is_zero_phase_and_attenuates_per_its_squared_magnitude(f_hz):
    """A sinusoid passes Q with no phase shift and the gain |H|^2 (below cutoff: ~1; above: attenuated)."""
    setup = _setup(Lp=1.0, Ld=0.0)  # out = Q[uff + e_m]
    t = np.arange(4001) * 1e-3
    x = np.sin(2 * np.pi * f_hz * t + 0.3)
    rows = np.zeros((t.size, 6))
    rows[:, 2] = rows[:, 3] = x
    y = hand_over(setup, rows)[:, 0]
    mid = slice(1000, 3000)  # away from the ends, where the padding matters
    amp, ph = _amplitude_phase(y[mid], t[mid], f_hz)
    gain = _bilinear_butterworth_gain(f_hz, 20.0, 1000.0, 2)
    np.testing.assert_allclose(amp, gain, rtol=1e-4)
    assert abs(ph - 0.3) < 1e-6
    if f_hz > 20:
        assert gain < 0.05
    # the criterion's |Q| is the same closed form
    np.testing.assert_allclose(q_magnitude(np.array([f_hz]), q_coefficients(2, 20.0, 1e-3), 1e-3), gain, rtol=1e-10)


# ------------------------------------------------------------------ the criterion rho
def test_rho_of_p_type_at_zero_frequency_is_one_minus_lp_over_kp():
    """Q = identity, Ld = 0: 1 - Lp G(0) = 1 - Lp / Kp; with Lp = 2.5 Kp the maximum is there, 1.5 (B2)."""
    cfg = load_config(None, data={"controller": {"kind": "p_ilc", "Lp": 250.0, "q_cutoff": "none"}})
    c = criterion(cfg)
    np.testing.assert_allclose(c.rho, 1.5, rtol=1e-6)
    assert np.all(c.freq_hz < 1e-2)
    # a_i = (M^-1)_ii at qd(0) = 0 from the closed-form inertia
    np.testing.assert_allclose(c.a, np.diag(np.linalg.inv(arm_inertia(np.zeros(2)))), rtol=1e-12)
    for lp in (30.0, 80.0, 170.0):
        r0 = crit.ratio(np.array([1e-6]), c.a[0], KP, 0.0, lp, 0.0, TAU_D, None, 1e-3)[0]
        np.testing.assert_allclose(r0, abs(1 - lp / KP), rtol=1e-9)


def test_rho_curve_against_polynomial_evaluation():
    """|Q| |1 - L G| from the closed-loop transfer function as polynomials, evaluated by scipy.signal.freqs."""
    a, kp, kd, lp, ld, td = 0.17, 100.0, 60.0, 60.0, 3.0, 0.005
    # 1 - L G = (s^2 + a C - a L) / (s^2 + a C), times (td s + 1) above and below
    num = np.polyadd(np.polymul([1, 0, 0], [td, 1]), a * np.polysub([kp * td + kd, kp], [lp * td + ld, lp]))
    den = np.polyadd(np.polymul([1, 0, 0], [td, 1]), a * np.array([kp * td + kd, kp]))
    f = np.geomspace(1e-3, 499.0, 300)
    _, h = signal.freqs(num, den, worN=2 * np.pi * f)
    qgain = _bilinear_butterworth_gain(f, 20.0, 1000.0, 2)
    ba = q_coefficients(2, 20.0, 1e-3)
    np.testing.assert_allclose(crit.ratio(f, a, kp, kd, lp, ld, td, ba, 1e-3), qgain * np.abs(h), rtol=1e-9)
    best = crit.convergence_criterion([a], [kp], [kd], [lp], [ld], td, ba, 1e-3)
    assert best.rho[0] >= np.max(qgain * np.abs(h)) - 1e-12


def test_validate_reports_rho_of_the_defaults():
    """B2: rho about 1.02 at 1.5 Hz on joint 1 at the defaults (marginal): a warning, not an error."""
    cfg = load_config(None, data={"controller": {"kind": "pd_ilc"}})
    d = diagnose(cfg)
    assert d.ok
    c = criterion(cfg)
    assert 1.0 < c.rho[0] < 1.05 and 1.0 < c.freq_hz[0] < 2.0
    assert any("rho" in label for label, _ in d.kind_lines)
    rho_warnings = [w.message for w in d.warnings if "rho" in w.message]
    assert len(rho_warnings) == 1 and "joint 1 (1.02" in rho_warnings[0]
    assert "joint 2" not in rho_warnings[0]  # rho_2 < 1


# ------------------------------------------------- Q's (b, a) form against second-order sections
def _q_config(q_order, q_cutoff, T=2.0):
    return {
        "controller": {"kind": "pd_ilc", "q_order": q_order, "q_cutoff": q_cutoff},
        "simulation": {"T": T, "t_settle": 0.2, "iterations": 2},
    }


@pytest.mark.parametrize("q_order", range(1, 13))
@pytest.mark.parametrize("q_cutoff", [0.5, 1.0, 2.0, 5.0, 20.0, 100.0])
def test_an_accepted_q_filter_is_the_butterworth_its_sos_form_is(q_order, q_cutoff):
    """B2's ``filtfilt(b, a)`` is accepted only where it equals scipy's second-order-sections Butterworth.

    The reference is ``butter(..., output='sos')`` with ``sosfiltfilt`` (the same padding length) and
    ``sosfreqz``. Accepted: the filtered signal and ``rho`` agree with it to a few times the tolerance
    (``Q_GAIN_TOLERANCE``, 1e-4). Refused: the (b, a) form is unstable or its gain departs from the sos
    form's by more than the tolerance, and the message names both fields and the fix.
    """
    fs = 1000.0  # the profile grid: record_dt = 1 ms
    b, a = signal.butter(q_order, q_cutoff, fs=fs)
    sos = signal.butter(q_order, q_cutoff, fs=fs, output="sos")
    f = np.geomspace(1e-4, fs / 2, 4000)
    _, h_ba = signal.freqz(b, a, worN=f, fs=fs)
    _, h_sos = signal.sosfreqz(sos, worN=f, fs=fs)
    tol = Q_GAIN_TOLERANCE
    unsound = np.max(np.abs(np.roots(a))) >= 1 - 1e-6 or not np.max(np.abs(np.abs(h_ba) - np.abs(h_sos))) <= tol
    try:
        cfg = load_config(None, data=_q_config(q_order, q_cutoff))
    except ConfigError as exc:
        text = str(exc)
        assert unsound, text
        assert "controller.q_order" in text and "controller.q_cutoff" in text and "Fix:" in text
        return
    assert not unsound
    x = np.random.default_rng(3).standard_normal((2001, 2)).cumsum(axis=0)
    y_ba = signal.filtfilt(b, a, x, axis=0)
    y_sos = signal.sosfiltfilt(sos, x, axis=0, padlen=3 * (q_order + 1))
    assert np.max(np.abs(y_ba - y_sos)) <= 3 * tol * np.max(np.abs(x))
    rho_sos = [
        np.max(np.abs(h_sos) ** 2 * crit.ratio(f, a_i, KP, KD[i], LP[i], LD[i], TAU_D, None, 1e-3))
        for i, a_i in enumerate(criterion(cfg).a)
    ]
    rho_ba = [
        np.max(crit.ratio(f, a_i, KP, KD[i], LP[i], LD[i], TAU_D, (b, a), 1e-3))
        for i, a_i in enumerate(criterion(cfg).a)
    ]
    np.testing.assert_allclose(rho_ba, rho_sos, rtol=3 * tol)


@pytest.mark.parametrize(
    "sets,needles",
    [
        (["controller.q_order=16"], ["unstable", "q_order <= 10"]),
        (["controller.q_order=8", "controller.q_cutoff=1", "simulation.T=2"], ["|z| = 1.016", "q_order <= 4"]),
        (["controller.q_order=5", "controller.q_cutoff=0.5", "simulation.T=2"], ["inaccurate", "q_order <= 4"]),
    ],
)
def test_validate_refuses_an_unstable_or_inaccurate_q_filter(tmp_path, sets, needles):
    """The reviewer's cases: ``ailc validate`` printed a nonsense rho and exited 0; the run diverged."""
    path = tmp_path / "ilc.yaml"
    path.write_text("controller: {kind: pd_ilc}\nsimulation: {T: 0.5, t_settle: 0.2, iterations: 2}\n")
    r = CliRunner().invoke(app, ["validate", str(path), *[a for s in sets for a in ("--set", s)]])
    text = " ".join(cli_output(r).split())
    assert r.exit_code == 2, text
    assert isinstance(r.exception, SystemExit) and "Traceback" not in text
    for needle in ["controller.q_order", "controller.q_cutoff", "higher controller.q_cutoff", *needles]:
        assert needle in text, (needle, text)


# ------------------------------------------------------------ convergence theory
@pytest.fixture(scope="module")
def paper_pd_ilc():
    """pd_ilc at the defaults on the paper's arm, reference, schedule and horizon: 10 iterations."""
    cfg = load_config(None, data={"name": "paper-pd-ilc", "controller": {"kind": "pd_ilc"}})
    assert is_paper_arm(cfg.plant) and cfg.simulation.T == 15.0 and cfg.simulation.iterations == 10
    return simulate_experiment(cfg)


def test_pd_ilc_defaults_lower_the_settled_error_every_iteration(paper_pd_ilc):
    out = paper_pd_ilc
    assert out.status == "complete"
    settled = np.array([it.metrics["sup_abs_e_settled"] for it in out.iterations])
    assert np.all(np.diff(settled, axis=0) < 0), settled
    # B2's independent implementation: joint 1 starts at 0.11, joint 2 at 0.020 (and reach 0.0085, 0.0014 at 12)
    np.testing.assert_allclose(settled[0], [0.11, 0.020], rtol=0.05)
    assert np.all(settled[-1] < 0.1 * settled[0])


def test_p_ilc_with_lp_above_twice_kp_diverges():
    """Lp = 250 > 2 Kp: rho = 1.5 at low frequency, and the settled error grows (B2: from iteration 2)."""
    cfg = load_config(
        None,
        data={"name": "p-ilc-diverges", "controller": {"kind": "p_ilc", "Lp": 250.0}, "simulation": {"iterations": 4}},
    )
    assert criterion(cfg).rho[0] > 1.4
    out = simulate_experiment(cfg)
    settled = np.array([it.metrics["sup_abs_e_settled"][0] for it in out.iterations if it.status == "ok"])
    assert len(settled) >= 3
    assert np.all(np.diff(settled) > 0) and settled[-1] > 2 * settled[0], settled


# ------------------------------------------------------------------- bad configs
ROBOTS = Path(__file__).resolve().parents[1] / "configs" / "robots"
PUMA_POSITIONS = "initial_conditions: {positions: [[0.1, 0.6, 3.1, 0.0, 0.8, 0.0]]}\n"


@pytest.mark.parametrize(
    "content,needles",
    [
        # a missing gain off the paper's arm: the field, the reason, the arm
        (
            "plant: {kind: two_link_planar, m2: 6.0}\ncontroller: {kind: pd, Kd: 10.0}\n",
            ["controller.Kp: is not given", "m2 = 6, not 5", "controller.tau_d: is not given"],
        ),
        (
            f"plant: {{from: {ROBOTS / 'puma560.yaml'}}}\n{PUMA_POSITIONS}"
            "controller: {kind: pd_ilc, Kp: 50.0, Kd: 5.0, tau_d: 0.002, Lp: 10.0}\n",
            ["controller.Ld: is not given", "serial_dh with 6 joints"],
        ),
        ("controller: {kind: pd, Kp: [100, 100, 100]}\n", ["controller.Kp: has 3 entries; the arm has 2 joints"]),
        ("controller: {kind: pd_ilc, Lp: [1.0]}\n", ["controller.Lp: has 1 entries"]),
        ("controller: {kind: pd, tau_d: -0.005}\n", ["controller.tau_d", "greater than 0"]),
        ("controller: {kind: pd, Kp: -5}\n", ["controller.Kp", "must be > 0"]),
        ("controller: {kind: pd_ilc, Ld: -1}\n", ["controller.Ld", "must be >= 0"]),
        ("controller: {kind: p_ilc, Ld: 2.0}\n", ["controller.Ld", "fixed at 0 for p_ilc"]),
        ("controller: {kind: pd_ilc, q_cutoff: 600}\n", ["controller.q_cutoff", "Nyquist"]),
        ("controller: {kind: pd, tau_d: 5.0e-6}\n", ["simulation.dt", "unstable on the dirty derivative"]),
        ("controller: {kind: pd, velocity: estimated}\n", ["controller.velocity"]),
    ],
)
@pytest.mark.parametrize("command", ["validate", "run"])
def test_bad_baseline_configs_exit_2_naming_the_field(tmp_path, content, needles, command):
    path = tmp_path / "bad.yaml"
    path.write_text(content)
    out = tmp_path / "never.h5"
    args = [command, str(path)] + (["-o", str(out)] if command == "run" else [])
    r = CliRunner().invoke(app, args)
    text = " ".join(cli_output(r).split())
    assert r.exit_code == 2, text
    assert isinstance(r.exception, SystemExit) and "Traceback" not in text
    for needle in needles:
        assert needle in text, (needle, text)
    assert not out.exists()


def test_a_missing_gain_is_fine_when_given_on_another_arm():
    cfg = load_config(
        None,
        data={
            "plant": {"kind": "two_link_planar", "m2": 6.0},
            "controller": {"kind": "pd", "Kp": 80.0, "Kd": [40.0, 10.0], "tau_d": 0.004},
        },
    )
    assert not is_paper_arm(cfg.plant) and cfg.controller.Kp == 80.0
    # measured velocity needs no tau_d
    load_config(
        None,
        data={
            "plant": {"kind": "two_link_planar", "m2": 6.0},
            "controller": {"kind": "pd", "Kp": 80.0, "Kd": 40.0, "velocity": "measured"},
        },
    )


@pytest.mark.parametrize("velocity,oracle", [("dirty_derivative", False), ("measured", True)])
def test_validate_labels_measured_velocity_an_oracle(tmp_path, velocity, oracle):
    path = tmp_path / "pd.yaml"
    path.write_text(f"controller: {{kind: pd, velocity: {velocity}}}\n")
    r = CliRunner().invoke(app, ["validate", str(path)])
    text = " ".join(cli_output(r).split())
    assert r.exit_code == 0, text
    assert ("ORACLE" in text) is oracle
    assert is_oracle(load_config(path)) is oracle


def test_results_file_of_measured_velocity_says_oracle(tmp_path):
    from ailc_cli import load_results, run_experiment

    cfg = _short("pd", velocity="measured")
    run_experiment(cfg, tmp_path / "pd.h5")
    data = load_results(tmp_path / "pd.h5")
    assert bool(data.attrs["oracle"]) is True and data.attrs["controller_kind"] == "pd"
    assert "ed" in data.signals and "uff" not in data.signals
    import h5py

    with h5py.File(tmp_path / "pd.h5", "r") as f:
        assert f["signals/ed"].attrs["units"] == "rad/s" and "B1" in f["signals/ed"].attrs["description"]


def test_report_of_pd_ilc_draws_the_learned_feedforward(tmp_path):
    """``ailc report`` of a pd_ilc file: its feedforward figure, none of the paper controller's own."""
    from ailc_cli import load_results, run_experiment
    from ailc_cli.report import write_report
    from ailc_cli.report.feedforward import fig_feedforward

    run_experiment(_short("pd_ilc"), tmp_path / "ilc.h5")
    data = load_results(tmp_path / "ilc.h5")
    result = write_report(data, tmp_path / "report")
    assert {"convergence", "tracking", "control", "feedforward"} <= set(result.figures)
    assert not {"boundary_layer", "observer", "parameters", "terms"} & set(result.figures)
    fig = fig_feedforward(data)
    from ailc_cli.report.style import caption_of

    assert "iterations 1–2" in caption_of(fig) and "status complete" in caption_of(fig)
    for i, ax in enumerate(fig.axes[:2]):
        drawn = [line.get_ydata() for line in ax.get_lines()]
        assert len(drawn) == 2  # one line per iteration
        for j, y in enumerate(drawn):
            np.testing.assert_array_equal(y, data.signals["uff"][j, :, i])


def test_a_left_out_default_hashes_like_the_written_default():
    """On the paper's arm, ``Kp`` left out is ``Kp: 100``: the same experiment, the same hash."""
    from ailc_cli.config.loader import config_hash

    short = {"kind": "pd_ilc"}
    full = {"kind": "pd_ilc", "Kp": 100.0, "Kd": [60.0, 20.0], "tau_d": 0.005, "Lp": [60.0, 30.0], "Ld": [3.0, 0.15]}
    a, b = (load_config(None, data={"controller": c}) for c in (short, full))
    assert config_hash(a) == config_hash(b)
    c = load_config(None, data={"controller": {**full, "Lp": [60.0, 31.0]}})
    assert config_hash(c) != config_hash(a)


def test_report_compare_overlays_a_baseline_with_the_paper_run(tmp_path, small_run):
    """``ailc report --compare`` of a paper run and a pd_ilc run: the measures each has, '–' where not."""
    from ailc_cli import load_results, run_experiment
    from ailc_cli.report import write_compare
    from ailc_cli.report.compare import compare_table, fig_compare_convergence
    from ailc_cli.report.context import RunView

    run_experiment(_short("pd_ilc"), tmp_path / "ilc.h5")
    paper, ilc = load_results(small_run), load_results(tmp_path / "ilc.h5")
    views = [RunView(paper, "paper"), RunView(ilc, "pd_ilc")]
    table = compare_table(views)
    ephi = [k for k, h in enumerate(table.headers) if h[0] == "sup|eφ|"]
    assert table.rows[1][ephi[0]] == "–" and table.rows[0][ephi[0]] != "–"
    fig = fig_compare_convergence(views)
    settled = [ax for ax in fig.axes if "settled" in ax.get_title() and ax.get_title().startswith("joint 1")][0]
    np.testing.assert_array_equal(settled.get_lines()[1].get_ydata(), ilc.metrics["sup_abs_e_settled"][:, 0])
    write_compare([small_run, tmp_path / "ilc.h5"], tmp_path / "cmp")


def test_the_run_table_of_a_baseline_shows_its_own_metrics_not_dashes(tmp_path):
    """``ailc run`` of a kind without ``ephi`` prints B5's common metrics, every cell a number."""
    from ailc_cli.cli import app

    path = tmp_path / "pd.yaml"
    path.write_text(
        f"name: pd-short\ncontroller: {{kind: pd}}\nsimulation: {{T: {T_SHORT}, t_settle: 0.25, iterations: 2}}\n"
    )
    r = CliRunner().invoke(app, ["run", str(path), "-o", str(tmp_path / "pd.h5")])
    text = cli_output(r)
    assert r.exit_code == 0, text
    lines = text.splitlines()
    header = next(line for line in lines if line.split()[:1] == ["iter"])
    assert header.split() == ["iter", "sup|e|", "t>=t_settle", "rms", "e", "sup|u|", "l2", "u", "wall", "s"], header
    rows = [line.split() for line in lines if line.split()[:1] in (["1"], ["2"])]
    assert len(rows) == 2 and all(len(row) == 6 and "-" not in row for row in rows), rows


# ------------------------------------------------- RK4 and the feedback's poles
@pytest.mark.parametrize("tau_d", [0.0, 0.005])
def test_the_feedback_poles_make_one_plus_the_loop_gain_vanish(tau_d):
    """B1's PD on the decoupled joint a / s^2: each pole is a root of 1 + P(s) C(s)."""
    from ailc_cli.controllers.baselines.kind import feedback_poles

    a, kp, kd = 3.2, 400.0, 60.0
    poles = feedback_poles(a, kp, kd, tau_d)
    assert len(poles) == (3 if tau_d else 2)
    for s in poles:
        loop = (a / s**2) * (kp + kd * s / (tau_d * s + 1.0))
        assert abs(1.0 + loop) < 1e-9 * max(1.0, abs(loop))


@pytest.mark.parametrize(("factor", "diverges"), [(0.9, False), (1.1, True)])
def test_gains_whose_poles_leave_rk4s_region_are_warned_about_and_the_run_diverges(factor, diverges):
    """With measured velocity the fast pole is about -a Kd: Kd 10 % below RK4's bound runs, 10 % above it the
    run diverges by the step alone, and only then ailc validate warns, naming the largest stable dt."""
    c = _short("pd", velocity="measured")
    a = np.diag(np.linalg.inv(arm_inertia(np.zeros(2))))  # qd(0) = 0 on the paper's reference
    dt = c.simulation.dt
    kd = 2.785 * factor / (a.max() * dt)
    cfg = _short("pd", velocity="measured", Kp=100.0, Kd=kd)
    warnings = [w for w in diagnose(cfg).warnings if "RK4's stability region" in w.message]
    assert bool(warnings) is diverges
    if diverges:
        (w,) = warnings
        assert w.field == "controller.Kd" and w.message.startswith("joint 2: on the linearised arm (a = (M^-1)_ii")
        bound = float(w.fix.rsplit("simulation.dt <= ", 1)[1].split(" s")[0])
        assert 0.85 * dt < bound < dt
    outcome = simulate_experiment(cfg)
    assert (outcome.status == "diverged") is diverges


@pytest.mark.parametrize("velocity", ["measured", "dirty_derivative"])
@pytest.mark.parametrize("kind", ["pd", "pd_ilc", "p_ilc"])
def test_an_undamped_joint_far_inside_rk4s_region_is_not_warned_about(kind, velocity):
    """Found by review: Kd = 0 puts two poles on the imaginary axis, where |R(iy)| < 1 exactly but may round to
    1 + 2.2e-16, and validate warned 'outside RK4's stability region' with a bound 6000 times the step."""
    from ailc_cli.config.diagnostics import rk4_growth, rk4_stable

    rounded = [y for y in np.linspace(1e-4, 1e-3, 200) if rk4_growth(1j * y) > 1.0]
    assert rounded  # the rounding the check must not read as growth
    # exactly, |R(iy)|^2 = 1 - y^6/72 + y^8/576, below 1 for y^2 < 8
    assert all(y * y < 8.0 and rk4_stable(1j * y) for y in rounded)
    assert not rk4_stable(2.9j) and rk4_stable(2.8j)  # the bound, 2 sqrt(2) on the imaginary axis, still holds
    extra = {"Lp": 50.0} if kind == "p_ilc" else {}
    for kp in (50.0, 100.0, 200.0):
        cfg = _short(kind, velocity=velocity, Kp=kp, Kd=0.0, **extra)
        assert not [w.message for w in diagnose(cfg).warnings if "RK4" in w.message]
