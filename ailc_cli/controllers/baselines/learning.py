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
