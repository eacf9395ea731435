"""Several runs in one figure set (``ailc report a.h5 b.h5 --compare``).

For comparisons such as gamma = 0 / 0.5 / 1 or printed against matched
observer gains. Each run is labelled by a short name: its ``name``
attribute (the config's ``name:``), unless ``--label`` gives one per file.

``convergence``
    The three error measures of the single-run convergence figure against
    iteration, one row per joint, every run overlaid (log y axis).
``settled_error``
    ``sup |e_ij|`` over ``t >= t_settle`` at each run's last finished
    iteration as grouped bars per joint (log y axis), with the value of
    iteration 1 as a marker: how far learning brought each run.

A run that did not complete is drawn with the iterations it has, and the
first line of the page says so; a file without any finished iteration is
left out of the figures, with a note. The table names each run's
controller kind; a controller that read the true state (computed torque,
B3; a baseline with ``velocity: measured``, B1) is marked ``(oracle)``
there, in the legends and in the captions, as everywhere else.
"""

from __future__ import annotations

import textwrap
from collections import Counter
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import cast

import numpy as np
from matplotlib.artist import Artist
from matplotlib.figure import Figure
from matplotlib.lines import Line2D

from ..storage.reader import RunData, open_run
from .build import check_dpi, check_format, prepare_out_dir
from .context import ReportError, RunView
from .figures import (
    CONVERGENCE,
    CONVERGENCE_COMMON,
    LABELS,
    ZERO_NOTE,
    convergence_metrics,
    iteration_axis,
    log_axis,
    mark_zeros,
)
from .page import FigureEntry, ReportDoc, Section, render_html, render_markdown
from .style import DEFAULT_DPI, add_caption, figure_legend, new_figure, png_bytes, save_figure, series, style
from .tables import Table


def resolve_labels(datas: list[RunData], labels: list[str] | None) -> list[str]:
    """One distinct short name per run.

    Default: each run's ``name``; names that repeat fall back to the file
    stem, and a stem that still repeats gets ``#k``. Given labels must be one
    per file and distinct.
    """
    if labels:
        if len(labels) != len(datas):
            raise ReportError(
                f"{len(labels)} --label given for {len(datas)} results files. "
                "Fix: give one --label per file, in the order of the files, or none."
            )
        dup = [k for k, c in Counter(labels).items() if c > 1]
        if dup:
            raise ReportError(f"--label {dup[0]!r} is given twice. Fix: give each run its own label.")
        return list(labels)
    names = [str(d.attrs.get("name") or d.path.stem) for d in datas]
    counts = Counter(names)
    names = [d.path.stem if counts[n] > 1 else n for n, d in zip(names, datas, strict=True)]
    counts = Counter(names)
    seen: Counter[str] = Counter()
    out = []
    for n in names:
        seen[n] += 1
        out.append(f"{n}#{seen[n]}" if counts[n] > 1 else n)
    return out


def oracle_mark(view: RunView) -> str:
    """`` (oracle)`` for a run whose controller read the true state (its file's ``oracle``: B1, B3), else ``""``."""
    return " (oracle)" if bool(view.data.attrs.get("oracle", False)) else ""


def shown_label(view: RunView) -> str:
    """The run's label as legends and captions show it: with the oracle mark."""
    return view.label + oracle_mark(view)


def controller_cell(view: RunView) -> str:
    """The run's ``controller_kind`` with the oracle mark, ``–`` for a file that does not name it."""
    kind = view.data.attrs.get("controller_kind")
    return f"{kind}{oracle_mark(view)}" if kind else "–"


SHORT_TITLES = {
    "sup_abs_ephi": r"peak $|e_\phi|$",
    "int_ephi_sq": r"$e_\phi$ energy",
    "sup_abs_e_settled": r"settled $|e|$",
}


def _runs_caption(views: list[RunView]) -> str:
    parts = [f"{shown_label(v)}: dt = {v.dt:g} s, t_s = {v.t_settle:g} s, {v.J} it., {v.status}" for v in views]
    return "\n".join(textwrap.wrap(" · ".join(parts), width=120))


