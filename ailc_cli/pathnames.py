"""Paths as the user typed them: what ``pathlib`` normalises away, read from the text.

A base module (no ailc imports): the config schema checks ``output.path``
with it, and :mod:`ailc_cli.storage.paths` every output a command writes.
"""

from __future__ import annotations

import os


def names_a_folder(text: str) -> bool:
    """Whether a path as typed names a folder: empty, ending in ``/`` or ``\\``, or in ``.`` or ``..``.

    ``Path()`` normalises every one of these away (``Path("out/")`` and
    ``Path("out/.")`` are ``out``), so the check reads the text.
    """
    return not text or text.endswith(("/", "\\")) or os.path.basename(text) in {".", ".."}
