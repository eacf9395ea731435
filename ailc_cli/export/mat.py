"""The MATLAB export: ``scipy.io.savemat``, MATLAB 5 format, 1-D arrays as columns.

A run's file (``K`` is the 1-based iteration; a name that is not a MATLAB
identifier becomes one by :func:`matlab_name`):

``iter_K``
    struct with ``iteration``, ``time`` (N, 1) s, ``signals.<name>`` (N, k)
    as stored, ``metrics.<name>`` (n, 1) or scalar, ``parameters.<c>_T``,
    ``schedule.<q0|qdot0|eps>`` (n, 1), ``provenance.{ailc_version,git_commit}``;
``time``
    (N, 1) s, the record's time vector (also when no iteration finished);
``reference.{qd,qd_dot,qd_ddot}``
    (N, n);
``parameters.<name>``
    every dataset of ``/parameters`` as stored (``<c>0``, ``<c>_T`` (J, ...),
    ``<c>_profile``, the profile the next trial would apply), and
    ``parameter_attrs.<name>.<attr>`` their attributes (a profile's
    ``iteration`` and ``dt``);
``diverged`` (when the run diverged)
    ``iteration``, ``diverged_at`` (s, the trial's last healthy sample) and
    the trial's ``signals`` on ``time``, NaN after the last healthy sample;
``units.{time,signals,metrics,reference}.<name>``, ``descriptions.{signals,metrics}.<name>``
    as strings;
``config``
    the resolved config, YAML text;
``provenance``
    every file attribute (status, message, config_sha256, git_commit,
    versions, dt, ...);
``status``, ``message``; ``iterations``
    the row of the exported K.

``scipy.io.loadmat`` gives every array of two or more dimensions back in its
HDF5 shape; a 1-D array of length N comes back as (N, 1).

A sweep's summary: ``summary.<column>`` (numbers as columns, text as cell
arrays), ``columns`` (the original names in order), ``keys``,
``metrics.<name>`` (P, J, n), ``units.metrics.<name>`` and ``attrs``.
"""

from __future__ import annotations

import re
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from ..durable import atomic_write
from ..storage.reader import RunData
from .content import Extras, file_attrs, metric_units, run_content

if TYPE_CHECKING:
    from ..sweep.summary_table import SummaryTable

_IDENT = re.compile(r"[^A-Za-z0-9_]")


def matlab_name(name: str) -> str:
    """``name`` as a MATLAB identifier: other characters become ``_``, a leading non-letter gets ``x``."""
    ident = _IDENT.sub("_", str(name))
    if not ident or not ident[0].isalpha():
        ident = "x" + ident
    return ident[:63]


def _mat_value(v: Any) -> Any:
    if isinstance(v, dict):
        return {matlab_name(k): _mat_value(x) for k, x in v.items()}
    return v


def run_mat(data: RunData, extras: Extras, js: list[int]) -> dict[str, Any]:
    """A run's iterations ``js`` (0-based) as the variables of the ``.mat`` file."""
    content = run_content(data, extras, js)
    content["provenance"] = file_attrs(data)
    content["message"] = str(data.attrs.get("message", ""))
    content["iterations"] = np.asarray([j + 1 for j in js], dtype=float).reshape(1, -1)
    return {matlab_name(k): _mat_value(v) for k, v in content.items()}


def sweep_mat(table: SummaryTable) -> dict[str, Any]:
    """A sweep's summary table as the variables of the ``.mat`` file."""
    summary = {}
    for c in table.columns:
        col = table.table[c]
        summary[matlab_name(c)] = (
            np.asarray(col, dtype=object) if col.dtype.kind in "OUS" else np.asarray(col, dtype=float)
        )
    return {
        "summary": summary,
        "columns": np.asarray(table.columns, dtype=object).reshape(1, -1),
        "keys": np.asarray(table.keys, dtype=object).reshape(1, -1),
        "metrics": {matlab_name(k): v for k, v in table.metrics.items()},
        "units": {"metrics": {matlab_name(k): metric_units(k) for k in table.metrics}},
        "attrs": {matlab_name(k): (v if isinstance(v, (str, int, float)) else str(v)) for k, v in table.attrs.items()},
    }


def write_mat(path: Path, content: dict[str, Any]) -> None:
    """Write ``content`` as the ``.mat`` file ``path``, durably."""
    # deferred for start-up time: scipy.io is loaded by a .mat export only, not by ailc export -f csv or npz
    from scipy.io import savemat

    def write(tmp: Path) -> None:  # opened here: savemat would replace the OS error by its own words
        with open(tmp, "wb") as f:
            # scipy takes an open file (documented), its type stubs only a path
            savemat(f, content, oned_as="column", long_field_names=True, do_compression=True)  # type: ignore[arg-type]

    atomic_write(path, write)
