"""The results-sink contract: where a run's trials go as they finish.

:class:`ResultsSink` is a :class:`typing.Protocol`: any object with these
members can take a run (:func:`ailc_cli.experiment.run_experiment` with
``sink=``), nothing to inherit. The results file's writer,
:class:`~ailc_cli.storage.writer.ResultsWriter`, is the one ailc ships
(one file per run, written iteration by iteration; ``docs/results.md``); a notebook can
pass its own (a database, a live plot, a test double).

What crosses is plain data: each finished trial as an
:class:`~ailc_cli.iterations.IterationResult`, the ``--check-step``
comparison as a :class:`~ailc_cli.storage.writer.StepCheck`. The run calls,
in this order:

1. ``__enter__`` (the sink is used as a context manager);
2. ``append(it)`` for every finished trial, in order (``it.j`` = 1, 2, ...);
   a sink that must not lose one stores it before returning;
3. at most once ``write_diverged(it)``: the trial that diverged, its
   signals NaN after its last healthy sample;
4. at most once ``write_step_check(check)`` (``check_step_too``);
5. ``finish(status, message, **attrs)`` with the final status (``complete``,
   ``diverged``, ``interrupted``) and numbers such as ``wall_time_total``,
   ``diverged_iteration``, ``diverged_time``;
6. ``__exit__``. When the run is left by an exception (Ctrl-C, a full disk)
   ``__exit__`` gets it, to record how the run ended; step 5 was then
   skipped, except for a Ctrl-C during the step check, which first calls
   ``finish("interrupted", ...)`` (every trial at ``dt`` is stored by then).

``count`` is how many iterations the sink holds.
"""

from __future__ import annotations

from types import TracebackType
from typing import TYPE_CHECKING, Protocol, Self, runtime_checkable

if TYPE_CHECKING:
    from ..iterations import IterationResult
    from .writer import StepCheck


@runtime_checkable
class ResultsSink(Protocol):
    """Takes a run's finished trials, its diverged trial, its step check and its end (see the module)."""

    @property
    def count(self) -> int:
        """Iterations stored (for a resumed results file, also those of its earlier sessions)."""

    def __enter__(self) -> Self:
        """Open the sink before the first trial."""

    def __exit__(
        self, exc_type: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None
    ) -> None:
        """Close it; ``exc_type`` is set when the run was left by an exception (nothing called ``finish``)."""

    def append(self, it: IterationResult) -> None:
        """Store one finished trial (``it.status == "ok"``)."""

    def write_diverged(self, it: IterationResult) -> None:
        """Store the trial that diverged (``it.status == "diverged"``, ``it.diverged_at`` set)."""

    def write_step_check(self, check: StepCheck) -> None:
        """Store the comparison with the run at half the step (``--check-step``)."""

    def finish(self, status: str, message: str = "", **attrs: float) -> None:
        """Record how the run ended, with numbers such as ``wall_time_total``."""


__all__ = ["ResultsSink"]
