"""What ``ailc sweep`` does once its options are parsed (:mod:`.command`): prepare, run, print.

Apart from the command's signature so that registering the command (every
``ailc`` start, ``ailc --version`` too) loads none of the sweep's machinery.
"""

from __future__ import annotations

from pathlib import Path

import typer
from rich.console import Console
from rich.markup import escape
from rich.progress import (
    BarColumn,
    MofNCompleteColumn,
    Progress,
    TaskID,
    TextColumn,
    TimeElapsedColumn,
    TimeRemainingColumn,
)
from rich.table import Table
from rich.text import Text

from ..config.loader import parse_override, read_yaml
from ..interrupts import sigterm_as_keyboard_interrupt
from ..storage.paths import one_folder
from .converge import converge_setting
from .estimate import estimate
from .executors import default_workers, make_executor
from .lock import SweepLock
from .manifest import MANIFEST
from .options import ExecutorKind
from .plan import Point, format_values
from .prepare import Prepared, prepare_sweep
from .run import SweepEvents, run_sweep, write_summary
from .spec import SweepError, is_sweep_file, parse_threshold, spec_from_dict, spec_from_options
from .summary_columns import headline_label
from .tasks import PointResult

console = Console(highlight=False)
err_console = Console(stderr=True, highlight=False)


def _headline(final: dict[str, float], headline: str) -> str:
    """A finished point's line: its settled error (max over joints) and its kind's headline metric (sum over
    joints), when that is another metric (the paper's ``int_ephi_sq``)."""
    e = [v for k, v in final.items() if k.startswith("sup_abs_e_settled_j")]
    q = [v for k, v in final.items() if k.startswith(f"{headline}_j")] if headline != "sup_abs_e_settled" else []
    parts = []
    if e:
        parts.append(f"sup|e| t>=t_settle {max(e):.3e}")
    if q:
        parts.append(f"{headline_label(headline)} {sum(q):.3e}")
    return "  ".join(parts)


STYLE = {"complete": "green", "diverged": "red", "failed": "bold red", "interrupted": "yellow"}


class ConsoleEvents(SweepEvents):
    """Progress bar with ETA over points, and one line per finished point."""

    def __init__(self) -> None:
        self.progress = Progress(
            TextColumn("points"),
            BarColumn(),
            MofNCompleteColumn(),
            TextColumn("elapsed"),
            TimeElapsedColumn(),
            TextColumn("ETA"),
            TimeRemainingColumn(),
            console=console,
            transient=False,
        )
        self.bar: TaskID | None = None
        self.variant_keys: set[str] = set()

    def started(self, prepared: Prepared, executor_description: str) -> None:
        self.variant_keys = prepared.manifest.variant_keys
        if prepared.lazy is None:
            console.print(
                f"[bold]sweep[/] {prepared.sweep_dir}: {len(prepared.points)} points, {prepared.done} already "
                f"finished, {len(prepared.to_run)} to run on {executor_description}"
            )
        else:
            console.print(
                f"[bold]sweep[/] {prepared.sweep_dir}: {prepared.lazy.count:,} points, planned one at a time as "
                f"they run ({len(prepared.points):,} listed by the folder, {prepared.done:,} of them finished), "
                f"on {executor_description}"
            )
        self.progress.start()
        self.bar = self.progress.add_task("points", total=prepared.run_total)

    def point_finished(self, point: Point, result: PointResult, finished: int, total: int) -> None:
        style = STYLE.get(result.status, "")
        width = len(str(total))
        line = Text.assemble(
            f"[{finished:>{width}}/{total}] ",
            (f"{result.status:<11}", style),
            f" {point.id}  ",
            format_values(point.values, point.labels, self.variant_keys),
            "  ",
        )
        if result.ok:
            line.append(_headline(result.final, result.headline))
        else:
            line.append(result.message or "(no message)", style=style)
        line.append(f"  ({result.wall_time:.1f} s)")
        self.progress.console.print(line, soft_wrap=True)
        if self.bar is not None:
            self.progress.advance(self.bar)

    def stop(self) -> None:
        self.progress.stop()


