"""Options of ``ailc sweep`` that the library takes too: executor kinds, store modes (no imports, for start-up)."""

from __future__ import annotations

from enum import StrEnum


class ExecutorKind(StrEnum):
    """The executors ``ailc sweep --executor`` names."""

    local = "local"
    dask = "dask"
    dask_local = "dask-local"


class StoreKind(StrEnum):
    """``ailc sweep --store``: what each point keeps (:data:`~ailc_cli.sweep.spec.STORE_HELP`)."""

    full = "full"
    metrics = "metrics"
