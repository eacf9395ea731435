"""The whole engine against independent references (spec 7, 9, 10).

- scipy's adaptive DOP853 at tight tolerance integrating the same closed
  loop (smooth ``tanh`` switching) over a short horizon;
- step convergence: halving dt (smooth: every metric; sliding mode: the
  tracking-error metrics), and ``--check-step`` flagging what does move;
- the profile grid of the adaptive laws: a finer grid changes nothing;
- properties the spec states: the hand-over W_j(0) = W_(j-1)(T), the
  algebraic law for gamma = 1, the integrator for gamma = 0, divergence of
  ``m`` driven by ``|u|``, determinism.
"""

from __future__ import annotations

import numpy as np
import pytest
from conftest import small_config
from scipy.integrate import solve_ivp

from ailc_cli import load_results, run_experiment, simulate_experiment
from ailc_cli.closed_loop import ClosedLoop
from ailc_cli.controllers.ailc_ffnn.kind import weights_to_loop
from ailc_cli.iterations import prepare
from ailc_cli.metrics import METRICS, euclidean_norm, relative_change, stack_metrics

SMOOTH = ["controller.robust.switching=tanh", "controller.robust.width=1.0e-3"]


def _carry(W: np.ndarray, theta: np.ndarray, n_profile: int) -> np.ndarray:
    """The paper controller's carry rows [W (joint by joint) | theta], constant over the profile grid."""
    row = np.concatenate([weights_to_loop(W), np.asarray(theta).reshape(-1)])
    return np.ascontiguousarray(np.broadcast_to(row, (n_profile, row.size)).copy())


def _reference_solution(loop, x0, carry_prev, t_eval):
    """The closed loop integrated by scipy's DOP853 (rtol 1e-11) on the plain f(t, x)."""
    return solve_ivp(
        lambda t, x: loop.f(t, x, carry_prev),
        (0.0, t_eval[-1]),
        x0,
        method="DOP853",
        rtol=1e-11,
        atol=1e-13,
        t_eval=t_eval,
    )


@pytest.mark.parametrize(
    "rules,extra", [("diagonal", []), ("grid", []), ("grid", ["controller.adaptation.gamma1=0.0"])]
)
def test_engine_matches_solve_ivp_over_two_iterations(rules, extra):
    """RK4 at dt = 2.5e-5 against DOP853 at rtol 1e-11, smooth loop, T = 0.2 s.

    Grid rules take the fused path of the paper's controller (RK4 of W and
    xi inside their laws' passes, ``kernel.fused_rhs``); DOP853 sees the
    plain right-hand side f(t, x).

    Iteration 1 starts from W0/theta0; iteration 2 from the engine's own
    iteration-1 profiles (gamma = 0.5 reads them, interpolated), so the
    hand-over and the interpolation are covered too. The issue's bound is
    1e-6 relative. The tanh width is 0.1 here: with width 1e-3 the switching
    gain theta/width is about 500 and the kink of the dead zone is crossed
    at that gain, so RK4 at the default step agrees only to ~3e-5 (measured;
    it converges as dt shrinks, ~2e-5 at dt/2). With width 0.1 the loop is
    smooth on the scale of the step and RK4 is in its fourth-order regime
    (measured error ratio ~40 per halving).
    """
    cfg = small_config(
        "controller.robust.switching=tanh",
        "controller.robust.width=0.1",
        "simulation.T=0.2",
        "simulation.t_settle=0.1",
        "simulation.iterations=2",
        f"controller.fnn.rules={rules}",
        *extra,
    )
    loop = ClosedLoop(cfg)
    setup, off = loop.setup, loop.offsets
    out = simulate_experiment(cfg)
    assert out.status == "complete"
    P, C = loop.params, loop.controller.params
    n, M, n_theta = P.n, C.M, C.n_theta
    carry = _carry(setup.W0, setup.theta0, P.n_profile)
    t_eval = setup.time
    for j, it in enumerate(out.iterations, start=1):
        x0 = loop.initial_state(j, carry)
        ref = _reference_solution(loop, x0, carry, t_eval)
        assert ref.success, ref.message
        for name, block in (("q", "iq"), ("q_dot", "iqd")):
            mine = it.signals[name]
            theirs = ref.y[off[block] : off[block] + n].T
            scale = np.max(np.abs(theirs))
            assert np.max(np.abs(mine - theirs)) <= 1e-6 * scale, name
        e_ref = setup.qd - ref.y[off["iq"] : off["iq"] + n].T
        assert np.max(np.abs(it.signals["e"] - e_ref)) <= 1e-6 * np.max(np.abs(e_ref))
        W_ref = ref.y[off["iW"] : off["iW"] + M * n, -1]
        assert np.max(np.abs(W_ref)) > 1e-6  # the weights did learn: the comparison is not vacuous
        th_ref = ref.y[off["ith"] : off["ith"] + 2 * n_theta, -1]
        assert np.allclose(it.carry_T["theta"].reshape(-1), th_ref, rtol=1e-6, atol=0)
        assert np.allclose(weights_to_loop(it.carry_T["W"]), W_ref, rtol=1e-6, atol=1e-6 * np.max(np.abs(W_ref)))
        # The interval-averaged torque is the difference of the quadrature state
        # int u dt. u = ubar' + l0 ubar is a derivative of the filter state and
        # peaks in the first milliseconds, where the step error is largest:
        # measured 4e-6 of its peak, so the bound here is 1e-5.
        Iu = ref.y[off["iIu"] : off["iIu"] + n].T
        u_avg = np.diff(Iu, axis=0) / cfg.simulation.record_dt
        assert np.max(np.abs(it.signals["u"][1:] - u_avg)) <= 1e-5 * np.max(np.abs(u_avg))
        carry = np.ascontiguousarray(
            np.concatenate(
                [weights_to_loop(it.carry_profile["W"]), it.carry_profile["theta"].reshape(P.n_profile, -1)], axis=1
            )
        )


