"""The report of a sweep directory: metrics against the swept values, convergence, a summary page.

``ailc report DIR`` calls :func:`report_sweep` when ``DIR`` holds a
``sweep.yaml``. It reads the manifest and the point files only (nothing is
re-run, nothing in the sweep directory is rewritten) and writes, in
``out_dir`` (default ``DIR/report``):

- ``final_vs_<key>.<fmt>``: final-iteration metrics against each swept key,
  one line per combination of the other keys (or their median and range
  when there are more than :data:`MAX_LINES` combinations);
- ``heatmap_<key1>__<key2>.<fmt>``: for each pair of swept keys, the
  final-iteration metrics over the pair's grid (median over other keys);
- ``convergence.<fmt>``: the error measures against iteration for every point;
- a sweep with a ``sample:`` block (issue 22): ``sample_ecdf.<fmt>``, one
  ``sample_vs_<key>.<fmt>`` per sampled parameter (:mod:`.sweep_sample`), and
  ``quantiles.csv``/``.md`` and ``sensitivity.csv``/``.md``, Spearman's rank
  correlations (:mod:`.sweep_sample_stats`). The sampled keys get no
  ``final_vs_`` lines and no heatmaps (drawn values are no grid): a
  sample-only sweep has none; a grid the samples cross keeps its own, each
  grid value's points drawn as their median and range; a grid beside the
  samples (``cross: false``) keeps its own over its points alone;
- ``report.md`` and the self-contained ``report.html``, in the layout of
  the single-run report (:mod:`ailc_cli.report.page`).

Its numbers and tables are :mod:`.sweep_tables`' and, for a sampled sweep,
:mod:`.sweep_sample_stats`' (which ``--table-only`` uses alone, without
matplotlib: :func:`~.sweep_sample_stats.sweep_report_tables`); the
comparison of a sweep with ``axes`` is :mod:`.sweep_compare`'s.
"""

from __future__ import annotations

import itertools
import json
import re
from collections.abc import Callable
from pathlib import Path

import matplotlib
import numpy as np
from matplotlib.colors import LogNorm, Normalize
from matplotlib.ticker import MaxNLocator

from ..errors import AilcUserError
from ..sweep.manifest import load_manifest
from ..sweep.plan import format_values
from ..sweep.summary_table import Row, build_rows, thresholds
from .build import check_dpi, prepare_out_dir
from .page import FigureEntry, ReportDoc, Section, render_html, render_markdown, table_markdown
from .style import DEFAULT_DPI, FORMATS, add_caption, figure_legend, new_figure, png_bytes, save_figure, series, style
from .sweep_compare import comparison_table, figure_bars, figure_convergence_by
from .sweep_sample import figure_ecdf, figure_vs_param
from .sweep_sample_stats import quantiles_csv, sample_report, sensitivity_csv
from .sweep_tables import (
    CONVERGENCE_MEASURES,
    HEATMAP_MEASURES,
    MEASURES,
    by_variants,
    distinct,
    failures_table,
    final_value,
    hashable,
    is_numeric,
    iterations_to_threshold,
    points_table,
    short_key,
    varying,
)

MAX_LINES = 8
MAX_PAIRS = 6
MAX_LEGEND_POINTS = 12


def _slug(key: str) -> str:
    return re.sub(r"[^A-Za-z0-9]+", "_", key).strip("_")


def _set_log_if_wide(ax, values: np.ndarray, axis: str) -> None:
    """Log scale for a positive range of two decades or more; otherwise plain numbers, no offset."""
    v = values[np.isfinite(values)]
    if v.size and np.all(v > 0) and v.max() / v.min() >= 100:
        (ax.set_yscale if axis == "y" else ax.set_xscale)("log")
    else:
        ax.ticklabel_format(axis=axis, useOffset=False)


