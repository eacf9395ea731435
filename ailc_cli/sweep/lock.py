"""One coordinator per sweep folder: an exclusive ``filelock`` on ``DIR/.sweep.lock``.

:func:`~ailc_cli.sweep.run.run_sweep` holds the lock from before it
reads the folder's manifest until the summary is written, so two
coordinators never race on ``sweep.yaml`` or on a point file; the second
one is refused with :class:`SweepBusyError` (exit code 2 in the CLI)
before it writes anything. The lock is an OS lock (``flock`` on POSIX), so
the kernel drops it when its process dies, even by ``kill -9``: a killed
sweep never leaves a stale lock behind. The lock file itself stays in the
folder (waiters must share its inode); it is empty.

Local-pool workers do not inherit the lock's descriptor (Python opens files
non-inheritable), and :mod:`ailc_cli.sweep.executors.local` ties each worker's
life to its coordinator's, so a killed coordinator leaves no worker that
could still write a point file.
"""

from __future__ import annotations

import os
import socket
from pathlib import Path
from typing import Any

from filelock import FileLock, Timeout

from ..durable import make_dirs_durably
from ..storage.provenance import utc_now
from .spec import SweepError

LOCK_NAME = ".sweep.lock"


class SweepBusyError(SweepError):
    """The sweep folder is locked by another coordinator."""


def coordinator_info() -> dict[str, Any]:
    """Who holds the lock: recorded in the manifest so a refused sweep can name it."""
    return {"host": socket.gethostname(), "pid": os.getpid(), "started_utc": utc_now()}


class SweepLock:
    """Exclusive lock of a sweep folder (a context manager; not reentrant).

    Parameters
    ----------
    sweep_dir : Path
        Created (with its parents) if missing.
    holder : callable, optional
        Returns a description of the current holder for the refusal message
        (the coordinator reads the manifest's ``coordinator`` entry).
    """

    def __init__(self, sweep_dir: Path, holder=None) -> None:
        self.sweep_dir = Path(sweep_dir)
        self.path = self.sweep_dir / LOCK_NAME
        self._holder = holder
        self._lock: FileLock | None = None

    def acquire(self) -> SweepLock:
        """Take the lock now, or raise :class:`SweepBusyError` (never waits)."""
        lock = FileLock(str(self.path), timeout=0)
        try:
            make_dirs_durably(self.sweep_dir)
            lock.acquire()
        except Timeout:  # before OSError: filelock's Timeout is a TimeoutError
            who = ""
            if self._holder is not None:
                try:
                    who = self._holder() or ""
                except Exception:  # a half-written or foreign manifest: the message can do without
                    who = ""
            raise SweepBusyError(
                f"Sweep folder '{self.sweep_dir}' is in use by another 'ailc sweep'{who}; two coordinators "
                "would race on its sweep.yaml and point files, so this one did not start and wrote nothing. "
                "Fix: wait for that sweep to finish (or stop it with Ctrl-C), then resume with "
                f"'ailc sweep --resume {self.sweep_dir}', or write to another folder with -o."
            ) from None
        except OSError as exc:
            raise SweepError(
                f"Cannot create or lock the sweep folder '{self.sweep_dir}' ({exc.strerror or exc}). "
                "Fix: choose a folder you can write to with -o."
            ) from None
        self._lock = lock
        return self

    def release(self) -> None:
        if self._lock is not None:
            self._lock.release()
            self._lock = None

    @property
    def held(self) -> bool:
        return self._lock is not None and self._lock.is_locked

    def __enter__(self) -> SweepLock:
        return self.acquire()

    def __exit__(self, *exc) -> None:
        self.release()