def _metrics(*overrides, dt=None):
    cfg = small_config("simulation.T=2.0", "simulation.t_settle=1.0", "simulation.iterations=2", *overrides)
    out = simulate_experiment(cfg, dt=dt)
    assert out.status == "complete"
    return stack_metrics([it.metrics for it in out.iterations])


def test_halving_the_step_changes_no_metric_of_the_smooth_loop():
    """With tanh switching the loop is smooth: every metric moves < 1e-3 (issue 2)."""
    a = _metrics(*SMOOTH)
    b = _metrics(*SMOOTH, dt=1.25e-5)
    changes = {k: relative_change(a[k], b[k]) for k in METRICS if k in a}  # the paper controller's metrics
    assert max(changes.values()) < 1e-3, changes


def test_sliding_mode_tracking_error_is_step_converged_and_check_step_flags_the_rest(tmp_path):
    """Under sign switching only the tracking-error metrics converge at dt (spec 9).

    Halving dt moves sup_abs_e and rms_e by < 5 %; the ephi metrics move far
    more, and ``--check-step`` must say so in the file.
    """
    cfg = small_config("simulation.T=2.0", "simulation.t_settle=1.0", "simulation.iterations=2")
    summary = run_experiment(cfg, tmp_path / "r.h5", check_step_too=True)
    check = summary.step_check
    assert check is not None and check.dt_fine == pytest.approx(cfg.simulation.dt / 2)
    assert check.relative_change["sup_abs_e"] < 0.05
    assert check.relative_change["rms_e"] < 0.05
    assert "int_ephi_sq" in check.flagged  # a joint in ideal sliding has ephi of the size of the step
    data = load_results(tmp_path / "r.h5")
    assert data.step_check is not None
    for name, value in check.relative_change.items():
        assert data.step_check["relative_change"][name] == pytest.approx(value)
        assert data.step_check["flagged"][name] == (value > cfg.simulation.step_tolerance)


def test_finer_profile_grid_changes_nothing_reported():
    """The previous iteration's profiles are stored on a grid and interpolated (spec 7).

    gamma = 0.5 reads them at every stage; halving the profile grid must not
    change any reported metric beyond interpolation noise (smooth loop,
    3 iterations so two hand-overs are read).
    """
    base = ["simulation.iterations=3", *SMOOTH]
    a = _metrics(*base)
    b = _metrics(*base, "simulation.profile_dt=5.0e-4")
    changes = {k: relative_change(a[k], b[k]) for k in METRICS if k in a}  # the paper controller's metrics
    assert max(changes.values()) < 1e-4, changes


