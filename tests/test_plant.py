"""Two-link planar arm (spec 1) against independent oracles.

Oracles: the structural properties of rigid-body dynamics (D symmetric
positive definite, D' - 2C skew-symmetric, energy conservation with u = 0),
numpy.linalg.solve of D q'' = tau - C q' - G, and finite differences of the
potential energy. None of the expected values come from running the code.
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st
from scipy.integrate import solve_ivp

from ailc_cli.plants import PLANTS, two_link
from ailc_cli.plants.two_link import TwoLinkPlanar, parameters
from ailc_cli.plants.two_link_dynamics import (
    coriolis,
    forward_dynamics,
    gravity,
    inertia,
    inverse_dynamics,
    potential_energy,
)

PAPER = parameters(TwoLinkPlanar())  # spec 8 values
angles = st.floats(-2 * np.pi, 2 * np.pi, allow_nan=False)
rates = st.floats(-5.0, 5.0, allow_nan=False)
HYP = settings(max_examples=50, deadline=None)


def _params(gravity_: float = 0.0, **kw) -> np.ndarray:
    return parameters(TwoLinkPlanar(gravity=gravity_, **kw))


WORK = np.zeros(0)


def _accel(q, qd, tau, p) -> np.ndarray:
    out = np.full(2, np.nan)
    forward_dynamics(
        np.asarray(q, dtype=float), np.asarray(qd, dtype=float), np.asarray(tau, dtype=float), p, WORK, out
    )
    return out


def acceleration(x, iq, iqd, tau, p, out, iout):
    """The state-vector form the energy tests use: q at x[iq:], q' at x[iqd:], q'' into out[iout:]."""
    forward_dynamics(x[iq : iq + 2], x[iqd : iqd + 2], tau, p, WORK, out[iout : iout + 2])


def test_parameter_order_matches_spec8():
    # spec 8: m1=10, m2=5, l1=1, l2=0.5, lc1=0.5, lc2=0.25, I1=0.83, I2=0.3; g = 0 [choice]
    np.testing.assert_array_equal(PAPER, [10.0, 5.0, 1.0, 0.5, 0.5, 0.25, 0.83, 0.3, 0.0])
    assert PLANTS["two_link_planar"] is two_link.KIND
    assert two_link.N_JOINTS == 2


def test_inertia_matches_spec_formula_at_known_angles():
    # spec 1 entries evaluated by hand: at q2 = 0 cos = 1, at q2 = pi/2 cos = 0.
    m1, m2, l1, lc1, lc2, I1, I2 = 10.0, 5.0, 1.0, 0.5, 0.25, 0.83, 0.3
    for q2, c2 in [(0.0, 1.0), (np.pi / 2, 0.0), (np.pi, -1.0)]:
        D = inertia(np.array([0.3, q2]), PAPER)
        d11 = m1 * lc1**2 + m2 * (l1**2 + lc2**2 + 2 * l1 * lc2 * c2) + I1 + I2
        d12 = m2 * (lc2**2 + l1 * lc2 * c2) + I2
        d22 = m2 * lc2**2 + I2
        # cos(pi/2) is 6e-17, not 0: 1e-12 absolute is far above that rounding
        np.testing.assert_allclose(D, [[d11, d12], [d12, d22]], rtol=0, atol=1e-12)


