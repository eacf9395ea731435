"""Observed order, Richardson extrapolation, Roache's GCI and the verdicts.

Pure functions of plain arrays (any shape: every entry is its own study).
Levels are numbered from the coarsest: ``f1`` is the coarsest of the three
finest levels, ``f3`` the finest, the step shrinking by ``r`` from one level
to the next. With ``e21 = f2 - f1`` and ``e32 = f3 - f2``::

    R     = e32 / e21                    convergence ratio
    p     = ln(1 / |R|) / ln r           observed order
    f_ext = f3 + e32 / (r^p - 1)         Richardson-extrapolated value
    GCI   = 1.25 |e32 / f3| / (r^p - 1)  Roache's grid convergence index of the finest level

(Roache 1998, *Verification and Validation in Computational Science and
Engineering*; Celik et al. 2008, J. Fluids Eng. 130, 078001, whose
procedure with unequal ratios :func:`observed_order_unequal` implements.)

The verdict of each entry is the first that applies (the order of
:data:`VERDICTS`):

1. ``converged``: ``|e32|`` and ``|e21|`` both below ``1e-12 max(|f3|, 1e-300)``
   (round-off; no order is computed: ``p`` and ``GCI`` are NaN, ``f_ext = f3``);
2. ``oscillatory``: ``R < 0``;
3. ``divergent``: ``|R| >= 1`` (``p <= 0``: ``f_ext`` and ``GCI`` are NaN);
4. ``converged``: ``GCI < tolerance``;
5. ``asymptotic``: ``0.5 <= p <= 6``;
6. ``not_asymptotic``: otherwise.

An entry with a non-finite value at any of the three levels (a level that
did not finish that iteration) is ``missing``, an addition to the list.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

SAFETY_FACTOR = 1.25
ROUND_OFF = 1e-12
ORDER_RANGE = (0.5, 6.0)

#: Verdict names; stored in files as these strings, in arrays as their index.
VERDICTS = ("converged", "oscillatory", "divergent", "asymptotic", "not_asymptotic", "missing")
CONVERGED, OSCILLATORY, DIVERGENT, ASYMPTOTIC, NOT_ASYMPTOTIC, MISSING = range(len(VERDICTS))


@dataclass
class Triple:
    """The study of three levels, entry by entry (arrays of one common shape).

    Attributes
    ----------
    e21, e32 : ndarray
        ``f2 - f1`` and ``f3 - f2``.
    R : ndarray
        ``e32 / e21`` (inf where ``e21 = 0``).
    p : ndarray
        Observed order (NaN at round-off).
    f_ext : ndarray
        Richardson-extrapolated value (``f3`` at round-off; NaN when ``p <= 0``).
    gci : ndarray
        Roache's GCI of the finest level, relative to ``|f3|`` (NaN at round-off or when ``p <= 0``).
    verdict : ndarray of int
        Index into :data:`VERDICTS`.
    round_off : ndarray of bool
        Entries decided by rule 1.
    """

    e21: np.ndarray
    e32: np.ndarray
    R: np.ndarray
    p: np.ndarray
    f_ext: np.ndarray
    gci: np.ndarray
    verdict: np.ndarray
    round_off: np.ndarray

    def verdict_names(self) -> np.ndarray:
        """The verdicts as strings, same shape."""
        return np.asarray(VERDICTS, dtype=object)[self.verdict]


def _check_ratio(r: float) -> float:
    r = float(r)
    if not r > 1.0:
        raise ValueError(f"refinement ratio must exceed 1, got {r}")
    return r


def observed_order(f1, f2, f3, r: float) -> np.ndarray:
    """``p = ln(1/|R|) / ln r`` with ``R = (f3 - f2) / (f2 - f1)`` (no round-off test)."""
    r = _check_ratio(r)
    f1, f2, f3 = (np.asarray(a, dtype=float) for a in (f1, f2, f3))
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.log(np.abs(f2 - f1) / np.abs(f3 - f2)) / np.log(r)


def observed_order_unequal(
    f1, f2, f3, r_coarse: float, r_fine: float, *, tol: float = 1e-14, max_iter: int = 500
) -> float:
    """Observed order for unequal ratios by Celik et al. (2008), eqs. 3a-3c (one entry).

    ``r_coarse = h1 / h2`` and ``r_fine = h2 / h3`` (``f1`` coarsest). Solves
    ``p = |ln|e32' / e21'| + q(p)| / ln r_fine`` with
    ``q(p) = ln((r_fine^p - s) / (r_coarse^p - s))``, ``s = sign(R)``, by fixed-point
    iteration, in Celik's notation where his ``e21' = f3 - f2`` is the finest pair.
    With equal ratios ``q = 0`` and it reduces to :func:`observed_order`.
    """
    rc, rf = _check_ratio(r_coarse), _check_ratio(r_fine)
    e_fine, e_coarse = float(f3) - float(f2), float(f2) - float(f1)
    s = float(np.sign(e_fine / e_coarse))
    base = np.log(abs(e_coarse / e_fine))
    p = abs(base) / np.log(rf)
    for _ in range(max_iter):
        q = np.log((rf**p - s) / (rc**p - s))
        p_new = abs(base + q) / np.log(rf)
        if abs(p_new - p) <= tol * max(1.0, abs(p)):
            return float(p_new)
        p = p_new
    raise ArithmeticError(f"Celik's fixed-point iteration for p did not settle in {max_iter} steps")


def extrapolate(f2, f3, p, r_fine: float):
    """Richardson: ``f3 + (f3 - f2) / (r_fine^p - 1)``."""
    f2, f3, p = (np.asarray(a, dtype=float) for a in (f2, f3, p))
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        return f3 + (f3 - f2) / (r_fine**p - 1.0)


def gci_fine(f2, f3, p, r_fine: float, safety: float = SAFETY_FACTOR):
    """Roache's GCI of the finest level: ``safety |(f3 - f2) / f3| / (r_fine^p - 1)`` (a fraction)."""
    f2, f3, p = (np.asarray(a, dtype=float) for a in (f2, f3, p))
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        return safety * np.abs((f3 - f2) / f3) / (r_fine**p - 1.0)