def test_the_stored_norms_are_correctly_rounded_whatever_the_order_of_the_entries():
    """``norm_W`` and ``norm_theta`` do not depend on the BLAS kernel of the processor.

    Checked against closed forms (3-4-5; four entries of 1e150), against
    the exact sum of the rounded squares in :class:`fractions.Fraction`
    (rounded once to float, then square-rooted), and by the property a BLAS
    dot product does not have: any permutation of the entries gives the
    same bits.
    """
    from fractions import Fraction

    assert euclidean_norm(np.array([3.0, 4.0])) == 5.0
    assert euclidean_norm(np.array([[1e150, 1e150], [1e150, 1e150]])) == 2e150
    rng = np.random.default_rng(7)
    for shape in [(625, 2), (2, 2), (1, 1), (40,)]:
        a = rng.standard_normal(shape) * rng.choice([1e-8, 1.0, 1e6], size=shape)
        exact = sum((Fraction(float(v) * float(v)) for v in a.ravel()), Fraction(0))  # rounded squares, exact sum
        got = euclidean_norm(a)
        assert got == np.sqrt(float(exact)), shape  # sqrt of the exactly rounded sum, one rounding more
        np.testing.assert_allclose(got, np.linalg.norm(a), rtol=4e-16)
        for _ in range(5):
            assert euclidean_norm(rng.permutation(a.ravel()).reshape(shape)) == got, shape


def test_parameters_hand_over_between_iterations():
    """W_j(0) = W_(j-1)(T) and theta_j(0) = theta_(j-1)(T) for gamma < 1 (spec 7)."""
    out = simulate_experiment(small_config())
    its = out.iterations
    assert its[0].theta_profile[0] == pytest.approx(out.setup.theta0)
    for prev, cur in zip(its, its[1:], strict=False):
        np.testing.assert_array_equal(cur.W_profile[0], prev.W_profile[-1])
        np.testing.assert_array_equal(cur.theta_profile[0], prev.theta_profile[-1])


@pytest.mark.parametrize("m_per_joint", [False, True])
def test_gamma_one_is_the_algebraic_iteration_law(m_per_joint):
    """theta_j(t) = theta_(j-1)(t) + b2 sum_i Y_ij |ephi_ij(t)| pointwise (spec 7, g = 1).

    With one m this is b2 Y ||ephi||_1; with per-joint m (and one theta)
    each joint contributes the Y_i = [1, m_i] that multiplies theta in its
    own control law.
    """
    cfg = small_config(
        "controller.adaptation.gamma1=1.0",
        "controller.adaptation.gamma2=1.0",
        f"controller.normalization.per_joint={str(m_per_joint).lower()}",
    )
    out = simulate_experiment(cfg)
    assert out.status == "complete"
    b2 = cfg.controller.adaptation.beta2
    for prev, cur in zip(out.iterations, out.iterations[1:], strict=False):
        abs_ephi = np.abs(cur.signals["ephi"])  # (N, n)
        m = cur.m if m_per_joint else cur.m[:, :1]  # (N, n) or (N, 1)
        expected_1 = prev.theta_profile[:, 0, 0] + b2 * np.sum(abs_ephi, axis=1)
        expected_m = prev.theta_profile[:, 1, 0] + b2 * np.sum(m * abs_ephi, axis=1)
        np.testing.assert_allclose(cur.theta_profile[:, 0, 0], expected_1, rtol=1e-12, atol=1e-15)
        np.testing.assert_allclose(cur.theta_profile[:, 1, 0], expected_m, rtol=1e-12, atol=1e-15)
        # W_j(0) = W_(j-1)(0): ephi(0) = 0 and xi(0) = 0
        np.testing.assert_array_equal(cur.W_profile[0], prev.W_profile[0])


def test_gamma_zero_integrates_the_drive():
    """g = 0: theta_j(T) - theta_j(0) = b2 int_0^T ||ephi||_1 dt (spec 7).

    Smooth loop on a fine record grid, so the trapezoid of the recorded
    |ephi| is an independent quadrature (error O(record_dt^2)).
    """
    cfg = small_config(
        "controller.adaptation.gamma1=0.0",
        "controller.adaptation.gamma2=0.0",
        "simulation.record_dt=5.0e-5",
        "simulation.iterations=1",
        *SMOOTH,
    )
    it = simulate_experiment(cfg).iterations[0]
    drive = np.sum(np.abs(it.signals["ephi"]), axis=1)
    integral = np.trapezoid(drive, dx=cfg.simulation.record_dt)
    gain = it.theta_T[0, 0] - it.theta_profile[0, 0, 0]
    assert gain == pytest.approx(cfg.controller.adaptation.beta2 * integral, rel=1e-3)
    assert gain > 0


