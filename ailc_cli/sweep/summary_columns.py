"""The sweep summary's columns: their names, and the numbers a point's metrics give them.

``first_iter_<headline>_below`` is the first iteration (1-based) at which
the headline metric of the point's controller kind (``ControllerKind.headline``),
summed over the joints, is below the threshold, ``-1`` if it never is: for
the paper's ``ailc_ffnn`` ``first_iter_int_ephi_sq_below``, for every other
shipped kind ``first_iter_sup_abs_e_settled_below``. A sweep mixing kinds
has one such column per headline present; a point of a kind with another
headline leaves it empty (NaN). The threshold is the sweep's ``threshold``
when one is given (one number for every headline), else the headline's own
default (:func:`~ailc_cli.metrics.headline_threshold`: 1e-5 for
``int_ephi_sq``, 1e-3 rad for ``sup_abs_e_settled``).

``sample`` (:data:`SAMPLE`) is a sampled point's index in its sweep's
draws (:mod:`.sample`), the one its manifest entry records; the summary
has that column only when some point has an index, and a point without
one (a grid point beside the samples) leaves it empty.

``iterations_to`` (spec B5, comparable across controller kinds)
is the first iteration whose ``sup_abs_e_settled`` is below its threshold
on every joint (the sweep file's ``iterations_to``, recorded in the
manifest; default 1e-3 rad, :data:`DEFAULT_ITERATIONS_TO`), ``-1`` if none
is. A metric's columns hold its final-iteration value (:func:`final_values`).

No kind's metric is named here: a point's headline comes from the registry
(:func:`headline_of`), its column from :func:`first_below_column`, its
threshold from :func:`threshold_of`. This module is light (no HDF5, no
kernels): the sweep file's schema checks axis names against it.
"""

from __future__ import annotations

import functools
import re
from collections.abc import Iterable

import numpy as np

from ..config.schema import DEFAULT_KINDS
from ..controllers.base import DEFAULT_HEADLINE
from ..metrics import COMMON_RUN_COLUMNS, METRICS, PAPER_RUN_COLUMNS, headline_threshold
from ..registry import CONTROLLERS

#: A first-below column's name: ``first_iter_<headline>_below``.
_FIRST_BELOW = re.compile(r"first_iter_(.+)_below")


def headline_of(kind: str | None) -> str:
    """The headline metric of controller kind ``kind`` (``None``: the default kind's; an unknown kind: B5's)."""
    try:
        return CONTROLLERS.get(kind or DEFAULT_KINDS["controller"]).headline
    except ValueError:  # a kind no longer registered (a test's, a notebook's): its file's metrics still count
        return DEFAULT_HEADLINE


def first_below_column(headline: str) -> str:
    """The summary column of headline metric ``headline``: ``first_iter_<headline>_below``."""
    return f"first_iter_{headline}_below"


def is_first_below_column(name: str) -> bool:
    """Whether ``name`` is the form of a first-below column (of any headline)."""
    return _FIRST_BELOW.fullmatch(name) is not None


def threshold_of(headline: str, threshold: float | None) -> float:
    """The threshold of ``headline``'s first-below column: the sweep's ``threshold`` if given, else its default."""
    return float(threshold) if threshold is not None else headline_threshold(headline)


def headline_label(metric: str) -> str:
    """How the sweep's lines and the report's points table call ``metric`` (the run table's header, or its name)."""
    return next((h for h, m, _ in (*PAPER_RUN_COLUMNS, *COMMON_RUN_COLUMNS) if m == metric), metric)


ITERATIONS_TO = "iterations_to"
#: The sample index of a point of a ``sample:`` block (issue 22: "a sampled point is identified by its sample
#: index and values"); a summary has this column only when some point is sampled, so that the summary of a
#: sweep without samples is the one it always was. A grid point of a sampled sweep leaves it empty.
SAMPLE = "sample"
#: B5: ``iterations_to`` counts iterations until every joint's settled error is below this, rad.
DEFAULT_ITERATIONS_TO = 1.0e-3
#: The columns of every summary besides the axes, the swept keys, the first-below columns (one per headline,
#: before ``iterations_to``) and the metrics.
FIXED_COLUMNS = ("point_id", "status", "message", "iterations_completed", ITERATIONS_TO, "file")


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
    if name in (*FIXED_COLUMNS, SAMPLE) or is_first_below_column(name):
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


def headline_first_below(metrics: dict[str, np.ndarray], headline: str, threshold: float | None) -> int:
    """A point's ``first_iter_<headline>_below`` (:func:`threshold_of`; -1 when it lacks ``headline``)."""
    return first_below(metrics.get(headline, np.empty((0,))), threshold_of(headline, threshold))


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
