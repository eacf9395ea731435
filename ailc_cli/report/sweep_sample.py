"""The figures of a sampled sweep's report: each metric's ECDF, each metric against each sampled parameter (issue 22).

:func:`~.sweep.report_sweep` draws them when the sweep's definition has a
``sample:`` block, over the points :func:`~.sweep_sample_stats.sampled_points`
keeps (the completed sampled points):

- ``sample_ecdf.<fmt>``: the empirical CDF of each final-iteration measure,
  its 5, 50 and 95 % quantiles marked (the numbers of
  :func:`~.sweep_sample_stats.quantiles`);
- ``sample_vs_<key>.<fmt>``: each measure against the sampled parameter
  ``key``, one dot per point, Spearman's rho in each panel's title. The
  parameter's axis is logarithmic when its distribution is ``loguniform``,
  a measure's when its values span two decades or more; a ``choice`` of
  things other than numbers is drawn by category.
"""

from __future__ import annotations

import json
import math

import numpy as np
from matplotlib.ticker import MaxNLocator, NullFormatter

from .style import add_caption, new_figure, series
from .sweep_sample_stats import QUANTILES, SampledPoints, Sensitivity
from .sweep_tables import MEASURES, short_key


def _log_if_wide(ax, values: np.ndarray, axis: str) -> bool:
    """Log scale for a positive range of two decades or more (as the grid figures); True when set."""
    v = values[np.isfinite(values)]
    if v.size and np.all(v > 0) and v.max() / v.min() >= 100:
        _log(ax, axis)
        return True
    ax.ticklabel_format(axis=axis, useOffset=False)
    (ax.yaxis if axis == "y" else ax.xaxis).set_major_locator(MaxNLocator(4))
    return False


def _log(ax, axis: str) -> None:
    """A log axis labelled at its decades only (a narrow range's minor labels overlap)."""
    (ax.set_yscale if axis == "y" else ax.set_xscale)("log")
    (ax.yaxis if axis == "y" else ax.xaxis).set_minor_formatter(NullFormatter())


def figure_ecdf(points: SampledPoints, caption: str):
    """The ECDF of each final-iteration measure with its :data:`QUANTILES` marked."""
    fig = new_figure(4.6)
    axes = fig.subplots(2, 3).ravel()
    for ax, m in zip(axes, MEASURES, strict=True):
        y = points.finals(m)
        y = np.sort(y[np.isfinite(y)])
        ax.set_title(m.label)
        ax.set_ylim(0, 1.02)
        ax.set_ylabel("fraction of points")
        if not y.size:
            ax.text(0.5, 0.5, "no value", ha="center", va="center", transform=ax.transAxes)
            continue
        ax.step(y, np.arange(1, y.size + 1) / y.size, where="post", **series(0).line())
        for k, (q, v) in enumerate(zip(QUANTILES, np.quantile(y, QUANTILES), strict=True)):
            ax.axvline(v, color=series(k + 1).color, linestyle=":", linewidth=1.0, label=f"{100 * q:g} %")
        _log_if_wide(ax, y, "x")
        ax.legend(fontsize=6, loc="lower right")
    add_caption(fig, caption + f"; dotted: the {', '.join(f'{100 * q:g}' for q in QUANTILES)} % quantiles")
    return fig


def figure_vs_param(points: SampledPoints, key: str, sens: list[Sensitivity], caption: str):
    """Each final-iteration measure against the sampled parameter ``key``, one dot per point."""
    raw = [r.values.get(key) for r in points.rows]
    numeric = points.numeric(key)
    if numeric:
        x = points.column(key)
    else:  # a choice of things: one column of dots per choice, in the block's order
        choices = list(dict.fromkeys(json.dumps(v, sort_keys=True) for v in raw))
        x = np.array([choices.index(json.dumps(v, sort_keys=True)) for v in raw], dtype=float)
    rho = {s.measure: s.rho for s in sens if s.param == key}
    fig = new_figure(4.6)
    axes = fig.subplots(2, 3).ravel()
    name = short_key(key, points.params)
    for ax, m in zip(axes, MEASURES, strict=True):
        y = points.finals(m)
        ax.plot(x, y, linestyle="none", marker="o", markersize=3, alpha=0.7, color=series(0).color)
        r = rho.get(m.name, math.nan)
        ax.set_title(m.label + (f"\nSpearman rho {r:+.2f}" if math.isfinite(r) else ""), fontsize=7)
        _log_if_wide(ax, y, "y")
        if not numeric:
            ax.set_xticks(range(len(choices)), choices, rotation=30)
        elif "loguniform" in points.dists.get(key, {}) and np.all(x > 0):
            _log(ax, "x")
        else:
            _log_if_wide(ax, x, "x")
        ax.set_xlabel(name)
    add_caption(fig, caption)
    return fig