def fig_compare_convergence(views: list[RunView]) -> Figure:
    """The convergence measures of several runs against iteration, one row per joint."""
    n = max(v.n for v in views)
    with style():
        # the measures some run has (a baseline kind has no ephi); a run without one is left out of its panels
        shown = [m for m in CONVERGENCE if any(m in v.data.metrics for v in views)]
        # and each run's headline metric that is not among them (a plug-in kind's own), by its convergence panels
        shown += [m for v in views for m in convergence_metrics(v.data) if m not in CONVERGENCE_COMMON + CONVERGENCE]
        shown = list(dict.fromkeys(shown))
        fig = new_figure(0.9 + 2.1 * n)
        axes = np.atleast_2d(fig.subplots(n, len(shown), squeeze=False))
        zeros = False
        for i in range(n):
            for c, metric in enumerate(shown):
                ax = axes[i, c]
                values = []
                for k, v in enumerate(views):
                    if i >= v.n or metric not in v.data.metrics:
                        continue
                    j = np.arange(1, v.J + 1)
                    y = v.data.metrics[metric][:, i]
                    ax.plot(j, y, label=shown_label(v), **series(k).line(with_marker=True))
                    zeros |= mark_zeros(ax, j, y, k)
                    values.append(y)
                log_axis(ax, np.concatenate(values) if values else np.array([]))
                ax.set_ylabel(LABELS.get(metric, metric))
                ax.set_title(f"joint {i + 1}: {SHORT_TITLES[metric]}")
                iteration_axis(ax)
        figure_legend(fig)
        add_caption(fig, _runs_caption(views) + ("\n" + ZERO_NOTE if zeros else ""))
    return fig


def fig_compare_settled(views: list[RunView]) -> Figure:
    """Bars of the settled error at each run's last iteration, per joint; iteration 1 as markers."""
    n = max(v.n for v in views)
    width = 0.8 / len(views)
    with style():
        fig = new_figure(3.0)
        ax = fig.subplots()
        ax.set_yscale("log", nonpositive="clip")  # before the bars, so that they start at the axis
        handles: list[Artist | tuple[Artist, ...]] = []  # a BarContainer is a tuple of bars
        names: list[str] = []
        shown: list[np.ndarray] = []
        marker: Line2D | None = None
        for k, v in enumerate(views):
            s = series(k)
            values = v.data.metrics["sup_abs_e_settled"]
            x = np.arange(v.n) + (k - (len(views) - 1) / 2) * width
            bars = ax.bar(
                x,
                values[-1],
                width=width * 0.92,
                color=s.color,
                hatch=s.hatch,
                edgecolor="black",
                linewidth=0.6,
                label=f"{shown_label(v)}, iteration {v.J}",
                gid=f"bars:{v.label}",
            )
            (marker,) = ax.plot(
                x,
                values[0],
                linestyle="none",
                marker="D",
                markersize=4.5,
                markerfacecolor="white",
                markeredgecolor="black",
                label="_first",
                gid=f"first:{v.label}",
            )
            handles.append(bars)
            names.append(f"{shown_label(v)}, iteration {v.J}")
            shown += [values[0], values[-1]]
        allv = np.concatenate(shown)
        log_axis(ax, allv, nonpositive="clip")
        pos = allv[allv > 0]
        if pos.size:
            ax.set_ylim(0.5 * pos.min(), 2.0 * pos.max())
        ax.set_xticks(np.arange(n), [f"joint {i + 1}" for i in range(n)])
        ax.grid(axis="x", visible=False)
        ax.set_ylabel(LABELS["sup_abs_e_settled"])
        ax.set_title("settled tracking error: last iteration (bars), iteration 1 (◇)")
        if marker is not None:  # there are runs
            handles.append(marker)
            names.append("iteration 1")
        # matplotlib's stubs take Artists only; its legend draws a BarContainer (its default handler map has one)
        fig.legend(cast(list[Artist], handles), names, loc="outside upper center", ncols=min(len(handles), 4))
        add_caption(fig, _runs_caption(views))
    return fig


COMPARE_FIGURES = {
    "convergence": (fig_compare_convergence, "Error measures against iteration, every run overlaid."),
    "settled_error": (
        fig_compare_settled,
        "Settled tracking error at the last iteration (bars) and at iteration 1 (◇).",
    ),
}


def compare_table(views: list[RunView]) -> Table:
    """One row per run: controller (oracle marked), status, iterations, step, its last-iteration error measures."""
    n = max(v.n for v in views)
    headers: list[tuple[str, ...]] = [
        ("run",),
        ("controller",),
        ("status",),
        ("iterations",),
        ("dt (s)",),
        ("t_s (s)",),
    ]
    for _metric, head in (("sup_abs_e_settled", "sup|e| t≥t_s"), ("sup_abs_ephi", "sup|eφ|")):
        headers += [(head, "rad", f"joint {i + 1}") for i in range(n)]
    headers += [("‖θ(T)‖", "N m", ""), ("config sha256",), ("file",)]
    rows = []
    for v in views:
        row = [v.label, controller_cell(v), v.status, str(v.J), f"{v.dt:g}", f"{v.t_settle:g}"]
        for metric in ("sup_abs_e_settled", "sup_abs_ephi"):
            for i in range(n):
                has = v.J and i < v.n and metric in v.data.metrics
                row.append(f"{v.data.metrics[metric][-1, i]:.2e}" if has else "–")
        row.append(f"{float(v.data.metrics['norm_theta'][-1]):.2e}" if v.J and "norm_theta" in v.data.metrics else "–")
        row += [str(v.data.attrs.get("config_sha256", ""))[:12], str(v.data.path)]
        rows.append(row)
    return Table(
        headers,
        rows,
        notes=[
            "Error measures and θ are those of each run's last finished iteration; "
            "– where a run's controller has no such measure. (oracle) marks a controller that reads the "
            "true state (and, for computed torque, a model of the plant)."
        ],
    )


