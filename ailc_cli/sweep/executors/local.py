"""Where points run on this machine: a local pool of worker processes.

:class:`LocalExecutor` follows the executor contract,
:class:`~ailc_cli.sweep.executors.base.Executor` (a protocol); its handles
are :class:`concurrent.futures.Future`.

The local pool uses :class:`concurrent.futures.ProcessPoolExecutor` with
the ``spawn`` start method (no fork of a process that holds numba, HDF5 and
a progress-bar thread). BLAS/OpenMP threads are pinned to one per worker:
the variables are set in the environment the workers are spawned with, so
they hold before numpy loads its BLAS. On Linux each worker asks the kernel
to kill it when its coordinator dies (``PR_SET_PDEATHSIG``): a coordinator
killed with ``kill -9`` leaves no orphan still writing a point file that
the resumed sweep would then write too. A worker takes Ctrl-C and SIGTERM
as :mod:`ailc_cli.convergence.pool` says (the pool helpers a study's level
pool shares).
"""

from __future__ import annotations

import concurrent.futures as cf
import ctypes
import multiprocessing as mp
import os
import signal
import sys
from concurrent.futures.process import BrokenProcessPool
from types import TracebackType

from ...convergence.pool import THREAD_VARS, init_worker_signals, pinned_threads, run_interruptible
from ..tasks import PointResult, PointTask, execute_point
from .base import interrupted_result

# ------------------------------------------------------------ worker side
PR_SET_PDEATHSIG = 1


def die_with_parent(parent_pid: int) -> None:
    """Linux: have the kernel SIGKILL this process when ``parent_pid`` (its parent) exits.

    If the parent is already gone (it died before this call), exit now.
    Elsewhere a no-op: there an orphaned worker finishes its point first.
    """
    if not sys.platform.startswith("linux"):
        return
    try:
        libc = ctypes.CDLL(None, use_errno=True)
        libc.prctl(PR_SET_PDEATHSIG, signal.SIGKILL, 0, 0, 0)
    except (OSError, AttributeError):
        return
    if os.getppid() != parent_pid:
        os._exit(1)


def _init_worker(parent_pid: int | None = None) -> None:
    for name in THREAD_VARS:
        os.environ[name] = "1"
    init_worker_signals()
    if parent_pid is not None:
        die_with_parent(parent_pid)


def _pool_execute(task: PointTask) -> PointResult:
    return run_interruptible(execute_point, task)


# ------------------------------------------------------------- local pool
class LocalExecutor:
    """A pool of ``workers`` processes on this machine, one point per task.

    An :class:`~ailc_cli.sweep.executors.base.Executor` whose handles are the pool's futures.

    Parameters
    ----------
    workers : int
        Number of worker processes (the pool's capacity).
    start_method : str
        ``spawn`` (default) or ``forkserver``.
    """

    ships_files = False  # the workers share this machine's disk

    def __init__(self, workers: int, start_method: str = "spawn") -> None:
        if workers < 1:
            raise ValueError("workers must be at least 1")
        self.capacity = workers
        self.start_method = start_method
        self.description = f"local pool of {workers} worker processes ({start_method}, 1 BLAS thread each)"
        self._pool: cf.ProcessPoolExecutor | None = None
        self._env = pinned_threads()
        self._interrupting = False

    def _new_pool(self) -> cf.ProcessPoolExecutor:
        # spawn: the worker is a child of this process (forkserver's are children of the server)
        parent = os.getpid() if self.start_method == "spawn" else None
        return cf.ProcessPoolExecutor(
            max_workers=self.capacity,
            mp_context=mp.get_context(self.start_method),
            initializer=_init_worker,
            initargs=(parent,),
        )

    def __enter__(self) -> LocalExecutor:
        self._env.__enter__()  # workers spawn lazily, so the variables stay set while the pool lives
        self._pool = self._new_pool()
        return self

    def __exit__(
        self, exc_type: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None
    ) -> None:
        try:
            if self._pool is not None:
                self._pool.shutdown(wait=True, cancel_futures=True)
                self._pool = None
        finally:
            self._env.__exit__(None, None, None)

    def submit(self, task: PointTask) -> cf.Future:
        assert self._pool is not None, "use the executor as a context manager"
        try:
            return self._pool.submit(_pool_execute, task)
        except BrokenProcessPool:  # a worker died earlier: start a fresh pool
            self._pool.shutdown(wait=False, cancel_futures=True)
            self._pool = self._new_pool()
            return self._pool.submit(_pool_execute, task)

    def wait(self, handles: list[cf.Future], timeout: float) -> list[cf.Future]:
        done, _ = cf.wait(handles, timeout=timeout, return_when=cf.FIRST_COMPLETED)
        return list(done)

    def collect(self, handle: cf.Future, task: PointTask) -> PointResult:
        try:
            return handle.result()
        except KeyboardInterrupt:
            if task.store == "metrics":  # nothing of it was kept: a resume runs it from its first iteration
                return interrupted_result(task, "interrupted while running; store: metrics keeps no file, so it reruns")
            return interrupted_result(task, "interrupted while running; the file keeps its finished iterations")
        except BrokenProcessPool:
            if self._interrupting:  # a worker still starting when the interrupt reached it
                return interrupted_result(task, "interrupted: its worker process stopped before the point finished")
            return PointResult(task.id, "failed", "the worker process died (killed, or out of memory?)")

    def interrupt(self, handles: list[cf.Future], timeout: float) -> list[cf.Future]:
        """Stop the running points and wait up to ``timeout`` s for them to report.

        After Ctrl-C in a terminal the workers got the SIGINT too; the ones
        that have not reported within a second (the coordinator alone got
        SIGTERM, or a worker's interrupt was swallowed) get a SIGINT from here.
        """
        pool = self._pool
        self._interrupting = True
        if pool is None:
            return [h for h in handles if h.done()]
        for h in handles:
            h.cancel()
        done, running = cf.wait(handles, timeout=min(1.0, timeout))
        if running:
            for proc in list(getattr(pool, "_processes", {}).values()):  # no public handle on the workers
                try:
                    os.kill(proc.pid, signal.SIGINT)
                except (OSError, AttributeError, TypeError):
                    continue  # that worker has already exited
            done, _ = cf.wait(handles, timeout=timeout)
        return [h for h in done if not h.cancelled()]
