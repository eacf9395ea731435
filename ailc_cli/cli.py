"""The ``ailc`` command line: a thin typer shell over the library.

Commands hand their work to library functions and only format. Every
:class:`~ailc_cli.errors.AilcUserError` becomes a one-paragraph message on
stderr and exit code 2, without a traceback; Ctrl-C (or SIGTERM) during a
run leaves the results file marked ``interrupted`` and exits with 130.
"""

from __future__ import annotations

# Deferred imports: each command imports what it uses, inside its function, so that `ailc --version`,
# `ailc schema`, `ailc report` and `ailc export` load neither numba nor the engine (start-up time;
# tests/test_cheap_commands.py).
import functools
from collections.abc import Callable
from pathlib import Path
from typing import Annotated

import typer
from rich.console import Console
from rich.table import Table
from rich.text import Text

from .errors import AilcUserError
from .interrupts import ignore_from_now, sigterm_as_keyboard_interrupt

app = typer.Typer(
    help="Adaptive iterative learning control experiments for robot manipulators.",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
)
console = Console(highlight=False)
err_console = Console(stderr=True, highlight=False)

ConfigArg = Annotated[Path, typer.Argument(help="Experiment config (YAML).", show_default=False)]
SetOpt = Annotated[
    list[str] | None,
    typer.Option("--set", help="Override a config value: path.to.key=value (YAML value). Repeatable."),
]


#: Set by :func:`entry`, the console script: only a process of its own may ignore signals once a command ends
#: (the wrapper also runs inside notebooks and test runners, through the library and typer's ``CliRunner``).
_console_script = False


#: What an interrupted command left, by command (the function's name); the default is a run's or a sweep's.
INTERRUPTED = {
    "export": "the previous export, if any, is as it was (the new one is written whole before it replaces it).",
    "report_command": "the report folder may hold part of the new report; run the command again.",
}


def user_errors(func: Callable) -> Callable:
    """Turn user errors into exit code 2 and interrupts into 130, without tracebacks."""
    interrupted = INTERRUPTED.get(func.__name__, "everything finished so far was kept on disk.")

    @functools.wraps(func)
    def wrapper(*args, **kwargs):
        try:
            try:
                return func(*args, **kwargs)
            finally:
                if _console_script:  # the command is over, however it ended: only printing and teardown are left
                    ignore_from_now()
        except AilcUserError as exc:
            err_console.print(Text.assemble(("error: ", "bold red"), str(exc)), soft_wrap=True)
            raise typer.Exit(code=exc.exit_code) from None
        except KeyboardInterrupt:
            err_console.print(f"[yellow]interrupted[/]: {interrupted}")
            raise typer.Exit(code=130) from None
        except OSError as exc:  # the output's disk or folder, if it is one of those (otherwise a bug: traceback)
            from .storage.commit import storage_error

            err = storage_error(exc, Path(getattr(exc, "filename", None) or "the output"))
            if err is None:
                raise
            err_console.print(Text.assemble(("error: ", "bold red"), str(err)), soft_wrap=True)
            raise typer.Exit(code=err.exit_code) from None

    return wrapper


def _version(value: bool) -> None:
    if value:
        from .storage.provenance import ailc_version, git_commit

        commit = git_commit()
        console.print(f"ailc {ailc_version()}" + (f" ({commit})" if commit else ""))
        raise typer.Exit()


@app.callback()
def main(
    version: Annotated[
        bool, typer.Option("--version", callback=_version, is_eager=True, help="Print the version.")
    ] = False,
) -> None:
    """Adaptive iterative learning control experiments (see README.md)."""


def _warn(issue) -> None:
    err_console.print(Text.assemble(("warning: ", "yellow"), str(issue)), soft_wrap=True)


def _fmt(x: float) -> str:
    return f"{x:.3e}"