def test_normalization_driven_by_u_diverges_and_is_reported(tmp_path):
    """Spec 5: driving m by |u| diverges in the first iteration; the file says so."""
    cfg = small_config("controller.normalization.signal=u", "simulation.T=5.0", "simulation.t_settle=1.0")
    summary = run_experiment(cfg, tmp_path / "div.h5")
    assert summary.status == "diverged"
    assert summary.diverged_iteration == 1
    data = load_results(tmp_path / "div.h5")
    assert data.status == "diverged"
    assert data.attrs["diverged_iteration"] == 1
    assert 0.0 <= data.attrs["diverged_time"] < cfg.simulation.T
    assert data.iterations == 0 and data.signals["e"].shape[0] == 0
    import h5py

    with h5py.File(tmp_path / "div.h5", "r") as f:  # the diverged trial itself is kept for inspection
        g = f["diverged"]
        assert g.attrs["iteration"] == 1 and g.attrs["time"] == pytest.approx(data.attrs["diverged_time"])
        k = int(round(g.attrs["time"] / cfg.simulation.record_dt))
        q = g["signals/q"][...]
        assert np.all(np.isfinite(q[: k + 1])) and np.all(np.isnan(q[k + 2 :]))


def test_divergence_keeps_finished_iterations(tmp_path):
    """A later iteration beyond the divergence bound stops the run; earlier ones stay."""
    cfg = small_config(
        "initial_conditions.positions=[[0.05, 0.3], [0.05, 0.3], [3.0, 0.3]]", "simulation.divergence_bound=2.0"
    )
    summary = run_experiment(cfg, tmp_path / "d.h5")
    assert summary.status == "diverged" and summary.diverged_iteration == 3
    data = load_results(tmp_path / "d.h5")
    assert data.iterations == 2
    assert data.signals["q"].shape[0] == 2
    assert np.all(np.isfinite(data.signals["q"]))


def test_interrupt_leaves_a_readable_file(tmp_path):
    """Ctrl-C between iterations: the file says interrupted and keeps what finished."""
    cfg = small_config()
    calls = []

    def stop_after_first(it):
        calls.append(it.j)
        raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        run_experiment(cfg, tmp_path / "i.h5", on_iteration=stop_after_first)
    data = load_results(tmp_path / "i.h5")
    assert calls == [1]
    assert data.status == "interrupted"
    assert data.iterations == 1 and data.metrics["sup_abs_e"].shape == (1, 2)


def test_same_config_same_numbers():
    """Deterministic, also with a seeded random schedule."""
    ov = [
        "initial_conditions.then=random",
        "initial_conditions.random.seed=7",
        "simulation.iterations=2",
        "initial_conditions.positions=[[0.05, 0.3]]",
    ]
    a, b = simulate_experiment(small_config(*ov)), simulate_experiment(small_config(*ov))
    for x, y in zip(a.iterations, b.iterations, strict=True):
        for name in x.signals:
            np.testing.assert_array_equal(x.signals[name], y.signals[name])


@pytest.mark.parametrize("rules", ["diagonal", "grid"])
def test_rule_structures_run_and_stay_bounded(rules):
    cfg = small_config(f"controller.fnn.rules={rules}", "simulation.iterations=2")
    out = simulate_experiment(cfg)
    assert out.status == "complete"
    assert out.setup.layout.M == (5 if rules == "diagonal" else 625)
    assert all(np.all(np.isfinite(it.W_T)) for it in out.iterations)


def test_per_joint_options_run():
    cfg = small_config(
        "controller.robust.per_joint=true",
        "controller.normalization.per_joint=true",
        "controller.robust.theta0=[[0.1, 0.1], [0.1, 0.1]]",
        "simulation.iterations=2",
    )
    out = simulate_experiment(cfg)
    assert out.status == "complete"
    assert out.iterations[-1].theta_T.shape == (2, 2) and out.iterations[-1].m.shape[1] == 2


@pytest.mark.slow
def test_paper_experiment_end_to_end(tmp_path):
    """configs/paper.yaml, 10 iterations of 15 s (spec 8, 10)."""
    import h5py

    from ailc_cli import load_config

    cfg = load_config("configs/paper.yaml")
    summary = run_experiment(cfg, tmp_path / "paper.h5")
    assert summary.status == "complete" and summary.iterations_completed == 10
    m = summary.metrics
    assert np.sum(m["int_ephi_sq"][9]) < np.sum(m["int_ephi_sq"][0])
    assert np.all(np.isfinite(m["norm_theta"])) and np.max(m["norm_theta"]) < 10.0
    # spec 10 reports, for this case: the settled joint-1 error about 9e-3 in
    # iteration 1 and W below 1e-3 (the basis stays below 0.07)
    assert 5e-3 < m["sup_abs_e_settled"][0, 0] < 1.5e-2
    assert np.min(m["sup_abs_e_settled"][1:, 0]) < m["sup_abs_e_settled"][0, 0] / 3
    assert np.max(m["norm_W"]) < 1e-3
    with h5py.File(tmp_path / "paper.h5", "r") as f:
        assert f.attrs["status"] == "complete"
        assert f["signals/e"].shape == (10, 15001, 2)
        assert f["metrics/int_ephi_sq"].attrs["description"]
        assert "Kc" in f["config"][()].decode()


