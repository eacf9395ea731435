"""Crash-safe commits of an HDF5 file: two copies, the target is only ever renamed into place.

HDF5 does not survive a process killed in the middle of a write or flush:
its metadata is updated in place, in an order the library chooses, so a
SIGKILL there can leave a file that no longer opens (issue 9). This module
never writes the file that the target name points to. A run keeps two
copies of its results file, both open and both holding every committed
change:

``NAME.h5``
    the committed copy: complete, flushed and fsynced; only ever replaced by
    :func:`os.rename`, which is atomic on POSIX file systems;
``NAME.h5.partial``
    the working copy, where the next change is written.

A commit (:meth:`FilePair.commit`) applies a change to the working copy,
flushes and fsyncs it, then swaps the names (``link(NAME.h5,
NAME.h5.spare)``, ``rename(NAME.h5.partial, NAME.h5)``,
``rename(NAME.h5.spare, NAME.h5.partial)``, fsync of the folder) and
finally applies the same change to the former committed copy, which is the
working copy from then on. At every instant ``NAME.h5`` names a complete
copy: the old one until the rename, the new one after it. Leftover
``.partial`` or ``.spare`` files of a killed run are removed by the next run
or ``--resume`` on the same path.

The last commit of a pair (:meth:`FilePair.close`, which sets ``mirror``
false) needs no old copy, so it is the single ``rename(NAME.h5.partial,
NAME.h5)``: the instant the final status is committed the working copy is
gone too, and a finished file never has a ``.partial`` beside it.

The first commit of a new file links the working copy to ``NAME.h5``
(``os.link`` fails if the name exists, so creating a results file is
exclusive), or with ``overwrite`` renames it over the old file, which is
therefore untouched until the new run has a commit to replace it with.

Each copy is locked with ``flock(LOCK_EX)`` (HDF5's own locking is turned
off for these files, so that its error text need not be parsed): a second
writer on the same path (``--resume``, ``--overwrite``, a second run) gets
:class:`~ailc_cli.errors.FileInUseError`. Readers take no lock. The locks
are :mod:`.locks`.

On a file system without hard links the swap falls back to
``rename(NAME.h5.partial, NAME.h5)`` followed by a fresh copy of the new
file as the working copy (a whole-file copy per commit instead of the
change twice).

Every commit fsyncs the working copy before a rename and the folder after
it, with the failure rule of :mod:`ailc_cli.durable`: a failure before the
rename leaves ``NAME.h5`` as it was, and a folder that cannot be fsynced
after it is skipped (the rename has happened, and the pair's state follows
the names on disk).
"""

from __future__ import annotations

import errno
import os
import shutil
from collections.abc import Callable
from contextlib import suppress
from pathlib import Path

import h5py

from .. import interrupts
from ..durable import fsync_dir
from ..errors import AilcUserError, DiskFullError, FileInUseError, OutputExistsError, shortened
from .locks import is_locked, lock_fd, remove_stale

Change = Callable[[h5py.File], None]


def sidecar(path: Path, suffix: str) -> Path:
    """``NAME.h5`` -> ``NAME.h5<suffix>`` in the same folder."""
    return path.with_name(path.name + suffix)


def partial_path(path: Path) -> Path:
    """The working copy beside ``path``: ``NAME.h5.partial``."""
    return sidecar(path, ".partial")


def spare_path(path: Path) -> Path:
    """The second name the old committed copy holds for an instant during a swap: ``NAME.h5.spare``."""
    return sidecar(path, ".spare")


def storage_error(exc: OSError, path: Path) -> AilcUserError | None:
    """A user-facing error for an OS error on the output (``None`` if it is not one of those)."""
    code = getattr(exc, "errno", None)
    text = str(exc)
    if code in (errno.ENOSPC, errno.EDQUOT) or "No space left" in text or "quota" in text.lower():
        return DiskFullError(
            f"The disk holding '{path}' is full (or over quota). Everything committed before is kept in "
            f"'{path}' (status still 'running' if it could not be updated). Fix: free space, then continue "
            "with --resume, or write elsewhere with -o."
        )
    if code == errno.ENAMETOOLONG:
        where = shortened(getattr(exc, "filename", None) or path)
        return AilcUserError(
            f"The path '{where}' is too long for the file system ({exc.strerror or exc}): a name of more than "
            "255 bytes or a whole path of more than 4096 on most systems. Fix: choose a shorter path."
        )
    if code in (errno.EACCES, errno.EPERM, errno.EROFS):
        return AilcUserError(
            f"Cannot write '{path}': permission denied or read-only file system ({exc.strerror or exc}). "
            "Fix: choose a folder you can write to with -o."
        )
    return None


