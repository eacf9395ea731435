"""Worker processes of a local pool: how many, one BLAS thread each, and how a worker takes Ctrl-C and SIGTERM.

Shared by the two process pools ailc runs on one machine, a convergence
study's levels (:mod:`.study`) and a sweep's points
(:mod:`ailc_cli.sweep.executors.local`); it lives here, in the lower of the
two layers (the sweep builds on the study, never the other way round).

A pool's worker calls :func:`init_worker_signals` when it starts and runs
each job through :func:`run_interruptible`. While a job runs, SIGINT or
SIGTERM raises ``KeyboardInterrupt`` in it, so the run marks its file
``interrupted``; a second signal within :data:`DEBOUNCE_SECONDS` is ignored,
so that the terminal's SIGINT and the coordinator's do not break that write,
and a later one raises again (the first may have been swallowed by a
finalizer, where Python ignores exceptions). An idle worker ignores SIGINT
(its coordinator decides) and exits on SIGTERM.
"""

from __future__ import annotations

import os
import signal
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from typing import TypeVar

#: The thread counts of BLAS and OpenMP, pinned to 1 in every worker (the pool's processes share the cores).
THREAD_VARS = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "VECLIB_MAXIMUM_THREADS")
DEBOUNCE_SECONDS = 0.5

T = TypeVar("T")
R = TypeVar("R")

_state = {"busy": False, "last_raise": float("-inf")}


def default_workers() -> int:
    """Cores this process may use (affinity-aware where the OS tells)."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except (AttributeError, OSError):
        return max(1, os.cpu_count() or 1)


@contextmanager
def pinned_threads() -> Iterator[None]:
    """Set :data:`THREAD_VARS` to 1 in this process's environment, restoring them after.

    Workers spawned inside inherit the variables, so they hold before numpy loads its BLAS.
    """
    saved = {k: os.environ.get(k) for k in THREAD_VARS}
    os.environ.update({k: "1" for k in THREAD_VARS})
    try:
        yield
    finally:
        for k, v in saved.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v


def on_worker_signal(signum: int, frame) -> None:
    """SIGINT or SIGTERM in a worker: interrupt the running job; when idle, ignore SIGINT and exit on SIGTERM.

    A second signal within :data:`DEBOUNCE_SECONDS` of the one that interrupted the job is ignored.
    """
    if not _state["busy"]:
        if signum == signal.SIGTERM:
            raise SystemExit(128 + signum)
        return
    now = time.monotonic()
    if now - _state["last_raise"] > DEBOUNCE_SECONDS:
        _state["last_raise"] = now
        raise KeyboardInterrupt


def init_worker_signals() -> None:
    """Install :func:`on_worker_signal` for SIGINT and SIGTERM (a pool's initializer calls it)."""
    signal.signal(signal.SIGINT, on_worker_signal)
    signal.signal(signal.SIGTERM, on_worker_signal)


def run_interruptible(job: Callable[[T], R], arg: T) -> R:
    """``job(arg)`` in a worker, interruptible by a signal while it runs (see the module docstring)."""
    _state["busy"] = True
    try:
        return job(arg)
    finally:
        _state["busy"] = False
