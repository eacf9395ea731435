"""The executor contract: what the sweep's coordinator needs from whatever runs its points.

:class:`Executor` is a :class:`typing.Protocol`: an executor is any object
with these members, nothing to inherit. The coordinator
(:func:`~ailc_cli.sweep.run.run_sweep`) relies on exactly this;
:class:`~ailc_cli.sweep.executors.serial.SerialExecutor`,
:class:`~ailc_cli.sweep.executors.local.LocalExecutor` and
:class:`~ailc_cli.sweep.executors.dask_cluster.DaskExecutor` implement it. What
crosses is plain data: a :class:`~ailc_cli.sweep.tasks.PointTask` in, a
:class:`~ailc_cli.sweep.tasks.PointResult` out, and handles the coordinator
only hands back (the executor's own type, ``H``: a
:class:`concurrent.futures.Future`, a ``distributed.Future``, ...).

1. It is a context manager; resources (processes, a cluster) live inside,
   and the coordinator is handed an entered one.
2. ``capacity`` is how many points it runs at once; the coordinator never
   has more than that many submitted, so "submitted" means "running".
3. ``submit(task)`` returns a handle; ``wait(handles, timeout)`` returns
   the handles that are done (possibly none after ``timeout`` seconds).
4. ``collect(handle, task)`` returns the point's result (writing the
   point's file first when the worker did not).
5. ``interrupt(handles, timeout)`` stops the running points after Ctrl-C
   and returns the handles that still reported back.
6. ``ships_files``: a task to continue a point carries the unfinished
   file's bytes (workers that cannot read the coordinator's disk).
"""

from __future__ import annotations

from collections.abc import Hashable
from types import TracebackType
from typing import Protocol, Self, TypeVar, runtime_checkable

from ..tasks import PointResult, PointTask

#: An executor's handle on one submitted point: opaque to the coordinator, a key of its bookkeeping.
H = TypeVar("H", bound=Hashable)


@runtime_checkable
class Executor(Protocol[H]):
    """Runs sweep points for the coordinator (the contract of this module's docstring).

    Attributes
    ----------
    capacity : int
        Points run at once (valid once entered).
    description : str
        Where the points run, for the sweep's first line of output.
    ships_files : bool
        Put an unfinished point file's bytes in its task (``PointTask.data``).
    """

    capacity: int
    description: str
    ships_files: bool

    def __enter__(self) -> Self:
        """Start the resources (processes, a cluster connection)."""

    def __exit__(
        self, exc_type: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None
    ) -> None:
        """Release them; points still running are stopped."""

    def submit(self, task: PointTask) -> H:
        """Start the point ``task``; the handle identifies it in the other calls."""

    def wait(self, handles: list[H], timeout: float) -> list[H]:
        """Those of ``handles`` that are done, waiting up to ``timeout`` s for one (none when none is)."""

    def collect(self, handle: H, task: PointTask) -> PointResult:
        """The result of a done point (its file is written when this returns)."""

    def interrupt(self, handles: list[H], timeout: float) -> list[H]:
        """After Ctrl-C: stop the running points, wait up to ``timeout`` s; the handles that reported back."""


def interrupted_result(task: PointTask, message: str = "") -> PointResult:
    """The record of a point that a Ctrl-C stopped before it finished."""
    return PointResult(task.id, "interrupted", message or "the sweep was interrupted before this point finished")


__all__ = ["Executor", "H", "interrupted_result"]
