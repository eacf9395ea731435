"""``ailc report``'s CLI glue: parse options, call the library, print.

Registered in :mod:`ailc_cli.cli` behind ``user_errors``, so every
:class:`~ailc_cli.errors.AilcUserError` (a bad file, a bad option) becomes a
one-paragraph message and exit code 2, without a traceback. The library
modules (and matplotlib) are imported only when the command runs: the CLI
imports this module for every command, ``ailc --version`` included.
"""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer
from rich import box
from rich.console import Console
from rich.measure import Measurement
from rich.table import Table as RichTable
from rich.text import Text

from ..errors import AilcUserError
from ..storage.paths import one_folder

console = Console(highlight=False)
err_console = Console(stderr=True, highlight=False)

PathsArg = Annotated[
    list[Path],
    typer.Argument(
        help="Results file(s) written by 'ailc run' (or one sweep folder holding sweep.yaml).", show_default=False
    ),
]


def print_table(table, out: Console | None = None) -> None:
    """Print a :class:`ailc_cli.report.tables.Table` without wrapping its cells."""
    out = out or console
    rt = RichTable(box=box.SIMPLE_HEAD, show_edge=False, pad_edge=False)
    lines = max(len(h) for h in table.headers)
    previous: tuple[str, ...] = ()
    for k, head in enumerate(table.headers):
        head = tuple(head) + ("",) * (lines - len(head))
        # a metric's name and unit only over its first joint column, to keep the table narrow
        shown = head if len(head) < 3 or head[:2] != previous[:2] else ("", "", *head[2:])
        previous = head
        rt.add_column("\n".join(shown), justify="left" if k == 0 or not table.numeric else "right", no_wrap=True)
    for row in table.rows:
        rt.add_row(*row)
    saved = out.width
    out.width = max(saved, Measurement.get(out, out.options.update_width(100_000), rt).maximum)
    try:  # a narrow terminal wraps the long lines; rich would otherwise cut the numbers
        out.print(rt, markup=False)
    finally:
        out.width = saved
    for note in table.notes:
        out.print(note, markup=False, style="dim", soft_wrap=True)


def _warn(text: str) -> None:
    err_console.print(Text.assemble(("warning: ", "bold yellow"), text), soft_wrap=True)


def is_sweep_folder(path: Path) -> bool:
    """A folder holding a sweep manifest (``sweep.yaml``)."""
    return path.is_dir() and (path / "sweep.yaml").is_file()


def _check_sweep_options(paths: list[Path], iteration: int | None, compare: bool, label: list[str] | None) -> None:
    """Refuse the options that have no meaning for a sweep folder (one paragraph each)."""
    folder = next(p for p in paths if is_sweep_folder(p))
    if len(paths) > 1 or compare:
        raise AilcUserError(
            f"'{folder}' is a sweep folder, and a sweep is reported on its own: its report already compares "
            "every point. Fix: run 'ailc report' on the sweep folder alone (without --compare), or compare "
            f"chosen points with 'ailc report --compare {folder}/points/<id>.h5 ...'."
        )
    if iteration is not None:
        raise AilcUserError(
            f"--iteration selects the time signals of one run, and the report of sweep folder '{folder}' shows "
            "each point's final iteration and the convergence over all iterations, no time signals. Fix: drop "
            f"--iteration, or report one point with 'ailc report {folder}/points/<id>.h5 --iteration N'."
        )
    if label:
        raise AilcUserError(
            f"--label names runs in the legends of a single or --compare report; the figures of sweep folder "
            f"'{folder}' label each point by its swept values. Fix: drop --label."
        )


def _report_sweep(
    folder: Path, output: Path | None, fmt: str, table_only: bool, dpi: int, iterations_to: float | None = None
) -> None:
    # deferred, as in _single: the table alone does not load matplotlib
    if table_only:  # the points table; a sampled sweep's quantiles and sensitivity tables after it
        from .sweep_sample_stats import sweep_report_tables

        for k, (title, table) in enumerate(sweep_report_tables(folder)):
            if k:  # the points table is printed as before, untitled; the others under their report.md section's title
                console.print(f"\n{title}", style="bold", markup=False, soft_wrap=True)
            print_table(table)
        return
    from .sweep import report_sweep  # matplotlib, for the figures

    out = report_sweep(folder, output, fmt, dpi, iterations_to)
    console.print(f"sweep report: {out}")


