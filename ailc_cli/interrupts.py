"""SIGTERM handled like Ctrl-C, so that a killed job leaves files that say so.

Python delivers a signal between bytecodes, so a signal that arrives while
the compiled loop runs takes effect when the current iteration (or sweep
point) returns: about a second for the paper case, longer with grid rules.
"""

from __future__ import annotations

import signal
import sys


def sigterm_as_keyboard_interrupt() -> None:
    """Make SIGTERM raise ``KeyboardInterrupt`` in the main thread (no-op elsewhere)."""

    def handler(signum, frame):
        raise KeyboardInterrupt

    if sys.platform == "win32":
        return
    try:
        signal.signal(signal.SIGTERM, handler)
    except ValueError:  # not in the main thread (e.g. a test runner's worker thread): keep the default
        return