class _Copy:
    """One open copy: its h5py file and the locked descriptor (used to fsync)."""

    def __init__(self, path: Path, fd: int, f: h5py.File):
        self.path, self.fd, self.f = path, fd, f

    @classmethod
    def create(cls, path: Path) -> _Copy:
        fd = os.open(path, os.O_RDWR | os.O_CREAT | os.O_EXCL, 0o644)
        try:
            lock_fd(fd, path)
            f = h5py.File(path, "w", locking=False, rdcc_nbytes=0)
        except BaseException:
            os.close(fd)
            raise
        return cls(path, fd, f)

    @classmethod
    def open(cls, path: Path) -> _Copy:
        fd = os.open(path, os.O_RDWR)
        try:
            lock_fd(fd, path)
            f = h5py.File(path, "r+", locking=False, rdcc_nbytes=0)
        except BaseException:
            os.close(fd)
            raise
        return cls(path, fd, f)

    def sync(self) -> None:
        self.f.flush()
        os.fsync(self.fd)

    def close(self) -> None:
        try:
            if self.f:
                self.f.close()
        finally:
            os.close(self.fd)


class FilePair:
    """The committed and the working copy of one results file (see module docstring).

    Parameters
    ----------
    target : Path
        ``NAME.h5``.
    overwrite : bool
        The first commit may replace an existing ``target``.
    mirror : bool
        Keep the second copy up to date after every commit (a live run).
        ``False`` keeps only the working copy, for a file committed once
        (a whole stored outcome).

    Notes
    -----
    A change is a function of an open :class:`h5py.File`; :meth:`write`
    applies it to the working copy, :meth:`commit` makes every change so
    far the committed file and replays them into the other copy.
    """

    def __init__(self, target: Path, *, overwrite: bool = False, mirror: bool = True):
        self.target = Path(target)
        self.overwrite = overwrite
        self.mirror = mirror
        self.work: _Copy | None = None
        self.done: _Copy | None = None  # the copy at the target, once committed
        self.clean = True  # the working copy holds the committed changes and the recorded uncommitted ones
        self._uncommitted: list[Change] = []

    # ------------------------------------------------------------- opening
    @classmethod
    def create(cls, target: Path, *, overwrite: bool = False, mirror: bool = True) -> FilePair:
        """A new working copy beside ``target`` (refused if ``target`` exists, unless ``overwrite``)."""
        if target.exists() and not overwrite:
            raise OutputExistsError(
                f"Output file '{target}' already exists and is never overwritten silently. "
                "Fix: choose another path with -o, or pass --overwrite to replace it."
            )
        if overwrite and is_locked(target):
            raise FileInUseError(
                f"'{target}' is held by a live ailc run, so --overwrite would replace a file that is still "
                "being written. Fix: wait for that run to end (or stop it), or write to another file with -o."
            )
        remove_stale(spare_path(target))
        remove_stale(partial_path(target))
        pair = cls(target, overwrite=overwrite, mirror=mirror)
        pair.work = _Copy.create(partial_path(target))
        return pair

    @classmethod
    def reopen(cls, target: Path) -> FilePair:
        """Both copies of an existing committed ``target`` (the working one made by copying it)."""
        pair = cls(target, mirror=True)
        pair.done = _Copy.open(target)
        try:
            remove_stale(spare_path(target))
            remove_stale(partial_path(target))
            pair.work = pair._copy_of_target()
        except BaseException:
            pair.done.close()
            raise
        return pair

    def _copy_of_target(self) -> _Copy:
        work = partial_path(self.target)
        fd = os.open(work, os.O_RDWR | os.O_CREAT | os.O_EXCL, 0o644)
        try:
            lock_fd(fd, work)
            with open(self.target, "rb") as src, open(fd, "wb", closefd=False) as dst:
                shutil.copyfileobj(src, dst, 1 << 22)
            return _Copy(work, fd, h5py.File(work, "r+", locking=False, rdcc_nbytes=0))
        except BaseException:
            os.close(fd)
            work.unlink(missing_ok=True)
            raise

    @property
    def committed(self) -> h5py.File | None:
        """The copy at the target (``None`` before the first commit)."""
        return self.done.f if self.done else None

    @property
    def latest(self) -> h5py.File:
        """The working copy: everything written so far, committed or not."""
        return self._work().f

    def _work(self) -> _Copy:
        """The working copy, which a closed pair, or one committed once without a mirror, no longer has."""
        if self.work is None:
            raise RuntimeError(
                f"'{self.target}': no working copy (the pair is closed, or was committed once without a mirror)"
            )
        return self.work

    # -------------------------------------------------------------- writing
    def write(self, change: Change) -> None:
        """Apply ``change`` to the working copy (committed by the next :meth:`commit`)."""
        if not self.clean:
            self._repair()
        self.clean = False
        change(self._work().f)
        self._uncommitted.append(change)
        self.clean = True

    def commit(self, change: Change | None = None) -> None:
        """Apply ``change`` (if any) and make everything written so far the committed file.

        SIGINT and SIGTERM are held back until both copies hold the change.
        A failure leaves the committed file as it was before the call.
        """
        with interrupts.deferred():
            if change is not None:
                self.write(change)
            if not self.clean:
                self._repair()
            self.clean = False
            self._work().sync()
            first = self.done is None
            self._swap()
            changes, self._uncommitted = self._uncommitted, []
            if not self.mirror:  # the other copy is not kept up to date: stale from here on
                return
            if first:  # the second copy: a new file with every change so far
                self.work = _Copy.create(partial_path(self.target))
            work = self._work()
            for c in changes:
                c(work.f)
            work.f.flush()
            self.clean = True

    def _swap(self) -> None:
        """Put the synced working copy at the target; the former target copy becomes the working one."""
        synced = self._work()
        target, work, spare = self.target, synced.path, spare_path(self.target)
        if self.done is None:
            if self.overwrite:
                os.replace(work, target)
            else:
                try:
                    os.link(work, target)
                except FileExistsError:
                    raise OutputExistsError(
                        f"Output file '{target}' appeared while this run computed its first iteration "
                        "(another run writes to the same path). Fix: use another path with -o."
                    ) from None
                os.unlink(work)
            fsync_dir(target.parent)
            synced.path = target
            self.done, self.work = synced, None
            return
        linked = False
        if self.mirror:  # the old copy becomes the next working copy: a second name keeps it through the rename
            try:
                os.link(target, spare)
                linked = True
            except OSError as exc:
                if exc.errno not in (errno.EPERM, errno.ENOTSUP, errno.EOPNOTSUPP, errno.EMLINK, errno.EXDEV):
                    raise
        os.replace(work, target)
        if linked:
            os.replace(spare, work)
            fsync_dir(target.parent)
            former = self.done
            synced.path, former.path = target, work
            self.done, self.work = synced, former
            return
        # The old copy lost its name. The last commit (no mirror) needs no working copy, so this one rename
        # also leaves no .partial; without hard links the next working copy is a whole copy of the target.
        fsync_dir(target.parent)
        old = self.done
        synced.path = target
        self.done, self.work = synced, None
        old.close()
        if self.mirror:
            self.work = self._copy_of_target()
            self._uncommitted = []

    def _repair(self) -> None:
        """Rebuild the working copy from the committed one (after a write that failed half way)."""
        if self.done is None:
            raise AilcUserError(
                f"The results file '{self.target}' could not be written and nothing of it was "
                "committed. Fix: see the error before this one."
            )
        broken = self._work()
        broken.close()
        broken.path.unlink(missing_ok=True)
        self.done.f.flush()
        self.work = self._copy_of_target()
        for c in self._uncommitted:
            c(self.work.f)
        self.clean = True

    # -------------------------------------------------------------- closing
    def close(self, *, commit: bool = True) -> None:
        """Commit what is uncommitted (unless ``commit`` is false), close both copies, remove the working one.

        With ``commit=False`` a file never committed leaves nothing behind
        (and an old target stays as it was).
        """
        with interrupts.deferred():
            try:
                if commit and self.work is not None and (self._uncommitted or self.done is None):
                    self.mirror = False
                    self.commit()
            finally:
                for copy in (self.work, self.done):
                    if copy is not None:
                        with suppress(Exception):  # closing after a failed write: the committed file is already safe
                            copy.close()
                if self.work is not None:
                    self.work.path.unlink(missing_ok=True)
                self.work = self.done = None
