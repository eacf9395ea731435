"""What an export holds: a results file's :class:`~ailc_cli.storage.reader.RunData` and what it leaves out.

The names of ``/signals``, ``/metrics`` and ``/parameters`` are read from
the file, never assumed: an export holds whatever the controller kind
recorded, with units, descriptions, the config text and the provenance.
:func:`run_content` is what the ``.mat`` and the ``.npz`` export share
before each format's naming and typing (:mod:`.mat`, :mod:`.npz`).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ..metrics import METRIC_UNITS, METRICS
from ..storage.layout import SIGNAL_INFO
from ..storage.reader import RunData, open_results, plain_value


@dataclass
class Extras:
    """What :func:`~ailc_cli.storage.reader.load_results` leaves out.

    Attributes
    ----------
    signal_units, signal_descriptions : dict of str
        Per signal name (of ``/signals`` and ``/diverged/signals``).
    provenance : dict of list of str
        ``/provenance/<name>`` of the finished iterations.
    diverged : dict or None
        The diverged trial: ``iteration``, ``diverged_at`` (s, its last healthy
        sample; the file's ``/diverged`` attribute ``time``) and ``signals``.
    parameter_attrs : dict of dict
        The attributes of each ``/parameters`` dataset that has any (a
        profile's ``iteration`` and ``dt``).
    """

    signal_units: dict[str, str]
    signal_descriptions: dict[str, str]
    provenance: dict[str, list[str]]
    diverged: dict[str, Any] | None
    parameter_attrs: dict[str, dict[str, Any]]


def read_extras(path: Path, count: int) -> Extras:
    """The :class:`Extras` of the results file ``path``, provenance of its first ``count`` iterations."""
    with open_results(path) as f:
        units, desc = {}, {}
        for name, d in f["signals"].items():
            default = SIGNAL_INFO.get(name, ("", ""))
            desc[name] = str(plain_value(d.attrs.get("description", default[0])))
            units[name] = str(plain_value(d.attrs.get("units", default[1])))
        prov = {}
        if "provenance" in f:
            for name, d in f["provenance"].items():
                prov[name] = [str(plain_value(v)) for v in d[:count]]
        div: dict[str, Any] | None = None
        if "diverged" in f:
            g = f["diverged"]
            div = {
                "iteration": int(plain_value(g.attrs.get("iteration", 0))),
                "diverged_at": float(plain_value(g.attrs.get("time", np.nan))),
                "signals": {k: d[...] for k, d in g["signals"].items()} if "signals" in g else {},
            }
            for name in div["signals"]:
                units.setdefault(name, SIGNAL_INFO.get(name, ("", ""))[1])
                desc.setdefault(name, SIGNAL_INFO.get(name, ("", ""))[0])
        par_attrs = {k: {a: plain_value(v) for a, v in d.attrs.items()} for k, d in f["parameters"].items() if d.attrs}
    return Extras(units, desc, prov, div, par_attrs)


def metric_units(name: str) -> str:
    """The unit of a metric (empty when a plug-in kind's metric has none listed)."""
    return METRIC_UNITS.get(name, "")


def _metric_description(data: RunData, name: str) -> str:
    text = data.metric_descriptions.get(name, "")
    if not text and name in METRICS:
        text = METRICS[name].description
    return text


def _iteration_content(data: RunData, extras: Extras, j: int) -> dict[str, Any]:
    """Iteration ``j`` (0-based) as nested dicts of arrays."""
    out: dict[str, Any] = {
        "iteration": j + 1,
        "time": data.time,
        "signals": {k: v[j] for k, v in data.signals.items()},
        "metrics": {k: v[j] for k, v in data.metrics.items()},
        "parameters": {k: v[j] for k, v in data.parameters.items() if k.endswith("_T")},
        "schedule": {k: v[j] for k, v in data.schedule.items() if v.ndim and v.shape[0] > j},
        "provenance": {k: v[j] for k, v in extras.provenance.items() if len(v) > j},
    }
    return out


def units(data: RunData, extras: Extras) -> dict[str, Any]:
    """The units of time, of every signal, metric and reference signal."""
    return {
        "time": "s",
        "signals": dict(extras.signal_units),
        "metrics": {k: metric_units(k) for k in data.metrics},
        "reference": {"qd": "rad", "qd_dot": "rad/s", "qd_ddot": "rad/s^2"},
    }


def descriptions(data: RunData, extras: Extras) -> dict[str, Any]:
    """The descriptions of every signal and metric."""
    return {
        "signals": dict(extras.signal_descriptions),
        "metrics": {k: _metric_description(data, k) for k in data.metrics},
    }


def file_attrs(data: RunData) -> dict[str, Any]:
    """File attributes as plain str/int/float/bool."""
    out = {}
    for k, v in data.attrs.items():
        v = plain_value(v)
        if isinstance(v, np.ndarray):
            v = v.tolist()
        out[k] = v if isinstance(v, (str, int, float, bool)) else str(v)
    return out


def run_content(data: RunData, extras: Extras, js: list[int]) -> dict[str, Any]:
    """What both the .mat and the .npz export hold, before each format's naming and typing.

    ``time`` is the record's time vector, also of the diverged trial, whatever
    was exported; ``parameters`` every dataset of ``/parameters`` as stored
    (``<c>_T`` up to the finished iterations), ``parameter_attrs`` their attributes.
    """
    content: dict[str, Any] = {f"iter_{j + 1}": _iteration_content(data, extras, j) for j in js}
    content["time"] = data.time
    content["reference"] = dict(data.reference)
    content["parameters"] = dict(data.parameters)
    content["parameter_attrs"] = dict(extras.parameter_attrs)
    if extras.diverged is not None:
        content["diverged"] = extras.diverged
    content["units"] = units(data, extras)
    content["descriptions"] = descriptions(data, extras)
    content["config"] = data.config_yaml
    content["status"] = data.status
    return content
