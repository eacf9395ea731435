"""Output paths: folders made if missing and checked writable, names checked, refused in one paragraph.

``ailc run -o``, ``ailc export -o`` and ``ailc report -o`` (and the library
calls behind them) name a folder that may not exist, may lie under a file,
on a read-only file system or where the user has no permission, or a name
too long for the file system. Each case is an
:class:`~ailc_cli.errors.OutputPathError` naming the path and the fix, never
an ``OSError`` traceback. :func:`check_output_path` checks a new results
file's path before a run spends any time.
"""

from __future__ import annotations

import errno
import os
from contextlib import suppress
from pathlib import Path

from ..errors import FileInUseError, OutputExistsError, OutputPathError, shortened
from ..pathnames import names_a_folder
from .locks import is_locked

FIX = "Fix: choose a folder you can write to with -o."
#: Bytes a results file's name must leave for its working copies ``NAME.h5.partial`` and ``NAME.h5.spare``.
WORKING_COPY_BYTES = len(".partial")
#: Bytes an export's or a study's name must leave for the temporary ``.NAME.<pid>.tmp`` it is written as
#: (a pid has at most 7 digits on Linux).
TEMPORARY_BYTES = len("..") + 7 + len(".tmp")
#: The longest file name most file systems take (ext4, XFS, btrfs, APFS, NTFS), when the folder says nothing.
NAME_MAX = 255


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
        if exc.errno == errno.ENAMETOOLONG:
            raise OutputPathError(
                f"Cannot create the {what} '{shortened(folder)}': its name is too long for the file system. "
                "Fix: choose a shorter path with -o."
            ) from None
        raise OutputPathError(
            f"Cannot create the {what} '{folder}' ({exc.strerror or exc}): a missing drive, a read-only file "
            f"system or no permission. {FIX}"
        ) from None
    if not os.access(folder, os.W_OK | os.X_OK):
        raise OutputPathError(f"Cannot write into the {what} '{folder}' ({_why_not_writable(folder)}). {FIX}")
    return folder


def _why_not_writable(folder: Path) -> str:
    """ "a read-only file system" when the folder's mount is one (os.access says only "no"), else "no permission"."""
    with suppress(OSError, AttributeError):  # statvfs is POSIX only; without it, the plain answer below
        if os.statvfs(folder).f_flag & os.ST_RDONLY:
            return "a read-only file system"
    return "no permission"


def _as_typed(option: str, value: str) -> str:
    """How a fix writes a value: ``-o value`` for a command-line option, ``output='value'`` for a parameter."""
    return f"{option} {value}" if option.startswith("-") else f"{option}='{value}'"


def _refuse_blank(text: str, option: str, what: str, example: str, kind: str) -> None:
    if not text.strip():
        given = f"{option} is empty" if not text else f"{option} '{text}' is blank"
        raise OutputPathError(f"{given}, but {what}. Fix: name the {kind}, e.g. {_as_typed(option, example)}.")


def one_folder(path: str | os.PathLike[str], option: str, what: str, example: str) -> Path:
    """``path`` as the name of a folder to write into; an empty or blank name is refused.

    ``Path("")`` is the current directory and ``Path(" ")`` a folder named
    by a space: ``ailc report a.h5 -o ''`` wrote the report into the current
    directory, ``-o ' '`` into a new folder ``' '``.

    Parameters
    ----------
    path : str or PathLike
        As the user wrote it.
    option, what, example : str
        As for :func:`one_file`; ``example`` is a folder name to suggest.

    Raises
    ------
    OutputPathError
    """
    text = os.fspath(path)
    _refuse_blank(text, option, what, example, "folder")
    return Path(text)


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
    _refuse_blank(text, option, what, example, "file")
    if names_a_folder(text):
        # the file in that folder, written the way the folder was (with its own separator)
        fix = text + example if text.endswith(("/", "\\")) else str(Path(text) / example)
        raise OutputPathError(
            f"{option} '{text}' names a folder, but {what}. Fix: name the file, e.g. {_as_typed(option, fix)}."
        )
    return Path(text)