# ------------------------------------------------------------------ validate
@app.command()
@user_errors
def validate(config: ConfigArg, set_: SetOpt = None) -> None:
    """Check a config: print it resolved, with poles, matching, rule count and memory.

    Exit code 0 if the config can run, 2 if not.
    """
    from .config import config_to_yaml, diagnose, resolve
    from .config.diagnostics import format_polynomial
    from .config.loader import apply_overrides, config_from_dict, read_yaml, resolve_references
    from .errors import ConfigError

    raw = apply_overrides(read_yaml(config), set_ or [])
    raw = resolve_references(raw, Path(config).parent, str(config))
    cfg = config_from_dict(raw, str(config))
    d = diagnose(cfg)
    if d.ok:
        console.print("[bold]Resolved config[/]")
        console.print(config_to_yaml(resolve(cfg)), markup=False)
    console.print("[bold]Diagnostics[/]")
    from .controllers import controller_kind, is_oracle
    from .scenarios import scenario_summary

    oracle = ""
    if is_oracle(cfg):
        model = " and a model of the plant" if controller_kind(cfg.controller.kind).model_torque else ""
        oracle = f" (an ORACLE: reads the true plant state{model})"
    console.print(
        f"  plant:                   {cfg.plant.kind}, {cfg.n_joints} joints; controller: {cfg.controller.kind}"
        f"{oracle}",
        markup=False,
    )
    for label, value in d.plant_lines:  # the plant kind's own (a URDF robot's joints, masses, cond(M))
        console.print(f"  {label + ':':<24} {value}", markup=False)
    from .config.plugins import describe

    for line in describe(cfg.plugins):  # trust is explicit: loading a plugin ran its code (issue 21)
        console.print(f"  plugin:                  {line}", markup=False)
    scen = scenario_summary(cfg)
    if scen:
        console.print(f"  scenarios (B4):          {scen}", markup=False)
    if d.ac_poles is not None:  # the observer checks of the paper's controller (other kinds have none)
        p, q = d.observer_polynomial, d.target_polynomial
        # the paper's check fills these in together
        assert d.ao_poles is not None and p is not None and q is not None and d.matched_Ko is not None
        console.print(f"  poles of Ac (joint 1):   {d.ac_poles.round(4).tolist()}")
        console.print(f"  poles of Ao (joint 1):   {d.ao_poles.round(4).tolist()}")
        console.print(f"  observer polynomial:     {format_polynomial(p)}")
        console.print(f"  l(s) L(s):               {format_polynomial(q)}")
        console.print(
            f"  matching condition:      {'holds' if d.matching_holds else 'VIOLATED'}"
            f" (matched Ko = [{d.matched_Ko[0]:g}, {d.matched_Ko[1]:g}])"
        )
    if d.n_rules is not None:
        console.print(f"  FNN rules:               {d.n_rules}")
    for label, value in d.kind_lines:
        console.print(f"  {label + ':':<24} {value}", markup=False)
    if d.memory_bytes is not None:
        assert d.file_bytes_uncompressed is not None  # estimated with the memory
        console.print(f"  steps per iteration:     {d.n_steps} (dt = {cfg.simulation.dt:g} s), samples {d.n_samples}")
        console.print(
            f"  memory for the run:      {d.memory_bytes / 2**20:.1f} MiB;"
            f" results file <= {d.file_bytes_uncompressed / 2**20:.1f} MiB before compression"
        )
        from .config.cost import run_cost

        console.print(f"  time for the run:        {run_cost(cfg).describe_time()}", markup=False)
    for w in d.warnings:
        _warn(w)
    if not d.ok:
        raise ConfigError(d.errors, str(config))
    console.print("[green]runnable[/]")


# ----------------------------------------------------------------------- run
def _default_output(cfg, output: str | None) -> tuple[Path, str]:
    """The results file and where it came from, as a fix names it: -o, output.path, or the default from name."""
    from .storage.paths import one_file

    if output is not None:
        return one_file(output, "-o", "a run writes one results file", f"{cfg.name}.h5"), "-o"
    if cfg.output.path:  # a folder-like output.path is refused by the config
        return Path(cfg.output.path), "output.path (or -o)"
    return Path("outputs") / f"{cfg.name}.h5", "-o, or a shorter config name"


def _columns(cfg) -> tuple:
    """The run table's metric columns for the config's controller kind (:func:`ailc_cli.metrics.run_columns`)."""
    from .controllers import controller_kind
    from .metrics import run_columns

    return run_columns(info.name for info in controller_kind(cfg.controller.kind).metric_info)


def _iteration_row(it, columns) -> list[str]:
    m = it.metrics

    def cell(name: str, reduce) -> str:  # a metric this iteration lacks is shown as '-'
        return _fmt(float(reduce(m[name]))) if name in m else "-"

    return [str(it.j), *(cell(metric, reduce) for _, metric, reduce in columns), f"{it.wall_time:.2f}"]


def _headers(columns) -> list[str]:
    return ["iter", *(header for header, _, _ in columns), "wall s"]


WIDTHS = [5, 19, 11, 11, 11, 7]


def _line(cells: list[str]) -> str:
    return "  ".join(c.rjust(w) for c, w in zip(cells, WIDTHS, strict=True))


