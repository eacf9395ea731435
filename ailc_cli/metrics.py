"""Per-iteration metrics of spec section 10, from one iteration's record.

Pure functions of plain arrays. :func:`common_metrics` computes the metrics
every controller kind has; a kind computes its own (the paper's controller:
:func:`ailc_cli.controllers.ailc_ffnn.kind.metrics`). :data:`METRICS` names
every metric a registered kind can produce with its description (stored as
the HDF5 ``description`` attribute) and whether it is per joint.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable
from dataclasses import dataclass

import numpy as np

from .registry import CONTROLLERS

#: One iteration's value of a metric: per joint (an array), or one number (a numpy scalar).
MetricValue = np.ndarray | np.float64


@dataclass(frozen=True)
class MetricInfo:
    """A metric's name, meaning and shape (per joint or one per iteration)."""

    name: str
    description: str
    per_joint: bool = True


#: Metrics every controller kind has (B5 of the baselines spec: from the true positions and the torque).
COMMON_METRICS: tuple[MetricInfo, ...] = (
    MetricInfo("sup_abs_e", "sup_t |e_ij(t)| over [0, T], rad (set by the initial error)"),
    MetricInfo("rms_e", "sqrt((1/T) int_0^T e_ij^2 dt), rad"),
    MetricInfo("sup_abs_e_settled", "sup |e_ij(t)| over t >= t_settle, rad (what learning improves)"),
    MetricInfo("sup_abs_u", "sup |u_ij| of the interval-averaged torque, N m"),
    MetricInfo("l2_u", "sqrt(int_0^T u_ij^2 dt) of the interval-averaged torque, N m s^0.5"),
)

#: Display order of the paper's metrics (spec 10); other kinds' come after, in their own order.
_ORDER = (
    "sup_abs_e",
    "rms_e",
    "sup_abs_e_settled",
    "sup_abs_ephi",
    "int_ephi_sq",
    "ea_in_layer",
    "sup_abs_u",
    "l2_u",
    "sup_abs_fnn",
    "sup_abs_robust",
    "sup_abs_stab",
    "norm_W",
    "norm_theta",
    "theta_1",
    "theta_m",
    "max_m",
)


class _MetricTable(dict):
    """Every known metric by name: the common ones and every registered controller kind's (read live)."""

    #: :attr:`CONTROLLERS.version <ailc_cli.registry.Registry.version>` the table was built at (a sweep asks
    #: it about 20 times a point)
    _built_at: int = -1

    def _refresh(self) -> None:
        if CONTROLLERS.version == self._built_at:
            return
        kinds = CONTROLLERS.values()  # may load declared kinds, a change of the registry itself
        self._built_at = CONTROLLERS.version
        infos = list(COMMON_METRICS) + [m for k in kinds for m in k.metric_info]
        rank = {name: i for i, name in enumerate(_ORDER)}
        infos.sort(key=lambda m: rank.get(m.name, len(rank)))
        dict.clear(self)
        for m in infos:
            dict.setdefault(self, m.name, m)

    def __getitem__(self, key):
        if not dict.__contains__(self, key):
            self._refresh()
        return dict.__getitem__(self, key)

    def __iter__(self):
        self._refresh()
        return dict.__iter__(self)

    def __contains__(self, key) -> bool:
        self._refresh()
        return dict.__contains__(self, key)

    def __len__(self) -> int:
        self._refresh()
        return dict.__len__(self)

    def keys(self):
        self._refresh()
        return dict.keys(self)

    def values(self):
        self._refresh()
        return dict.values(self)

    def items(self):
        self._refresh()
        return dict.items(self)

    def get(self, key, default=None):
        self._refresh()
        return dict.get(self, key, default)


#: Units of every metric a shipped kind produces (``ailc export`` states them; spec 10). A metric of a
#: plug-in kind without an entry is exported with an empty unit and its description.
METRIC_UNITS: dict[str, str] = {
    "sup_abs_e": "rad",
    "rms_e": "rad",
    "sup_abs_e_settled": "rad",
    "sup_abs_u": "N m",
    "l2_u": "N m s^0.5",
    "sup_abs_ephi": "rad",
    "int_ephi_sq": "rad^2 s",
    "ea_in_layer": "1",
    "sup_abs_fnn": "N m",
    "sup_abs_robust": "N m",
    "sup_abs_stab": "N m",
    "norm_W": "N m",
    "norm_theta": "N m",
    "theta_1": "N m",
    "theta_m": "N m",
    "max_m": "1",
    "sup_abs_uff": "N m",
    "l2_uff": "N m s^0.5",
    "wall_time": "s",
}

#: Default threshold of a controller kind's headline metric (``ControllerKind.headline``) summed over joints, in
#: its units: what the sweep's ``first_iter_<headline>_below`` counts iterations to when the sweep file gives no
#: ``threshold``. Per metric, so that a summary column has one threshold whichever kinds share it. The paper's
#: ``int_ephi_sq`` keeps its 1e-5 rad^2 s; the settled error (every other shipped kind's) takes B5's 1e-3 rad.
HEADLINE_THRESHOLDS: dict[str, float] = {"int_ephi_sq": 1.0e-5, "sup_abs_e_settled": 1.0e-3}
#: The default threshold of a headline metric without an entry in :data:`HEADLINE_THRESHOLDS` (a plug-in's own).
DEFAULT_HEADLINE_THRESHOLD = 1.0e-3