def report_command(
    paths: PathsArg,
    output_text: Annotated[
        str | None,  # as typed: Path("") would be the current directory (refused)
        typer.Option(
            "-o",
            "--output",
            help="Report folder (default: <file stem>-report/ next to the file; "
            "with --compare, compare-report/ next to the first file).",
        ),
    ] = None,
    fmt: Annotated[str, typer.Option("--format", help="Figure files: png, pdf or svg.")] = "png",
    iteration: Annotated[
        int | None,
        typer.Option(
            "--iteration",
            help="Iteration shown by the time-signal figures (1-based; default the last). "
            "The paper shows 5. Not for a sweep folder.",
        ),
    ] = None,
    table_only: Annotated[
        bool,
        typer.Option(
            "--table-only",
            help="Only print the per-iteration metrics table (a sweep folder: the points table, and for a sampled "
            "sweep the quantiles and Spearman sensitivity tables of its report); write no files.",
        ),
    ] = False,
    compare: Annotated[
        bool,
        typer.Option("--compare", help="Overlay several runs in one figure set (results files, not a sweep folder)."),
    ] = False,
    label: Annotated[
        list[str] | None,
        typer.Option(
            "--label",
            help="Short name of a run in legends, one per file in order (default: the config's name). "
            "Repeatable. Not for a sweep folder.",
        ),
    ] = None,
    dpi: Annotated[int, typer.Option("--dpi", help="Resolution of raster figures (150 to 1200).")] = 150,
    iterations_to: Annotated[
        str | None,
        typer.Option(
            "--iterations-to",
            help="Sweep folders: threshold (rad) of iterations_to, the iterations until the "
            "settled error is below it on every joint (default the sweep file's, else 1e-3).",
        ),
    ] = None,
) -> None:
    """Figures of the paper and a one-page summary (report.md, report.html) of a results file.

    Reads only the file; the simulation is never re-run. A diverged,
    interrupted or unfinished run is reported with the iterations it holds.
    """
    output = None if output_text is None else one_folder(output_text, "-o", "a report is a folder", "report")
    if any(is_sweep_folder(p) for p in paths):
        _check_sweep_options(paths, iteration, compare, label)
        # deferred: the sweep file's module loads the config schema (pydantic), which only a sweep folder needs
        from ..sweep.spec import parse_threshold

        _report_sweep(paths[0], output, fmt, table_only, dpi, parse_threshold(iterations_to, "--iterations-to", "1e-3"))
        return
    if iterations_to is not None:
        raise AilcUserError(
            "--iterations-to sets the threshold of a sweep report's comparison table; a results file's report "
            "has no such table. Fix: drop --iterations-to, or report the sweep folder."
        )
    if compare:
        if iteration is not None:
            raise AilcUserError(
                "--iteration applies to the report of one run; the --compare figures show "
                "every iteration. Fix: drop --iteration."
            )
        _compare(paths, output, fmt, label, table_only, dpi)
        return
    if len(paths) > 1:
        raise AilcUserError(
            f"{len(paths)} results files given without --compare. Fix: add --compare to "
            "overlay them, or run 'ailc report' once per file."
        )
    if label and len(label) > 1:
        raise AilcUserError(f"{len(label)} --label given for one results file. Fix: give at most one.")
    _single(paths[0], output, fmt, iteration, label[0] if label else None, table_only, dpi)


def _single(
    path: Path, output: Path | None, fmt: str, iteration: int | None, label: str | None, table_only: bool, dpi: int
) -> None:
    # deferred (see the module docstring): h5py, and matplotlib through .build, load when a report is made; the
    # file is read (and a damaged one refused) before matplotlib's second of import
    from ..config.plugins import load_recorded
    from ..storage.reader import open_run

    with open_run(path) as data:  # one iteration at a time: the figures read the iteration they show (issue 20)
        # deferred: matplotlib (through .build), after the file is known to be readable
        from .build import write_report
        from .context import RunView
        from .tables import metrics_table

        for note in load_recorded(data.attrs.get("plugins")):  # the kinds the file was made with (issue 21)
            _warn(note)
        view = RunView(data, label)
        if table_only:
            status = view.status_line()
            if status:
                _warn(status)
            print_table(metrics_table(view))
            return
        result = write_report(data, output, fmt, iteration, dpi=dpi, label=label)
        if result.status_line:
            _warn(result.status_line)
        print_table(metrics_table(view))
    n = len(result.figures)
    what = f"{n} figure{'s' if n != 1 else ''} ({fmt})" if result.figures else "no figures (no finished iteration)"
    if "diverged_trial" in result.figures:
        what += ": the diverged trial's" if n == 1 else ", the diverged trial's among them"
    shown = f", time signals at iteration {result.iteration}" if result.iteration is not None else ""
    console.print(
        f"report: {result.markdown}, {result.html.name}, {result.csv.name}, {what}{shown}", markup=False, soft_wrap=True
    )


def _compare(
    paths: list[Path], output: Path | None, fmt: str, labels: list[str] | None, table_only: bool, dpi: int
) -> None:
    from .compare import compare_table, load_views, write_compare  # deferred: matplotlib, as in _single

    if table_only:
        print_table(compare_table(load_views(paths, labels)))
        return
    result = write_compare(paths, output, fmt, labels=labels, dpi=dpi)
    if result.status_line:
        _warn(result.status_line)
    if result.table is not None:
        print_table(result.table)
    console.print(
        f"comparison report: {result.markdown}, {result.html.name}, {len(result.figures)} figures ({fmt})",
        markup=False,
        soft_wrap=True,
    )
