"""Durable writes: after a crash, a file's name holds the old file or the new one, whole, never a part.

Every file that ailc writes as a whole goes through :func:`atomic_write`
(or :func:`atomic_write_bytes`). That covers a sweep's ``sweep.yaml``,
``summary.csv`` and ``summary.h5``, a task's answer, each file of an
export and a convergence study's file. The steps are:

1. write the new content to a temporary file beside the target,
   ``.NAME.<pid>.tmp`` (:func:`temporary_name`). It is in the same folder,
   so the rename is atomic;
2. fsync the temporary file, so that its bytes are on disk;
3. rename it over the target with :func:`os.replace`, atomic on POSIX file
   systems;
4. fsync the folder, so that the new name is on disk (:func:`fsync_dir`).

A run's results file is committed by
:class:`~ailc_cli.storage.commit.FilePair` instead. It keeps two open copies
and swaps their names, but it follows the same steps and the same rule: it
fsyncs the working copy, renames, then calls :func:`fsync_dir`. A sweep
point's file is made durable with :func:`fsync_file` and :func:`fsync_dir`
before the manifest names it finished. :func:`make_dirs_durably` makes
folders.

The failure rule
----------------
Up to and including the rename (steps 1 to 3), a failure removes the
temporary file and is raised. The target is left as it was: the old file,
or no file. This holds for a full disk, a failed fsync, a refused rename
and a Ctrl-C alike. A file whose bytes may not be on disk is never renamed
into place.

The rename is the point of no return. Once it has happened the write has
happened, and it is never reported as failed. So the fsync of the folder
(step 4) is best effort: a folder that cannot be opened or fsynced is
skipped without an error. Some file systems refuse fsync on a folder
(``EINVAL`` on some FUSE and network file systems), and Windows cannot
open one. The reasons:

* The folder fsync guards only the new name against a power cut. Without
  it, a crash may bring back the previous version, which is a whole file.
  That is the state a kill just before the rename leaves, and every caller
  handles it already (a sweep reruns the point, a run resumes from its last
  commit). Atomicity, old or new but never a part, rests on steps 2 and 3.
* Raising would report a write as failed while the new file is in place
  under its name. The caller would then act on a state that is not the one
  on disk. The results file's swap would lose track of which copy holds
  which name, and a sweep would stop after it had recorded its point.
* Raising would make every write fail on a file system that refuses folder
  fsyncs, where the files themselves are written and synced correctly.

``storage/commit.py`` already followed this rule. ``sweep/durable.py``
raised when the folder fsync failed, export did not fsync at all and the
convergence study did not fsync the folder. All four now follow this one
rule.
"""

from __future__ import annotations

import os
from collections.abc import Callable
from contextlib import suppress
from pathlib import Path


def temporary_name(path: Path) -> Path:
    """The hidden temporary sibling that a new version of ``path`` is written to: ``.NAME.<pid>.tmp``."""
    return path.with_name(f".{path.name}.{os.getpid()}.tmp")


def fsync_file(path: Path) -> None:
    """Flush ``path``'s data to disk, raising on failure (on POSIX, fsync on any descriptor flushes the inode)."""
    fd = os.open(path, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def fsync_dir(folder: Path) -> None:
    """Flush the entries of ``folder`` (new, renamed or removed names); best effort, never raises ``OSError``.

    See the module docstring for why a failure here is skipped.
    """
    try:
        fd = os.open(folder, os.O_RDONLY | getattr(os, "O_DIRECTORY", 0))
    except OSError:  # e.g. Windows, which cannot open a folder
        return
    try:
        with suppress(OSError):  # some file systems refuse fsync on folders
            os.fsync(fd)
    finally:
        os.close(fd)


def atomic_write(path: Path, write: Callable[[Path], None]) -> None:
    """Write ``path`` durably: ``write(tmp)`` fills a temporary file, which is fsynced, renamed, its folder fsynced.

    Parameters
    ----------
    path : Path
        The target, created or replaced.
    write : callable
        Writes the whole new content to the path it is given and closes the file.

    Raises
    ------
    BaseException
        Whatever ``write``, the fsync of the file or the rename raised. The
        temporary file is then removed and ``path`` is as it was. A failed
        fsync of the folder is not raised (see the module docstring).
    """
    path = Path(path)
    tmp = temporary_name(path)
    try:
        write(tmp)
        fsync_file(tmp)
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
    fsync_dir(path.parent)


def atomic_write_bytes(path: Path, data: bytes) -> None:
    """Write ``data`` to ``path`` durably (:func:`atomic_write`)."""

    def write(tmp: Path) -> None:
        tmp.write_bytes(data)

    atomic_write(path, write)


def make_dirs_durably(path: Path) -> None:
    """``mkdir -p path``, then fsync each folder whose entries changed (best effort, as :func:`fsync_dir`)."""
    path = Path(path)
    missing = []
    p = path
    while not p.exists():
        missing.append(p)
        if p.parent == p:
            break
        p = p.parent
    path.mkdir(parents=True, exist_ok=True)
    for p in reversed(missing):
        fsync_dir(p.parent)