@app.command()
@user_errors
def run(
    config: ConfigArg,
    output: Annotated[
        str | None,  # as typed: Path() would drop the '/' that shows a folder was named (refused)
        typer.Option(
            "-o", "--output", help="Results file (default: output.path of the config, else outputs/<name>.h5)."
        ),
    ] = None,
    set_: SetOpt = None,
    check_step: Annotated[
        bool,
        typer.Option(
            "--check-step", help="Also run at dt/2 and flag the metrics that move more than simulation.step_tolerance."
        ),
    ] = False,
    overwrite: Annotated[bool, typer.Option("--overwrite", help="Replace an existing results file.")] = False,
    resume: Annotated[
        bool,
        typer.Option(
            "--resume",
            help="Continue the interrupted run in the output file (same config) from its last finished iteration.",
        ),
    ] = False,
    converge: Annotated[
        bool,
        typer.Option(
            "--converge",
            help="Step-convergence study: run at dt, dt/r, dt/r^2, ... and store the observed order, "
            "extrapolated values, GCI and verdicts.",
        ),
    ] = False,
    levels: Annotated[
        int | None,
        typer.Option(
            "--levels", help="With --converge: number of steps (at least 3) [default: 3].", show_default=False
        ),
    ] = None,
    ratio: Annotated[
        float | None,
        typer.Option(
            "--ratio",
            help="With --converge: the step is divided by this from level to level [default: 2].",
            show_default=False,
        ),
    ] = None,
    workers: Annotated[
        int | None,
        typer.Option(
            "--workers",
            help="With --converge: processes running levels at once (default: the number of cores; 1 runs them here).",
        ),
    ] = None,
    force: Annotated[
        bool,
        typer.Option(
            "--force",
            help="With --resume: continue although the file's iterations were computed by another ailc version "
            "or git commit (the file records it).",
        ),
    ] = False,
    json_: Annotated[
        bool,
        typer.Option(
            "--json",
            help="Print a JSON summary (status, path, config hash, per-iteration metrics) on stdout instead of "
            "the table; the rest goes to stderr. Also for a diverged or interrupted run.",
        ),
    ] = False,
    no_resource_check: Annotated[
        bool,
        typer.Option(
            "--no-resource-check",
            help="Run although the estimated memory or results file exceeds the memory available or the free disk "
            "(ailc validate prints the estimates).",
        ),
    ] = False,
) -> None:
    """Run an experiment and write its HDF5 results file, iteration by iteration."""
    from .config import diagnose, load_config, resolve
    from .errors import ConfigError, OutputPathError
    from .experiment import run_experiment
    from .storage.paths import check_output_path, path_state

    sigterm_as_keyboard_interrupt()  # before anything is written (commits hold both signals back)
    cfg = load_config(config, set_ or [], check=False)
    diagnostics = diagnose(cfg)
    if diagnostics.errors:
        raise ConfigError(diagnostics.errors, str(config))
    cfg = resolve(cfg)
    for w in diagnostics.warnings:
        _warn(w)
    path, where = _default_output(cfg, output)
    from .convergence.command import check_converge_options, converge_command

    check_converge_options(converge, check_step, levels, ratio, workers)
    if converge and json_:
        raise AilcUserError(
            "--json is not available with --converge (the study prints its own table). "
            "Fix: drop --json, or run the study and read its file with 'ailc export'."
        )
    out = err_console if json_ else console  # with --json, stdout carries the JSON only
    columns = _columns(cfg)
    if converge:  # the study's own module (ailc_cli.convergence) does the rest
        return converge_command(
            cfg,
            path,
            levels=levels,
            ratio=ratio,
            workers=workers,
            overwrite=overwrite,
            resume=resume,
            console=console,
            err_console=err_console,
            print_row=lambda it: console.print(_line(_iteration_row(it, columns)), markup=False),
            header=_line(_headers(columns)),
            check_resources=not no_resource_check,
        )
    if resume and overwrite:
        raise AilcUserError("--resume continues a file and --overwrite replaces it. Fix: pass one of them.")
    if force and not resume:
        raise AilcUserError(
            "--force only lets --resume continue a file made by other code. Fix: add --resume, or drop --force."
        )
    if resume and path_state(path, f"choose a shorter path with {where}.") == "folder":
        raise OutputPathError(
            f"--resume: '{path}' is a folder, not a results file. Fix: name the interrupted .h5 file with -o."
        )
    if resume and not path.exists():
        raise AilcUserError(f"--resume: there is no '{path}' to continue. Fix: name the interrupted file with -o.")
    if not resume:
        check_output_path(path, overwrite, where)  # refuse before spending any time
    out.print(
        f"[bold]{cfg.name}[/]: {cfg.simulation.iterations} iterations of T = {cfg.simulation.T:g} s, "
        f"dt = {cfg.simulation.dt:g} s, record_dt = {cfg.simulation.record_dt:g} s -> {path}"
    )
    from .config.cost import run_cost

    out.print(f"  estimate: {run_cost(cfg, check_step=check_step).describe()}", markup=False, soft_wrap=True)
    out.print(_line(_headers(columns)), markup=False)
    previous = _file_identity(path) if overwrite else None  # the file --overwrite replaces at its first commit
    try:
        with _TrialProgress(cfg, out) as bar:
            summary = run_experiment(
                cfg,
                path,
                check_step_too=check_step,
                overwrite=overwrite,
                resume=resume,
                force=force,
                on_iteration=lambda it: bar.finished(_line(_iteration_row(it, columns))),
                progress=bar.update,
                check_resources=not no_resource_check,
            )
    except KeyboardInterrupt:
        if json_ and previous is not None and _file_identity(path) == previous:
            _print_unwritten_json(  # the previous file, untouched: its summary is another run's
                cfg,
                path,
                f"interrupted before the first iteration was committed; '{path}' is the previous file, untouched "
                "(--overwrite replaces it only at the first commit)",
            )
        elif json_ and path.exists():
            _print_json(path)  # the file says interrupted, with what it kept
        elif json_:
            _print_unwritten_json(cfg, path, "interrupted before the results file was made; nothing was written")
        raise
    if summary.status == "diverged":
        err_console.print(
            f"[bold red]{summary.message}[/]; the file keeps the {summary.iterations_completed} finished iterations."
        )
    if summary.step_check is not None:
        _print_step_check(summary.step_check, out)
        from .convergence.command import print_marked_table

        print_marked_table(out, path)
    out.print(f"status: {summary.status}; results: {path}")
    if json_:
        _print_json(path)
    if summary.status != "complete":
        raise typer.Exit(code=1)