def _print_skipped(prepared: Prepared) -> None:
    """The invalid points ``--skip-invalid`` leaves out, each with its reason (on stderr)."""
    shown = prepared.manifest.variant_keys
    for p in prepared.invalid:
        err_console.print(
            Text.assemble(("skipped invalid: ", "yellow"), f"[{p.describe(shown)}] {p.error}"), soft_wrap=True
        )


def _print_dry_run(prepared: Prepared, workers: int) -> None:
    if prepared.lazy is not None:
        _print_large_dry_run(prepared, workers)
        return
    manifest = prepared.manifest
    axes = list(manifest.definition.get("axes") or {})
    # a sweep with axes lists its points by their variants, then the keys no variant sets
    keys = [k for k in manifest.keys if k not in manifest.variant_keys]
    table = Table(title=f"Sweep {prepared.sweep_dir}: {len(prepared.points)} points (dry run, nothing written)")
    table.add_column("point")
    for k in [*axes, *keys]:
        table.add_column(k)
    table.add_column("state")
    run_ids = {p.id for p in prepared.to_run}
    for e in manifest.points:
        state = "to run" if e["id"] in run_ids else f"done ({e['status']})"
        cells = [e.get("labels", {}).get(a, "?") for a in axes] + [str(e["values"].get(k)) for k in keys]
        table.add_row(e["id"], *[escape(c) for c in cells], state)
    console.print(table)
    _print_skipped(prepared)
    if not prepared.to_run:
        console.print("Every point is finished; nothing to run.")
        return
    est = estimate(prepared.to_run, workers, store=manifest.definition.get("store"))
    console.print(f"{len(prepared.to_run)} points to run; {est.describe(workers)}", soft_wrap=True)


#: Points a large dry run shows: the first few, then the checked ones spread over the sweep.
DRY_RUN_SHOWN = 10


