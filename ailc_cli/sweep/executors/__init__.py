"""Where a sweep's points run: the executor contract, the executors ailc ships, and the choice between them.

- :mod:`.base`: the contract, the protocol :class:`~.base.Executor` (any object with its members is one);
- :mod:`.serial`: :class:`~.serial.SerialExecutor`, the points one by one in this process (``--workers 1``);
- :mod:`.local`: :class:`~.local.LocalExecutor`, a pool of worker processes on this machine;
- :mod:`.dask_cluster`: :class:`~.dask_cluster.DaskExecutor`, a Dask cluster (the optional extra
  ``ailc[dask]``; ``distributed`` is imported only when such an executor starts).

:func:`make_executor` is the choice ``ailc sweep --executor`` makes.
"""

from __future__ import annotations

from typing import Any

from ...convergence.pool import default_workers
from ..options import ExecutorKind
from .base import Executor, H, interrupted_result
from .dask_cluster import DaskExecutor
from .local import LocalExecutor
from .serial import SerialExecutor


def make_executor(kind: ExecutorKind, workers: int, scheduler: str | None = None) -> Executor[Any]:
    """The executor of ``--executor KIND`` (not entered yet).

    ``local``: this process with one worker, else a pool of ``workers``
    processes; ``dask``: the running cluster at ``scheduler``;
    ``dask-local``: a local Dask cluster of ``workers`` processes.
    """
    if kind is ExecutorKind.local:
        return SerialExecutor() if workers == 1 else LocalExecutor(workers)
    return DaskExecutor(scheduler=scheduler if kind is ExecutorKind.dask else None, workers=workers)


__all__ = [
    "DaskExecutor",
    "Executor",
    "ExecutorKind",
    "H",
    "LocalExecutor",
    "SerialExecutor",
    "default_workers",
    "interrupted_result",
    "make_executor",
]
