"""The project's exceptions.

Every error a user can cause (a bad config, a bad results file, an output
path that already exists) is an :class:`AilcUserError`. The CLI prints its
message as one paragraph and exits with code 2, without a traceback; the
library raises it so that a notebook user sees the same message.
"""

from __future__ import annotations

import os
from dataclasses import dataclass


class AilcUserError(Exception):
    """An error caused by input the user can fix (exit code 2 in the CLI)."""

    exit_code = 2


@dataclass(frozen=True)
class ConfigIssue:
    """One problem (or warning) found in a config.

    Attributes
    ----------
    field : str
        Dotted path of the offending field, e.g. ``controller.observer.Ko``.
    message : str
        What is wrong.
    fix : str
        What to change; may be empty when the message says it already.
    """

    field: str
    message: str
    fix: str = ""

    def __str__(self) -> str:
        text = f"{self.field}: {self.message}" if self.field else self.message
        if self.fix:
            text += f" Fix: {self.fix}"
        return text


class ConfigError(AilcUserError):
    """A config that cannot be run: malformed YAML, a schema violation, or a
    design condition of the spec (non-Hurwitz gains, unstable step, ...)."""

    def __init__(self, issues: list[ConfigIssue] | ConfigIssue | str, source: str | None = None):
        if isinstance(issues, str):
            issues = [ConfigIssue("", issues)]
        elif isinstance(issues, ConfigIssue):
            issues = [issues]
        self.issues = list(issues)
        self.source = source
        head = f"Invalid config {source}" if source else "Invalid config"
        body = " ".join(str(i) if str(i).endswith(".") else f"{i}." for i in self.issues)
        super().__init__(f"{head}: {body}")


class ResultsFileError(AilcUserError):
    """A results file that is missing, not HDF5, or not of the ailc layout."""


class OutputExistsError(AilcUserError):
    """Refusal to overwrite an existing results file silently."""


class OutputPathError(AilcUserError):
    """An output path that cannot hold a results file: a folder, unwritable, on a missing drive."""


class FileInUseError(AilcUserError):
    """A results file that a live run holds (locked for writing)."""


class DiskFullError(AilcUserError):
    """The disk filled up while a results file was written (committed iterations are kept)."""


class CodeVersionError(AilcUserError):
    """``--resume`` with code other than the code that computed the file's iterations."""


def shortened(path: str | os.PathLike[str], keep: int = 60) -> str:
    """``path`` as a message shows it: whole up to ``keep`` characters, else its two ends around ``...``.

    A path too long for the file system (the error it gets) would otherwise fill the paragraph.
    """
    text = os.fspath(path)
    return text if len(text) <= keep else f"{text[: keep // 2]}...{text[-(keep // 2) :]}"
