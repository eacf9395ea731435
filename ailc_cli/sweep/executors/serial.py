"""Where points run without a pool: one by one, in this process (``--workers 1``).

:class:`SerialExecutor` follows the executor contract,
:class:`~ailc_cli.sweep.executors.base.Executor` (a protocol); its handles
are :class:`concurrent.futures.Future` it resolves itself.
"""

from __future__ import annotations

import concurrent.futures as cf
from types import TracebackType

from ..tasks import PointResult, PointTask, execute_point


class SerialExecutor:
    """Runs points one by one in this process (``--workers 1``).

    An :class:`~ailc_cli.sweep.executors.base.Executor` whose handles are futures it resolves itself, in
    :meth:`wait`.
    """

    capacity = 1
    ships_files = False  # the point runs here, next to its file

    def __init__(self) -> None:
        self.description = "this process (1 worker)"
        self._pending: dict[cf.Future, PointTask] = {}

    def __enter__(self) -> SerialExecutor:
        return self

    def __exit__(
        self, exc_type: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None
    ) -> None:
        self._pending.clear()

    def submit(self, task: PointTask) -> cf.Future:
        fut: cf.Future = cf.Future()
        self._pending[fut] = task
        return fut

    def wait(self, handles: list[cf.Future], timeout: float) -> list[cf.Future]:
        for fut in handles:
            if fut.done():
                return [fut]
        for fut in handles:
            task = self._pending.pop(fut, None)
            if task is not None:
                fut.set_result(execute_point(task))  # a KeyboardInterrupt propagates: the file says 'interrupted'
                return [fut]
        return []

    def collect(self, handle: cf.Future, task: PointTask) -> PointResult:
        return handle.result()

    def interrupt(self, handles: list[cf.Future], timeout: float) -> list[cf.Future]:
        return [h for h in handles if h.done()]
