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

import hashlib
import warnings
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..config.schema import MinJerk, Multisine, Sinusoid, Table
from ..errors import ConfigError, ConfigIssue, shortened
from ..schedule import per_joint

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


def _is_header(line: str) -> bool:
    """Whether a CSV table's first line is a header: letters in it, and not a row of numbers (``nan``, ``inf``)."""
    if not any(c.isalpha() for c in line.replace("e", "").replace("E", "")):
        return False
    try:
        [float(field) for field in line.split(",")]
    except ValueError:
        return True
    return False  # e.g. "-0.01,nan,0.3": data, which the finite check below refuses with its place


def _numeric(data: np.ndarray, p: Path, fix: str) -> np.ndarray:
    """``data`` loaded from an NPY file as a float array; strings, records and complex numbers are refused."""
    if data.dtype.names is not None:
        raise _refused(
            "reference.path",
            f"the table '{p}' is a structured array (fields {', '.join(data.dtype.names)}), not a plain array.",
            "save the columns as one 2-D float array, e.g. np.save(path, np.column_stack([t, q1, q2])).",
        )
    if data.dtype.kind == "c":
        raise _refused(
            "reference.path",
            f"the table '{p}' holds complex numbers ({data.dtype}); positions are real.",
            "save the real part as a float array, e.g. np.save(path, data.real), if that is what was meant.",
        )
    if data.dtype.kind not in "biuf":
        what = "text" if data.dtype.kind in "US" else f"{data.dtype} values"
        raise _refused("reference.path", f"the table '{p}' holds {what} ({data.dtype}), not numbers.", fix)
    return np.asarray(data, dtype=float)


def read_table(path: str | Path, n: int | None = None) -> np.ndarray:
    """The samples of a table reference as an (N, 1 + n) float array: columns ``t, q_1..q_n`` (B4).

    Parameters
    ----------
    path : str or Path
        A CSV file (comma separated; a first line with letters that is not a
        row of numbers such as ``nan``, ``inf`` is a header) or an NPY file
        of a real numeric array.
    n : int, optional
        The arm's joint count, to check the number of columns.

    Returns
    -------
    numpy.ndarray
        The samples, finite, with strictly increasing times.

    Raises
    ------
    ConfigError
        Naming ``reference.path``, for anything else (a folder, a missing or
        unreadable file, strings, records, complex numbers, a wrong shape,
        a value that is not finite, times that do not increase).
    """
    p = Path(path)
    fix = "give a CSV or NPY file with columns t, q_1..q_n, one row per sample, t increasing."
    try:
        kind = "folder" if p.is_dir() else "file" if p.is_file() else None
    except OSError as exc:  # is_dir raises on a path too long to look up (ENAMETOOLONG)
        raise _refused("reference.path", f"cannot look up '{shortened(p)}' ({exc.strerror or exc}).", fix) from None
    if kind == "folder":
        raise _refused("reference.path", f"the table '{p}' is a folder, not a file.", fix)
    if kind is None:
        raise _refused("reference.path", f"the table '{p}' does not exist.", fix)
    try:
        if p.suffix.lower() == ".npy":
            data = _numeric(np.load(p, allow_pickle=False), p, fix)
        else:
            text = p.read_text().splitlines()
            skip = 1 if text and _is_header(text[0]) else 0
            with warnings.catch_warnings():  # an empty file: the shape check below says so
                warnings.simplefilter("ignore", UserWarning)
                data = np.loadtxt(p, delimiter=",", skiprows=skip, ndmin=2)
    except (ValueError, TypeError, OSError, UnicodeDecodeError) as exc:
        raise _refused("reference.path", f"cannot read the table '{p}': {exc}.", fix) from None
    if data.ndim != 2 or data.shape[0] < 4 or data.shape[1] < 2:
        raise _refused(
            "reference.path",
            f"the table '{p}' has shape {data.shape}; it needs at least 4 rows and the columns t, q_1..q_n.",
            fix,
        )
    if n is not None and data.shape[1] != n + 1:
        raise _refused(
            "reference.path",
            f"the table '{p}' has {data.shape[1] - 1} position columns; the arm has {n} joints.",
            f"give the columns t, q_1..q_{n}.",
        )
    bad = np.argwhere(~np.isfinite(data))
    if bad.size:
        row, col = (int(k) for k in bad[0])
        raise _refused(
            "reference.path",
            f"the table '{p}' holds a value that is not a finite number: {data[row, col]:g} in sample row "
            f"{row + 1}, column {col + 1}.",
            fix,
        )
    if not np.all(np.diff(data[:, 0]) > 0):
        raise _refused("reference.path", f"the times of the table '{p}' do not increase strictly.", fix)
    return data


def table_digest(path: str | Path) -> str:
    """SHA-256 of a table's samples (what a config hash covers instead of the file's name)."""
    try:
        data = read_table(path)
    except ConfigError:
        return "unreadable"  # the config's checks refuse it with the reason
    return hashlib.sha256(np.ascontiguousarray(data).tobytes()).hexdigest()


def _table(ref: Table, n: int, T: float | None) -> ReferenceArrays:
    from scipy.interpolate import CubicSpline

    data = read_table(ref.path, n)
    t = data[:, 0]
    if T is not None and (t[0] > 0.0 or t[-1] < T):
        raise _refused(
            "reference.path",
            f"the table '{ref.path}' covers [{t[0]:g}, {t[-1]:g}] s, not the trial [0, {T:g}] s.",
            "extend the samples to cover [0, T], or shorten simulation.T.",
        )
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