@dataclass
class CompareResult:
    """What :func:`write_compare` wrote (``figures``: name to file)."""

    out_dir: Path
    markdown: Path
    html: Path
    labels: list[str]
    figures: dict[str, Path] = field(default_factory=dict)
    status_line: str | None = None
    table: Table | None = None


def default_compare_dir(paths: list[Path]) -> Path:
    """``compare-report/`` next to the first file."""
    return paths[0].parent / "compare-report"


def load_views(paths: Sequence[str | Path], labels: list[str] | None = None) -> list[RunView]:
    """Open every file (clear errors for bad ones) and label the runs.

    The files are read as :func:`~ailc_cli.storage.reader.open_run` reads them: the comparison draws metrics
    only, so no signal is read (issue 20).
    """
    if len(paths) < 2:
        raise ReportError(
            "--compare needs at least two results files. Fix: name two or more .h5 files, "
            "or drop --compare to report one run."
        )
    datas = [open_run(p) for p in paths]
    for d in datas:
        d.close()  # metrics, attributes and the config are in memory; a signal read would open its file again
    return [RunView(d, lab) for d, lab in zip(datas, resolve_labels(datas, labels), strict=True)]


def write_compare(
    paths: Sequence[str | Path],
    out_dir: str | Path | None = None,
    fmt: str = "png",
    *,
    labels: list[str] | None = None,
    dpi: int = DEFAULT_DPI,
) -> CompareResult:
    """Overlay several runs: convergence and settled-error figures, report.md/html.

    Parameters
    ----------
    paths : list of str or Path
        Two or more results files.
    out_dir : str or Path, optional
        Default ``compare-report/`` next to the first file.
    fmt : {"png", "pdf", "svg"}
    labels : list of str, optional
        One short name per file (default: each run's ``name``).
    dpi : int

    Raises
    ------
    ailc_cli.errors.ResultsFileError
        A file is missing, not HDF5, or not of the ailc layout.
    ReportError
        Fewer than two files, wrong number of labels, nothing to compare.
    """
    fmt = check_format(fmt)
    dpi = check_dpi(dpi)
    views = load_views(paths, labels)
    shown = [v for v in views if v.J]
    if not shown:
        raise ReportError("None of the results files holds a finished iteration, so there is nothing to compare.")
    out = prepare_out_dir(Path(out_dir) if out_dir is not None else default_compare_dir([Path(p) for p in paths]))
    incomplete = [v for v in views if v.status != "complete"]
    status_line = None
    if incomplete:
        status_line = (
            "Not every run completed: "
            + "; ".join(
                f"{v.label} is {v.status.upper()} with {v.J} finished iteration{'s' if v.J != 1 else ''}"
                for v in incomplete
            )
            + ". Each run is shown with the iterations its file holds."
        )
    entries, files = [], {}
    for name, (make, title) in COMPARE_FIGURES.items():
        fig = make(shown)
        target = save_figure(fig, out / f"{name}.{fmt}", fmt, dpi)
        files[name] = target
        png = target.read_bytes() if fmt == "png" else png_bytes(fig, dpi)
        entries.append(FigureEntry(name, title, target.name, png))
    table = compare_table(views)
    left_out = [v.label for v in views if not v.J]
    if left_out:
        table.notes.append(f"Left out of the figures (no finished iteration): {', '.join(left_out)}.")
    doc = ReportDoc(
        title="ailc report: " + " vs ".join(shown_label(v) for v in views),
        status_line=status_line,
        intro=f"Comparison of {len(views)} runs, read from their results files.",
        sections=[Section("Runs", table=table), Section("Figures", figures=entries)],
    )
    md = out / "report.md"
    md.write_text(render_markdown(doc), encoding="utf-8")
    page = out / "report.html"
    page.write_text(render_html(doc), encoding="utf-8")
    return CompareResult(out, md, page, [v.label for v in views], files, status_line, table)