def _file_identity(path: Path) -> tuple[int, int, int, int] | None:
    """Device, inode, size and modification time of ``path`` (``None`` if absent): a replaced file differs."""
    try:
        st = path.stat()
    except OSError:
        return None
    return (st.st_dev, st.st_ino, st.st_size, st.st_mtime_ns)


def _print_unwritten_json(cfg, path: Path, message: str) -> None:
    """The JSON summary of a run interrupted before anything of it was on disk (no file, or --overwrite's old one)."""
    import json

    from .storage.run_summary import unwritten_summary

    typer.echo(json.dumps(unwritten_summary(cfg, path, "interrupted", message), indent=2, allow_nan=False))


def _print_json(path: Path) -> None:
    """The results file's summary (:func:`ailc_cli.storage.run_summary.results_summary`) as one JSON document."""
    import json

    from .storage.run_summary import results_summary

    typer.echo(json.dumps(results_summary(path), indent=2, allow_nan=False))


class _TrialProgress:
    """A progress bar inside the trial being simulated (on a terminal only); finished rows print above it."""

    def __init__(self, cfg, out: Console | None = None) -> None:
        from rich.progress import BarColumn, Progress, TextColumn, TimeRemainingColumn

        out = out or console

        self.T = cfg.simulation.T
        self.progress = Progress(
            TextColumn("  trial {task.fields[j]}"),
            BarColumn(),
            TextColumn("t = {task.fields[t]} s"),
            TimeRemainingColumn(),
            console=out,
            transient=True,
            disable=not out.is_terminal,
        )
        self.task = self.progress.add_task("trial", total=self.T, j="-", t="0")

    def __enter__(self) -> _TrialProgress:
        self.progress.start()
        return self

    def __exit__(self, *exc) -> None:
        self.progress.stop()

    def update(self, j: int, t: float) -> None:
        self.progress.update(self.task, completed=t, j=str(j), t=f"{t:.2f}")

    def finished(self, row: str) -> None:
        self.progress.console.print(row, markup=False)
        self.progress.update(self.task, completed=0.0, t="0")


