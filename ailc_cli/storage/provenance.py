"""Where a number came from: code version, git commit, host, library versions."""

from __future__ import annotations

import functools
import json
import platform
import socket
import subprocess
import sys
from datetime import UTC, datetime
from importlib import metadata
from pathlib import Path
from typing import Any


def ailc_version() -> str:
    """The installed distribution's version (``0+unknown`` when not installed)."""
    try:
        return metadata.version("ailc")
    except metadata.PackageNotFoundError:
        return "0+unknown"


@functools.lru_cache(maxsize=1)
def git_commit() -> str:
    """``HEAD`` of the checkout the package runs from, ``+dirty`` if modified; ``""`` if unknown."""
    here = Path(__file__).resolve().parent
    try:
        head = subprocess.run(["git", "rev-parse", "HEAD"], cwd=here, capture_output=True, text=True, timeout=5)
        if head.returncode != 0:
            return ""
        dirty = subprocess.run(
            ["git", "status", "--porcelain", "--untracked-files=no"],
            cwd=here,
            capture_output=True,
            text=True,
            timeout=5,
        )
        return head.stdout.strip() + ("+dirty" if dirty.stdout.strip() else "")
    except (OSError, subprocess.SubprocessError):
        return ""


def utc_now() -> str:
    """Current UTC time, ISO 8601 with seconds."""
    return datetime.now(UTC).isoformat(timespec="seconds")


def environment() -> dict[str, str]:
    """Versions and host recorded in every results file."""
    # deferred for start-up time: this module gives `ailc --version` its version, which must not load numba or h5py
    import h5py
    import numba
    import numpy

    return {
        "ailc_version": ailc_version(),
        "git_commit": git_commit(),
        "python_version": platform.python_version(),
        "numpy_version": numpy.__version__,
        "numba_version": numba.__version__,
        "h5py_version": h5py.__version__,
        "hdf5_version": h5py.version.hdf5_version,
        "host": socket.gethostname(),
        "platform": f"{sys.platform}-{platform.machine()}",
    }


def plugin_attrs(cfg: Any) -> dict[str, str]:
    """The results file's record of the code a config's plugins ran (issue 21); ``{}`` when it names none.

    Attribute ``plugins``: a JSON list with each plugin file's path and
    SHA-256, each plugin module's name and version, and the distribution and
    version of a kind an installed package's entry point registered.
    """
    # deferred for start-up time: `ailc --version` imports this module, and the config package loads pydantic
    from ..config.plugins import provenance

    kinds = [("plant", cfg.plant.kind), ("controller", cfg.controller.kind)]
    records = provenance([p.model_dump() for p in cfg.plugins], kinds)
    return {"plugins": json.dumps(records)} if records else {}
