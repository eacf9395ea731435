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
- ``report.md`` and the self-contained ``report.html``, in the layout of
  the single-run report (:mod:`ailc_cli.report.page`).

matplotlib is imported only here, through the report's style module.
"""

from __future__ import annotations

import itertools
import json
import re
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import AilcUserError
from .manifest import Manifest, load_manifest
from .plan import format_values
from .summary_columns import FIRST_BELOW
from .summary_table import Row, build_rows

MAX_LINES = 8
MAX_PAIRS = 6
MAX_LEGEND_POINTS = 12


@dataclass(frozen=True)
class Measure:
    """A final-iteration number of a point, reduced over joints."""

    name: str
    label: str
    reduce: Callable[[np.ndarray], float]
    metric: str

    def per_iteration(self, arr: np.ndarray) -> np.ndarray:
        """(J, n) or (J,) -> (J,)."""
        a = np.asarray(arr, dtype=float)
        return a if a.ndim == 1 else np.apply_along_axis(self.reduce, 1, a)


def _max(a: np.ndarray) -> float:
    return float(np.max(a))


def _sum(a: np.ndarray) -> float:
    return float(np.sum(a))


MEASURES = (
    Measure("sup_abs_e_settled", "max_i sup|e_i| t>=t_settle (rad)", _max, "sup_abs_e_settled"),
    Measure("rms_e", "max_i rms(e_i) (rad)", _max, "rms_e"),
    Measure("int_ephi_sq", "sum_i int ephi_i^2 dt", _sum, "int_ephi_sq"),
    Measure("sup_abs_u", "max_i sup|u_i| (N m)", _max, "sup_abs_u"),
    Measure("norm_theta", "||theta(T)||", _max, "norm_theta"),
    Measure("norm_W", "||W(T)||_F", _max, "norm_W"),
)
HEATMAP_MEASURES = MEASURES[:4]
CONVERGENCE_MEASURES = (MEASURES[0], MEASURES[2])


def _final(row: Row, m: Measure) -> float:
    arr = row.metrics.get(m.metric)
    if arr is None or not np.size(arr) or row.iterations_completed == 0:
        return float("nan")
    return float(m.per_iteration(arr)[-1])


def _slug(key: str) -> str:
    return re.sub(r"[^A-Za-z0-9]+", "_", key).strip("_")


def _hashable(v: Any) -> Any:
    return json.dumps(v, sort_keys=True)


def _distinct(rows: list[Row], key: str) -> list[Any]:
    seen: dict[str, Any] = {}
    for r in rows:
        seen.setdefault(_hashable(r.values.get(key)), r.values.get(key))
    vals = list(seen.values())
    if all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in vals):
        return sorted(vals)
    return vals


def _numeric(vals: list[Any]) -> bool:
    return all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in vals)


def _short(key: str, keys: list[str]) -> str:
    last = key.rsplit(".", 1)[-1]
    return last if [k.rsplit(".", 1)[-1] for k in keys].count(last) == 1 else key


def _set_log_if_wide(ax, values: np.ndarray, axis: str) -> None:
    """Log scale for a positive range of two decades or more; otherwise plain numbers, no offset."""
    v = values[np.isfinite(values)]
    if v.size and np.all(v > 0) and v.max() / v.min() >= 100:
        (ax.set_yscale if axis == "y" else ax.set_xscale)("log")
    else:
        ax.ticklabel_format(axis=axis, useOffset=False)


# ----------------------------------------------------------------- figures
def figure_final_vs_key(rows: list[Row], key: str, keys: list[str], caption: str):
    """Final-iteration measures against ``key``; lines per combination of the other keys."""
    from ..report.style import add_caption, figure_legend, new_figure, series

    xs = _distinct(rows, key)
    numeric = _numeric(xs)
    pos = {_hashable(v): (float(v) if numeric else i) for i, v in enumerate(xs)}
    others = [k for k in keys if k != key and len(_distinct(rows, k)) > 1]
    groups: dict[str, list[Row]] = {}
    for r in rows:
        label = format_values({_short(k, keys): r.values.get(k) for k in others}) if others else "all points"
        groups.setdefault(label, []).append(r)

    fig = new_figure(4.6)
    axes = fig.subplots(2, 3).ravel()
    for ax, m in zip(axes, MEASURES, strict=True):
        if len(groups) <= MAX_LINES:
            for k, (label, members) in enumerate(groups.items()):
                pts = sorted((pos[_hashable(r.values.get(key))], _final(r, m)) for r in members)
                x, y = np.array(pts).T
                ax.plot(x, y, label=label, **series(k).line(with_marker=True))
        else:
            x = np.array([pos[_hashable(v)] for v in xs])
            table = [[_final(r, m) for r in rows if _hashable(r.values.get(key)) == _hashable(v)] for v in xs]
            y = np.array([np.nanmedian(t) if np.isfinite(t).any() else np.nan for t in table])
            lo = np.array([np.nanmin(t) if np.isfinite(t).any() else np.nan for t in table])
            hi = np.array([np.nanmax(t) if np.isfinite(t).any() else np.nan for t in table])
            ax.fill_between(x, lo, hi, color="#d9d9d9", label="range over the other keys")
            ax.plot(x, y, label="median", **series(0).line(with_marker=True))
        finals = np.array([_final(r, m) for r in rows])
        _set_log_if_wide(ax, finals, "y")
        if numeric:
            _set_log_if_wide(ax, np.array(xs, dtype=float), "x")
        else:
            ax.set_xticks(range(len(xs)), [json.dumps(v) for v in xs], rotation=30)
        ax.set_title(m.label)
        ax.set_xlabel(_short(key, keys))
    figure_legend(fig, ncols=min(4, len(groups)) if len(groups) <= MAX_LINES else 2)
    add_caption(fig, caption)
    return fig


def figure_heatmap(rows: list[Row], kx: str, ky: str, keys: list[str], caption: str):
    """Final-iteration measures over the grid of ``kx`` x ``ky`` (median over other keys)."""
    import matplotlib
    from matplotlib.colors import LogNorm, Normalize

    from ..report.style import add_caption, new_figure

    xs, ys = _distinct(rows, kx), _distinct(rows, ky)
    ix = {_hashable(v): i for i, v in enumerate(xs)}
    iy = {_hashable(v): i for i, v in enumerate(ys)}
    fig = new_figure(5.2)
    axes = fig.subplots(2, 2).ravel()
    cmap = matplotlib.colormaps["viridis"].with_extremes(bad="#d9d9d9")
    for ax, m in zip(axes, HEATMAP_MEASURES, strict=True):
        cells: dict[tuple[int, int], list[float]] = {}
        for r in rows:
            cells.setdefault((iy[_hashable(r.values.get(ky))], ix[_hashable(r.values.get(kx))]), []).append(
                _final(r, m)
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
        ax.set_xticks(range(len(xs)), [f"{v:g}" if _numeric([v]) else json.dumps(v) for v in xs], rotation=30)
        ax.set_yticks(range(len(ys)), [f"{v:g}" if _numeric([v]) else json.dumps(v) for v in ys])
        ax.set_xlabel(_short(kx, keys))
        ax.set_ylabel(_short(ky, keys))
        ax.set_title(m.label)
        ax.grid(False)
        bar = fig.colorbar(im, ax=ax, shrink=0.9)
        if not use_log:
            bar.ax.ticklabel_format(useOffset=False)
    add_caption(fig, caption + "; grey cells: no finished iteration")
    return fig


def figure_convergence(rows: list[Row], keys: list[str], caption: str):
    """The error measures against iteration, every point in one figure."""
    from matplotlib.ticker import MaxNLocator

    from ..report.style import add_caption, figure_legend, new_figure, series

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
                label=format_values({_short(q, keys): r.values.get(q) for q in keys}),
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
def _fmt(v: float) -> str:
    return "" if not np.isfinite(v) else f"{v:.3e}"


def _points_table(rows: list[Row], keys: list[str]):
    from ..report.tables import Table

    headers = [
        ("point",),
        *[(_short(k, keys),) for k in keys],
        ("status",),
        ("iterations",),
        *[(m.name, "final") for m in MEASURES[:4]],
        ("first iter", "int ephi^2 < thr"),
    ]
    body = [
        [
            r.point_id,
            *[r.labels[k] if k in r.labels else json.dumps(r.values.get(k)) for k in keys],  # variants by name
            r.status,
            str(r.iterations_completed),
            *[_fmt(_final(r, m)) for m in MEASURES[:4]],
            "never" if r.first_below < 0 else str(r.first_below),
        ]
        for r in rows
    ]
    notes = [
        "Final iteration of each point; joints reduced as in the figure titles (max, or sum for int ephi^2).",
        f"Every metric per joint is in summary.csv and summary.h5 ({FIRST_BELOW}).",
    ]
    return Table(headers, body, notes)


def _failures_table(rows: list[Row], keys: list[str]):
    from ..report.tables import Table

    bad = [r for r in rows if r.status != "complete"]
    if not bad:
        return None
    return Table(
        [("point",), ("values",), ("status",), ("message",)],
        [[r.point_id, format_values(r.values), r.status, r.message] for r in bad],
        numeric=False,
    )


def sweep_table(sweep_dir: Path):
    """The points table of a sweep directory (``ailc report DIR --table-only``); writes nothing.

    Raises
    ------
    AilcUserError
        An unreadable manifest.
    """
    manifest = load_manifest(Path(sweep_dir))
    rows = build_rows(manifest.points, Path(sweep_dir), manifest.threshold, manifest.iterations_to)
    axes, others = _by_variants(rows, manifest)
    return _points_table(rows, _varying(rows, [*axes, *others]) if axes else manifest.keys)


def _by_variants(rows: list[Row], manifest: Manifest) -> tuple[list[str], list[str]]:
    """A comparison's axes and the swept keys no variant sets; each row's values gain its variants.

    Returns ``([], manifest.keys)`` for a sweep without axes. With axes, the
    figures and the points table go by the variants' names and those other keys.
    """
    axes = list(dict.fromkeys(a for r in rows for a in r.labels))
    if not axes:
        return [], list(manifest.keys)
    for r in rows:
        r.values = {**r.values, **r.labels}
    return axes, [k for k in manifest.keys if k not in manifest.variant_keys]


def _varying(rows: list[Row], keys: list[str]) -> list[str]:
    """The keys with more than one value over ``rows``."""
    return [k for k in keys if len(_distinct(rows, k)) > 1]


def iterations_to_threshold(manifest, override: float | None = None) -> float:
    """The threshold of ``iterations_to``: the report's option, else the sweep file's, else 1e-3 rad (B5)."""
    if override is not None:
        if not (np.isfinite(override) and override > 0):
            raise AilcUserError(
                f"--iterations-to {override}: must be a positive finite error in rad. Fix: e.g. --iterations-to 1e-3."
            )
        return float(override)
    return float(manifest.iterations_to)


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
    from ..report.build import check_dpi, prepare_out_dir
    from ..report.page import FigureEntry, ReportDoc, Section, render_html, render_markdown
    from ..report.style import DEFAULT_DPI, FORMATS, png_bytes, save_figure

    sweep_dir = Path(sweep_dir)
    fmt = str(fmt).lower().lstrip(".")
    if fmt not in FORMATS:
        raise AilcUserError(f"Unknown figure format '{fmt}'. Fix: pass --format png, pdf or svg.")
    dpi = check_dpi(DEFAULT_DPI if dpi is None else dpi)
    manifest = load_manifest(sweep_dir)
    out = Path(out_dir) if out_dir is not None else sweep_dir / "report"
    if out.exists() and not out.is_dir():
        raise AilcUserError(f"Report folder '{out}' exists and is not a folder. Fix: pass another -o DIR.")
    to_threshold = iterations_to_threshold(manifest, iterations_to)
    rows = build_rows(manifest.points, sweep_dir, manifest.threshold, to_threshold)
    if not any(r.iterations_completed for r in rows):
        raise AilcUserError(
            f"Sweep '{sweep_dir}' has no point with a finished iteration yet, so there is nothing "
            f"to plot. Fix: run or resume it (ailc sweep --resume {sweep_dir})."
        )
    prepare_out_dir(out)
    axes, others = _by_variants(rows, manifest)  # a comparison: the points are named by their variants
    keys = _varying(rows, [*axes, *others])
    caption = (
        f"sweep {sweep_dir.name}: {len(rows)} points, base {Path(manifest.base_path).name} "
        f"(hash {manifest.base_sha256[:12]}); final iteration of each point"
    )

    entries: dict[str, list[FigureEntry]] = {"lines": [], "heatmaps": [], "convergence": []}

    def emit(section: str, name: str, title: str, make: Callable) -> None:
        with style():
            fig = make()
        target = save_figure(fig, out / f"{name}.{fmt}", fmt, dpi)
        png = target.read_bytes() if fmt == "png" else png_bytes(fig, dpi)
        entries[section].append(FigureEntry(name, title, target.name, png))

    from ..report.style import style

    for key in keys:
        emit(
            "lines",
            f"final_vs_{_slug(key)}",
            f"Final-iteration metrics against {key}",
            lambda key=key: figure_final_vs_key(rows, key, keys, caption),
        )
    for kx, ky in list(itertools.combinations(keys, 2))[:MAX_PAIRS]:
        emit(
            "heatmaps",
            f"heatmap_{_slug(kx)}__{_slug(ky)}",
            f"Final-iteration metrics over {kx} x {ky}",
            lambda kx=kx, ky=ky: figure_heatmap(rows, kx, ky, keys, caption),
        )
    emit(
        "convergence",
        "convergence",
        "Error measures against iteration, every point",
        lambda: figure_convergence(rows, keys, caption.replace("; final iteration of each point", "")),
    )
    if axes:
        from .compare import figure_bars, figure_convergence_by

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
        f"{manifest.base_path} (hash {manifest.base_sha256[:16]}). Threshold of {FIRST_BELOW}: "
        f"{manifest.threshold:g}. Point files: {sweep_dir / 'points'}."
    )
    sections = []
    if axes:
        from .compare import comparison_table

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
    sections.append(Section("Points", table=_points_table(rows, keys if axes else manifest.keys)))
    failures = _failures_table(rows, manifest.keys)
    if failures is not None:
        sections.append(Section("Failures", table=failures))
    if entries["lines"]:
        sections.append(
            Section(
                "Final metrics against each swept key",
                ["One line per combination of the other swept keys."],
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
