"""Write the report of one results file: figures, report.md, report.html, metrics.csv.

:func:`write_report` is what ``ailc report FILE`` calls. It reads the file
only (the simulation is never re-run), checks every option before writing
anything, and reports a diverged, interrupted, failed or still-running run
with the iterations it holds, saying so in the first line of the page.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

from ..storage.paths import one_folder, path_state, writable_folder
from ..storage.reader import RunData, open_run
from . import diverged
from .context import ReportError, RunView
from .figures import FIGURES
from .page import FigureEntry, ReportDoc, Section, render_html, render_markdown
from .style import DEFAULT_DPI, FORMATS, png_bytes, save_figure
from .tables import metrics_csv, metrics_table, provenance_table, settings_table

MIN_DPI, MAX_DPI = 150, 1200
#: File stem of the figure of a diverged run's diverged trial (:mod:`ailc_cli.report.diverged`).
DIVERGED_FIGURE = "diverged_trial"


@dataclass
class ReportResult:
    """What :func:`write_report` wrote.

    Attributes
    ----------
    out_dir : Path
    markdown, html, csv : Path
        ``report.md``, ``report.html`` and ``metrics.csv`` in ``out_dir``.
    figures : dict of str to Path
        Figure name to file, in report order; a diverged run adds ``diverged_trial`` when its trial
        has a line to draw (empty without iterations and without one).
    iteration : int or None
        The iteration the time-signal figures show (``None`` without iterations).
    status : str
        The run's status attribute.
    status_line : str or None
        The first line of the report for a run that did not complete.
    """

    out_dir: Path
    markdown: Path
    html: Path
    csv: Path
    figures: dict[str, Path] = field(default_factory=dict)
    iteration: int | None = None
    status: str = ""
    status_line: str | None = None


def default_out_dir(path: Path) -> Path:
    """``<file stem>-report/`` next to the results file."""
    return path.parent / f"{path.stem}-report"


def check_format(fmt: str) -> str:
    """Normalize a figure format, refusing anything but png, pdf, svg."""
    f = str(fmt).lower().lstrip(".")
    if f not in FORMATS:
        raise ReportError(f"Unknown figure format '{fmt}'. Fix: pass --format png, pdf or svg.")
    return f


def check_dpi(dpi: int) -> int:
    """``dpi`` as an int, or a :class:`ReportError` outside [MIN_DPI, MAX_DPI]."""
    if not MIN_DPI <= int(dpi) <= MAX_DPI:
        raise ReportError(f"--dpi {dpi} is out of range. Fix: pass a resolution from {MIN_DPI} to {MAX_DPI}.")
    return int(dpi)


def prepare_out_dir(out_dir: Path) -> Path:
    """Create the report folder ``out_dir`` (``-o``) and return it.

    Parameters
    ----------
    out_dir : Path
        The folder to write the report into; made with its parents.

    Returns
    -------
    Path
        ``out_dir``, an existing folder that can be written into.

    Raises
    ------
    ReportError
        ``out_dir`` is an existing file.
    OutputPathError
        It cannot be made (a file above it, a missing drive, a read-only file
        system, no permission) or written into, as ``ailc run -o`` says it.
    """
    out_dir = one_folder(out_dir, "out_dir", "a report is a folder", "report")
    if path_state(out_dir) == "file":
        raise ReportError(f"Report folder '{out_dir}' exists and is not a folder. Fix: pass another -o DIR.")
    return writable_folder(out_dir, "report folder")


def build_doc(view: RunView, K: int | None, figures: list[FigureEntry], csv_name: str) -> ReportDoc:
    """The report page of one run (see :mod:`ailc_cli.report.page`)."""
    a = view.data.attrs
    intro = (
        f"Results file {view.data.path}: {view.J} finished iteration{'s' if view.J != 1 else ''} of "
        f"T = {float(a.get('T', float('nan'))):g} s at dt = {view.dt:g} s, recorded every {view.record_dt:g} s; "
        + (f"time-signal figures show iteration {K}." if K is not None else "no time signals to show.")
    )
    table = metrics_table(view)
    if view.J:
        table.notes.append(
            f"Every metric of every iteration, per joint: [{csv_name}]({csv_name}) (definitions in spec section 10)."
        )
    metrics = Section("Per-iteration metrics", table=table)
    fig_section = Section("Figures", figures=figures)
    if not figures:
        fig_section.paragraphs.append("No figures: the file holds no finished iteration.")
    elif not view.J:
        fig_section.paragraphs.append("The file holds no finished iteration: the one figure is the diverged trial's.")
    sections = [
        Section("Provenance", table=provenance_table(view)),
        Section("Controller and plant settings", table=settings_table(view)),
    ]
    if view.data.diverged is not None:
        sections.append(Section("How it diverged", paragraphs=[diverged.describe(view.data)]))
    return ReportDoc(
        title=f"ailc report: {view.label}",
        status_line=view.status_line(),
        intro=intro,
        sections=[*sections, metrics, fig_section],
    )


def write_report(
    path: str | Path | RunData,
    out_dir: str | Path | None = None,
    fmt: str = "png",
    iteration: int | None = None,
    *,
    dpi: int = DEFAULT_DPI,
    label: str | None = None,
) -> ReportResult:
    """Write the figures and the summary of one results file.

    Parameters
    ----------
    path : str, Path or RunData
        A results file written by ``ailc run`` (or one already read, whole or by
        :func:`~ailc_cli.storage.reader.open_run`). A file is read one iteration at a
        time: the figures take the iteration they show, so the memory is one iteration's
        slice and the metrics, not the file (issue 20).
    out_dir : str or Path, optional
        Folder for the report; default ``<file stem>-report/`` next to the
        file. Created if needed; files of the same names are replaced.
    fmt : {"png", "pdf", "svg"}
        Format of the figure files (the HTML embeds PNG renditions).
    iteration : int, optional
        1-based iteration of the time-signal figures; default the last one.
    dpi : int
        Resolution of raster output, 150 to 1200.
    label : str, optional
        Run name in titles and captions (default the run's ``name``).

    Returns
    -------
    ReportResult

    Raises
    ------
    ailc_cli.errors.ResultsFileError
        The file is missing, not HDF5, or not of the ailc layout.
    ReportError
        A bad option (format, dpi, iteration out of range) or output folder.
    """
    fmt = check_format(fmt)
    dpi = check_dpi(dpi)
    if isinstance(path, RunData):
        return _write_report(path, out_dir, fmt, iteration, dpi, label)
    with open_run(path) as data:
        return _write_report(data, out_dir, fmt, iteration, dpi, label)


def _write_report(
    data: RunData, out_dir: str | Path | None, fmt: str, iteration: int | None, dpi: int, label: str | None
) -> ReportResult:
    view = RunView(data, label)
    K = view.iteration(iteration) if (iteration is not None or view.J) else None
    out = prepare_out_dir(Path(out_dir) if out_dir is not None else default_out_dir(Path(data.path)))

    entries: list[FigureEntry] = []
    files: dict[str, Path] = {}
    skipped = []
    if view.J:
        for spec in FIGURES.values():
            if not spec.available(data):  # another controller kind: it does not record what the figure reads
                skipped.append(spec.name)
                continue
            fig = spec.make(data, K, label=view.label)
            target = save_figure(fig, out / f"{spec.name}.{fmt}", fmt, dpi)
            files[spec.name] = target
            png = target.read_bytes() if fmt == "png" else png_bytes(fig, dpi)
            entries.append(FigureEntry(spec.name, spec.title, target.name, png))
    trial = data.diverged
    if trial is not None and diverged.drawable(data):
        fig = diverged.fig_diverged(data, label=view.label)
        target = save_figure(fig, out / f"{DIVERGED_FIGURE}.{fmt}", fmt, dpi)
        files[DIVERGED_FIGURE] = target
        png = target.read_bytes() if fmt == "png" else png_bytes(fig, dpi)
        entries.append(
            FigureEntry(
                DIVERGED_FIGURE,
                f"The DIVERGED trial (iteration {trial.iteration}) up to its divergence at t = {trial.time:.4g} s.",
                target.name,
                png,
            )
        )
    csv_path = out / "metrics.csv"
    csv_path.write_text(metrics_csv(view), encoding="utf-8")
    doc = build_doc(view, K, entries, csv_path.name)
    kind = str(data.attrs.get("controller_kind", "ailc_ffnn"))
    if skipped and kind != "ailc_ffnn":  # the paper's own report has every figure it can have
        note = f"Not drawn: {', '.join(skipped)}; they show signals that {kind} does not record."
        for section in doc.sections:
            if section.heading == "Figures":
                section.paragraphs.append(note)
    md = out / "report.md"
    md.write_text(render_markdown(doc), encoding="utf-8")
    page = out / "report.html"
    page.write_text(render_html(doc), encoding="utf-8")
    return ReportResult(out, md, page, csv_path, files, K, view.status, view.status_line())
