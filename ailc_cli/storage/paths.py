"""Folders that outputs are written into: made if missing, checked writable, refused in one paragraph.

``ailc run -o``, ``ailc export -o`` and ``ailc report -o`` (and the library
calls behind them) name a folder that may not exist, may lie under a file,
on a read-only file system or where the user has no permission. Each case
is an :class:`~ailc_cli.errors.OutputPathError` naming the folder and the
fix, never an ``OSError`` traceback.
"""

from __future__ import annotations

import os
from pathlib import Path

from ..errors import OutputPathError

FIX = "Fix: choose a folder you can write to with -o."


def writable_folder(folder: Path, what: str) -> Path:
    """Make ``folder`` (and its parents) if missing, and check that files can be written into it.

    Parameters
    ----------
    folder : Path
    what : str
        How messages name it, e.g. ``"report folder"`` or ``"folder of 'outputs/paper.h5'"``.

    Raises
    ------
    OutputPathError
        When it cannot be made (a file in its place or above it, a missing
        drive, a read-only file system, no permission) or written into.
    """
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except (FileExistsError, NotADirectoryError):
        raise OutputPathError(
            f"Cannot create the {what} '{folder}': it, or a folder above it, is a file. Fix: choose another path "
            "with -o."
        ) from None
    except OSError as exc:
        raise OutputPathError(
            f"Cannot create the {what} '{folder}' ({exc.strerror or exc}): a missing drive, a read-only file "
            f"system or no permission. {FIX}"
        ) from None
    if not os.access(folder, os.W_OK | os.X_OK):
        raise OutputPathError(f"Cannot write into the {what} '{folder}' ({_why_not_writable(folder)}). {FIX}")
    return folder


def _why_not_writable(folder: Path) -> str:
    """ "a read-only file system" when the folder's mount is one (os.access says only "no"), else "no permission"."""
    try:
        if os.statvfs(folder).f_flag & os.ST_RDONLY:
            return "a read-only file system"
    except (OSError, AttributeError):  # statvfs is POSIX only
        pass
    return "no permission"


def one_file(path: str | os.PathLike[str], option: str, what: str, example: str) -> Path:
    """``path`` as the name of one file: a name ending in a path separator names a folder and is refused.

    ``Path("out/")`` drops the separator, so without this check ``ailc run -o
    out/`` wrote a file called ``out`` and ``ailc export -f mat -o out/`` a
    file ``out.mat``.

    Parameters
    ----------
    path : str or PathLike
        As the user wrote it.
    option : str
        How messages name where it came from (``"-o"``, ``"output.path"``).
    what : str
        Why one file is wanted, e.g. ``"a run writes one results file"``.
    example : str
        A file name to suggest inside the folder.

    Raises
    ------
    OutputPathError
    """
    text = os.fspath(path)
    if text.endswith(tuple(sep for sep in (os.sep, os.altsep) if sep)):
        raise OutputPathError(
            f"{option} '{text}' ends with '{text[-1]}', so it names a folder, but {what}. "
            f"Fix: name the file, e.g. {option} {Path(text) / example}."
        )
    return Path(text)