@pytest.mark.parametrize("initial_state", ["zero", "output"])
def test_observer_initial_state(initial_state):
    """Eh_j(0) = 0 [choice] gives et_j(0) = e_j(0); 'output' gives eh_j(0) = e_j(0), et_j(0) = 0 (spec 3)."""
    cfg = small_config(f"controller.observer.initial_state={initial_state}", "simulation.iterations=1")
    it = simulate_experiment(cfg).iterations[0]
    e0 = it.signals["e"][0]
    assert np.all(np.abs(e0) > 0)
    expected = e0 if initial_state == "zero" else np.zeros_like(e0)
    np.testing.assert_array_equal(it.signals["e_tilde"][0], expected)
    np.testing.assert_array_equal(it.signals["ephi"][0], 0.0)  # ea(0) starts inside the layer either way


def test_gamma_one_weight_law_is_rank_one_in_xi_and_ephi():
    """g1 = 1: W_j(t) - W_(j-1)(t) = b1 xi_j(t) ephi_j(t)^T pointwise (spec 7).

    xi is not recorded, but the law fixes the structure: column i of the
    difference is ephi_i times one common vector b1 xi >= 0 (the filtered
    Gaussian basis is positive), and is zero where ephi_i = 0. Starting on
    the reference (q(0) = qd(0) = 0) makes the layer width 0, so ephi = ea
    is non-zero on both joints at once and the columns can be compared.
    """
    cfg = small_config(
        "controller.adaptation.gamma1=1.0",
        "simulation.iterations=2",
        "initial_conditions.positions=[[0.0, 0.0]]",
        "controller.fnn.centers=[-0.2, -0.1, 0.0, 0.1, 0.2]",
        "controller.fnn.sigmas=1.0",
    )
    out = simulate_experiment(cfg)
    prev, cur = out.iterations
    diff = cur.W_profile - prev.W_profile  # (N, M, n)
    ephi = cur.signals["ephi"]  # (N, n)
    both = np.all(np.abs(ephi) > 1e-9, axis=1)
    assert both.sum() > 10
    b_xi = diff[both] / ephi[both][:, None, :]  # (K, M, n): the same b1 xi for both joints
    np.testing.assert_allclose(b_xi[:, :, 0], b_xi[:, :, 1], rtol=1e-9, atol=1e-300)
    assert np.all(b_xi >= 0) and np.max(b_xi) > 0
    inside = ephi == 0.0
    assert np.all(diff.transpose(0, 2, 1)[inside] == 0.0)


def test_step_check_is_inconclusive_when_the_fine_run_diverges(monkeypatch):
    """A fine run that does not finish flags every metric (relative change inf)."""
    import dataclasses

    import ailc_cli.experiment as experiment

    cfg = small_config("simulation.iterations=2")
    metrics = stack_metrics([it.metrics for it in simulate_experiment(cfg).iterations])
    real = experiment.iterate

    def fine_diverges_in_iteration_2(cfg, **kw):  # the fine run blows up after its first trial
        for it in real(cfg, **kw):
            yield it if it.j == 1 else dataclasses.replace(it, status="diverged", metrics={}, diverged_at=0.1)
            if it.j == 2:
                return

    monkeypatch.setattr(experiment, "iterate", fine_diverges_in_iteration_2)
    check = experiment.check_step(cfg, metrics)
    assert check.status_fine == "diverged"
    assert set(check.flagged) == set(metrics)
    assert all(v == float("inf") for v in check.relative_change.values())


