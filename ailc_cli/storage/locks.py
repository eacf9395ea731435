"""Locks of a results file's copies: one live writer per path; a leftover copy of a dead one is removed.

Each open copy of a results file (:mod:`.commit`) is locked with
``flock(LOCK_EX)``: a second writer on the same path (``--resume``,
``--overwrite``, a second run) gets :class:`~ailc_cli.errors.FileInUseError`.
Readers take no lock. The lock goes with the process, so a copy that no
process holds is a killed run's, and safe to remove.
"""

from __future__ import annotations

import os
from pathlib import Path

from ..errors import FileInUseError

try:  # POSIX
    import fcntl
except ImportError:  # pragma: no cover - Windows: no locking
    fcntl = None  # type: ignore[assignment]


def lock_fd(fd: int, path: Path) -> None:
    """``flock(LOCK_EX | LOCK_NB)`` on ``fd``, or :class:`FileInUseError` naming ``path``."""
    if fcntl is None:  # pragma: no cover
        return
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        raise FileInUseError(
            f"'{path}' is held by a live ailc run (another process has it locked for writing). "
            "Fix: wait for that run to end (or stop it), then try again; or write to another file with -o."
        ) from None


def is_locked(path: Path) -> bool:
    """Whether a live writer holds ``path`` (``False`` if it does not exist)."""
    try:
        fd = os.open(path, os.O_RDONLY)
    except OSError:
        return False
    try:
        lock_fd(fd, path)
    except FileInUseError:
        return True
    finally:
        os.close(fd)
    return False


def remove_stale(path: Path) -> None:
    """Remove a leftover ``path`` of a run that is no longer alive (refuse if one holds it)."""
    try:
        fd = os.open(path, os.O_RDONLY)
    except FileNotFoundError:
        return
    try:
        lock_fd(fd, path)
        st = os.fstat(fd)
        try:
            now = os.stat(path)
        except FileNotFoundError:
            return
        if (now.st_dev, now.st_ino) == (st.st_dev, st.st_ino):  # still the file we locked
            os.unlink(path)
    finally:
        os.close(fd)