def _print_large_dry_run(prepared: Prepared, workers: int) -> None:
    """A sweep too large to list (issue 22): its count, a sample of its points, what was checked, the estimate."""
    lazy, manifest = prepared.lazy, prepared.manifest
    assert lazy is not None
    plan = prepared.plan
    checked = plan.points if plan is not None else []
    axes = list(manifest.definition.get("axes") or {})
    keys = [k for k in manifest.keys if k not in manifest.variant_keys]
    table = Table(
        title=f"Sweep {prepared.sweep_dir}: {lazy.count:,} points, {DRY_RUN_SHOWN} of them shown "
        "(dry run, nothing written)"
    )
    table.add_column("index")
    for k in [*axes, *keys]:
        table.add_column(k)
    step = max(1, len(checked) // DRY_RUN_SHOWN)
    for p in checked[::step][:DRY_RUN_SHOWN]:
        cells = [p.labels.get(a, "") for a in axes] + [str(p.values.get(k, "")) for k in keys]
        table.add_row("?" if p.index is None else f"{p.index:,}", *[escape(c) for c in cells])
    console.print(table)
    parts = " x ".join(str(n) for n in lazy.spec.part_lengths()) or "the base"
    console.print(
        f"Checked before the start: {prepared.checked} points (each value of each part once, applied to the first "
        f"point, and a random sample of combinations of {parts}), "
        f"{len(prepared.invalid)} invalid. The other points are validated and hashed as they run; an invalid one is "
        "recorded as refused (skipped_invalid in sweep.db) and the sweep goes on.",
        soft_wrap=True,
    )
    _print_skipped(prepared)
    if prepared.points:
        console.print(f"The folder lists {len(prepared.points):,} points already, {prepared.done:,} finished.")
    est = estimate(checked, workers, max(0, lazy.count - prepared.done), manifest.definition.get("store"))
    console.print(f"{est.points:,} points to run at most; {est.describe(workers)}", soft_wrap=True)


def _check_options(target, resume, grid, zip_, set_, executor, scheduler, workers) -> None:
    if resume is not None and (target is not None or grid or zip_ or set_):
        raise SweepError(
            "--resume DIR continues the sweep recorded in DIR and takes no CONFIG, --grid, --zip or "
            "--set. Fix: drop them, or re-run the full sweep command with -o DIR to add points."
        )
    if resume is None and target is None:
        raise SweepError(
            "Name a config or sweep file, or --resume DIR. "
            "Fix: e.g. ailc sweep configs/paper.yaml --grid controller.lam=5,10 -o outputs/sweep-lam."
        )
    if executor is ExecutorKind.dask and not scheduler:
        raise SweepError(
            "--executor dask needs --scheduler tcp://HOST:PORT. "
            "Fix: give the scheduler address, or use --executor dask-local for a local cluster."
        )
    if scheduler and executor is not ExecutorKind.dask:
        raise SweepError("--scheduler is only used with --executor dask. Fix: add --executor dask.")
    if workers is not None and workers < 1:
        raise SweepError(f"--workers {workers}: need at least 1. Fix: e.g. --workers 2.")


def _summary_only(resume: Path | None, target: Path | None, dry_run: bool) -> None:
    """``ailc sweep --resume DIR --summary``: the summary written from the folder's state, on demand (issue 22)."""
    if resume is None or target is not None or dry_run:
        raise SweepError(
            "--summary rewrites the summary of a sweep folder and runs nothing. Fix: pass it with --resume DIR "
            "alone (no config, no --dry-run)."
        )
    if not (resume / MANIFEST).is_file():
        raise SweepError(f"Nothing to summarise in '{resume}': it has no {MANIFEST}. Fix: name a sweep folder.")
    with SweepLock(resume, holder=lambda: ""):
        n = write_summary(resume, requeue=True)
    console.print(f"summary of {n} points: {resume / 'summary.csv'}, {resume / 'summary.h5'}", soft_wrap=True)


def run_sweep_command(
    target,
    grid,
    zip_,
    set_,
    output_text,
    workers,
    executor,
    scheduler,
    dry_run,
    skip_invalid,
    resume,
    force,
    converge,
    levels,
    ratio,
    threshold,
    max_points=None,
    summary_only=False,
    store=None,
) -> None:
    """The body of :func:`~.command.sweep_command` (its options, as parsed)."""
    if summary_only:
        _summary_only(resume, target, dry_run)
        return
    grid, zip_, set_ = grid or [], zip_ or [], set_ or []
    output = None if output_text is None else one_folder(output_text, "-o", "a sweep is a folder", "outputs/sweep-lam")
    _check_options(target, resume, grid, zip_, set_, executor, scheduler, workers)
    threshold_value = parse_threshold(threshold, "--threshold", "1e-5")
    n_workers = workers or default_workers()
    if resume is not None:
        spec, sweep_dir = None, resume
    else:
        if target is None:  # _check_options asks for one without --resume
            raise SweepError("Name a config or sweep file, or --resume DIR.")
        data = read_yaml(target)
        if is_sweep_file(data):
            if grid or zip_:
                raise SweepError(
                    f"'{target}' is a sweep file; --grid and --zip go with an experiment config. "
                    "Fix: put the values in the sweep file's grid/zip."
                )
            spec = spec_from_dict(data, str(target), target.parent)  # the file as written, checked first
            if set_:  # read as if written in the file's set (its file names relative to the file's folder)
                given = {".".join(parts): value for parts, value in map(parse_override, set_)}
                spec = spec_from_dict({**data, "set": {**(data.get("set") or {}), **given}}, str(target), target.parent)
        else:
            spec = spec_from_options(target, grid, zip_, set_)
        sweep_dir = output or (Path(spec.output) if spec.output else Path("outputs") / "sweeps" / target.stem)
    if resume is not None and output is not None and output != resume:
        raise SweepError("--resume DIR and -o name different directories. Fix: give only --resume DIR.")

    study = converge_setting(converge, levels, ratio)
    if resume is not None and study is not None:
        raise SweepError(
            "--resume DIR continues the sweep with the setting recorded in DIR. Fix: drop --converge, "
            "--levels and --ratio."
        )
    prepared = prepare_sweep(
        spec,
        sweep_dir,
        force=force,
        skip_invalid=skip_invalid,
        threshold=threshold_value,
        converge=study,
        max_points=max_points,
        store=store,
    )
    if prepared.manifest.definition.get("converge") and executor is not ExecutorKind.local:
        raise SweepError(
            "A --converge sweep runs each point's levels in the worker that writes its files, so it "
            "needs the local executor. Fix: drop --executor (and --scheduler)."
        )
    for w in prepared.warnings:
        err_console.print(Text.assemble(("warning: ", "yellow"), w), soft_wrap=True)
    if prepared.dropped:
        err_console.print(
            Text.assemble(
                ("warning: ", "yellow"),
                f"--force: {prepared.dropped} points of the old base "
                "are no longer listed in the manifest; their files stay in points/.",
            ),
            soft_wrap=True,
        )
    if dry_run:
        _print_dry_run(prepared, n_workers)
        return
    _print_skipped(prepared)

    sigterm_as_keyboard_interrupt()
    events = ConsoleEvents()
    try:
        with make_executor(executor, n_workers, scheduler) as ex:
            try:
                result = run_sweep(prepared, ex, events)
            finally:
                events.stop()
    except KeyboardInterrupt:
        counts = prepared.manifest.counts()
        done = counts.get("complete", 0) + counts.get("diverged", 0)
        total = prepared.lazy.count if prepared.lazy is not None else len(prepared.points)
        err_console.print(
            f"[yellow]sweep interrupted[/]: {done:,} of {total:,} points finished and kept; "
            f"{prepared.sweep_dir / 'sweep.db'} says which. Resume with: "
            f"ailc sweep --resume {prepared.sweep_dir}",
            soft_wrap=True,
        )
        raise
    except OSError as exc:  # the coordinator's own writes: a full disk, a folder made read-only, ...
        raise SweepError(
            f"The sweep stopped: cannot write in '{prepared.sweep_dir}' ({exc}). Every point that "
            "finished before is kept in its file. Fix: free disk space or restore write access, then "
            f"ailc sweep --resume {prepared.sweep_dir}."
        ) from None
    _print_result(result)
    if result.exit_code:
        raise typer.Exit(code=result.exit_code)


def _print_result(result) -> None:
    counts = result.manifest.counts()
    text = ", ".join(f"{n} {s}" for s, n in sorted(counts.items()))
    console.print(
        f"[bold]done[/]: {text}; summary: {result.sweep_dir / 'summary.csv'}, "
        f"{result.sweep_dir / 'summary.h5'}; state: {result.sweep_dir / 'sweep.db'}"
    )
    if result.failures:
        table = Table(title="Points that did not complete", title_style="bold red")
        table.add_column("point")
        table.add_column("values")
        table.add_column("status")
        table.add_column("message")
        for e in result.failures:
            table.add_row(
                e["id"],
                escape(format_values(e["values"], e.get("labels"), result.manifest.variant_keys)),
                e["status"],
                escape(e.get("message") or ""),
            )
        err_console.print(table)
        more = result.failed - len(result.failures)
        if more > 0:  # a large sweep lists the first FAILURES_LISTED; the database holds every one
            err_console.print(
                f"... and {more:,} more points that did not complete: the status and message columns of "
                f"{result.sweep_dir / 'summary.csv'} list every one",
                soft_wrap=True,
            )