@HYP
@given(q1=angles, q2=angles)
def test_inertia_symmetric_positive_definite_with_bounds(q1, q2):
    D = inertia(np.array([q1, q2]), PAPER)
    assert D.shape == (2, 2)
    assert D[0, 1] == D[1, 0]
    eig = np.linalg.eigvalsh(D)
    # m1 I <= D(q) <= m2 I (spec 1): D depends on q only through c = cos q2, so
    # the eigenvalues over all q lie between the extremes over c in [-1, 1];
    # the smallest/largest eigenvalue of D(c) is concave/convex in c (D is affine
    # in c), so its extremes over [-1, 1] are bounded by sampling c finely plus
    # a margin. Independent: a dense grid of the spec formula.
    m1, m2, l1, lc1, lc2, I1, I2 = 10.0, 5.0, 1.0, 0.5, 0.25, 0.83, 0.3
    lo, hi = np.inf, -np.inf
    for c in np.linspace(-1.0, 1.0, 401):
        Dc = np.array(
            [
                [m1 * lc1**2 + m2 * (l1**2 + lc2**2 + 2 * l1 * lc2 * c) + I1 + I2, m2 * (lc2**2 + l1 * lc2 * c) + I2],
                [m2 * (lc2**2 + l1 * lc2 * c) + I2, m2 * lc2**2 + I2],
            ]
        )
        ev = np.linalg.eigvalsh(Dc)
        lo, hi = min(lo, ev[0]), max(hi, ev[1])
    assert eig[0] > 0
    # min eigenvalue is concave in c, so the grid minimum is attained at an
    # endpoint (exact); the max is convex, also at an endpoint: 1e-12 rounding.
    assert lo - 1e-12 <= eig[0] and eig[1] <= hi + 1e-12


@HYP
@given(q1=angles, q2=angles, qd1=rates, qd2=rates)
def test_Ddot_minus_2C_is_skew_symmetric(q1, q2, qd1, qd2):
    q, qd = np.array([q1, q2]), np.array([qd1, qd2])
    # D' along q' by central differences: D(q + h q') - D(q - h q') / 2h.
    # D is a trigonometric polynomial with derivatives of order |D| ~ 2.6, so the
    # truncation error is h^2/6 |D'''| |q'|^3 <~ 1e-10 * 125, round-off 1e-16/h ~ 1e-11.
    h = 1e-5
    Ddot = (inertia(q + h * qd, PAPER) - inertia(q - h * qd, PAPER)) / (2 * h)
    N = Ddot - 2 * coriolis(q, qd, PAPER)
    np.testing.assert_allclose(N + N.T, 0.0, atol=1e-7)
    # and x^T N x = 0 for any x (the passivity property it encodes)
    x = np.array([0.7, -1.3])
    assert abs(x @ N @ x) < 1e-7


@HYP
@given(
    q1=angles,
    q2=angles,
    qd1=rates,
    qd2=rates,
    t1=st.floats(-50, 50),
    t2=st.floats(-50, 50),
    g=st.sampled_from([0.0, 9.81]),
)
def test_acceleration_equals_linear_solve(q1, q2, qd1, qd2, t1, t2, g):
    p = _params(g)
    q, qd, tau = np.array([q1, q2]), np.array([qd1, qd2]), np.array([t1, t2])
    D = inertia(q, p)
    rhs = tau - coriolis(q, qd, p) @ qd - gravity(q, p)
    expected = np.linalg.solve(D, rhs)
    # cond(D) < 30 on the paper arm; both sides are O(1e-15 cond |rhs| / m1)
    np.testing.assert_allclose(_accel(q, qd, tau, p), expected, rtol=1e-10, atol=1e-10)


def test_forward_dynamics_reads_views_and_writes_only_its_slot():
    # the contract (plants/base.py): q, q' may be views into a state vector;
    # q'' is written into its view and nothing else.
    p = _params(9.81)
    q, qd, tau = np.array([0.4, -1.1]), np.array([0.9, 2.0]), np.array([3.0, -1.0])
    x = np.array([99.0, qd[0], qd[1], -7.0, q[0], q[1]])
    out = np.full(7, 123.0)
    acceleration(x, 4, 1, tau, p, out, 3)
    expected = np.linalg.solve(inertia(q, p), tau - coriolis(q, qd, p) @ qd - gravity(q, p))
    np.testing.assert_allclose(out[3:5], expected, rtol=1e-12)
    assert np.all(out[[0, 1, 2, 5, 6]] == 123.0)


@HYP
@given(q1=angles, q2=angles, qd1=rates, qd2=rates, a1=rates, a2=rates, g=st.sampled_from([0.0, 9.81]))
def test_inverse_dynamics_is_the_spec_formula(q1, q2, qd1, qd2, a1, a2, g):
    # tau = D q'' + C q' + G from the numpy verbs (spec 1)
    p = _params(g)
    q, qd, qdd = np.array([q1, q2]), np.array([qd1, qd2]), np.array([a1, a2])
    tau = np.full(2, np.nan)
    inverse_dynamics(q, qd, qdd, p, WORK, tau)
    expected = inertia(q, p) @ qdd + coriolis(q, qd, p) @ qd + gravity(q, p)
    np.testing.assert_allclose(tau, expected, rtol=1e-12, atol=1e-11)


