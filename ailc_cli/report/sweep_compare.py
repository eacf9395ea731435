"""The sweep report's comparison of a sweep with ``axes`` (spec B5, issue "Baselines, scenarios and comparisons").

Points that differ in controller kind share only the common metrics of B5:
the settled error ``sup_abs_e_settled``, ``rms_e``, the control effort
``l2_u`` and ``sup_abs_u``, and ``iterations_to`` (the first iteration whose
settled error is below a threshold on every joint). This module reduces every
point to those numbers, joints reduced by their maximum, and lays them out
by the sweep's axes, for example controller x scenario:

- :func:`comparison_table`: one row per point, its variants, then the numbers;
- :func:`figure_bars`: the same numbers as grouped bars (first axis within a group, one group per value of the
  other axes);
- :func:`figure_convergence_by`: the settled error against iteration, one panel per value of the last axis
  (the scenario), one line per value of the others (the controller).

Oracle controllers (computed torque) are marked ``(oracle)`` in every label.
"""

from __future__ import annotations

import json
from collections.abc import Sequence

import numpy as np
from matplotlib.ticker import MaxNLocator

from ..sweep.summary_table import Row
from .style import add_caption, figure_legend, new_figure, series
from .tables import Table

#: (metric, label, units) of the comparison, each reduced over joints by max.
NUMBERS = (
    ("sup_abs_e_settled", "settled |e|", "rad"),
    ("rms_e", "rms e", "rad"),
    ("l2_u", "l2 u", "N m s^0.5"),
    ("sup_abs_u", "sup |u|", "N m"),
)


def final_max(row: Row, metric: str) -> float:
    """The final iteration's ``metric``, maximum over joints (NaN when the point has none)."""
    arr = row.metrics.get(metric)
    if arr is None or not np.size(arr) or row.iterations_completed == 0:
        return float("nan")
    a = np.asarray(arr, dtype=float)
    return float(np.max(a[-1])) if a.ndim > 1 else float(a[-1])


def oracle_mark(row: Row) -> str:
    """`` (oracle)`` for a point whose controller read the true state (its file says so: B3, B1 with measured
    velocity)."""
    return " (oracle)" if row.oracle else ""


def _short(key: str) -> str:
    return key.rsplit(".", 1)[-1]


def _joined(row: Row, axes: list[str], keys: Sequence[str] = ()) -> str:
    """The point's variants of ``axes``, then its values of ``keys``, joined by " / " ("all" for none)."""
    values = [f"{_short(k)}={json.dumps(row.values.get(k))}" for k in keys]
    return " / ".join([row.labels.get(a, "?") for a in axes] + values) or "all"


def comparison_table(rows: list[Row], axes: list[str], threshold: float, keys: Sequence[str] = ()) -> Table:
    """The B5 numbers of every point, by its variants (a :class:`~ailc_cli.report.tables.Table`).

    ``keys`` are the swept keys no variant sets (a grid's, say): a column each, after the axes.
    """
    headers: list[tuple[str, ...]] = [(a,) for a in [*axes, *map(_short, keys)]]
    headers += [(name, units, "final, max over joints") for _, name, units in NUMBERS]
    headers.append(("iterations to", "", f"settled |e| < {threshold:g} rad"))
    body = []
    for r in rows:
        cells = [r.labels.get(a, "?") + (oracle_mark(r) if k == 0 else "") for k, a in enumerate(axes)]
        cells += [json.dumps(r.values.get(k)) for k in keys]
        cells += ["" if not np.isfinite(v) else f"{v:.3e}" for v in (final_max(r, m) for m, _, _ in NUMBERS)]
        cells.append("never" if r.iterations_to < 0 else str(r.iterations_to))
        if r.status != "complete":
            cells[-1] += f" ({r.status})"
        body.append(cells)
    notes = [
        "Common metrics of spec B5 only: every controller kind has them. Final iteration of each point; "
        "(oracle) marks a controller that reads the true state (and, for computed torque, a model).",
        "Every metric per joint is in summary.csv and summary.h5.",
    ]
    return Table(headers, body, notes, numeric=True)


