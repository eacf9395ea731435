"""Options of ``ailc sweep`` that the library takes too: the executor kinds (no imports, for the command's start-up)."""

from __future__ import annotations

from enum import StrEnum


class ExecutorKind(StrEnum):
    """The executors ``ailc sweep --executor`` names."""

    local = "local"
    dask = "dask"
    dask_local = "dask-local"
