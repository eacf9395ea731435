"""Points on a Dask cluster through ``dask.distributed`` (the optional extra ``ailc[dask]``).

Workers run :func:`~ailc_cli.sweep.tasks.execute_point_detached` and return
the bytes of the point's results file (what the coordinator stores, no
more: not the in-memory iterations); the coordinator writes each point file
itself, durably, so no two processes write one file and workers need no
shared disk. A point to continue from its finished iterations ships its
unfinished file to the worker (``ships_files``). A worker that dies
mid-point (killed, out of memory) loses nothing stored: the scheduler runs
the point again on another worker (up to ``distributed.scheduler.allowed-failures``
times, then the point is ``failed`` and a resume reruns it). Every worker
needs the same ailc version installed (a worker whose ailc hashes a point
differently reports the point ``failed``). Dask is imported here only,
when the executor starts (:func:`_import_distributed`): importing this
module, or the sweep, does not import it.

The executor implements :class:`~ailc_cli.sweep.executors.base.Executor`; its
handles are ``distributed.Future``.
``--executor dask-local`` starts a :class:`distributed.LocalCluster` of
single-threaded worker processes on the loopback interface (the Nanny
already pins OMP/MKL/OpenBLAS threads to 1 through
``distributed.nanny.pre-spawn-environ``); ``--executor dask --scheduler
tcp://HOST:PORT`` connects to a running cluster.
"""

from __future__ import annotations

import logging
from types import TracebackType
from typing import TYPE_CHECKING, Any

from ...errors import AilcUserError
from ..tasks import PointResult, PointTask, execute_point_detached, store_detached
from .base import interrupted_result

if TYPE_CHECKING:
    from distributed import Future

CONNECT_TIMEOUT = "20s"


def _import_distributed():
    try:
        import distributed  # deferred: an optional extra, and slow to import; only a Dask executor needs it
    except ImportError:
        raise AilcUserError(
            "The Dask executors need dask.distributed, which is not installed. "
            "Fix: pip install 'ailc[dask]', or use the local pool (--executor local)."
        ) from None
    return distributed


class DaskExecutor:
    """Run points on a Dask cluster.

    Parameters
    ----------
    scheduler : str, optional
        Address of a running scheduler (``tcp://HOST:PORT``). Omit it to
        start a local cluster.
    workers : int
        Worker processes of the local cluster (ignored with ``scheduler``).
    in_flight_per_thread : int
        Points submitted per worker thread (1: "submitted" means "running";
        more keeps workers busy while the coordinator writes files).
    """

    ships_files = True  # the coordinator puts an unfinished point file's bytes in the task

    def __init__(self, scheduler: str | None = None, workers: int = 2, in_flight_per_thread: int = 1) -> None:
        self.scheduler = scheduler
        self.workers = workers
        self.per_thread = in_flight_per_thread
        self.capacity = 1
        self.description = ""
        self._cluster: Any = None
        self._client: Any = None
        self._distributed: Any = None

    def __enter__(self) -> DaskExecutor:
        distributed = self._distributed = _import_distributed()
        if self.scheduler is None:
            self._cluster = distributed.LocalCluster(
                n_workers=self.workers,
                threads_per_worker=1,
                processes=True,
                host="127.0.0.1",
                dashboard_address=None,
                silence_logs=logging.ERROR,
            )
            address = self._cluster.scheduler_address
        else:
            address = self.scheduler
        try:
            self._client = distributed.Client(address, timeout=CONNECT_TIMEOUT)  # default client for distributed.wait
        except (OSError, TimeoutError) as exc:
            self.__exit__(None, None, None)
            raise AilcUserError(
                f"Cannot connect to the Dask scheduler at {address} ({exc}). "
                "Fix: check the address (tcp://HOST:PORT) and that the scheduler runs."
            ) from None
        threads = sum(self._client.nthreads().values())
        if threads == 0:
            self._client.wait_for_workers(1, timeout=60)
            threads = sum(self._client.nthreads().values())
        self.capacity = max(1, threads * self.per_thread)
        where = "a local Dask cluster" if self.scheduler is None else f"the Dask cluster at {address}"
        self.description = f"{where} ({threads} worker threads)"
        return self

    def __exit__(
        self, exc_type: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None
    ) -> None:
        if self._client is not None:
            self._client.close()
            self._client = None
        if self._cluster is not None:
            self._cluster.close()
            self._cluster = None

    def submit(self, task: PointTask) -> Future:
        return self._client.submit(execute_point_detached, task, pure=False, key=f"ailc-point-{task.id}")

    def wait(self, handles: list[Future], timeout: float) -> list[Future]:
        if not handles:
            return []
        try:
            done, _ = self._distributed.wait(handles, timeout=timeout, return_when="FIRST_COMPLETED")
        except TimeoutError:
            return []
        return list(done)

    def collect(self, handle: Future, task: PointTask) -> PointResult:
        """Fetch the file's bytes and write the point file here, in the coordinator."""
        if handle.status == "cancelled":
            return interrupted_result(task)
        try:
            answer = handle.result()
        except Exception as exc:  # the task itself could not run (worker lost, unpicklable, ...)
            return PointResult(task.id, "failed", f"{type(exc).__name__} on the Dask cluster: {exc}")
        finally:
            handle.release()
        return store_detached(task, answer)

    def interrupt(self, handles: list[Future], timeout: float) -> list[Future]:
        """Cancel the submitted points; nothing of theirs was written, so none reports back."""
        if handles and self._client is not None:
            self._client.cancel(handles)
        return []