def figure_bars(rows: list[Row], axes: list[str], caption: str, keys: Sequence[str] = ()):
    """Grouped bars of the B5 numbers: bars = the first axis's variants, groups = the other axes' and the
    values of ``keys``, the swept keys no variant sets (log scale)."""
    first = list(dict.fromkeys(r.labels.get(axes[0], "?") for r in rows))
    groups = list(dict.fromkeys(_joined(r, axes[1:], keys) for r in rows))
    fig = new_figure(3.0 * 2)
    panels = fig.subplots(2, 2).ravel()
    width = 0.8 / max(len(first), 1)
    for ax, (metric, name, units) in zip(panels, NUMBERS, strict=True):
        for k, v in enumerate(first):
            xs, ys = [], []
            for g, group in enumerate(groups):
                match = [r for r in rows if r.labels.get(axes[0], "?") == v and _joined(r, axes[1:], keys) == group]
                if match:
                    xs.append(g + (k - (len(first) - 1) / 2) * width)
                    ys.append(final_max(match[0], metric))
            st = series(k)
            oracle = any(oracle_mark(r) for r in rows if r.labels.get(axes[0], "?") == v)
            ax.bar(
                xs,
                ys,
                width,
                color=st.color,
                hatch=st.hatch,
                edgecolor="black",
                linewidth=0.4,
                label=v + (" (oracle)" if oracle else ""),
            )
        ax.set_xticks(range(len(groups)), groups, rotation=20, fontsize=7)
        ax.set_yscale("log")
        ax.set_ylabel(f"{name} ({units})")
    figure_legend(fig, ncols=min(len(first), 4))
    add_caption(fig, caption)
    return fig


def figure_convergence_by(rows: list[Row], axes: list[str], caption: str, threshold: float, keys: Sequence[str] = ()):
    """The settled error (max over joints) against iteration: one panel per value of the last axis, one line
    per value of the other axes and of ``keys`` (the swept keys no variant sets)."""
    last = axes[-1]
    panels_of = list(dict.fromkeys(r.labels.get(last, "?") for r in rows))
    lines_of = list(dict.fromkeys(_joined(r, axes[:-1], keys) for r in rows))
    ncols = min(len(panels_of), 2)
    nrows = -(-len(panels_of) // ncols)
    fig = new_figure(2.6 * nrows)
    panels = np.atleast_1d(fig.subplots(nrows, ncols, squeeze=False).ravel())
    for ax, panel in zip(panels, panels_of, strict=False):  # an odd count leaves the last panel empty
        for k, line in enumerate(lines_of):
            for r in rows:
                if r.labels.get(last, "?") != panel or _joined(r, axes[:-1], keys) != line:
                    continue
                arr = r.metrics.get("sup_abs_e_settled")
                if arr is None or not np.size(arr):
                    continue
                y = np.max(np.asarray(arr, dtype=float).reshape(len(arr), -1), axis=1)
                st = series(k)
                ax.plot(
                    np.arange(1, len(y) + 1),
                    y,
                    color=st.color,
                    linestyle=st.linestyle,
                    marker=st.marker,
                    markersize=3,
                    label=line + oracle_mark(r),
                )
        ax.axhline(threshold, color="0.5", linewidth=0.6, linestyle=":", label="_threshold")
        ax.set_yscale("log")
        ax.set_title(f"{last}: {panel}", fontsize=8)
        ax.set_xlabel("iteration")
        ax.set_ylabel("settled |e|, max over joints (rad)")
        ax.xaxis.set_major_locator(MaxNLocator(integer=True))
    for ax in panels[len(panels_of) :]:
        ax.set_visible(False)
    figure_legend(fig, ncols=min(len(lines_of), 4))
    add_caption(fig, caption)
    return fig