def band_label(spread: bool, others: list[str], keys: list[str] | None = None) -> str:
    """The legend of the grey band of :func:`figure_final_vs_key`: what the range at each value is over.

    ``spread``: the points at a value are a grid point's samples (a ``sample:``
    block crossing the grid, issue 22), pooled with the other swept keys
    ``others`` when there are any; otherwise the band stands for the
    combinations of ``others``, too many for a line each. ``keys`` shorten the
    names as the figure's axes do.
    """
    if not spread:
        return "range over the other keys"
    names = ", ".join(short_key(k, keys or others) for k in others)
    return f"range over the samples and {names}" if others else "range over the samples"


# ----------------------------------------------------------------- figures
def figure_final_vs_key(rows: list[Row], key: str, keys: list[str], caption: str, spread: bool = False):
    """Final-iteration measures against ``key``; lines per combination of the other keys.

    ``spread``: draw the median and range over the points at each value (a
    grid whose points each hold many samples), not one line per combination.
    """
    xs = distinct(rows, key)
    numeric = is_numeric(xs)
    pos = {hashable(v): (float(v) if numeric else i) for i, v in enumerate(xs)}
    others = [k for k in keys if k != key and len(distinct(rows, k)) > 1]
    groups: dict[str, list[Row]] = {}
    for r in rows:
        label = format_values({short_key(k, keys): r.values.get(k) for k in others}) if others else "all points"
        groups.setdefault(label, []).append(r)

    fig = new_figure(4.6)
    axes = fig.subplots(2, 3).ravel()
    for ax, m in zip(axes, MEASURES, strict=True):
        if len(groups) <= MAX_LINES and not spread:
            for k, (label, members) in enumerate(groups.items()):
                pts = sorted((pos[hashable(r.values.get(key))], final_value(r, m)) for r in members)
                x, y = np.array(pts).T
                ax.plot(x, y, label=label, **series(k).line(with_marker=True))
        else:
            x = np.array([pos[hashable(v)] for v in xs])
            table = [[final_value(r, m) for r in rows if hashable(r.values.get(key)) == hashable(v)] for v in xs]
            y = np.array([np.nanmedian(t) if np.isfinite(t).any() else np.nan for t in table])
            lo = np.array([np.nanmin(t) if np.isfinite(t).any() else np.nan for t in table])
            hi = np.array([np.nanmax(t) if np.isfinite(t).any() else np.nan for t in table])
            ax.fill_between(x, lo, hi, color="#d9d9d9", label=band_label(spread, others, keys))
            ax.plot(x, y, label="median", **series(0).line(with_marker=True))
        finals = np.array([final_value(r, m) for r in rows])
        _set_log_if_wide(ax, finals, "y")
        if numeric:
            _set_log_if_wide(ax, np.array(xs, dtype=float), "x")
        else:
            ax.set_xticks(range(len(xs)), [json.dumps(v) for v in xs], rotation=30)
        ax.set_title(m.label)
        ax.set_xlabel(short_key(key, keys))
    figure_legend(fig, ncols=min(4, len(groups)) if len(groups) <= MAX_LINES and not spread else 2)
    add_caption(fig, caption)
    return fig


