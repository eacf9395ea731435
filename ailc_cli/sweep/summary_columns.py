"""The sweep summary's columns: their names, and the numbers a point's metrics give them.

``first_iter_int_ephi_sq_below`` is the first iteration (1-based) at which
``int_ephi_sq`` summed over the joints is below the threshold, ``-1`` if it
never is. ``iterations_to`` (spec B5, comparable across controller kinds)
is the first iteration whose ``sup_abs_e_settled`` is below its threshold
on every joint (the sweep file's ``iterations_to``, recorded in the
manifest; default 1e-3 rad, :data:`DEFAULT_ITERATIONS_TO`), ``-1`` if none
is. A metric's columns hold its final-iteration value (:func:`final_values`).

The paper controller's headline metric is named here, and nowhere else in
the sweep: :data:`HEADLINE_METRIC`, its column :data:`FIRST_BELOW`, the
default of the sweep file's ``threshold`` (:data:`DEFAULT_THRESHOLD`) and
how listings call it (:data:`HEADLINE_LABEL`). The rest of the sweep (and
the sweep's report) reads them from here, through
:func:`headline_first_below` where a value is computed. This module is
light (no HDF5): the sweep file's schema checks axis names against it.
"""

from __future__ import annotations

import functools
import re
from collections.abc import Iterable

import numpy as np

from ..metrics import METRICS

#: The paper controller's (``ailc_ffnn``) headline metric, summed over joints: what ``threshold`` is a threshold of.
HEADLINE_METRIC = "int_ephi_sq"
#: The summary column of the first iteration whose :data:`HEADLINE_METRIC` is below the threshold.
FIRST_BELOW = "first_iter_int_ephi_sq_below"
#: :data:`HEADLINE_METRIC` as the sweep's lines and the sweep report's points table name it.
HEADLINE_LABEL = "int ephi^2"
#: The threshold of :data:`FIRST_BELOW` when neither the sweep file, the folder nor ``--threshold`` gives one.
DEFAULT_THRESHOLD = 1.0e-5
ITERATIONS_TO = "iterations_to"
#: B5: ``iterations_to`` counts iterations until every joint's settled error is below this, rad.
DEFAULT_ITERATIONS_TO = 1.0e-3
#: The columns of every summary besides the axes, the swept keys and the metrics.
FIXED_COLUMNS = ("point_id", "status", "message", "iterations_completed", FIRST_BELOW, ITERATIONS_TO, "file")


@functools.cache
def metric_column() -> re.Pattern[str]:
    """A metric's column: ``<metric>``, ``<metric>_j1``, and a study's ``<metric>_ext_j1``, ``_gci``, ``_verdict``.

    Made on first use: the metric table loads every controller kind (and numba), which the sweep file's
    schema (``ailc schema``) does not need.
    """
    return re.compile(rf"({'|'.join(map(re.escape, METRICS))})(_ext|_gci|_verdict)?(_j\d+)?")


def column_clash(name: str, keys: Iterable[str]) -> str | None:
    """The summary column an axis named ``name`` would collide with (``None`` when it is free).

    Parameters
    ----------
    name : str
        An axis name (the summary gives every axis a column).
    keys : iterable of str
        The swept keys, each a column too.
    """
    if name in FIXED_COLUMNS:
        return f"the summary column '{name}'"
    if name in set(keys):
        return f"the swept key '{name}'"
    if metric_column().fullmatch(name):
        return f"the metric column '{name}'"
    return None


def first_below(per_iteration: np.ndarray, threshold: float) -> int:
    """First iteration (1-based) whose values summed over joints are below ``threshold``; -1 if none."""
    arr = np.asarray(per_iteration, dtype=float)
    if arr.size == 0:
        return -1
    total = arr.reshape(arr.shape[0], -1).sum(axis=1)
    hits = np.flatnonzero(total < threshold)
    return int(hits[0]) + 1 if hits.size else -1


def headline_first_below(metrics: dict[str, np.ndarray], threshold: float) -> int:
    """The :data:`FIRST_BELOW` column of a point's metrics (-1 when it lacks :data:`HEADLINE_METRIC`)."""
    return first_below(metrics.get(HEADLINE_METRIC, np.empty((0,))), threshold)


def iterations_to(sup_abs_e_settled: np.ndarray, threshold: float) -> int:
    """B5: the first iteration (1-based) whose settled error is below ``threshold`` on every joint; -1 if none."""
    arr = np.asarray(sup_abs_e_settled, dtype=float)
    if arr.size == 0:
        return -1
    hits = np.flatnonzero(np.all(arr.reshape(arr.shape[0], -1) < threshold, axis=1))
    return int(hits[0]) + 1 if hits.size else -1


def final_values(metrics: dict[str, np.ndarray]) -> dict[str, float]:
    """Final-iteration values of the metrics the point has, as flat columns (``<m>_j1``... or ``<m>``)."""
    out: dict[str, float] = {}
    # only the metrics the point has (a kind's own metrics are absent from another kind's run);
    # the table's other columns are filled with NaN by _fill_missing_columns
    for name in (n for n in METRICS if n in metrics):
        arr = np.asarray(metrics[name], dtype=float)
        if arr.ndim == 2:
            last = arr[-1] if arr.shape[0] else np.full(arr.shape[1], np.nan)
            for i, v in enumerate(last):
                out[f"{name}_j{i + 1}"] = float(v)
        else:
            out[name] = float(arr[-1]) if arr.size else float("nan")
    return out
