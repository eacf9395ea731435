"""Signals: SIGTERM handled like Ctrl-C, and both held back while a file is committed.

Python delivers a signal between bytecodes, so a signal that arrives while
the compiled loop runs takes effect when the current iteration (or sweep
point) returns: about a second for the paper case, longer with grid rules.

:func:`deferred` marks a section that must not be cut short by SIGINT or
SIGTERM (the commit of an iteration to the results file, and the final
status written on the way out): a signal that arrives inside it is recorded
and re-delivered, to the handler that was in force, when the outermost such
section ends. SIGKILL cannot be deferred; the results file survives it by
its commit protocol (:mod:`ailc_cli.storage.commit`), not by this module.
"""

from __future__ import annotations

import contextlib
import os
import signal
import sys
import threading
from collections.abc import Iterator

_DEFERRED = (signal.SIGINT, signal.SIGTERM)
_depth = 0
_pending: list[int] = []


def _raise_keyboard_interrupt(signum, frame):
    raise KeyboardInterrupt


def sigterm_as_keyboard_interrupt() -> None:
    """Make SIGTERM raise ``KeyboardInterrupt`` in the main thread (no-op elsewhere)."""
    if sys.platform == "win32":
        return
    try:
        signal.signal(signal.SIGTERM, _raise_keyboard_interrupt)
    except ValueError:  # not in the main thread (e.g. a test runner's worker thread): keep the default
        return


def ignore_from_now() -> None:
    """Ignore SIGINT and SIGTERM from here on: for a process whose work is over and that only tears down.

    The ``ailc`` console script calls it when its command has returned.
    Python's teardown (joining threads, finalizing modules, HDF5 and numba
    closing) takes tens of milliseconds after the last line is printed; a
    Ctrl-C there used to end in a ``KeyboardInterrupt`` traceback from
    ``threading._shutdown`` or in death by the signal (exit -2), although
    everything was committed. Main thread only (a no-op elsewhere).
    """
    if sys.platform == "win32" or threading.current_thread() is not threading.main_thread():
        return
    for s in _DEFERRED:
        signal.signal(s, signal.SIG_IGN)


def _record(signum, frame):
    if signum not in _pending:
        _pending.append(signum)


@contextlib.contextmanager
def deferred() -> Iterator[None]:
    """Hold SIGINT and SIGTERM back for the duration of the block.

    Re-entrant. Outside the main thread (where Python delivers no signals
    to the code anyway) it does nothing. When the outermost block ends, the
    previous handlers are restored and every signal that arrived meanwhile
    is raised again, once, so it takes effect as if it had come just then
    (``KeyboardInterrupt`` under the default SIGINT handler and under
    :func:`sigterm_as_keyboard_interrupt`; termination under the default
    SIGTERM action).
    """
    global _depth
    if threading.current_thread() is not threading.main_thread() or sys.platform == "win32":
        yield
        return
    if _depth:
        _depth += 1
        try:
            yield
        finally:
            _depth -= 1
        return
    previous = {s: signal.signal(s, _record) for s in _DEFERRED}
    _depth = 1
    try:
        yield
    finally:
        _depth = 0
        for s, handler in previous.items():
            signal.signal(s, handler if handler is not None else signal.SIG_DFL)
        pending, _pending[:] = list(_pending), []
        for signum in pending:
            os.kill(os.getpid(), signum)  # delivered to the restored handler at the next bytecode