def _print_step_check(check, console: Console = console) -> None:
    table = Table(
        title=f"Step check: dt = {check.dt:g} s against dt/2 = {check.dt_fine:g} s (tolerance {check.tolerance:g})"
    )
    table.add_column("metric")
    table.add_column("relative change", justify="right")
    table.add_column("")
    for name, value in check.relative_change.items():
        flagged = value > check.tolerance
        table.add_row(name, f"{value:.2e}", "[red]STEP-SENSITIVE[/]" if flagged else "[green]ok[/]")
    console.print(table)
    if check.flagged:
        console.print(
            "[yellow]Metrics marked STEP-SENSITIVE moved more than the tolerance when the step was halved: "
            "do not report them at this step (spec 9: under sign switching ephi, u and theta converge "
            "only at steps far below tau).[/]"
        )
    if check.status_fine != "complete":
        console.print(f"[red]The dt/2 run ended '{check.status_fine}'.[/]")


# -------------------------------------------------------------------- export
@app.command("export")
@user_errors
def export(
    source: Annotated[
        Path,
        typer.Argument(help="Results file of 'ailc run', or a sweep folder (its summary table).", show_default=False),
    ],
    fmt: Annotated[
        str,
        typer.Option(
            "--format",
            "-f",
            help="mat (MATLAB, scipy.io.savemat), csv (a folder: a file per iteration, metrics.csv, meta.json) or npz.",
        ),
    ] = "mat",
    iteration: Annotated[str, typer.Option("--iteration", help="1-based iteration to export, or 'all'.")] = "all",
    output: Annotated[
        str | None,  # as typed: Path() would drop the '/' that shows a folder was named
        typer.Option(
            "-o",
            "--output",
            help="Output file (.mat/.npz) or folder (csv); default next to the source.",
            show_default=False,
        ),
    ] = None,
    overwrite: Annotated[bool, typer.Option("--overwrite", help="Replace an existing export.")] = False,
) -> None:
    """Export a results file (signals, metrics, parameters, units, config, provenance) to MATLAB, CSV or npz."""
    from .export import export_results

    result = export_results(source, fmt, iteration, output, overwrite=overwrite)
    for note in result.notes:
        _warn(note)
    if result.status == "sweep":
        console.print(f"sweep summary ({result.message}) -> {result.output}")
        return
    what = f"{len(result.iterations)} iteration{'s' if len(result.iterations) != 1 else ''}" + (
        " and the diverged trial" if result.diverged else ""
    )
    line = f"status: {result.status}" + (f" ({result.message})" if result.message else "")
    if result.status != "complete":
        err_console.print(f"[yellow]{line}[/]: exported what the file holds.", soft_wrap=True)
    else:
        console.print(line, soft_wrap=True)
    console.print(f"exported {what} -> {result.output}", soft_wrap=True)


# -------------------------------------------------------------------- schema
@app.command("schema")
@user_errors
def schema(
    file_type: Annotated[str, typer.Argument(help="experiment, sweep or robot.")] = "experiment",
    write: Annotated[
        Path | None,
        typer.Option(
            "--write",
            help="Instead of printing: write every type's <type>.schema.json (shipped kinds only) into this "
            "folder, e.g. configs/schemas.",
            show_default=False,
        ),
    ] = None,
) -> None:
    """Print the JSON Schema of a config file type (for editors: yaml-language-server, VS Code)."""
    from .json_schema import schema_text, write_schemas

    if write is not None:
        try:
            for p in write_schemas(write):
                err_console.print(f"wrote {p}")
        except OSError as exc:
            raise AilcUserError(
                f"Cannot write the schemas into '{write}' ({exc.strerror or exc}). Fix: name a folder you can write to."
            ) from None
        return
    # the shipped files' text (sorted keys): `ailc schema sweep > configs/schemas/sweep.schema.json` is --write's
    typer.echo(schema_text(file_type), nl=False)


# --------------------------------------------------------------------- sweep
from .sweep.command import sweep_command  # noqa: E402

app.command("sweep")(user_errors(sweep_command))


# -------------------------------------------------------------------- report
from .report.command import report_command  # noqa: E402

app.command("report")(user_errors(report_command))


def entry() -> None:
    """The ``ailc`` console script: the app, then a teardown that a late Ctrl-C or SIGTERM cannot disturb.

    The command itself handles interrupts (exit 130, the file marked
    ``interrupted``). Once it has returned, or exited, everything is on disk
    and the process only prints and tears down, so the signals are ignored
    from then on (:func:`ailc_cli.interrupts.ignore_from_now`): first inside
    :func:`user_errors`, where a signal that comes during that call is
    still an orderly exit 130, and again here, for commands without it.
    Tested by ``tests/test_interrupt.py``.
    """
    global _console_script
    _console_script = True
    try:
        app()
    finally:
        ignore_from_now()


if __name__ == "__main__":  # pragma: no cover
    entry()