def figure_heatmap(rows: list[Row], kx: str, ky: str, keys: list[str], caption: str):
    """Final-iteration measures over the grid of ``kx`` x ``ky`` (median over other keys)."""
    xs, ys = distinct(rows, kx), distinct(rows, ky)
    ix = {hashable(v): i for i, v in enumerate(xs)}
    iy = {hashable(v): i for i, v in enumerate(ys)}
    fig = new_figure(5.2)
    axes = fig.subplots(2, 2).ravel()
    cmap = matplotlib.colormaps["viridis"].with_extremes(bad="#d9d9d9")
    for ax, m in zip(axes, HEATMAP_MEASURES, strict=True):
        cells: dict[tuple[int, int], list[float]] = {}
        for r in rows:
            cells.setdefault((iy[hashable(r.values.get(ky))], ix[hashable(r.values.get(kx))]), []).append(
                final_value(r, m)
            )
        grid = np.full((len(ys), len(xs)), np.nan)
        for (i, j), vals in cells.items():
            vals_a = np.array(vals)
            if np.isfinite(vals_a).any():
                grid[i, j] = np.nanmedian(vals_a)
        finite = grid[np.isfinite(grid)]
        use_log = finite.size and np.all(finite > 0) and finite.max() / finite.min() >= 100
        norm = (
            LogNorm(finite.min(), finite.max())
            if use_log
            else (Normalize(finite.min(), finite.max()) if finite.size else Normalize(0, 1))
        )
        im = ax.imshow(np.ma.masked_invalid(grid), origin="lower", aspect="auto", cmap=cmap, norm=norm)
        if len(xs) * len(ys) <= 64:
            for (i, j), v in np.ndenumerate(grid):
                text = "n/a" if not np.isfinite(v) else f"{v:.3g}"
                ax.text(
                    j,
                    i,
                    text,
                    ha="center",
                    va="center",
                    fontsize=6,
                    color="black" if not np.isfinite(v) or norm(v) > 0.5 else "white",
                )
        ax.set_xticks(range(len(xs)), [f"{v:g}" if is_numeric([v]) else json.dumps(v) for v in xs], rotation=30)
        ax.set_yticks(range(len(ys)), [f"{v:g}" if is_numeric([v]) else json.dumps(v) for v in ys])
        ax.set_xlabel(short_key(kx, keys))
        ax.set_ylabel(short_key(ky, keys))
        ax.set_title(m.label)
        ax.grid(False)
        bar = fig.colorbar(im, ax=ax, shrink=0.9)
        if not use_log:
            bar.ax.ticklabel_format(useOffset=False)
    add_caption(fig, caption + "; grey cells: no finished iteration")
    return fig


def figure_convergence(rows: list[Row], keys: list[str], caption: str):
    """The error measures against iteration, every point in one figure."""
    fig = new_figure(3.4)
    axes = fig.subplots(1, 2)
    legend = len(rows) <= MAX_LEGEND_POINTS
    for ax, m in zip(axes, CONVERGENCE_MEASURES, strict=True):
        for k, r in enumerate(rows):
            arr = r.metrics.get(m.metric)
            if arr is None or not np.size(arr):
                continue
            y = m.per_iteration(arr)
            style = series(k).line(with_marker=len(y) <= 20) if legend else {"color": "#0072B2", "alpha": 0.35}
            ax.plot(
                np.arange(1, len(y) + 1),
                y,
                label=format_values({short_key(q, keys): r.values.get(q) for q in keys}),
                **style,
            )
        ax.set_yscale("log")
        ax.xaxis.set_major_locator(MaxNLocator(integer=True))
        ax.set_xlabel("iteration j")
        ax.set_title(m.label)
    if legend:
        figure_legend(fig, ncols=3)
    add_caption(fig, caption)
    return fig