@pytest.mark.parametrize("dt", [3e-5, 4e-4])
def test_a_step_the_loop_cannot_run_is_refused_at_every_entry_point(dt, tmp_path):
    """dt = 3e-5 with record_dt = 1e-3 would end the trial at 0.495 s while /time says 0.5 s; 4e-4 is
    beyond RK4's bound for the averaging filter. The library refuses both, however the step arrives."""
    from ailc_cli import load_config
    from ailc_cli.errors import ConfigError
    from ailc_cli.experiment import check_step

    cfg = small_config()
    with pytest.raises(ConfigError, match="simulation"):
        simulate_experiment(cfg, dt=dt)  # a step override
    with pytest.raises(ConfigError, match="simulation"):
        check_step(cfg, {}, dt_fine=dt)
    mutated = small_config()
    mutated.simulation.dt = dt  # accepted field by field by pydantic, refused as a whole
    with pytest.raises(ConfigError, match="simulation"):
        prepare(mutated)
    with pytest.raises(ConfigError, match="simulation"):
        run_experiment(mutated, tmp_path / "never.h5")
    assert not (tmp_path / "never.h5").exists()
    unchecked = load_config(None, [f"simulation.dt={dt}"], check=False)
    with pytest.raises(ConfigError, match="simulation"):
        simulate_experiment(unchecked)


def test_resumed_run_is_identical_to_an_unbroken_one(tmp_path):
    """Interrupt after iteration 1, resume: the file equals an uninterrupted run's, bit for bit."""
    import h5py

    cfg = small_config()
    run_experiment(cfg, tmp_path / "whole.h5")

    def stop(it):
        raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        run_experiment(cfg, tmp_path / "cut.h5", on_iteration=stop)
    summary = run_experiment(cfg, tmp_path / "cut.h5", resume=True)
    assert summary.status == "complete" and summary.iterations_completed == 3
    assert summary.metrics["sup_abs_e"].shape[0] == 2  # the iterations computed now
    with h5py.File(tmp_path / "whole.h5", "r") as a, h5py.File(tmp_path / "cut.h5", "r") as b:
        assert b.attrs["status"] == "complete" and "resumed_utc" in b.attrs
        for group in ("signals", "metrics", "parameters"):
            for name in a[group]:
                if name == "wall_time":
                    continue
                np.testing.assert_array_equal(a[group][name][...], b[group][name][...], err_msg=name)


def test_resume_refuses_what_cannot_be_continued(tmp_path):
    from ailc_cli.errors import AilcUserError

    cfg = small_config()
    run_experiment(cfg, tmp_path / "done.h5")
    with pytest.raises(AilcUserError, match="already complete"):
        run_experiment(cfg, tmp_path / "done.h5", resume=True)
    with pytest.raises(AilcUserError, match="different config"):
        run_experiment(small_config("controller.lam=5.0"), tmp_path / "done.h5", resume=True)


def test_step_loop_is_compiled_without_the_runtime():
    """Every array-taking function of the step loop is a loop kernel (ailc_cli.jit): no refcounts, no allocation."""
    from ailc_cli.controllers import CONTROLLERS
    from ailc_cli.controllers.ailc_ffnn import kernel
    from ailc_cli.controllers.ailc_ffnn.fnn import rule_layer
    from ailc_cli.controllers.profile import profile_at
    from ailc_cli.engine import defaults
    from ailc_cli.engine.compose import stepper_for
    from ailc_cli.plants import PLANTS

    mod = stepper_for("two_link_planar", "ailc_ffnn")
    kernels = [
        mod.simulate_chunk,
        mod.rhs_at,
        mod.closed_loop_rhs,
        mod.reference_signals,
        mod.all_time_signals,
        mod._record,
        mod._healthy,
        profile_at,
        kernel._theta_drive,
        kernel._norm_source,
        kernel._dot,
        kernel._dot_vectorised,
        kernel._weight_column_stage,
        kernel._basis_stage,
        rule_layer,
    ]
    kernels += [f for k in CONTROLLERS.values() for f in k.compiled if f is not None]
    kernels += [getattr(defaults, name) for name in ("no_time_signals", "no_record", "no_record_carry", "no_fused_rhs")]
    kernels += [f for k in PLANTS.values() for f in (k.forward_dynamics, k.inverse_dynamics)]
    for fn in kernels:
        assert fn.targetoptions.get("_nrt") is False, fn.py_func.__name__

    # only the generated steppers' entry points are cached on disk (ailc_cli.jit: no stale callee)
    def cached(fn):
        return type(fn._cache).__name__ != "NullCache"

    assert cached(mod.simulate_chunk) and cached(mod.rhs_at)
    assert not any(cached(fn) for fn in kernels if fn not in (mod.simulate_chunk, mod.rhs_at))


def _allocates(n):
    return np.empty(n)


def test_a_loop_kernel_cannot_allocate():
    """The guarantee ailc_cli.jit relies on: allocating inside a loop kernel is a compile error."""
    from numba.core.errors import TypingError

    from ailc_cli.jit import loop_kernel

    with pytest.raises(TypingError, match="empty"):
        loop_kernel(_allocates)(3)


