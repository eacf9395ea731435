"""Reference kinds (spec 8, B4) as one generic form the engine evaluates.

Every kind becomes :class:`ReferenceArrays`: per joint ``i``

``qd_i(t) = offset_i + sum_k A_ki sin(w_ki t + phi_ki) + pp_i(t)``

with ``pp`` a piecewise polynomial of degree at most 5 (scipy's ``PPoly``
layout: coefficients highest power first, in powers of ``t - breaks[m]``;
beyond the last break its last piece continues). ``qd'`` and ``qd''`` are
exact derivatives of the same form, so a reference kind is one Python
function here and nothing in the compiled loop changes when one is added.

- ``sinusoid`` (spec 8): one term, no polynomial;
- ``multisine``: K terms;
- ``min_jerk``: a quintic from ``start`` to ``goal`` over ``duration``, then a
  constant piece that holds the goal;
- ``table``: ``scipy.interpolate.CubicSpline`` of the file's samples.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..config.schema import MinJerk, Multisine, Sinusoid, Table
from ..config.tables import table_samples
from ..errors import ConfigError, ConfigIssue
from ..numerics import per_joint

#: Coefficients per polynomial piece (degree 5: min_jerk's quintic).
PP_ORDER = 6


def _refused(field: str, message: str, fix: str) -> ConfigError:
    """A reference that cannot be built (a table that is missing, malformed or too short): exit code 2."""
    return ConfigError(ConfigIssue(field, message, fix))


@dataclass(frozen=True)
class ReferenceArrays:
    """The generic reference of one run (module docstring).

    Attributes
    ----------
    sines : ndarray, shape (K, 3, n), K >= 1
        Rows amplitude (rad), angular frequency (rad/s), phase (rad) of each term
        (a kind without sinusoids has one of amplitude 0: the loop evaluates the
        first term unconditionally).
    offset : ndarray, shape (n,)
    breaks : ndarray, shape (m + 1,)
        Piece boundaries (s); one entry and ``m = 0`` when there is no polynomial.
    coefs : ndarray, shape (PP_ORDER, m, n)
        Piece ``p`` of joint ``i`` is ``sum_c coefs[c, p, i] (t - breaks[p])^(5 - c)``.
    """

    sines: np.ndarray
    offset: np.ndarray
    breaks: np.ndarray
    coefs: np.ndarray


def _no_pp(n: int) -> tuple[np.ndarray, np.ndarray]:
    return np.zeros(1), np.zeros((PP_ORDER, 0, n))


def reference_arrays(ref, n: int, T: float | None) -> ReferenceArrays:
    """The generic form of ``ref`` (a validated reference block) for ``n`` joints and horizon ``T``.

    A table must cover ``[0, T]`` (not checked when ``T`` is None).
    """
    if isinstance(ref, Sinusoid):
        sines = np.array([[per_joint(ref.amplitude, n), per_joint(ref.frequency, n), per_joint(ref.phase, n)]])
        return ReferenceArrays(sines, per_joint(ref.offset, n), *_no_pp(n))
    if isinstance(ref, Multisine):
        K = len(ref.amplitude)
        phases = ref.phase if ref.phase is not None else [0.0] * K
        sines = np.array(
            [
                [per_joint(ref.amplitude[k], n), per_joint(ref.frequency[k], n), per_joint(phases[k], n)]
                for k in range(K)
            ]
        )
        return ReferenceArrays(sines, per_joint(ref.offset, n), *_no_pp(n))
    if isinstance(ref, MinJerk):
        return _min_jerk(ref, n)
    if isinstance(ref, Table):
        return _table(ref, n, T)
    raise TypeError(f"no generic form for reference {type(ref).__name__}")  # pragma: no cover - schema-guarded


def _min_jerk(ref: MinJerk, n: int) -> ReferenceArrays:
    """``start + (goal - start)(10 s^3 - 15 s^4 + 6 s^5)``, ``s = t / D``, then the goal held (B4)."""
    q0, q1, D = per_joint(ref.start, n), per_joint(ref.goal, n), float(ref.duration)
    d = q1 - q0
    coefs = np.zeros((PP_ORDER, 2, n))
    coefs[0, 0] = 6.0 * d / D**5  # t^5
    coefs[1, 0] = -15.0 * d / D**4  # t^4
    coefs[2, 0] = 10.0 * d / D**3  # t^3
    coefs[5, 0] = q0  # t^0
    coefs[5, 1] = q1  # the hold
    return ReferenceArrays(np.zeros((1, 3, n)), np.zeros(n), np.array([0.0, D, np.inf]), coefs)


def _table(ref: Table, n: int, T: float | None) -> ReferenceArrays:
    from scipy.interpolate import CubicSpline

    data = table_samples(ref.path, n, T)
    t = data[:, 0]
    spline = CubicSpline(t, data[:, 1:], axis=0, bc_type=ref.bc_type)
    coefs = np.zeros((PP_ORDER, t.size - 1, n))
    coefs[PP_ORDER - 4 :] = spline.c  # cubic: the three highest powers stay 0
    return ReferenceArrays(np.zeros((1, 3, n)), np.zeros(n), np.ascontiguousarray(t), coefs)


def evaluate(arrays: ReferenceArrays, t: np.ndarray | float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``qd, qd', qd''`` of the generic form at ``t`` in numpy (the compiled loop's twin), shapes (N, n) or (n,)."""
    t_arr = np.asarray(t, dtype=float)
    tt = t_arr.reshape(-1)
    n = arrays.offset.shape[0]
    q = np.tile(arrays.offset, (tt.size, 1))
    v = np.zeros((tt.size, n))
    a = np.zeros((tt.size, n))
    for amp, w, ph in arrays.sines:
        arg = np.multiply.outer(tt, w) + ph
        s, c = np.sin(arg), np.cos(arg)
        q += amp * s
        v += amp * w * c
        a -= amp * w * w * s
    m = arrays.coefs.shape[1]
    if m:
        idx = np.clip(np.searchsorted(arrays.breaks, tt, side="right") - 1, 0, m - 1)
        x = (tt - arrays.breaks[idx])[:, None]
        c = arrays.coefs[:, idx, :]  # (6, N, n)
        p0 = np.zeros_like(q)
        p1 = np.zeros_like(q)
        p2 = np.zeros_like(q)
        for k in range(PP_ORDER):
            power = PP_ORDER - 1 - k
            p0 += c[k] * x**power
            if power >= 1:
                p1 += power * c[k] * x ** (power - 1)
            if power >= 2:
                p2 += power * (power - 1) * c[k] * x ** (power - 2)
        q += p0
        v += p1
        a += p2
    shape = t_arr.shape + (n,)
    return q.reshape(shape), v.reshape(shape), a.reshape(shape)
