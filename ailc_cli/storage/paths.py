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


def names_a_folder(text: str) -> bool:
    """Whether a path as typed names a folder: empty, ending in ``/`` or ``\\``, or in ``.`` or ``..``.

    ``Path()`` normalises every one of these away (``Path("out/")`` and
    ``Path("out/.")`` are ``out``), so the check reads the text.
    """
    return not text or text.endswith(("/", "\\")) or os.path.basename(text) in {".", ".."}


def one_file(path: str | os.PathLike[str], option: str, what: str, example: str) -> Path:
    """``path`` as the name of one file; a name that names a folder (:func:`names_a_folder`) is refused.

    Without this check ``ailc run -o out/`` wrote a file called ``out`` and
    ``ailc export -f mat -o out/`` a file ``out.mat``.

    Parameters
    ----------
    path : str or PathLike
        As the user wrote it.
    option : str
        Where it came from: a command-line option (``"-o"``) or a library
        parameter (``"output"``), which the suggested fix is written for.
    what : str
        Why one file is wanted, e.g. ``"a run writes one results file"``.
    example : str
        A file name to suggest inside the folder.

    Raises
    ------
    OutputPathError
    """
    text = os.fspath(path)
    if names_a_folder(text):
        # the file in that folder, written the way the folder was (with its own separator)
        fix = text + example if text.endswith(("/", "\\")) else str(Path(text or ".") / example)
        given = f"{option} is empty" if not text else f"{option} '{text}' names a folder"
        raise OutputPathError(
            f"{given}, but {what}. Fix: name the file, e.g. "
            + (f"{option} {fix}." if option.startswith("-") else f"{option}='{fix}'.")
        )
    return Path(text)