def test_scratch_buffers_are_cache_line_aligned():
    from ailc_cli.engine.layout import ALIGN, aligned_zeros

    loop = ClosedLoop(small_config("controller.fnn.rules=grid"))
    B, P, C, W = loop.scratch, loop.params, loop.controller.params, loop.controller.work
    for name, buf in list(B._asdict().items()) + list(W._asdict().items()):
        assert buf.flags.c_contiguous and not buf.any(), name
    for name in ("x", "dx", "ksum", "xs"):  # and so are the O(M) blocks, by the layout's padding
        for start in (0, C.ixi, C.iW):
            assert getattr(B, name)[start:].ctypes.data % ALIGN == 0, (name, start)
    for name in ("O3", "W_buf", "mu"):
        assert getattr(W, name).ctypes.data % ALIGN == 0, name
    assert B.ts.shape[1] >= P.ts_size and B.ts.shape[1] % (ALIGN // 8) == 0  # padded rows
    for r in range(3):
        assert B.ts[r, C.ts_W :].ctypes.data % ALIGN == 0
    a = aligned_zeros((3, 5))
    assert a.shape == (3, 5) and a.ctypes.data % ALIGN == 0


@pytest.mark.parametrize("rules,gamma1", [("diagonal", 0.5), ("grid", 0.5), ("grid", 0.0)])
def test_stepper_is_classic_rk4_of_the_right_hand_side(rules, gamma1):
    """The compiled stepper (including the fused weight path for grid rules) against RK4
    written in numpy on the plain right-hand side f(t, x), 160 steps, to rounding.

    The augmented signal ya starts outside the boundary layer, and W0, theta
    and the previous profiles are nonzero, so that every block moves from the
    first step (inside the layer W would not learn at all).
    """
    cfg = small_config(
        *SMOOTH,
        "controller.robust.width=0.1",
        "simulation.T=0.004",
        "simulation.t_settle=0.002",
        "simulation.iterations=1",
        f"controller.fnn.rules={rules}",
        "controller.fnn.W0=0.05",
        f"controller.adaptation.gamma1={gamma1}",
    )
    loop = ClosedLoop(cfg)
    P, C, off = loop.params, loop.controller.params, loop.offsets
    assert C.fuse == (rules == "grid")
    rng = np.random.default_rng(11)
    Np, Mn = P.n_profile, C.M * C.n
    carry = np.ascontiguousarray(
        np.concatenate(
            [0.05 + 0.01 * np.cumsum(rng.normal(size=(Np, Mn)), axis=0), 0.1 + 0.01 * rng.random((Np, 2 * C.n_theta))],
            axis=1,
        )
    )
    x0 = loop.initial_state(1, carry)
    x0[off["iya"] : off["iya"] + P.n] = [0.4, -0.5]  # ea outside the layer: ephi != 0
    status, _, _, x_final = loop.trial(x0, carry)
    assert status == loop.module.STATUS_DONE

    dt, x = P.dt, x0.copy()
    for step in range((P.n_samples - 1) * P.record_every):
        k1 = loop.f(step * dt, x, carry)
        k2 = loop.f((step + 0.5) * dt, x + 0.5 * dt * k1, carry)
        k3 = loop.f((step + 0.5) * dt, x + 0.5 * dt * k2, carry)
        k4 = loop.f((step + 1) * dt, x + dt * k3, carry)
        x = x + dt / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
    W_block = slice(off["iW"], off["iW"] + Mn)
    assert np.max(np.abs(x[W_block] - x0[W_block])) > 1e-6  # the weights moved: the comparison is not vacuous
    np.testing.assert_allclose(x_final, x, rtol=1e-10, atol=1e-13 * np.max(np.abs(x)))


@pytest.mark.parametrize("rules", ["diagonal", "grid"])
def test_fused_path_equals_plain_path_step_for_step(rules):
    """The fused fast path (grid rules) is an implementation detail: same trajectory as plain RK4 on f(t, x).

    Run with ``fuse=False`` the stepper integrates every state generically
    from the plain right-hand side; the records agree to rounding at every
    sample (the fused path regroups the sum W^T xi, ailc_cli.jit).
    """
    cfg = small_config(
        "controller.robust.switching=tanh",
        "controller.robust.width=0.01",
        "simulation.T=0.05",
        "simulation.t_settle=0.02",
        "simulation.iterations=2",
        f"controller.fnn.rules={rules}",
    )
    fused, plain = simulate_experiment(cfg), simulate_experiment(cfg, fuse=False)
    setup = prepare(cfg).engine.controller
    assert setup.params.fuse == (rules == "grid")
    assert setup.fused_from == (setup.params.ixi if rules == "grid" else None)  # the stepper stops there
    assert prepare(cfg, fuse=False).engine.controller.fused_from is None
    for a, b in zip(fused.iterations, plain.iterations, strict=True):
        for name, sig in a.signals.items():
            np.testing.assert_allclose(
                sig, b.signals[name], rtol=1e-11, atol=1e-13 * max(1.0, np.max(np.abs(sig))), err_msg=name
            )


CHUNKED_CASES = {
    "paper": [],
    # the noise table's cursor (sample in force, steps to the next) crosses the chunk boundaries too
    "noise and quantization": [
        "measurement.noise.sigma=1e-3",
        "measurement.noise.dt=5e-3",
        "measurement.quantization.counts_per_rev=65536",
        "seed=3",
    ],
    # the fused W and xi stages, and the reassociated weight pass
    "grid rules": ["controller.fnn.rules=grid"],
}


@pytest.mark.parametrize("case", sorted(CHUNKED_CASES))
def test_chunked_trial_is_bit_identical_to_one_call(monkeypatch, case):
    """Running a trial in chunks (progress, interrupts) continues the state exactly."""
    import ailc_cli.iterations as iterations

    cfg = small_config("simulation.T=0.3", "simulation.t_settle=0.1", "simulation.iterations=2", *CHUNKED_CASES[case])
    if case != "paper":  # the case is really on
        assert cfg.controller.fnn.rules == "grid" or cfg.measurement.noise.sigma > 0
    monkeypatch.setattr(iterations, "CHUNK_SECONDS", 10.0)  # one chunk per trial
    whole = simulate_experiment(cfg)
    # chunks of at most 0.0123 s, ending between record samples
    monkeypatch.setattr(iterations, "CHUNK_SECONDS", 0.0123)
    seen = []
    chunked = simulate_experiment(cfg, progress=lambda j, t: seen.append((j, t)))
    assert len(seen) > 40 and all(0 < t < 0.3 for _, t in seen)
    # a machine too slow for any chunk: every call overruns the wall target, so the sizer keeps cutting the
    # chunks down (to single steps), at places that depend on timing alone
    monkeypatch.setattr(iterations, "CHUNK_SECONDS", 0.25)
    monkeypatch.setattr(iterations, "CHUNK_WALL_SECONDS", 1e-9)
    tiny = []
    cut = simulate_experiment(cfg, progress=lambda j, t: tiny.append(t))
    assert len(tiny) > 5000
    for a, b, c in zip(whole.iterations, chunked.iterations, cut.iterations, strict=True):
        for name in a.signals:
            np.testing.assert_array_equal(a.signals[name], b.signals[name], err_msg=name)
            np.testing.assert_array_equal(a.signals[name], c.signals[name], err_msg=name)
        for name in a.carry_profile:
            np.testing.assert_array_equal(a.carry_profile[name], b.carry_profile[name], err_msg=name)
            np.testing.assert_array_equal(a.carry_profile[name], c.carry_profile[name], err_msg=name)


def test_the_chunk_sizer_shrinks_slow_calls_to_the_wall_target_and_grows_fast_ones_to_the_cap():
    from ailc_cli.iterations import CHUNK_WALL_SECONDS, ChunkSizer

    sizer = ChunkSizer(8000)
    assert sizer.steps == 1000  # a trial starts with an eighth of the cap
    assert sizer.update(10 * CHUNK_WALL_SECONDS) == 100  # ten times too slow: a tenth of the steps
    assert sizer.update(0.8 * CHUNK_WALL_SECONDS) == 100  # near the target: kept
    grown = [sizer.update(0.1 * CHUNK_WALL_SECONDS) for _ in range(8)]
    assert grown[:4] == [200, 400, 800, 1600] and grown[-1] == 8000  # doubling, up to the cap
    assert sizer.update(1e6) == 1  # never below one step


def test_the_sweep_dry_run_times_a_shortened_trial_on_a_valid_time_base():
    """--dry-run times a short trial; its T must stay a whole number of record intervals.

    With record_dt = 2.25e-3 the former shortening (T = 2000 dt = 0.05 s) was 22.2
    record intervals: a silently wrong time base, now refused by the loop.
    """
    from ailc_cli.sweep.estimate import _throughput

    cfg = small_config("simulation.record_dt=2.25e-3", "simulation.T=0.9", "simulation.t_settle=0.45")
    assert _throughput(cfg) > 0
