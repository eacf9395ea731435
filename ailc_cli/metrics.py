"""Per-iteration metrics of spec section 10, from one iteration's record.

Pure functions of plain arrays. :data:`METRICS` names every metric with its
description (stored as the HDF5 ``description`` attribute) and whether it
is per joint; :func:`iteration_metrics` computes them all.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class MetricInfo:
    """A metric's name, meaning and shape (per joint or one per iteration)."""

    name: str
    description: str
    per_joint: bool = True


METRICS: dict[str, MetricInfo] = {
    m.name: m
    for m in [
        MetricInfo("sup_abs_e", "sup_t |e_ij(t)| over [0, T], rad (set by the initial error)"),
        MetricInfo("rms_e", "sqrt((1/T) int_0^T e_ij^2 dt), rad"),
        MetricInfo("sup_abs_e_settled", "sup |e_ij(t)| over t >= t_settle, rad (what learning improves)"),
        MetricInfo("sup_abs_ephi", "sup_t |ephi_ij(t)|, the dead-zone error"),
        MetricInfo("int_ephi_sq", "int_0^T ephi_ij^2 dt (integrated by RK4 with the loop)"),
        MetricInfo("ea_in_layer", "fraction of samples with |ea_ij| <= phi_ij + in_layer_tol"),
        MetricInfo("sup_abs_u", "sup |u_ij| of the interval-averaged torque, N m"),
        MetricInfo("l2_u", "sqrt(int_0^T u_ij^2 dt) of the interval-averaged torque, N m s^0.5"),
        MetricInfo("sup_abs_fnn", "sup_t |(W^T xi)_i|, the filtered-FNN term"),
        MetricInfo("sup_abs_robust", "sup_t |sgn(ephi_i) theta^T Y|, the robust learning term"),
        MetricInfo("sup_abs_stab", "sup_t |ephi_i Y^T Y|, the stabilization term"),
        MetricInfo("norm_W", "Frobenius norm ||W_j(T)||", per_joint=False),
        MetricInfo("norm_theta", "Euclidean norm ||theta_j(T)||", per_joint=False),
        MetricInfo("theta_1", "theta_j(T) entry multiplying 1 in Y = [1, m] (per joint if robust.per_joint)", per_joint=False),
        MetricInfo("theta_m", "theta_j(T) entry multiplying m in Y = [1, m] (per joint if robust.per_joint)", per_joint=False),
        MetricInfo("max_m", "max_t m_j(t), the normalization signal", per_joint=False),
    ]
}


def iteration_metrics(
    time: np.ndarray,
    signals: dict[str, np.ndarray],
    m: np.ndarray,
    W_T: np.ndarray,
    theta_T: np.ndarray,
    int_ephi_sq: np.ndarray,
    *,
    t_settle: float,
    in_layer_tol: float,
    record_dt: float,
) -> dict[str, np.ndarray]:
    """Every metric of :data:`METRICS` for one iteration.

    Parameters
    ----------
    time : ndarray, shape (N,)
    signals : dict of ndarray, each shape (N, n)
        At least ``e, ephi, ea, phi, u, fnn, robust, stab``; ``u`` is the
        interval average (sample ``k`` averages ``[t_(k-1), t_k]``).
    m : ndarray, shape (N, n_m)
    W_T : ndarray, shape (M, n)
    theta_T : ndarray, shape (2, n_theta)
    int_ephi_sq : ndarray, shape (n,)
        From the loop's quadrature state.

    Returns
    -------
    dict of ndarray
        Shape (n,) for per-joint metrics; scalars or (n_theta,) otherwise.
    """
    e, ephi, ea, phi, u = (signals[k] for k in ("e", "ephi", "ea", "phi", "u"))
    T = time[-1] - time[0]
    settled = time >= t_settle - 1e-12
    theta_T = np.asarray(theta_T)
    squeeze = (lambda a: a[0]) if theta_T.shape[1] == 1 else (lambda a: a)
    return {
        "sup_abs_e": np.max(np.abs(e), axis=0),
        "rms_e": np.sqrt(np.trapezoid(e**2, time, axis=0) / T),
        "sup_abs_e_settled": np.max(np.abs(e[settled]), axis=0),
        "sup_abs_ephi": np.max(np.abs(ephi), axis=0),
        "int_ephi_sq": np.asarray(int_ephi_sq, dtype=float),
        "ea_in_layer": np.mean(np.abs(ea) <= phi + in_layer_tol, axis=0),
        "sup_abs_u": np.max(np.abs(u[1:]), axis=0),
        "l2_u": np.sqrt(np.sum(u[1:] ** 2, axis=0) * record_dt),
        "sup_abs_fnn": np.max(np.abs(signals["fnn"]), axis=0),
        "sup_abs_robust": np.max(np.abs(signals["robust"]), axis=0),
        "sup_abs_stab": np.max(np.abs(signals["stab"]), axis=0),
        "norm_W": np.float64(np.linalg.norm(W_T)),
        "norm_theta": np.float64(np.linalg.norm(theta_T)),
        "theta_1": squeeze(theta_T[0]).copy(),
        "theta_m": squeeze(theta_T[1]).copy(),
        "max_m": np.float64(np.max(m)),
    }


def stack_metrics(per_iteration: list[dict[str, np.ndarray]]) -> dict[str, np.ndarray]:
    """Stack per-iteration metric dicts into arrays (J, n) or (J,); empty (0,) arrays for J = 0."""
    if not per_iteration:
        return {k: np.empty((0,)) for k in METRICS}
    return {k: np.stack([np.asarray(m[k]) for m in per_iteration]) for k in METRICS}


def relative_change(a: np.ndarray, b: np.ndarray, floor: float = 1e-12) -> float:
    """``max |a - b| / max(|a|, |b|, floor)`` over all entries (``--check-step``)."""
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    scale = np.maximum(np.maximum(np.abs(a), np.abs(b)), floor)
    return float(np.max(np.abs(a - b) / scale))