def name_max(folder: Path) -> int:
    """The longest file name, in bytes, that ``folder``'s file system takes (its nearest existing ancestor's)."""
    for place in (folder, *folder.parents):
        try:
            if place.is_dir():
                return int(os.pathconf(place, "PC_NAME_MAX"))
        except (OSError, ValueError, AttributeError):  # pathconf is POSIX only; a path too long to stat
            continue
    return NAME_MAX


def can_exist(path: Path) -> bool:
    """Whether ``path``'s name is short enough for its file system to hold (and to look up) at all."""
    return len(os.fsencode(path.name)) <= name_max(path.parent)


def check_name_length(path: Path, option: str, room: int) -> None:
    """Refuse an output whose name, with the bytes ailc adds for its temporary files, is too long to write.

    Without this a 300-character ``-o`` (or ``name``) ended in ``OSError: File name too long`` and a
    traceback, and a name within 8 bytes of the limit failed only at its working copy ``NAME.h5.partial``.

    Parameters
    ----------
    path : Path
        The output file or folder.
    option : str
        Where it came from, for the fix: ``"-o"``, ``"output"`` (the library) or ``"output.path"``.
    room : int
        Bytes the name must leave free: :data:`WORKING_COPY_BYTES` for a results file,
        :data:`TEMPORARY_BYTES` for an export or a study.

    Raises
    ------
    OutputPathError
    """
    size, limit = len(os.fsencode(path.name)), name_max(path.parent)
    if size + room > limit:
        raise OutputPathError(
            f"Output name '{shortened(path.name)}' is {size} bytes long; this file system takes names of at "
            f"most {limit} bytes, and ailc needs {room} more for the temporary file it writes beside it. "
            f"Fix: choose a name of at most {limit - room} bytes with {option}."
        )


def path_state(path: Path, fix: str = "choose a shorter path with -o.") -> str | None:
    """``"folder"``, ``"file"`` or ``None`` (nothing there) for an output path, refusing one the OS cannot look up.

    ``Path.is_dir()`` raises, rather than answering, on a path too long for the system (``ENAMETOOLONG``).

    Raises
    ------
    OutputPathError
    """
    try:
        return "folder" if path.is_dir() else "file" if path.exists() else None
    except OSError as exc:
        why = "its name is too long for the file system" if exc.errno == errno.ENAMETOOLONG else exc.strerror
        raise OutputPathError(f"Cannot use the path '{shortened(path)}': {why or exc}. Fix: {fix}") from None


def check_output_path(path: Path, overwrite: bool, option: str = "-o") -> None:
    """Refuse an output path that cannot take a new results file; create its folder.

    Raises
    ------
    OutputExistsError
        ``path`` exists and ``overwrite`` is false.
    OutputPathError
        ``path`` is a folder, its folder cannot be made or written.
    FileInUseError
        ``overwrite`` of a file that a live run holds.
    """
    path = Path(path)
    check_name_length(path, option, WORKING_COPY_BYTES)  # also a name too long to look up
    state = path_state(path, f"choose a shorter path with {option}.")
    if state == "folder":
        raise OutputPathError(
            f"Output path '{path}' is a folder, not a results file. Fix: name a file, e.g. -o {path / 'run.h5'}."
        )
    if state == "file" and not overwrite:
        raise OutputExistsError(
            f"Output file '{path}' already exists and is never overwritten silently. "
            "Fix: choose another path with -o, or pass --overwrite to replace it."
        )
    if overwrite and is_locked(path):
        raise FileInUseError(
            f"'{path}' is held by a live ailc run, so --overwrite would replace a file that is still being "
            "written. Fix: wait for that run to end (or stop it), or write to another file with -o."
        )
    writable_folder(path.parent, f"folder of '{path}'")