# -------------------------------------------------------------------- page
def report_sweep(
    sweep_dir: Path,
    out_dir: Path | None = None,
    fmt: str = "png",
    dpi: int | None = None,
    iterations_to: float | None = None,
) -> Path:
    """Write the report of a sweep directory (see the module docstring).

    Parameters
    ----------
    sweep_dir : Path
        A directory holding ``sweep.yaml``.
    out_dir : Path, optional
        Where to write; default ``sweep_dir/report``.
    fmt : str
        Figure format: png, pdf or svg.
    dpi : int, optional
        Resolution of raster figures (default that of the single-run report).
    iterations_to : float, optional
        Threshold (rad) of ``iterations_to``; default the sweep file's, else 1e-3.

    Returns
    -------
    Path
        The output directory.

    Raises
    ------
    AilcUserError
        Bad format, unreadable manifest, an output path that is a file, or a
        sweep without any finished point.
    """
    sweep_dir = Path(sweep_dir)
    fmt = str(fmt).lower().lstrip(".")
    if fmt not in FORMATS:
        raise AilcUserError(f"Unknown figure format '{fmt}'. Fix: pass --format png, pdf or svg.")
    dpi = check_dpi(DEFAULT_DPI if dpi is None else dpi)
    manifest = load_manifest(sweep_dir, with_metrics=True)  # a point that keeps no file: its metrics are there
    out = Path(out_dir) if out_dir is not None else sweep_dir / "report"
    if out.exists() and not out.is_dir():
        raise AilcUserError(f"Report folder '{out}' exists and is not a folder. Fix: pass another -o DIR.")
    to_threshold = iterations_to_threshold(manifest, iterations_to)
    rows = build_rows(manifest.points, sweep_dir, manifest.threshold, to_threshold, manifest.base_kind)
    if not any(r.iterations_completed for r in rows):
        raise AilcUserError(
            f"Sweep '{sweep_dir}' has no point with a finished iteration yet, so there is nothing "
            f"to plot. Fix: run or resume it (ailc sweep --resume {sweep_dir})."
        )
    prepare_out_dir(out)
    axes, others = by_variants(rows, manifest)  # a comparison: the points are named by their variants
    keys = varying(rows, [*axes, *others])
    sample = sample_report(manifest, rows)  # None without a sample block
    sampled = sample.points if sample is not None else None
    grid_rows, crossed = rows, sampled is not None and sampled.cross
    if sampled is not None and not sampled.cross:  # the samples stand beside the grid: its figures are its own
        grid_rows = [r for r, e in zip(rows, manifest.points, strict=True) if e.get("sample") is None]
    grid_keys = [k for k in varying(grid_rows, keys) if sampled is None or k not in sampled.params]
    caption = (
        f"sweep {sweep_dir.name}: {len(rows)} points, base {Path(manifest.base_path).name} "
        f"(hash {manifest.base_sha256[:12]}); final iteration of each point"
    )

    entries: dict[str, list[FigureEntry]] = {"lines": [], "heatmaps": [], "convergence": [], "sample": []}

    def emit(section: str, name: str, title: str, make: Callable) -> None:
        with style():
            fig = make()
        target = save_figure(fig, out / f"{name}.{fmt}", fmt, dpi)
        png = target.read_bytes() if fmt == "png" else png_bytes(fig, dpi)
        entries[section].append(FigureEntry(name, title, target.name, png))

    for key in grid_keys:
        emit(
            "lines",
            f"final_vs_{_slug(key)}",
            f"Final-iteration metrics against {key}",
            lambda key=key: figure_final_vs_key(grid_rows, key, grid_keys, caption, spread=crossed),
        )
    for kx, ky in list(itertools.combinations(grid_keys, 2))[:MAX_PAIRS]:
        emit(
            "heatmaps",
            f"heatmap_{_slug(kx)}__{_slug(ky)}",
            f"Final-iteration metrics over {kx} x {ky}",
            lambda kx=kx, ky=ky: figure_heatmap(grid_rows, kx, ky, grid_keys, caption),
        )
    sample_tables = []
    if sample is not None and sampled is not None:
        qrows, sens = sample.quantiles, sample.sensitivity
        sample_caption = (
            f"sweep {sweep_dir.name}: {len(sampled.rows)} completed sampled points of {sampled.drawn}; "
            "final iteration of each point"
        )
        emit(
            "sample",
            "sample_ecdf",
            "Distribution (ECDF) of each final-iteration metric",
            lambda: figure_ecdf(sampled, sample_caption),
        )
        for key in sampled.params:
            emit(
                "sample",
                f"sample_vs_{_slug(key)}",
                f"Final-iteration metrics against the sampled {key}",
                lambda key=key: figure_vs_param(sampled, key, sens, sample_caption),
            )
        sample_tables = sample.tables()  # (title, table): the page's sections, as --table-only prints them
        (out / "quantiles.csv").write_text(quantiles_csv(qrows), encoding="utf-8")
        (out / "sensitivity.csv").write_text(sensitivity_csv(sens), encoding="utf-8")
        (out / "quantiles.md").write_text(table_markdown(sample_tables[0][1]) + "\n", encoding="utf-8")
        (out / "sensitivity.md").write_text(table_markdown(sample_tables[1][1]) + "\n", encoding="utf-8")
    emit(
        "convergence",
        "convergence",
        "Error measures against iteration, every point",
        lambda: figure_convergence(rows, keys, caption.replace("; final iteration of each point", "")),
    )
    if axes:
        entries["compare"] = []
        emit(
            "compare",
            "compare_bars",
            f"Common metrics (B5) by {' x '.join(axes)}",
            lambda: figure_bars(rows, axes, caption, others),
        )
        emit(
            "compare",
            "compare_convergence",
            f"Settled error against iteration, by {axes[-1]}",
            lambda: figure_convergence_by(
                rows, axes, caption.replace("; final iteration of each point", ""), to_threshold, others
            ),
        )

    counts: dict[str, int] = {}
    for r in rows:
        counts[r.status] = counts.get(r.status, 0) + 1
    bad = len(rows) - counts.get("complete", 0)
    status_line = None
    if bad:
        detail = ", ".join(f"{n} {s}" for s, n in sorted(counts.items()) if s != "complete")
        status_line = f"{bad} of {len(rows)} points did not complete ({detail}); they are listed under Failures."
    intro = (
        f"{len(rows)} points swept over {', '.join(manifest.keys) or '(no key)'} on the base config "
        f"{manifest.base_path} (hash {manifest.base_sha256[:16]}). "
        + "".join(f"Threshold of {c}: {t:g}. " for c, t in thresholds(rows, manifest.threshold).items())
        + f"Point files: {sweep_dir / 'points'}."
    )
    sections = []
    if axes:
        sections.append(
            Section(
                f"Comparison: {' x '.join(axes)}",
                [
                    f"Points that differ in kind are compared on the common metrics of spec B5; iterations_to counts "
                    f"the iterations until the settled error is below {to_threshold:g} rad on every joint "
                    f"(ailc report --iterations-to changes it)."
                ],
                table=comparison_table(rows, axes, to_threshold, others),
                figures=entries["compare"],
            )
        )
    if sampled is not None:
        sections.append(
            Section(
                sample_tables[0][0],
                [
                    f"The sample block draws {', '.join(sampled.params)}. "
                    "Quantiles also in [quantiles.csv](quantiles.csv)."
                ],
                table=sample_tables[0][1],
                figures=entries["sample"][:1],
            )
        )
        sections.append(
            Section(
                sample_tables[1][0],
                [
                    "Spearman's rho of each final metric with each sampled parameter, over the same points "
                    "(also in [sensitivity.csv](sensitivity.csv)); one scatter per parameter below. Log axes: a "
                    "loguniform parameter, a metric spanning two decades or more."
                ],
                table=sample_tables[1][1],
                figures=entries["sample"][1:],
            )
        )
    sections.append(Section("Points", table=points_table(rows, keys if axes else manifest.keys)))
    failures = failures_table(rows)
    if failures is not None:
        sections.append(Section("Failures", table=failures))
    if entries["lines"]:
        sections.append(
            Section(
                "Final metrics against each swept key",
                [
                    "At each value, the median and range over its points' samples (and the other swept keys)."
                    if crossed
                    else "One line per combination of the other swept keys (their median and range when there "
                    f"are more than {MAX_LINES})."
                ],
                figures=entries["lines"],
            )
        )
    if entries["heatmaps"]:
        sections.append(
            Section("Pairs of swept keys", ["Median over the other swept keys, if any."], figures=entries["heatmaps"])
        )
    sections.append(Section("Convergence", figures=entries["convergence"]))
    doc = ReportDoc(f"Sweep {sweep_dir.name}", status_line, intro, sections)
    (out / "report.md").write_text(render_markdown(doc), encoding="utf-8")
    (out / "report.html").write_text(render_html(doc), encoding="utf-8")
    return out