@HYP
@given(q1=angles, q2=angles)
def test_gravity_is_gradient_of_potential(q1, q2):
    p = _params(9.81)
    q = np.array([q1, q2])
    h = 1e-6
    grad = np.array([(potential_energy(q + h * e, p) - potential_energy(q - h * e, p)) / (2 * h) for e in np.eye(2)])
    # central differences: truncation h^2/6 |P'''| ~ 1e-12 * 100, round-off |P| 1e-16 / h ~ 1e-8
    np.testing.assert_allclose(gravity(q, p), grad, atol=1e-6)


def test_gravity_matches_spec_formula():
    # spec 1: G1 = (m1 lc1 + m2 l1) g cos q1 + m2 lc2 g cos(q1+q2), G2 = m2 lc2 g cos(q1+q2)
    g = 9.81
    p = _params(g)
    q = np.array([0.3, 0.5])
    G1 = (10 * 0.5 + 5 * 1.0) * g * np.cos(0.3) + 5 * 0.25 * g * np.cos(0.8)
    G2 = 5 * 0.25 * g * np.cos(0.8)
    np.testing.assert_allclose(gravity(q, p), [G1, G2], rtol=1e-14)
    np.testing.assert_array_equal(gravity(q, PAPER), [0.0, 0.0])  # horizontal plane [choice]


def _energy(q, qd, p) -> float:
    return 0.5 * qd @ inertia(q, p) @ qd + potential_energy(q, p)


@pytest.mark.parametrize("g", [0.0, 9.81])
def test_energy_conserved_without_torque(g):
    p = _params(g)
    zero = np.zeros(2)
    x = np.zeros(4)
    out = np.zeros(2)

    def f(t, s):
        x[:] = s
        acceleration(x, 0, 2, zero, p, out, 0)
        return [s[2], s[3], out[0], out[1]]

    s0 = np.array([0.3, -0.8, 1.5, -2.0])
    sol = solve_ivp(
        f, (0.0, 3.0), s0, method="DOP853", rtol=1e-11, atol=1e-12, dense_output=False, t_eval=np.linspace(0, 3.0, 61)
    )
    assert sol.success
    E = np.array([_energy(sol.y[:2, k], sol.y[2:, k], p) for k in range(sol.y.shape[1])])
    # the motion is non-trivial (energy is exchanged between links)
    assert np.ptp(sol.y[3]) > 0.5
    # with gravity the potential swings by O(E): check it is exchanged, not lost
    scale = max(abs(E[0]), 0.5 * s0[2:] @ inertia(s0[:2], p) @ s0[2:])
    # DOP853 at rtol 1e-11 over ~100 steps: global error ~1e-9 relative
    assert np.max(np.abs(E - E[0])) / scale < 1e-8


def test_energy_changes_at_rate_of_power_input():
    # dE/dt = q'^T tau with a constant torque: an independent check that the
    # torque enters with the right sign and the D^-1 is the right inverse.
    p = _params(9.81)
    tau = np.array([2.0, -1.0])
    x = np.zeros(4)
    out = np.zeros(2)

    def f(t, s):
        x[:4] = s[:4]
        acceleration(x, 0, 2, tau, p, out, 0)
        return [s[2], s[3], out[0], out[1], s[2] * tau[0] + s[3] * tau[1]]

    s0 = np.array([0.1, 0.4, 0.0, 1.0, 0.0])
    sol = solve_ivp(f, (0.0, 2.0), s0, method="DOP853", rtol=1e-11, atol=1e-12)
    sT = sol.y[:, -1]
    work = sT[4]
    dE = _energy(sT[:2], sT[2:4], p) - _energy(s0[:2], s0[2:4], p)
    assert abs(work) > 1.0
    # same tolerance argument as above
    assert abs(dE - work) / abs(work) < 1e-8
