"""The convergence criterion ``rho`` of PD-type ILC (baselines spec B2), for ``ailc validate``.

For the linearised, decoupled arm, per joint ``i``::

    a_i    = (M(q)^-1)_ii at q = qd(0)
    P_i(s) = a_i / s^2
    C_i(s) = Kp_i + Kd_i s / (tau_d s + 1)
    L_i(s) = Lp_i + Ld_i s / (tau_d s + 1)
    G_i    = P_i / (1 + P_i C_i) = a_i / (s^2 + a_i C_i(s))
    rho_i  = max over w of |Q(jw)| |1 - L_i(jw) G_i(jw)|

with ``|Q|`` the Butterworth magnitude squared (filtfilt). ``rho_i < 1`` is
sufficient for monotone l2 convergence of the linear model (Bristow,
Tharayil and Alleyne 2006). With measured velocity the derivative term is
``Kd s`` (``tau_d = 0``). The maximum is sought on a dense log-spaced grid
from 1e-4 Hz to the Nyquist frequency of the profile grid, then refined by
a bounded scalar search between the grid's neighbours of the best point.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .learning import q_magnitude

#: Points of the log-spaced frequency grid, and its lowest frequency (Hz).
N_GRID = 4000
F_MIN = 1.0e-4


def frequency_grid(profile_dt: float) -> np.ndarray:
    """The log-spaced frequencies (Hz) on which ``rho`` is sought: ``F_MIN`` to the profile grid's Nyquist."""
    return np.geomspace(F_MIN, 0.5 / profile_dt, N_GRID)


@dataclass(frozen=True)
class Criterion:
    """``rho_i`` per joint, the frequency of each maximum (Hz) and the ``a_i`` used."""

    rho: np.ndarray
    freq_hz: np.ndarray
    a: np.ndarray


def ratio(
    freq_hz: np.ndarray,
    a: float,
    Kp: float,
    Kd: float,
    Lp: float,
    Ld: float,
    tau_d: float,
    ba: tuple[np.ndarray, np.ndarray] | None,
    profile_dt: float,
) -> np.ndarray:
    """``|Q(jw)| |1 - L(jw) G(jw)|`` of one joint at ``freq_hz`` (array)."""
    s = 2j * np.pi * np.asarray(freq_hz, dtype=float)
    deriv = s / (tau_d * s + 1.0)
    C = Kp + Kd * deriv
    L = Lp + Ld * deriv
    G = a / (s * s + a * C)
    return q_magnitude(freq_hz, ba, profile_dt) * np.abs(1.0 - L * G)


def convergence_criterion(
    a: np.ndarray,
    Kp: np.ndarray,
    Kd: np.ndarray,
    Lp: np.ndarray,
    Ld: np.ndarray,
    tau_d: float,
    ba: tuple[np.ndarray, np.ndarray] | None,
    profile_dt: float,
) -> Criterion:
    """``rho_i`` and the frequency of its maximum for every joint (per-joint arrays of length n)."""
    grid = frequency_grid(profile_dt)
    rho: list[float] = []
    at: list[float] = []
    for i in range(len(a)):
        args = (a[i], Kp[i], Kd[i], Lp[i], Ld[i], tau_d, ba, profile_dt)
        r = ratio(grid, *args)
        k = int(np.argmax(r))
        best_f, best = grid[k], r[k]
        lo, hi = grid[max(k - 1, 0)], grid[min(k + 1, N_GRID - 1)]
        if hi > lo:
            from scipy.optimize import minimize_scalar  # imported when used: slow to import

            res = minimize_scalar(
                lambda f, args=args: -ratio(np.array([f]), *args)[0],
                bounds=(lo, hi),
                method="bounded",
                options={"xatol": 1e-9 * hi},
            )
            if -res.fun > best:
                best_f, best = float(res.x), float(-res.fun)
        rho.append(best)
        at.append(best_f)
    return Criterion(np.array(rho), np.array(at), np.asarray(a, dtype=float))
