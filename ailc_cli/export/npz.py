"""The NumPy export: ``numpy.savez_compressed``, no pickled objects, arrays in their HDF5 shapes.

A run's file holds the ``.mat`` content (:mod:`.mat`) as flat keys:
``time``, ``iter_K/time``, ``iter_K/signals/<name>``,
``iter_K/metrics/<name>``, ``iter_K/parameters/<name>``,
``reference/<name>``, ``parameters/<name>``,
``parameter_attrs/<name>/<attr>``, ``diverged/diverged_at``,
``diverged/signals/<name>``, ``units/signals/<name>``, ``config``,
``attrs/<name>`` and ``iterations``.

A sweep's summary: ``table/<column>``, ``metrics/<name>``, ``columns`` and ``keys``.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from ..durable import atomic_write
from ..storage.reader import RunData
from .content import Extras, file_attrs, run_content

if TYPE_CHECKING:
    from ..sweep.summary_table import SummaryTable


def _flat(prefix: str, v: Any, out: dict[str, np.ndarray]) -> None:
    if isinstance(v, dict):
        for k, x in v.items():
            _flat(f"{prefix}/{k}" if prefix else str(k), x, out)
        return
    arr = np.asarray(v)
    if arr.dtype == object:
        arr = np.asarray([str(x) for x in arr.ravel()]).reshape(arr.shape)
    out[prefix] = arr


def run_npz(data: RunData, extras: Extras, js: list[int]) -> dict[str, np.ndarray]:
    """A run's iterations ``js`` (0-based) as the arrays of the ``.npz`` file."""
    content = run_content(data, extras, js)
    content["attrs"] = file_attrs(data)
    content["iterations"] = np.asarray([j + 1 for j in js], dtype=np.int64)
    out: dict[str, np.ndarray] = {}
    _flat("", content, out)
    return out


def sweep_npz(table: SummaryTable) -> dict[str, np.ndarray]:
    """A sweep's summary table as the arrays of the ``.npz`` file."""
    content = {
        f"table/{c}": np.asarray(table.table[c]).astype(str)
        if table.table[c].dtype.kind in "OS"
        else np.asarray(table.table[c])
        for c in table.columns
    }
    content.update({f"metrics/{k}": v for k, v in table.metrics.items()})
    content["columns"] = np.asarray(table.columns, dtype=str)
    content["keys"] = np.asarray(table.keys, dtype=str)
    return content


def write_npz(path: Path, content: Mapping[str, Any]) -> None:
    """Write ``content`` as the ``.npz`` file ``path``, durably."""

    def write(tmp: Path) -> None:
        with open(tmp, "wb") as f:
            np.savez_compressed(f, **content)

    atomic_write(path, write)
