"""``ailc sweep``'s CLI glue: the command's options; :mod:`.console` prepares, runs and prints.

Registered in :mod:`ailc_cli.cli` as ``app.command("sweep")(user_errors(sweep_command))``,
so a :class:`~ailc_cli.errors.AilcUserError` exits 2 without a traceback and
Ctrl-C exits 130.
"""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from .options import ExecutorKind, StoreKind


def sweep_command(
    target: Annotated[
        Path | None,
        typer.Argument(
            help="Experiment config (with --grid/--zip) or sweep file (a YAML with a top-level 'base:').",
            show_default=False,
            metavar="CONFIG_OR_SWEEPFILE",
        ),
    ] = None,
    grid: Annotated[
        list[str] | None,
        typer.Option(
            "--grid",
            help="Swept key and its values: path.to.key=v1,v2,... (YAML values; list values in brackets). "
            "Repeatable; the points are the Cartesian product.",
        ),
    ] = None,
    zip_: Annotated[
        list[str] | None,
        typer.Option("--zip", help="Like --grid, but all --zip keys advance together (one group; equal lengths)."),
    ] = None,
    set_: Annotated[
        list[str] | None,
        typer.Option("--set", help="Override a base config value: path.to.key=value (YAML value). Repeatable."),
    ] = None,
    output_text: Annotated[
        str | None,  # as typed: Path("") would be the current directory (refused)
        typer.Option(
            "-o", "--output", help="Sweep directory (default: the sweep file's output, else outputs/sweeps/<name>)."
        ),
    ] = None,
    workers: Annotated[
        int | None,
        typer.Option("--workers", help="Worker processes (default: the number of cores); 1 runs in this process."),
    ] = None,
    executor: Annotated[
        ExecutorKind,
        typer.Option(
            "--executor",
            help="local: a process pool; dask: a running Dask cluster (--scheduler); "
            "dask-local: a distributed.LocalCluster of --workers processes.",
        ),
    ] = ExecutorKind.local,
    scheduler: Annotated[
        str | None, typer.Option("--scheduler", help="Dask scheduler address tcp://HOST:PORT (with --executor dask).")
    ] = None,
    dry_run: Annotated[
        bool,
        typer.Option(
            "--dry-run",
            help="List the points (a sample of them above 1000) with an estimate of CPU time (steps x a measured "
            "cost per step), disk and memory; run nothing.",
        ),
    ] = False,
    skip_invalid: Annotated[
        bool,
        typer.Option("--skip-invalid", help="Run the valid points when some are invalid (default: refuse to start)."),
    ] = False,
    resume: Annotated[
        Path | None,
        typer.Option(
            "--resume",
            help="Continue the sweep recorded in this directory: interrupted points continue from their "
            "finished iterations, missing or corrupted ones are rerun.",
        ),
    ] = None,
    force: Annotated[
        bool,
        typer.Option(
            "--force",
            help="Accept a base config that differs from the one the directory was made with, or robot and table "
            "files edited since it recorded them (the points that read them are rerun).",
        ),
    ] = False,
    converge: Annotated[
        bool,
        typer.Option(
            "--converge",
            help="Run each point's step-convergence study (ailc run --converge); the summary gains "
            "extrapolated values, GCIs and verdicts.",
        ),
    ] = False,
    levels: Annotated[
        int | None, typer.Option("--levels", help="With --converge: steps per study [default: 3].", show_default=False)
    ] = None,
    ratio: Annotated[
        float | None,
        typer.Option("--ratio", help="With --converge: step ratio between levels [default: 2].", show_default=False),
    ] = None,
    threshold: Annotated[
        str | None,
        typer.Option(
            "--threshold",
            help="Threshold of first_iter_<headline>_below, the headline metric of each point's controller kind "
            "summed over joints (int_ephi_sq for ailc_ffnn, sup_abs_e_settled for the others) [default: the sweep "
            "file's, else the headline's: 1e-5 for int_ephi_sq, 1e-3 rad for sup_abs_e_settled].",
            show_default=False,
        ),
    ] = None,
    summary_only: Annotated[
        bool,
        typer.Option(
            "--summary",
            help="With --resume DIR: rewrite DIR/summary.csv and summary.h5 from the folder's state and point "
            "files (streamed, under the folder's lock), and run nothing.",
        ),
    ] = False,
    max_points: Annotated[
        int | None,
        typer.Option(
            "--max-points",
            min=1,
            help="Refuse a sweep of more points than this, before planning it [default: the sweep file's "
            "max_points, else 10000000].",
            show_default=False,
        ),
    ] = None,
    store: Annotated[
        StoreKind | None,
        typer.Option(
            "--store",
            help="What each point keeps. full: its HDF5 results file; metrics: no file, only its per-iteration "
            "metrics (small points cost their simulation and a few ms). metrics gives up: an unfinished point "
            "reruns from its first iteration instead of continuing; --converge (refused); report figures that "
            "need signals; the summary's file column; scripts that read point files "
            "(scripts/compare_step_check.py) [default: the sweep file's store, else the folder's, else full].",
            show_default=False,
        ),
    ] = None,
) -> None:
    """Run a grid of experiments, one HDF5 file per point, with a manifest and a summary table.

    Re-running the same command (or --resume DIR) skips finished points and
    continues interrupted ones. One sweep at a time per directory (a lock).
    Exit code 0 if every point completed, 1 if some diverged or failed, 2 for
    bad input or a directory in use (nothing runs), 130 on Ctrl-C or SIGTERM
    (finished points and iterations are kept).
    """
    # deferred (start-up time): the sweep's machinery loads the config schema, h5py and numpy
    from .console import run_sweep_command

    run_sweep_command(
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
        max_points,
        summary_only,
        store.value if store is not None else None,
    )
