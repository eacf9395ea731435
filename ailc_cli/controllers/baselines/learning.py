"""The between-trial update of PD-type ILC (baselines spec B2), on the profile grid.

``uff_(j+1) = Q[uff_j + Lp e_m,j(shifted) + Ld ed_j(shifted)]``: ``shifted``
advances a signal by ``lead`` samples and holds its last value; ``Q`` is
zero-phase, ``scipy.signal.filtfilt`` of ``butter(q_order, q_cutoff,
fs=1/profile_dt)`` with filtfilt's default padding, or the identity.
Plain numpy and scipy, run once per trial.
"""

from __future__ import annotations

import numpy as np

# scipy.signal is imported where it is used: it takes 1-3 s to import, which every `ailc` command paid

#: Q's (b, a) form is refused when a root of ``a`` lies within this of the unit circle (unstable or nearly).
Q_POLE_MARGIN = 1.0e-6
#: ... or when its gain ``|H|`` departs from the second-order-sections form's by more than this (``|H| <= 1``):
#: 1e-4 of the filtered signal is far below anything a run reports, and the broken forms are off by 1e-3 or more
Q_GAIN_TOLERANCE = 1.0e-4


def shift(x: np.ndarray, lead: int) -> np.ndarray:
    """``x`` (N, n) advanced by ``lead`` samples along axis 0, its last row held at the end."""
    x = np.asarray(x, dtype=float)
    if lead == 0:
        return x.copy()
    lead = min(lead, x.shape[0] - 1)
    return np.concatenate([x[lead:], np.repeat(x[-1:], lead, axis=0)], axis=0)


def q_coefficients(q_order: int, q_cutoff: float | None, profile_dt: float) -> tuple[np.ndarray, np.ndarray] | None:
    """``(b, a)`` of the Butterworth low-pass of Q, or ``None`` for Q = identity (``q_cutoff`` None)."""
    if q_cutoff is None:
        return None
    from scipy import signal

    return signal.butter(q_order, q_cutoff, fs=1.0 / profile_dt)


def q_defects(q_order: int, q_cutoff: float, profile_dt: float, freq_hz: np.ndarray) -> tuple[float, float]:
    """How far B2's ``(b, a)`` form of Q is from the filter it stands for.

    B2 runs Q as ``filtfilt(b, a, x)`` with ``b, a = butter(q_order,
    q_cutoff, fs=1/profile_dt)``. For a high order or a cutoff far below
    the profile grid's Nyquist frequency, the polynomial coefficients lose
    the poles to rounding: the filter is unstable or its gain is wrong.
    The reference is the same Butterworth as second-order sections
    (``butter(..., output='sos')``, ``sosfreqz``), which stays accurate.

    Parameters
    ----------
    q_order, q_cutoff, profile_dt
        The Q filter (B2): order, cutoff (Hz) and the profile grid's step (s).
    freq_hz : numpy.ndarray
        Frequencies (Hz) at which the gains are compared (the grid of ``rho``).

    Returns
    -------
    pole : float
        The largest modulus of the roots of ``a`` (``>= 1``: unstable).
    gain_error : float
        ``max | |H_ba| - |H_sos| |`` over ``freq_hz``; the passband gain is 1,
        so this is relative to it.
    """
    from scipy import signal

    fs = 1.0 / profile_dt
    b, a = signal.butter(q_order, q_cutoff, fs=fs)
    sos = signal.butter(q_order, q_cutoff, fs=fs, output="sos")
    _, h_ba = signal.freqz(b, a, worN=freq_hz, fs=fs)
    _, h_sos = signal.sosfreqz(sos, worN=freq_hz, fs=fs)
    pole = float(np.max(np.abs(np.roots(a))))
    gain_error = float(np.max(np.abs(np.abs(h_ba) - np.abs(h_sos))))
    return pole, gain_error if np.isfinite(gain_error) else float("inf")


def q_sound(q_order: int, q_cutoff: float, profile_dt: float, freq_hz: np.ndarray) -> bool:
    """Whether B2's ``(b, a)`` form of Q is stable and accurate (:func:`q_defects` within the tolerances)."""
    pole, gain_error = q_defects(q_order, q_cutoff, profile_dt, freq_hz)
    return pole < 1.0 - Q_POLE_MARGIN and gain_error <= Q_GAIN_TOLERANCE


def q_filter(x: np.ndarray, ba: tuple[np.ndarray, np.ndarray] | None) -> np.ndarray:
    """Q applied to ``x`` (N, n) along time: zero-phase filtfilt with its default padding, or a copy."""
    if ba is None:
        return np.array(x, dtype=float)
    from scipy import signal

    return signal.filtfilt(ba[0], ba[1], x, axis=0)


def update(
    uff: np.ndarray,
    em: np.ndarray,
    ed: np.ndarray,
    Lp: np.ndarray,
    Ld: np.ndarray,
    lead: int,
    ba: tuple[np.ndarray, np.ndarray] | None,
) -> np.ndarray:
    """The next trial's feedforward (B2) from this trial's ``uff``, ``e_m``, ``ed``, each (N_p, n)."""
    raw = np.asarray(uff, dtype=float) + Lp * shift(em, lead) + Ld * shift(ed, lead)
    return np.ascontiguousarray(q_filter(raw, ba))


def q_magnitude(freq_hz: np.ndarray, ba: tuple[np.ndarray, np.ndarray] | None, profile_dt: float) -> np.ndarray:
    """``|Q|`` at ``freq_hz``: the Butterworth's magnitude squared (filtfilt runs it twice), 1 for the identity."""
    freq_hz = np.asarray(freq_hz, dtype=float)
    if ba is None:
        return np.ones_like(freq_hz)
    from scipy import signal

    _, h = signal.freqz(ba[0], ba[1], worN=freq_hz, fs=1.0 / profile_dt)
    return np.asarray(np.abs(h) ** 2)
