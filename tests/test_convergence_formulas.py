"""The study's formulas against closed forms and a worked example from the literature.

- synthetic sequences ``f(h) = f0 + C h^p``: the observed order is ``p``, the
  Richardson value is ``f0`` and the GCI band holds ``f0``, exactly (to round-off);
- the verdicts, each case and the order in which they are decided;
- Roache's GCI against the worked example of Celik et al. (2008), J. Fluids
  Eng. 130, 078001, Table 1. The numbers used (the paper's inputs and its
  results) are those reproduced by the open-source GCI calculator
  github.com/oscar-monsalve/GCI (README and tests/test_2d_p_value_monotonic.py):
  2-D grids of N = 18000, 8000, 4500 cells (h = N^(-1/2)) with phi = 6.063,
  5.972, 5.863 give p = 1.5340 (1.5339689568101367), phi_ext = 6.1685,
  e_a21 = 1.5009 %, GCI_fine21 = 2.1750 %; the oscillatory column, N = 18000,
  4500, 980 with phi = 6.0042, 5.9624, 6.0909, gives p = 1.5077,
  phi_ext = 6.0269, GCI_fine21 = 0.4720 %.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from ailc_cli.convergence.richardson import (
    CONVERGED,
    DIVERGENT,
    MISSING,
    NOT_ASYMPTOTIC,
    OSCILLATORY,
    VERDICTS,
    analyse,
    extrapolate,
    gci_fine,
    observed_order,
    observed_order_unequal,
    triple,
)


def _levels(f0, C, p, h0, r, L=3, sign=1.0):
    return np.array([f0 + C * (sign**k) * (h0 / r**k) ** p for k in range(L)])


@pytest.mark.parametrize("p", [0.7, 1.0, 2.0, 3.0, 4.0, 5.5])
@pytest.mark.parametrize("r", [2.0, 1.5, 3.0])
def test_power_law_sequences_give_their_order_and_limit(p, r):
    f0, h0 = 2.5, 0.1
    f = _levels(f0, 0.05 / h0**p, p, h0, r)  # 2 % off at the coarsest level
    t = triple(*f, r=r, tolerance=1e-9)
    assert t.p == pytest.approx(p, rel=1e-9)
    assert t.f_ext == pytest.approx(f0, rel=1e-12)
    expected_gci = 1.25 * abs((f[2] - f[1]) / f[2]) / (r**p - 1)
    assert t.gci == pytest.approx(expected_gci, rel=1e-9)
    # the band of the finest level holds the exact value (factor of safety 1.25 > 1)
    assert abs(f[2] - f0) <= t.gci * abs(f[2])
    assert abs(f[2] - f0) == pytest.approx(t.gci * abs(f[2]) / 1.25, rel=1e-8)
    assert VERDICTS[int(t.verdict)] == ("asymptotic" if 0.5 <= p <= 6 else "not_asymptotic")


def test_gci_below_the_tolerance_is_converged_whatever_the_order():
    f = _levels(1.0, 1e-3, 8.0, 0.5, 2.0)  # p = 8: outside 0.5..6, but the GCI is tiny
    t = triple(*f, r=2.0, tolerance=0.02)
    assert t.p == pytest.approx(8.0, rel=1e-8)
    assert t.gci < 0.02 and int(t.verdict) == CONVERGED
    t = triple(*f, r=2.0, tolerance=1e-30)
    assert int(t.verdict) == NOT_ASYMPTOTIC


def test_round_off_converges_without_an_order():
    base = 3.0
    f = np.array([base, base * (1 + 4e-13), base * (1 - 3e-13)])  # differences below 1e-12 |f3|, oscillating
    t = triple(*f, r=2.0, tolerance=0.02)
    assert int(t.verdict) == CONVERGED and bool(t.round_off)
    assert math.isnan(float(t.p)) and math.isnan(float(t.gci)) and float(t.f_ext) == f[2]
    # zero at every level (a joint that never leaves the layer) is round-off too
    z = triple(0.0, 0.0, 0.0, r=2.0, tolerance=0.02)
    assert int(z.verdict) == CONVERGED and bool(z.round_off)
    # one difference above the floor: no longer round-off, and the sign change makes it oscillatory
    f[1] = base * (1 + 4e-11)
    t = triple(*f, r=2.0, tolerance=0.02)
    assert not bool(t.round_off) and int(t.verdict) == OSCILLATORY


def test_oscillatory_and_divergent_come_before_the_gci():
    osc = _levels(1.0, 1e-4, 2.0, 0.1, 2.0, sign=-1.0)  # alternating error: R < 0, GCI tiny
    t = triple(*osc, r=2.0, tolerance=0.02)
    assert float(t.R) == pytest.approx(-0.25) and t.gci < 0.02
    assert int(t.verdict) == OSCILLATORY
    div = np.array([1.0, 1.0 + 1e-6, 1.0 + 3e-6])  # |R| = 2: the change grows as the step shrinks
    t = triple(*div, r=2.0, tolerance=0.02)
    assert float(t.R) == pytest.approx(2.0) and int(t.verdict) == DIVERGENT
    assert float(t.p) == pytest.approx(-1.0) and math.isnan(float(t.f_ext)) and math.isnan(float(t.gci))
    flat = triple(1.0, 1.0, 1.0 + 1e-3, r=2.0, tolerance=0.02)  # e21 = 0: R infinite
    assert int(flat.verdict) == DIVERGENT
    exact = triple(1.0, 1.0 + 1e-3, 1.0 + 1e-3, r=2.0, tolerance=0.02)  # e32 = 0: p infinite, GCI 0
    assert int(exact.verdict) == CONVERGED and float(exact.gci) == 0.0 and float(exact.f_ext) == 1.0 + 1e-3


def test_not_asymptotic_and_missing():
    low = _levels(1.0, 0.5, 0.3, 0.5, 2.0)  # p = 0.3 < 0.5 and a large GCI
    t = triple(*low, r=2.0, tolerance=0.02)
    assert t.p == pytest.approx(0.3) and int(t.verdict) == NOT_ASYMPTOTIC
    t = triple(1.0, np.nan, 1.1, r=2.0, tolerance=0.02)
    assert int(t.verdict) == MISSING


def test_entries_are_independent_and_shapes_are_kept():
    p = np.array([[1.0, 2.0], [4.0, 0.3]])
    values = np.stack([1.0 + 0.5 * (0.1 / 2**k) ** p for k in range(4)])  # (L=4, J=2, n=2)
    a = analyse(values, 2.0, 1e-12)
    assert a.finest.p.shape == (2, 2) and a.orders.shape == (2, 2, 2)
    np.testing.assert_allclose(a.finest.p, p, rtol=1e-8)
    np.testing.assert_allclose(a.orders, np.broadcast_to(p, (2, 2, 2)), rtol=1e-8)
    names = a.finest.verdict_names()
    assert names[1, 1] == "not_asymptotic" and names[0, 0] == "asymptotic"
    with pytest.raises(ValueError):
        analyse(values[:2], 2.0, 0.02)
    with pytest.raises(ValueError):
        triple(1, 2, 3, r=1.0, tolerance=0.02)


def test_gci_of_the_worked_example_of_celik_et_al_2008():
    """Celik et al. (2008), Table 1, first column: unequal ratios, monotone convergence."""
    h = [n**-0.5 for n in (4500, 8000, 18000)]  # coarsest first, as in this module
    phi = (5.863, 5.972, 6.063)
    r_coarse, r_fine = h[0] / h[1], h[1] / h[2]
    assert r_fine == pytest.approx(1.5) and r_coarse == pytest.approx(4 / 3)
    p = observed_order_unequal(*phi, r_coarse=r_coarse, r_fine=r_fine)
    assert p == pytest.approx(1.5340, abs=5e-5)
    # the calculator's value, from a fixed-point iteration stopped at a looser tolerance
    assert p == pytest.approx(1.5339689568101367, rel=1e-7)
    assert float(extrapolate(phi[1], phi[2], p, r_fine)) == pytest.approx(6.1685, abs=5e-5)
    assert abs((phi[2] - phi[1]) / phi[2]) == pytest.approx(0.015009, abs=5e-7)
    assert float(gci_fine(phi[1], phi[2], p, r_fine)) == pytest.approx(0.021750, abs=5e-7)


def test_gci_of_the_oscillatory_column_of_celik_et_al_2008():
    h = [n**-0.5 for n in (980, 4500, 18000)]
    phi = (6.0909, 5.9624, 6.0042)
    r_coarse, r_fine = h[0] / h[1], h[1] / h[2]
    p = observed_order_unequal(*phi, r_coarse=r_coarse, r_fine=r_fine)
    assert p == pytest.approx(1.5077, abs=5e-5)
    assert float(extrapolate(phi[1], phi[2], p, r_fine)) == pytest.approx(6.0269, abs=5e-5)
    assert float(gci_fine(phi[1], phi[2], p, r_fine)) == pytest.approx(0.004720, abs=5e-7)
    assert VERDICTS[int(triple(*phi, r=2.0, tolerance=0.02).verdict)] == "oscillatory"


def test_equal_ratios_reduce_celiks_iteration_to_the_closed_form():
    f = (5.863, 5.972, 6.063)
    for r in (1.5, 2.0, 3.0):
        assert observed_order_unequal(*f, r_coarse=r, r_fine=r) == pytest.approx(
            float(observed_order(*f, r)), rel=1e-12
        )
