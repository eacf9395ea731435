"""Scalar controller blocks (spec 2-7) against closed forms and scipy.

Every compiled block is integrated (solve_ivp, tight tolerances) or
evaluated and compared with an oracle built here from the spec text: a
closed-form solution, scipy.signal (lsim / step / ss2tf) of the transfer
function the spec writes down, or a plain numpy formula.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st
from scipy import signal
from scipy.integrate import solve_ivp

from ailc_cli.controllers.ailc_ffnn.adaptive_law import adaptive_rate, iteration_update
from ailc_cli.controllers.ailc_ffnn.boundary_layer import dead_zone, layer_width
from ailc_cli.controllers.ailc_ffnn.config import FNN
from ailc_cli.controllers.ailc_ffnn.control_law import control_terms, switch
from ailc_cli.controllers.ailc_ffnn.design import (
    DIAGONAL,
    GRID,
    build_layout,
    joint_matrices,
    matched_observer_gains,
    memberships,
    rule_outputs,
    scratch_size,
)
from ailc_cli.controllers.ailc_ffnn.filters import (
    augmented_derivative,
    averaging_filter_derivative,
    averaging_filter_output,
    basis_filter_derivative,
)
from ailc_cli.controllers.ailc_ffnn.fnn import rule_layer
from ailc_cli.controllers.ailc_ffnn.normalization import normalization_derivative
from ailc_cli.controllers.ailc_ffnn.observer import observer_derivative
from ailc_cli.controllers.ailc_ffnn.params import SAT, SIGN, TANH

HYP = settings(max_examples=50, deadline=None)
finite = st.floats(-1e3, 1e3, allow_nan=False, allow_infinity=False)
positive = st.floats(1e-3, 1e2, allow_nan=False)

# Tight ODE tolerances used throughout: solve_ivp's local error control at
# rtol 1e-11 / atol 1e-13 gives global errors ~1e-9 on these O(1), O(1 s)
# problems, so 1e-7 comparisons leave two orders of margin.
TIGHT = dict(rtol=1e-11, atol=1e-13)


# ---------------------------------------------------------------- spec 2, 3
def _spec_matrices(k1c, k2c, k1o, k2o):
    """Per joint from spec 2: A = [[0,1],[0,0]], B = [0;1], C = [1;0], Ac = A - B Kc^T, Ao = Ac - Ko C^T."""
    A = np.array([[0.0, 1.0], [0.0, 0.0]])
    B = np.array([[0.0], [1.0]])
    C = np.array([[1.0], [0.0]])
    Kc = np.array([[k2c], [k1c]])
    Ko = np.array([[k1o], [k2o]])
    Ac = A - B @ Kc.T
    Ao = Ac - Ko @ C.T
    return Ac, Ao, B, C, Ko


@pytest.mark.parametrize("Kc,Ko", [([4.0, 4.0], [16.0, 9.0]), ([3.0, 7.0], [2.5, 11.0]), ([4.0, 4.0], [16.0, 32.0])])
def test_joint_matrices_follow_spec2(Kc, Ko):
    # Kc is printed [k2c, k1c] (spec 2: Kc = [k2c I, k1c I]^T); asymmetric gains catch a swap.
    Ac, Ao, *_ = _spec_matrices(k1c=Kc[1], k2c=Kc[0], k1o=Ko[0], k2o=Ko[1])
    Ac2, Ao2 = joint_matrices(Kc, Ko)
    np.testing.assert_array_equal(Ac2, Ac)
    np.testing.assert_array_equal(Ao2, Ao)
    # characteristic polynomial of Ac is s^2 + k1c s + k2c (spec 2)
    np.testing.assert_allclose(np.poly(Ac2), [1.0, Kc[1], Kc[0]], rtol=1e-12)


@pytest.mark.parametrize("Kc,Ko", [([4.0, 4.0], [16.0, 9.0]), ([3.0, 7.0], [2.5, 11.0])])
def test_observer_block_matches_lsim_of_transfer_function(Kc, Ko):
    k2c, k1c = Kc
    k1o, k2o = Ko
    Ac, Ao = joint_matrices(Kc, Ko)
    # eh = C^T (sI - Ao)^-1 Ko [e]: Eh' = Ac Eh + Ko (e - C^T Eh) = Ao Eh + Ko e
    sys = signal.StateSpace(Ao, np.array([[k1o], [k2o]]), np.array([[1.0, 0.0]]), np.zeros((1, 1)))

    def e_of(t):
        return np.sin(2.0 * t) + 0.3 * np.cos(0.7 * t)

    t = np.linspace(0.0, 3.0, 30001)  # h = 1e-4
    _, eh_lsim, _ = signal.lsim(sys, e_of(t), t)

    def f(tt, s):
        et = e_of(tt) - s[0]
        return observer_derivative(s[0], s[1], et, k1c, k2c, k1o, k2o)

    sol = solve_ivp(f, (0.0, 3.0), [0.0, 0.0], method="DOP853", t_eval=t[::1000], **TIGHT)
    assert sol.success
    assert np.ptp(sol.y[0]) > 0.3  # the signal is not trivially small
    # lsim interpolates e linearly between samples: input error <= h^2/8 max|e''| = 5.3e-9,
    # and the observer's gain from e to eh is O(1): 1e-7 leaves margin.
    np.testing.assert_allclose(sol.y[0], eh_lsim[::1000], atol=1e-7)


@pytest.mark.parametrize("Kc,Ko", [([4.0, 4.0], [16.0, 9.0]), ([3.0, 7.0], [2.5, 11.0]), ([1.5, 0.5], [4.0, 0.25])])
def test_observer_error_transfer_denominator(Kc, Ko):
    k2c, k1c = Kc
    k1o, k2o = Ko
    Ac, Ao, B, C, _ = _spec_matrices(k1c, k2c, k1o, k2o)
    num, den = signal.ss2tf(*joint_matrices(Kc, Ko)[1:], B, C.T, np.zeros((1, 1)))
    # spec 2: C^T (sI - Ao)^-1 B = 1 / (s^2 + (k1o + k1c) s + (k1o k1c + k2c + k2o))
    np.testing.assert_allclose(den, [1.0, k1o + k1c, k1o * k1c + k2c + k2o], rtol=1e-12)
    np.testing.assert_allclose(num[0], [0.0, 0.0, 1.0], atol=1e-12)


@pytest.mark.parametrize("Kc,lam,l0", [([4.0, 4.0], 10.0, 10.0), ([3.0, 7.0], 6.0, 9.0), ([2.0, 1.0], 5.0, 20.0)])
def test_matched_gains_give_l_times_L(Kc, lam, l0):
    Ko = matched_observer_gains(Kc, lam, l0)
    _, Ao = joint_matrices(Kc, Ko)
    _, den = signal.ss2tf(Ao, [[0.0], [1.0]], [[1.0, 0.0]], [[0.0]])
    np.testing.assert_allclose(den, np.polymul([1.0, lam], [1.0, l0]), rtol=1e-12)


def test_matched_gains_for_paper_and_printed_gains_polynomial():
    # spec 2 / 8: matched Ko = [16, 32]; printed Ko = [16, 9] gives s^2 + 20 s + 77,
    # roots -5.204 and -14.796.
    assert matched_observer_gains([4.0, 4.0], 10.0, 10.0) == pytest.approx((16.0, 32.0), abs=1e-12)
    _, Ao = joint_matrices([4.0, 4.0], [16.0, 9.0])
    _, den = signal.ss2tf(Ao, [[0.0], [1.0]], [[1.0, 0.0]], [[0.0]])
    np.testing.assert_allclose(den, [1.0, 20.0, 77.0], rtol=1e-12)
    roots = np.sort(np.linalg.eigvals(Ao).real)
    np.testing.assert_allclose(roots, [-14.796, -5.204], atol=5e-4)  # spec prints 3 decimals


# ------------------------------------------------------------------ spec 5
@pytest.mark.parametrize("tau", [0.02, 1e-4])
def test_averaging_filter_step_response(tau):
    l0 = 10.0
    T = 12 * tau

    def f(t, s):
        return averaging_filter_derivative(s[0], s[1], 1.0, tau)

    t = np.linspace(0.0, T, 61)
    # stiff for small tau relative to the horizon? no: T = 12 tau; DOP853 is fine,
    # and the tight tolerances give ~1e-9 global error on the O(1) state.
    sol = solve_ivp(f, (0.0, T), [0.0, 0.0], method="DOP853", t_eval=t, rtol=1e-11, atol=1e-13 / tau)
    assert sol.success
    ub_closed = 1.0 - (1.0 + t / tau) * np.exp(-t / tau)  # inverse Laplace of 1 / (s (tau s + 1)^2)
    ubd_closed = t / tau**2 * np.exp(-t / tau)
    np.testing.assert_allclose(sol.y[0], ub_closed, atol=1e-8)
    np.testing.assert_allclose(sol.y[1] * tau, ubd_closed * tau, atol=1e-8)  # ubar' is O(1/tau)

    u = np.array([averaging_filter_output(a, b, l0) for a, b in zip(sol.y[0], sol.y[1], strict=True)])
    # u = (L(s)/F(tau s))[v] = ((s + l0) / (tau s + 1)^2)[step]
    _, u_step = signal.step(signal.TransferFunction([1.0, l0], [tau**2, 2 * tau, 1.0]), T=t)
    scale = 1.0 / tau  # peak of u is ~ 1/(e tau)
    np.testing.assert_allclose(u / scale, u_step / scale, atol=1e-7)


def test_augmented_signal_matches_lsim():
    tau, lam = 0.05, 10.0

    def v_of(t):
        return np.sin(3.0 * t) + 0.5

    def f(t, s):
        v = v_of(t)
        d_ub, d_ubd = averaging_filter_derivative(s[0], s[1], v, tau)
        return [d_ub, d_ubd, augmented_derivative(s[2], s[0], v, lam)]

    t = np.linspace(0.0, 2.0, 20001)  # h = 1e-4
    sol = solve_ivp(f, (0.0, 2.0), [0.0, 0.0, 0.0], method="DOP853", t_eval=t[::500], **TIGHT)
    assert sol.success
    # ya = (1/l(s)) [ubar - v] = (1/(s + lam)) (1/F - 1)[v] = -(tau^2 s^2 + 2 tau s) / ((s + lam) F) [v]
    num = [-(tau**2), -2 * tau, 0.0]
    den = np.polymul([1.0, lam], [tau**2, 2 * tau, 1.0])
    _, ya_lsim, _ = signal.lsim(signal.TransferFunction(num, den), v_of(t), t)
    assert np.ptp(sol.y[2]) > 1e-2
    # lsim's linear input interpolation: h^2/8 max|v''| ~ 1.1e-8, gain <= 1
    np.testing.assert_allclose(sol.y[2], ya_lsim[::500], atol=1e-7)


def test_augmented_signal_closed_form_for_step():
    # v = 1: ubar - v = -(1 + t/tau) e^{-t/tau}; ya' = -lam ya + that, ya(0) = 0.
    # With a = 1/tau and b = lam - a: ya = -e^{-lam t} int_0^t (1 + a s) e^{b s} ds
    #   = -e^{-lam t} [ (e^{bt} - 1)/b + a ( (t/b - 1/b^2) e^{bt} + 1/b^2 ) ].
    tau, lam = 0.05, 10.0
    a, b = 1.0 / tau, lam - 1.0 / tau

    def closed(t):
        ebt = np.exp(b * t)
        return -np.exp(-lam * t) * ((ebt - 1.0) / b + a * ((t / b - 1.0 / b**2) * ebt + 1.0 / b**2))

    def f(t, s):
        d_ub, d_ubd = averaging_filter_derivative(s[0], s[1], 1.0, tau)
        return [d_ub, d_ubd, augmented_derivative(s[2], s[0], 1.0, lam)]

    t = np.linspace(0.0, 1.0, 41)
    sol = solve_ivp(f, (0.0, 1.0), [0.0, 0.0, 0.0], method="DOP853", t_eval=t, **TIGHT)
    assert np.max(np.abs(closed(t))) > 1e-2
    np.testing.assert_allclose(sol.y[2], closed(t), atol=1e-9)  # TIGHT tolerances, O(0.1) state


@pytest.mark.parametrize("a", [0.0, 3.0])
def test_basis_filter_closed_form(a):
    # xi = (1/(s + l0))[e^{-a t}] = (e^{-a t} - e^{-l0 t}) / (l0 - a)
    l0 = 10.0
    sol = solve_ivp(
        lambda t, s: [basis_filter_derivative(s[0], math.exp(-a * t), l0)],
        (0.0, 1.0),
        [0.0],
        method="DOP853",
        t_eval=np.linspace(0, 1, 21),
        **TIGHT,
    )
    t = sol.t
    np.testing.assert_allclose(sol.y[0], (np.exp(-a * t) - np.exp(-l0 * t)) / (l0 - a), atol=1e-10)


# ------------------------------------------------------------- dead zone
@HYP
@given(ea=finite, phi=st.floats(1e-6, 1e3))
def test_dead_zone_formula(ea, phi):
    expected = ea - phi * np.clip(ea / phi, -1.0, 1.0)  # spec 5: ea - phi sat(ea/phi)
    # the implementation subtracts without dividing: equal up to one rounding of ea/phi*phi
    assert dead_zone(ea, phi) == pytest.approx(expected, rel=1e-12, abs=1e-12 * max(1.0, abs(ea)))
    if abs(ea) <= phi:
        assert dead_zone(ea, phi) == 0.0
    else:
        assert np.sign(dead_zone(ea, phi)) == np.sign(ea)


@HYP
@given(ea=finite, phi=st.floats(1e-3, 1e2), h=st.floats(1e-9, 1e-3))
def test_dead_zone_continuous_and_1_lipschitz(ea, phi, h):
    # ea -> ephi is continuous with slope 0 or 1: |ephi(ea+h) - ephi(ea)| <= h
    assert abs(dead_zone(ea + h, phi) - dead_zone(ea, phi)) <= h * (1 + 1e-9) + 1e-12 * abs(ea)
    # at the edges of the layer the excess is zero
    assert dead_zone(phi, phi) == 0.0 and dead_zone(-phi, phi) == 0.0


@HYP
@given(ea=finite)
def test_dead_zone_zero_width_is_identity(ea):
    # spec 5: a zero width means no dead zone, ephi = ea, no division by zero
    out = dead_zone(ea, 0.0)
    assert not math.isnan(out)
    assert out == ea


def test_layer_width_decays_exponentially():
    eps, lam = 0.3, 10.0
    t = np.linspace(0.0, 2.0, 11)
    phi = np.array([layer_width(eps, lam, s) for s in t])
    assert phi[0] == eps
    # phi' = -lam phi by central differences (h = 1e-6: error h^2 lam^3 eps / 6 ~ 5e-11)
    h = 1e-6
    dphi = np.array([(layer_width(eps, lam, s + h) - layer_width(eps, lam, s - h)) / (2 * h) for s in t[1:]])
    np.testing.assert_allclose(dphi, -lam * phi[1:], rtol=1e-6, atol=1e-12)
    # semigroup property phi(t + s) eps = phi(t) phi(s)
    assert layer_width(eps, lam, 0.7) * eps == pytest.approx(
        layer_width(eps, lam, 0.3) * layer_width(eps, lam, 0.4), rel=1e-14
    )
    # spec 10: phi falls to ~1e-60 at T = 15 s with lam = 10 (e^-150 = 7e-66 times eps)
    assert 0.0 < layer_width(1.0, 10.0, 15.0) < 1e-60


# ------------------------------------------------------------------ spec 4
def _gauss(x, m, s):
    return math.exp(-(((x - m) / s) ** 2))


def test_memberships_gaussian_formula():
    lay = build_layout(FNN(), 2)
    x = np.array([0.2, -0.7, 1.3, 0.0])
    mu = memberships(lay, x)
    centers = [-1.0, -0.5, 0.0, 0.5, 1.0]
    assert mu.shape == (4, 5)
    for i in range(4):
        for k in range(5):
            assert mu[i, k] == pytest.approx(_gauss(x[i], centers[k], 0.25), rel=1e-14, abs=1e-300)
    # at a center the membership is exactly 1
    assert memberships(lay, np.array([0.5, 0.5, 0.5, 0.5]))[:, 3] == pytest.approx(np.ones(4), rel=0, abs=0)


@HYP
@given(x=st.lists(st.floats(-1.5, 1.5), min_size=4, max_size=4))
def test_rule_outputs_diagonal(x):
    lay = build_layout(FNN(rules="diagonal"), 2)
    assert lay.structure == DIAGONAL and lay.n_rules == 5
    O3 = rule_outputs(lay, np.array(x))
    centers = [-1.0, -0.5, 0.0, 0.5, 1.0]
    for k in range(5):
        expected = math.prod(_gauss(x[i], centers[k], 0.25) for i in range(4))
        assert O3[k] == pytest.approx(expected, rel=1e-12, abs=1e-300)


def test_grid_rules_every_combination_once_and_products():
    lay = build_layout(FNN(rules="grid"), 2)
    assert lay.structure == GRID
    assert lay.n_rules == 5**4 == 625  # spec 4: K^(2n) rules
    rows = {tuple(r) for r in lay.rule_table.tolist()}
    assert len(rows) == 625  # no duplicates
    assert rows == set(np.ndindex(5, 5, 5, 5))  # every combination
    x = np.array([0.1, -0.4, 0.8, -1.1])
    O3 = rule_outputs(lay, x)
    centers = [-1.0, -0.5, 0.0, 0.5, 1.0]
    for r, combo in enumerate(lay.rule_table.tolist()):
        expected = math.prod(_gauss(x[i], centers[combo[i]], 0.25) for i in range(4))
        assert O3[r] == pytest.approx(expected, rel=1e-12, abs=1e-300)
    # factorisation: the grid's rule outputs sum to prod_i sum_k mu_ik
    total = math.prod(sum(_gauss(x[i], c, 0.25) for c in centers) for i in range(4))
    assert O3.sum() == pytest.approx(total, rel=1e-12)


def _run_rule_layer(lay, x, uniform=None):
    O3 = np.full(lay.n_rules, np.nan)
    mu = np.full(scratch_size(lay), np.nan)
    rule_layer(
        np.ascontiguousarray(x, dtype=float),
        lay.centers,
        1.0 / lay.sigmas,
        lay.rule_table,
        lay.structure,
        mu,
        O3,
        lay.uniform if uniform is None else uniform,
        lay.chain,
    )
    return O3


@HYP
@given(x=st.lists(st.floats(-1.5, 1.5), min_size=4, max_size=4), rules=st.sampled_from(["diagonal", "grid"]))
def test_rule_layer_equals_rule_outputs(x, rules):
    lay = build_layout(FNN(rules=rules), 2)
    # diagonal uses exp(-sum z^2) instead of prod exp(-z^2): equal to a few ulps
    np.testing.assert_allclose(_run_rule_layer(lay, x), rule_outputs(lay, np.array(x)), rtol=1e-12, atol=1e-300)


@HYP
@given(x=st.lists(st.floats(-6.0, 6.0), min_size=4, max_size=4), rules=st.sampled_from(["diagonal", "grid"]))
def test_uniform_chain_equals_direct_rules(x, rules):
    """Equally spaced memberships: the two-exp chains against one exp each, near and far from the grid."""
    lay = build_layout(FNN(rules=rules), 2)
    assert lay.uniform  # the paper's grid: centres -1..1 step 0.5, sigma 0.25
    np.testing.assert_allclose(lay.chain[:4, :2], [[2.0, 0.5]] * 4)  # d_i = 0.5 / 0.25, 1 / d_i
    assert lay.chain[4, 0] == 16.0 and lay.chain[4, 2] == pytest.approx(np.exp(-32.0), rel=1e-15)
    chain = _run_rule_layer(lay, x, uniform=True)
    direct = _run_rule_layer(lay, x, uniform=False)
    np.testing.assert_allclose(chain, direct, rtol=1e-11, atol=1e-290)
    np.testing.assert_allclose(chain, rule_outputs(lay, np.array(x)), rtol=1e-11, atol=1e-290)


@pytest.mark.parametrize(
    "centers,sigmas,uniform",
    [
        (np.linspace(-1.3, 0.9, 7).tolist(), 0.3, True),  # not exact in binary
        ([[-1.0, 0.0, 1.0], [-0.5, 0.0, 0.5], [0.0, 0.3, 0.6], [-2.0, 0.0, 2.0]], [0.5, 0.25, 0.125], False),
        (
            [[-1.0, 0.0, 1.0], [-0.5, 0.0, 0.5], [0.0, 0.3, 0.6], [-2.0, 0.0, 2.0]],
            [[0.5], [0.25], [0.1], [1.5]],
            True,
        ),  # per-input spacing and width
        ([-1.0, -0.4, 0.0, 0.5, 1.0], 0.25, False),  # unequal spacing
    ],
)
@pytest.mark.parametrize("rules", ["diagonal", "grid"])
def test_uniform_chain_detection_and_agreement(centers, sigmas, uniform, rules):
    lay = build_layout(FNN(centers=centers, sigmas=sigmas, rules=rules), 2)
    assert lay.uniform is uniform
    rng = np.random.default_rng(7)
    for x in rng.uniform(-2.5, 2.5, size=(50, 4)):
        expected = rule_outputs(lay, x)
        np.testing.assert_allclose(_run_rule_layer(lay, x), expected, rtol=1e-11, atol=1e-290)


@pytest.mark.parametrize("rules", ["diagonal", "grid"])
@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf, 1e300])
def test_uniform_chain_handles_non_finite_inputs_within_its_buffers(rules, bad):
    """NaN propagates, +-inf and huge inputs underflow to 0 as the direct formula does, and
    nothing is written outside O3 and mu (numba does not check bounds: sentinels do)."""
    lay = build_layout(FNN(rules=rules), 2)
    M, S = lay.n_rules, scratch_size(lay)
    pad = 16
    O3_buf = np.full(M + 2 * pad, -7.0)
    mu_buf = np.full(S + 2 * pad, -7.0)
    O3, mu = O3_buf[pad : pad + M], mu_buf[pad : pad + S]
    x = np.array([bad, 0.1, -0.2, 0.3])
    rule_layer(x, lay.centers, 1.0 / lay.sigmas, lay.rule_table, lay.structure, mu, O3, True, lay.chain)
    for buf in (O3_buf, mu_buf):
        assert np.all(buf[:pad] == -7.0) and np.all(buf[-pad:] == -7.0)
    if np.isnan(bad):
        assert np.all(np.isnan(O3))
    else:
        with np.errstate(over="ignore"):  # the reference squares 1e300
            expected = rule_outputs(lay, x)
        np.testing.assert_array_equal(O3, expected)  # all 0: the input is (infinitely) far from the grid
        assert not np.any(np.isnan(O3))


def test_per_input_centers_and_sigmas():
    centers = [[-1.0, 0.0, 1.0], [-0.5, 0.5], [0.0, 0.2, 0.4, 0.6], [-2.0, 2.0]]
    sigmas = [[0.3], [0.2, 0.4], [0.1, 0.2, 0.3, 0.4], [1.0]]
    lay = build_layout(FNN(centers=centers, sigmas=sigmas, rules="grid"), 2)
    assert list(lay.n_memberships) == [3, 2, 4, 2]
    assert lay.n_rules == 3 * 2 * 4 * 2
    assert {tuple(r) for r in lay.rule_table.tolist()} == set(np.ndindex(3, 2, 4, 2))
    x = np.array([0.3, -0.1, 0.25, 1.0])
    O3 = rule_outputs(lay, x)
    sig_full = [[0.3] * 3, [0.2, 0.4], [0.1, 0.2, 0.3, 0.4], [1.0, 1.0]]
    for r, combo in enumerate(lay.rule_table.tolist()):
        expected = math.prod(_gauss(x[i], centers[i][combo[i]], sig_full[i][combo[i]]) for i in range(4))
        assert O3[r] == pytest.approx(expected, rel=1e-12)
    np.testing.assert_allclose(_run_rule_layer(lay, x), O3, rtol=1e-12)

    # diagonal with per-input rows of equal length: rule k uses each input's k-th membership
    c2 = [[-1.0, 0.0, 1.0], [-0.5, 0.0, 0.5], [0.0, 0.3, 0.6], [-2.0, 0.0, 2.0]]
    lay2 = build_layout(FNN(centers=c2, sigmas=[0.5, 0.25, 0.125], rules="diagonal"), 2)
    O3d = rule_outputs(lay2, x)
    for k in range(3):
        expected = math.prod(_gauss(x[i], c2[i][k], [0.5, 0.25, 0.125][k]) for i in range(4))
        assert O3d[k] == pytest.approx(expected, rel=1e-12)
    np.testing.assert_allclose(_run_rule_layer(lay2, x), O3d, rtol=1e-12)


@pytest.mark.parametrize(
    "kw,match",
    [
        (dict(centers=[[0.0, 1.0]] * 3), "rows"),  # 3 rows for 4 inputs
        (dict(centers=[[0.0, 1.0]] * 4, sigmas=[[0.1, 0.2, 0.3]] * 4), "sigmas"),  # 2 centers, 3 sigmas
        (dict(centers=[[0.0, 1.0], [0.0], [0.0, 1.0], [0.0, 1.0]], rules="diagonal"), "same number"),
        (dict(sigmas=[[0.2]] * 5), "rows"),
    ],
)
def test_build_layout_rejects_mismatched_lists(kw, match):
    with pytest.raises(ValueError, match=match):
        build_layout(FNN(**kw), 2)


# ------------------------------------------------------------------ spec 6
@HYP
@given(x=finite, width=positive)
def test_switch_definitions(x, width):
    assert switch(x, SIGN, width) == (1.0 if x > 0 else -1.0 if x < 0 else 0.0)
    assert switch(x, SAT, width) == pytest.approx(min(1.0, max(-1.0, x / width)), rel=1e-15, abs=0)
    assert switch(x, TANH, width) == pytest.approx(math.tanh(x / width), rel=1e-14, abs=1e-300)


def test_sign_of_zero_is_zero():
    assert switch(0.0, SIGN, 1.0) == 0.0
    assert switch(-0.0, SIGN, 1.0) == 0.0
    assert switch(0.0, SAT, 1e-3) == 0.0 and switch(0.0, TANH, 1e-3) == 0.0
    assert switch(1e-300, SIGN, 1.0) == 1.0 and switch(-1e-300, SIGN, 1.0) == -1.0


@HYP
@given(
    fnn=finite,
    ephi=finite,
    th1=finite,
    thm=finite,
    m=st.floats(1.0, 1e3),
    kind=st.sampled_from([SIGN, SAT, TANH]),
    width=positive,
)
def test_control_terms_spec6(fnn, ephi, th1, thm, m, kind, width):
    robust, stab, v = control_terms(fnn, ephi, th1, thm, m, kind, width)
    sg = {SIGN: float(np.sign(ephi)), SAT: float(np.clip(ephi / width, -1, 1)), TANH: math.tanh(ephi / width)}[kind]
    Y = np.array([1.0, m])
    th = np.array([th1, thm])
    # v = W^T xi + sgn(ephi) theta^T Y + ephi Y^T Y (spec 6)
    assert robust == pytest.approx(sg * (th @ Y), rel=1e-12, abs=1e-9)
    assert stab == pytest.approx(ephi * (Y @ Y), rel=1e-12, abs=1e-9)
    assert v == pytest.approx(fnn + sg * (th @ Y) + ephi * (Y @ Y), rel=1e-12, abs=1e-9 * (1 + abs(stab) + abs(robust)))


# ------------------------------------------------------------------ spec 7
def test_adaptive_rate_g0_is_integrator():
    # g = 0, no leakage: w' = drive; with drive = b cos(2t) xi(t)-like signal, w(T) = w0 + int drive
    def drive(t):
        return 3.0 * np.cos(2.0 * t) + 0.5 * t

    # w_prev must not matter for g = 0
    sol = solve_ivp(
        lambda t, s: [adaptive_rate(s[0], 1e6, drive(t), 0.0, 0.0)],
        (0.0, 2.0),
        [0.7],
        method="DOP853",
        t_eval=np.linspace(0, 2, 21),
        **TIGHT,
    )
    t = sol.t
    np.testing.assert_allclose(sol.y[0], 0.7 + 1.5 * np.sin(2.0 * t) + 0.25 * t**2, atol=1e-9)


@pytest.mark.parametrize("g,sigma", [(0.5, 0.0), (0.2, 0.0), (0.9, 0.0), (0.5, 0.05), (0.0, 0.3)])
def test_adaptive_rate_constant_inputs_closed_form(g, sigma):
    # (1 - g) w' = -g w + g wp + r - sigma w  =>  w' = -k (w - w*),
    # k = (g + sigma)/(1 - g), w* = (g wp + r)/(g + sigma): a first-order lag toward
    # w_prev + r/g (sigma = 0), reached at rate g/(1 - g).
    wp, r, w0 = 0.4, 1.3, -0.2
    k = (g + sigma) / (1.0 - g)
    wstar = (g * wp + r) / (g + sigma)
    sol = solve_ivp(
        lambda t, s: [adaptive_rate(s[0], wp, r, g, sigma)],
        (0.0, 5.0),
        [w0],
        method="DOP853",
        t_eval=np.linspace(0, 5, 26),
        **TIGHT,
    )
    expected = wstar + (w0 - wstar) * np.exp(-k * sol.t)
    np.testing.assert_allclose(sol.y[0], expected, rtol=1e-9, atol=1e-9)
    if sigma == 0.0:
        assert wstar == pytest.approx(wp + r / g)


@HYP
@given(wp=finite, r=finite, sigma=st.floats(0.0, 10.0))
def test_iteration_update_g1(wp, r, sigma):
    # spec 7: g = 1 gives w_j = w_(j-1) + drive; with leakage (w_(j-1) + drive)/(1 + sigma)
    assert iteration_update(wp, r, 0.0) == pytest.approx(wp + r, rel=1e-15, abs=1e-12)
    assert iteration_update(wp, r, sigma) == pytest.approx((wp + r) / (1.0 + sigma), rel=1e-14, abs=1e-12)


@pytest.mark.parametrize("sigma", [0.0, 0.1])
def test_algebraic_law_is_the_g_to_1_limit_of_the_ode(sigma):
    # the equilibrium of the ODE law, (g wp + r)/(g + sigma), tends to the algebraic
    # law (wp + r)/(1 + sigma) as g -> 1: the two branches of spec 7 agree.
    wp, r = 0.4, 1.3
    g = 1.0 - 1e-9
    # root of adaptive_rate(w) = 0 (linear in w): w = (g wp + r)/(g + sigma)
    w_eq = (g * wp + r) / (g + sigma)
    assert abs(adaptive_rate(w_eq, wp, r, g, sigma)) < 1e-5  # rate scale 1/(1-g) = 1e9, residual ~1e-16 * 1e9
    assert w_eq == pytest.approx(iteration_update(wp, r, sigma), rel=1e-8)


# ------------------------------------------------------------------ spec 5
@pytest.mark.parametrize("d1,d2,size", [(0.01, 0.01, 3.0), (0.5, 0.2, 1.7), (2.0, 0.01, 0.0)])
def test_normalization_constant_size_closed_form(d1, d2, size):
    sol = solve_ivp(
        lambda t, s: [normalization_derivative(s[0], size, d1, d2)],
        (0.0, 10.0),
        [1.0],
        method="DOP853",
        t_eval=np.linspace(0, 10, 21),
        **TIGHT,
    )
    expected = 1.0 + (d2 * size / d1) * (1.0 - np.exp(-d1 * sol.t))
    np.testing.assert_allclose(sol.y[0], expected, rtol=1e-9)


def test_normalization_equals_textbook_form_when_deltas_equal():
    # spec 5 remark: with delta1 = delta2 = d, m' = -d (m - 1) + d ||s||, m(0) = 1, equals
    # m' = -d m + d (1 + ||s||), m(0) = d/d, for any drive.
    d = 0.3

    def size(t):
        return abs(np.sin(3 * t)) * 5.0 + t

    def f(t, s):
        return [normalization_derivative(s[0], size(t), d, d), -d * s[1] + d * (1.0 + size(t))]

    sol = solve_ivp(f, (0.0, 5.0), [1.0, d / d], method="DOP853", t_eval=np.linspace(0, 5, 51), **TIGHT)
    assert np.ptp(sol.y[0]) > 1.0
    np.testing.assert_allclose(sol.y[0], sol.y[1], rtol=1e-9)
    # and with delta1 != delta2 the textbook form (m(0) = d2/d1) is a different signal
    d1, d2 = 0.3, 0.6
    sol2 = solve_ivp(
        lambda t, s: [normalization_derivative(s[0], size(t), d1, d2), -d1 * s[1] + d2 * (1.0 + size(t))],
        (0.0, 5.0),
        [1.0, d2 / d1],
        method="DOP853",
        t_eval=[5.0],
        **TIGHT,
    )
    assert abs(sol2.y[0, -1] - sol2.y[1, -1]) > 0.1


# --------------------------------------------- assembled right-hand side
RHS_VARIANTS = {
    "paper": (),
    "gamma1-leak": (
        "controller.adaptation.gamma1=1.0",
        "controller.adaptation.gamma2=1.0",
        "controller.adaptation.leakage=0.1",
    ),
    "per-joint-v-sat-friction-gravity": (
        "controller.robust.per_joint=true",
        "controller.normalization.per_joint=true",
        "controller.robust.theta0=[[0.1, 0.2], [0.3, 0.4]]",
        "controller.normalization.signal=v",
        "controller.robust.switching=sat",
        "controller.robust.width=0.05",
        "plant.gravity=9.81",
        "plant.friction.viscous=[0.5, 0.2]",
        "plant.friction.coulomb=[0.3, 0.1]",
        "plant.disturbance.kind=sinusoid",
        "plant.disturbance.amplitude=[1.0, -2.0]",
        "plant.disturbance.frequency=[3.0, 5.0]",
        "plant.disturbance.phase=[0.1, 0.2]",
        "reference.phase=[0.3, -0.2]",
        "reference.offset=[0.1, 0.05]",
        "reference.amplitude=[0.8, 1.2]",
        "controller.observer.Kc=[3.0, 7.0]",
        "controller.observer.Ko=auto",
        "controller.adaptation.gamma1=0.3",
        "controller.adaptation.gamma2=0.7",
        "controller.adaptation.leakage=0.05",
    ),
    "grid-u-tanh-gamma0": (
        "controller.fnn.rules=grid",
        "controller.normalization.signal=u",
        "controller.robust.switching=tanh",
        "controller.adaptation.gamma1=0.0",
        "controller.adaptation.gamma2=0.0",
        "controller.robust.theta0=[0.2, 0.05]",
    ),
    "theta-per-joint-m-shared": ("controller.robust.per_joint=true",),
}


@pytest.mark.parametrize("variant", list(RHS_VARIANTS))
def test_closed_loop_rhs_blocks_against_numpy(variant):
    """One evaluation of the compiled right-hand side against spec 1-7 written in numpy."""
    from conftest import small_config

    from ailc_cli.closed_loop import ClosedLoop
    from ailc_cli.controllers.ailc_ffnn.kind import weights_from_loop, weights_to_loop
    from ailc_cli.controllers.ailc_ffnn.params import AUX_EPHI, AUX_V
    from ailc_cli.plants.two_link_dynamics import coriolis, gravity, inertia

    cfg = small_config(*RHS_VARIANTS[variant])
    loop = ClosedLoop(cfg)
    s, P, C = loop.setup, loop.params, loop.controller.params
    n, M = P.n, C.M
    off = loop.offsets
    plant_p, rule_table = loop.plant_p, loop.controller.arrays.rule_table
    ctl, plant = cfg.controller, cfg.plant
    per_m, per_th = ctl.normalization.per_joint, ctl.robust.per_joint
    n_m, n_th = (n if per_m else 1), (n if per_th else 1)
    rng = np.random.default_rng(1234)
    x = rng.normal(scale=0.5, size=P.size)
    x[off["im"] : off["im"] + n_m] = [1.7, 2.3][:n_m]  # m >= 1
    x[off["ixi"] : off["ixi"] + M] = rng.uniform(0.0, 0.1, size=M)
    Np = P.n_profile
    W_prev = rng.normal(scale=0.1, size=(Np, M * n))
    th_prev = rng.normal(scale=0.1, size=(Np, 2 * n_th))
    carry = np.ascontiguousarray(np.concatenate([W_prev, th_prev], axis=1))
    loop.initial_state(1, carry)  # sets the trial's boundary-layer widths in the controller's work
    eps = np.ascontiguousarray(s.eps[0])
    t = 0.1234
    # Put the FNN inputs Xh = Xd - Eh near the centre 0.5 so that O3 is O(1) (a random Xh
    # gives O3 ~ 1e-30, which would hide wiring errors below any tolerance) and the
    # auxiliary error ea = e - eh + ya outside the layer phi on both joints.
    ref = cfg.reference
    a_, w_, ph_, of_ = (np.array(v, dtype=float) for v in (ref.amplitude, ref.frequency, ref.phase, ref.offset))
    qd_t, qd_dot_t = of_ + a_ * np.sin(w_ * t + ph_), a_ * w_ * np.cos(w_ * t + ph_)
    x[off["ieh"] : off["ieh"] + n] = qd_t - np.array([0.45, 0.55])
    x[off["ieh"] + n : off["ieh"] + 2 * n] = qd_dot_t - np.array([0.52, 0.47])
    e_t = qd_t - x[off["iq"] : off["iq"] + n]
    phi_t = eps * np.exp(-ctl.lam * t)
    x[off["iya"] : off["iya"] + n] = -(e_t - x[off["ieh"] : off["ieh"] + n]) + np.array([1.0, -1.0]) * (phi_t + 0.3)
    dx = loop.f(t, x, carry)
    aux, B = loop.controller.work.aux, loop.scratch
    assert np.all(np.isfinite(dx))

    # --- independent numpy evaluation of spec 1-7 at (t, x)
    k2c, k1c = ctl.observer.Kc
    k1o, k2o = ctl.observer.Ko
    lam, l0, tau = ctl.lam, ctl.l0, ctl.tau
    q, qdot = x[off["iq"] : off["iq"] + n], x[off["iqd"] : off["iqd"] + n]
    eh, ehd = x[off["ieh"] : off["ieh"] + n], x[off["ieh"] + n : off["ieh"] + 2 * n]
    xi = x[off["ixi"] : off["ixi"] + M]
    ub, ubd = x[off["iub"] : off["iub"] + n], x[off["iubd"] : off["iubd"] + n]
    ya = x[off["iya"] : off["iya"] + n]
    m = x[off["im"] : off["im"] + n_m]
    qd = of_ + a_ * np.sin(w_ * t + ph_)
    qd_dot = a_ * w_ * np.cos(w_ * t + ph_)
    e = qd - q
    et = e - eh
    ea = et + ya
    phi = eps * np.exp(-lam * t)
    ephi = ea - phi * np.clip(ea / phi, -1, 1)
    assert np.all(ephi != 0)  # the state was chosen to exercise the switching term

    # observer rows: Eh' = Ac Eh + Ko et per joint (spec 3)
    Ac = np.array([[0.0, 1.0], [-k2c, -k1c]])
    Ko = np.array([k1o, k2o])
    dEh = np.array([Ac @ np.array([eh[i], ehd[i]]) + Ko * et[i] for i in range(n)])
    np.testing.assert_allclose(dx[off["ieh"] : off["ieh"] + n], dEh[:, 0], rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(dx[off["ieh"] + n : off["ieh"] + 2 * n], dEh[:, 1], rtol=1e-12, atol=1e-12)

    # plant rows (spec 1): D q'' + C q' + G + Fv q' + Fc sgn(q') = u + d, u = ubar' + l0 ubar
    u = ubd + l0 * ub
    np.testing.assert_allclose(B.u, u, rtol=1e-14)
    np.testing.assert_array_equal(dx[off["iq"] : off["iq"] + n], qdot)
    fr, dist = plant.friction, plant.disturbance
    d = (
        np.array(dist.amplitude) * np.sin(np.array(dist.frequency) * t + np.array(dist.phase))
        if dist.kind == "sinusoid"
        else np.zeros(n)
    )
    tau_net = u + d - np.array(fr.viscous) * qdot - np.array(fr.coulomb) * np.sign(qdot)
    qdd = np.linalg.solve(inertia(q, plant_p), tau_net - coriolis(q, qdot, plant_p) @ qdot - gravity(q, plant_p))
    np.testing.assert_allclose(dx[off["iqd"] : off["iqd"] + n], qdd, rtol=1e-11, atol=1e-12)

    # FNN basis rows (spec 4): xi' = -l0 xi + O3(Xh), Xh = Xd - Eh, Gaussian memberships
    xh = np.concatenate([qd - eh, qd_dot - ehd])
    centers = np.array([-1.0, -0.5, 0.0, 0.5, 1.0])
    mu = np.exp(-(((xh[:, None] - centers[None, :]) / 0.25) ** 2))  # (2n, K)
    if ctl.fnn.rules == "diagonal":
        O3 = mu.prod(axis=0)
    else:  # rule order is the layout's (its set of combinations is tested above)
        O3 = np.array([np.prod([mu[i, r[i]] for i in range(2 * n)]) for r in rule_table])
    assert O3.max() > 0.3  # the basis is exercised
    np.testing.assert_allclose(dx[off["ixi"] : off["ixi"] + M], -l0 * xi + O3, rtol=1e-12, atol=1e-14)

    # W(t), theta(t): states (gamma < 1) or the algebraic law on the interpolated profile (gamma = 1)
    tgrid = np.arange(Np) * P.profile_dt

    def prev_at(profile):
        return np.array([np.interp(t, tgrid, profile[:, c]) for c in range(profile.shape[1])])

    ad = ctl.adaptation
    g1, g2, b1, b2, sig = ad.gamma1, ad.gamma2, ad.beta1, ad.beta2, ad.leakage
    drive_W = b1 * np.outer(xi, ephi)  # (M, n): b1 xi ephi^T (spec 7)
    if per_th:  # column i gets b2 Y_i |ephi_i|, Y_i = [1, m_i] (m shared: m_i = m)
        m_i = m if per_m else np.full(n, m[0])
        drive_th = b2 * np.vstack([np.ones(n), m_i]) * np.abs(ephi)  # (2, n)
    else:  # b2 Y ||ephi||_1
        drive_th = (b2 * np.array([1.0, m[0]]) * np.abs(ephi).sum())[:, None]  # (2, 1)
    if g1 < 1:
        # the loop stores W (and its profiles) joint by joint: weights_from_loop gives (M, n)
        W = weights_from_loop(x[off["iW"] : off["iW"] + M * n], M, n)
        Wp = weights_from_loop(prev_at(W_prev), M, n) if g1 > 0 else np.zeros((M, n))
        dW = (g1 * (Wp - W) + drive_W - sig * W) / (1 - g1)
        np.testing.assert_allclose(dx[off["iW"] : off["iW"] + M * n], weights_to_loop(dW), rtol=1e-11, atol=1e-12)
    else:
        W = (weights_from_loop(prev_at(W_prev), M, n) + drive_W) / (1 + sig)
    if g2 < 1:
        th = x[off["ith"] : off["ith"] + 2 * n_th].reshape(2, n_th)
        thp = prev_at(th_prev).reshape(2, n_th) if g2 > 0 else np.zeros((2, n_th))
        dth = (g2 * (thp - th) + drive_th - sig * th) / (1 - g2)
        np.testing.assert_allclose(dx[off["ith"] : off["ith"] + 2 * n_th], dth.ravel(), rtol=1e-11, atol=1e-12)
    else:
        th = (prev_at(th_prev).reshape(2, n_th) + drive_th) / (1 + sig)

    # control law (spec 6) per joint
    width = ctl.robust.width
    sw = {"sign": np.sign(ephi), "sat": np.clip(ephi / width, -1, 1), "tanh": np.tanh(ephi / width)}[
        ctl.robust.switching
    ]
    m_joint = m if per_m else np.full(n, m[0])
    th_joint = th if per_th else np.tile(th, (1, n))
    v = W.T @ xi + sw * (th_joint[0] + th_joint[1] * m_joint) + ephi * (1.0 + m_joint**2)
    np.testing.assert_allclose(aux[AUX_EPHI], ephi, rtol=1e-12)
    np.testing.assert_allclose(aux[AUX_V], v, rtol=1e-11, atol=1e-12)
    # filters driven by v (spec 5)
    np.testing.assert_array_equal(dx[off["iub"] : off["iub"] + n], ubd)
    # ubar'' is O(v / tau^2) = O(1e8): compare tau^2 ubar'' at rtol 1e-9 (cancellation of O(1) terms)
    np.testing.assert_allclose(
        dx[off["iubd"] : off["iubd"] + n] * tau**2, v - ub - 2 * tau * ubd, rtol=1e-9, atol=1e-12
    )
    np.testing.assert_allclose(dx[off["iya"] : off["iya"] + n], -lam * ya + ub - v, rtol=1e-11, atol=1e-12)
    # normalization (spec 5): m' = -delta1 (m - 1) + delta2 ||s|| (or |s_i| per joint)
    src = {"ubar": ub, "v": v, "u": u}[ctl.normalization.signal]
    size = np.abs(src) if per_m else np.array([np.linalg.norm(src)])
    nm = ctl.normalization
    np.testing.assert_allclose(dx[off["im"] : off["im"] + n_m], -nm.delta1 * (m - 1) + nm.delta2 * size, rtol=1e-12)
    # quadrature states
    np.testing.assert_allclose(dx[off["iIu"] : off["iIu"] + n], u, rtol=1e-14)
    np.testing.assert_allclose(dx[off["iIe"] : off["iIe"] + n], ephi**2, rtol=1e-12)


def test_spec2_claim_printed_gains_not_rescued_by_reversal_or_other_convention():
    # spec 2: neither Ko reversed nor Ao = A - Ko C^T turns [16, 9] into (s + 10)^2
    target = np.polymul([1.0, 10.0], [1.0, 10.0])
    A = np.array([[0.0, 1.0], [0.0, 0.0]])
    C = np.array([[1.0, 0.0]])
    for Ko in ([16.0, 9.0], [9.0, 16.0]):
        _, Ao = joint_matrices([4.0, 4.0], Ko)
        assert not np.allclose(np.poly(Ao), target)
        assert not np.allclose(np.poly(A - np.array([[Ko[0]], [Ko[1]]]) @ C), target)


def test_weights_loop_order_round_trip():
    """W (M, n) travels joint by joint in the loop: column i is one contiguous slice."""
    from ailc_cli.controllers.ailc_ffnn.kind import weights_from_loop, weights_to_loop

    W = np.arange(10.0).reshape(5, 2)  # M = 5, n = 2
    w = weights_to_loop(W)
    np.testing.assert_array_equal(w, [0.0, 2.0, 4.0, 6.0, 8.0, 1.0, 3.0, 5.0, 7.0, 9.0])
    np.testing.assert_array_equal(weights_from_loop(w, 5, 2), W)
    profiles = np.arange(30.0).reshape(3, 5, 2)  # (N_p, M, n)
    wp = weights_to_loop(profiles)
    assert wp.shape == (3, 10) and wp.flags.c_contiguous
    np.testing.assert_array_equal(weights_from_loop(wp, 5, 2), profiles)


def test_fused_weight_stage_is_the_law_plus_classic_rk4_bookkeeping():
    """_weight_column_stage against the weight law (spec 7) and RK4's stage updates (spec 9) in numpy."""
    from ailc_cli.controllers.ailc_ffnn.adaptive_law import adaptive_rate
    from ailc_cli.controllers.ailc_ffnn.kernel import _dot_vectorised, _weight_column_stage

    rng = np.random.default_rng(3)
    m = 625
    w, wp, xi, base, ksum = (rng.normal(size=m) for _ in range(5))
    drive, g, leak, h = 0.7, 0.5, 0.01, 1.25e-5
    r = np.array([adaptive_rate(w[k], wp[k], drive * xi[k], g, leak) for k in range(m)])
    np.testing.assert_allclose(_dot_vectorised(w, xi), w @ xi, rtol=1e-12)
    for stage in (1, 2, 3, 4):
        W, B, S, N = w.copy(), base.copy(), ksum.copy(), np.full(m, np.nan)
        if stage == 1:  # stage 1 evaluates at the step's start: w is base
            B = W
        dot = _weight_column_stage(stage, h, W, wp, xi, drive, g, leak, 1.0 / (1.0 - g), B, S, N)
        assert dot == pytest.approx(float(w @ xi), rel=1e-12)
        b0 = w if stage == 1 else base
        if stage == 1:
            np.testing.assert_allclose(S, r, rtol=1e-12)
            np.testing.assert_allclose(N, b0 + h * r, rtol=1e-12)
        elif stage < 4:
            np.testing.assert_allclose(S, ksum + 2.0 * r, rtol=1e-12)
            np.testing.assert_allclose(W, base + h * r, rtol=1e-12)
        else:
            np.testing.assert_allclose(B, base + h * (ksum + r), rtol=1e-12)