def headline_threshold(metric: str) -> float:
    """The default threshold of headline metric ``metric``, summed over joints (:data:`HEADLINE_THRESHOLDS`)."""
    return HEADLINE_THRESHOLDS.get(metric, DEFAULT_HEADLINE_THRESHOLD)


#: name -> :class:`MetricInfo` of every metric a registered kind can produce.
METRICS: dict[str, MetricInfo] = _MetricTable()


#: One column of the run table that ``ailc run`` prints per iteration: header, metric, reduction over joints.
RunColumn = tuple[str, str, Callable[[np.ndarray], float]]

#: The paper controller's columns (spec 10): the settled error, its boundary-layer error and the torque.
PAPER_RUN_COLUMNS: tuple[RunColumn, ...] = (
    ("sup|e| t>=t_settle", "sup_abs_e_settled", np.max),
    ("sup|ephi|", "sup_abs_ephi", np.max),
    ("int ephi^2", "int_ephi_sq", np.sum),
    ("sup|u|", "sup_abs_u", np.max),
)

#: Columns for a kind without the boundary-layer error: the common metrics of B5 only.
COMMON_RUN_COLUMNS: tuple[RunColumn, ...] = (
    ("sup|e| t>=t_settle", "sup_abs_e_settled", np.max),
    ("rms e", "rms_e", np.max),
    ("sup|u|", "sup_abs_u", np.max),
    ("l2 u", "l2_u", np.max),
)


def run_columns(metric_names: Iterable[str]) -> tuple[RunColumn, ...]:
    """The run table's columns for a kind with these metrics: the paper's if it has ``sup_abs_ephi``, else B5's."""
    return PAPER_RUN_COLUMNS if "sup_abs_ephi" in set(metric_names) else COMMON_RUN_COLUMNS


def euclidean_norm(a: np.ndarray) -> np.float64:
    """``||a||_2`` of all entries, correctly rounded and the same on every processor.

    ``np.linalg.norm`` goes through the BLAS dot product, whose kernel (and
    so its last bit) depends on the processor: a results file written on one
    machine then differed from the same run on another (``norm_theta`` of
    ``tests/fixtures/schema1-interrupted.h5``, by one unit in the last place).
    The squares are exact up to their own rounding, :func:`math.fsum` adds
    them exactly rounded, so the value depends only on ``a``.
    """
    squares = np.square(np.asarray(a, dtype=float)).ravel()
    return np.float64(math.sqrt(math.fsum(squares.tolist())))


def order_metrics(metrics: dict[str, MetricValue]) -> dict[str, MetricValue]:
    """The same dict in display order (spec 10 first)."""
    rank = {name: i for i, name in enumerate(_ORDER)}
    return {k: metrics[k] for k in sorted(metrics, key=lambda k: rank.get(k, len(rank)))}


def common_metrics(
    time: np.ndarray, signals: dict[str, np.ndarray], *, t_settle: float, record_dt: float
) -> dict[str, np.ndarray]:
    """The metrics of :data:`COMMON_METRICS` for one iteration.

    Parameters
    ----------
    time : ndarray, shape (N,)
    signals : dict of ndarray, each shape (N, n)
        At least ``e`` (true tracking error) and ``u`` (interval average:
        sample ``k`` averages ``[t_(k-1), t_k]``).
    """
    e, u = signals["e"], signals["u"]
    T = time[-1] - time[0]
    settled = time >= t_settle - 1e-12
    return {
        "sup_abs_e": np.max(np.abs(e), axis=0),
        "rms_e": np.sqrt(np.trapezoid(e**2, time, axis=0) / T),
        "sup_abs_e_settled": np.max(np.abs(e[settled]), axis=0),
        "sup_abs_u": np.max(np.abs(u[1:]), axis=0),
        "l2_u": np.sqrt(np.sum(u[1:] ** 2, axis=0) * record_dt),
    }


def stack_metrics(per_iteration: list[dict[str, MetricValue]]) -> dict[str, np.ndarray]:
    """Stack per-iteration metric dicts into arrays (J, n) or (J,); empty (0,) arrays for J = 0."""
    if not per_iteration:
        return {}
    names = [k for k in per_iteration[0] if all(k in m for m in per_iteration)]
    return {k: np.stack([np.asarray(m[k]) for m in per_iteration]) for k in names}


def relative_change(a: np.ndarray, b: np.ndarray, floor: float = 1e-12) -> float:
    """``max |a - b| / max(|a|, |b|, floor)`` over all entries (``--check-step``)."""
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    scale = np.maximum(np.maximum(np.abs(a), np.abs(b)), floor)
    return float(np.max(np.abs(a - b) / scale))