def triple(f1, f2, f3, r: float, tolerance: float) -> Triple:
    """The study of three levels refined by ``r`` (see the module docstring).

    Parameters
    ----------
    f1, f2, f3 : array_like
        Values at the coarsest, middle and finest level, one common shape.
    r : float
        Refinement ratio of the step, > 1.
    tolerance : float
        GCI below which an entry is ``converged`` (``simulation.step_tolerance``).
    """
    r = _check_ratio(r)
    f1, f2, f3 = np.broadcast_arrays(*(np.asarray(a, dtype=float) for a in (f1, f2, f3)))
    e21, e32 = f2 - f1, f3 - f2
    finite = np.isfinite(f1) & np.isfinite(f2) & np.isfinite(f3)
    floor = ROUND_OFF * np.maximum(np.abs(f3), 1e-300)
    round_off = finite & (np.abs(e32) < floor) & (np.abs(e21) < floor)
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        R = e32 / e21
        p = np.log(1.0 / np.abs(R)) / np.log(r)
        p = np.where(round_off | ~finite, np.nan, p)
        good = finite & ~round_off & (p > 0)
        f_ext = np.where(good, extrapolate(f2, f3, p, r), np.nan)
        gci = np.where(good, gci_fine(f2, f3, p, r), np.nan)
    f_ext = np.where(round_off, f3, f_ext)
    R = np.where(round_off | ~finite, np.nan, R)

    verdict = np.full(f3.shape, NOT_ASYMPTOTIC, dtype=np.int8)
    lo, hi = ORDER_RANGE
    asym = (p >= lo) & (p <= hi)
    conv = gci < tolerance
    # the rules from the last to the first, so that the first that applies wins
    verdict[asym] = ASYMPTOTIC
    verdict[conv] = CONVERGED
    verdict[np.abs(R) >= 1] = DIVERGENT
    verdict[R < 0] = OSCILLATORY
    verdict[round_off] = CONVERGED
    verdict[~finite] = MISSING
    return Triple(e21, e32, R, p, f_ext, gci, verdict, round_off)


@dataclass
class Analysis:
    """The study of ``L >= 3`` levels of one quantity.

    Attributes
    ----------
    values : ndarray, shape (L, ...)
        Level 0 is the coarsest (the config's dt), level L-1 the finest.
    ratio : float
    tolerance : float
    finest : Triple
        The three finest levels (what the verdict, ``f_ext`` and ``GCI`` are of).
    orders : ndarray, shape (L - 2, ...)
        ``p`` of each consecutive triple, coarsest first (the last equals ``finest.p``).
    """

    values: np.ndarray
    ratio: float
    tolerance: float
    finest: Triple
    orders: np.ndarray


def analyse(values, ratio: float, tolerance: float) -> Analysis:
    """Study a quantity computed at ``L >= 3`` levels (axis 0, coarsest first)."""
    v = np.asarray(values, dtype=float)
    if v.ndim < 1 or v.shape[0] < 3:
        raise ValueError(f"a convergence study needs at least 3 levels, got {v.shape[0] if v.ndim else 0}")
    orders = np.stack([triple(v[k], v[k + 1], v[k + 2], ratio, tolerance).p for k in range(v.shape[0] - 2)])
    return Analysis(v, float(ratio), float(tolerance), triple(v[-3], v[-2], v[-1], ratio, tolerance), orders)
