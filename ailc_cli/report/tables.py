"""The report's tables as plain data: metrics, provenance, settings.

A :class:`Table` is headers, rows of already formatted strings, and notes;
:mod:`ailc_cli.report.page` renders it as Markdown or HTML and the CLI as
a terminal table, so all three show the same numbers. Values come from the
results file only.
"""

from __future__ import annotations

import csv
import io
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import yaml

from .context import RunView
from .convergence_study import footer_rows, notes as study_notes, study_of, untrusted


@dataclass
class Table:
    """A table of formatted cells.

    Attributes
    ----------
    headers : list of tuple of str
        Each header as one to three lines (name, unit, joint); empty lines
        are skipped. Columns of one metric share name and unit.
    rows : list of list of str
    notes : list of str
        Sentences printed under the table.
    numeric : bool
        Right-align every column but the first (a table of numbers), or
        left-align all (a table of names and values).
    """

    headers: list[tuple[str, ...]]
    rows: list[list[str]]
    notes: list[str] = field(default_factory=list)
    numeric: bool = True


@dataclass(frozen=True)
class MetricColumn:
    """A metric shown in the per-iteration table: short header, unit, format."""

    name: str
    header: str
    unit: str
    fmt: str


#: The per-iteration table (terminal, report.md, report.html). Every metric
#: of the file, per joint, with the wall time, is in metrics.csv.
METRIC_COLUMNS = (
    MetricColumn("sup_abs_e_settled", "sup|e| t≥t_s", "rad", ".2e"),
    MetricColumn("sup_abs_ephi", "sup|eφ|", "rad", ".2e"),
    MetricColumn("int_ephi_sq", "∫eφ² dt", "rad² s", ".2e"),
    MetricColumn("ea_in_layer", "ea in layer", "fraction", ".3f"),
    MetricColumn("sup_abs_u", "sup|u|", "N m", ".2e"),
    MetricColumn("norm_W", "‖W(T)‖", "N m", ".2e"),
    MetricColumn("norm_theta", "‖θ(T)‖", "N m", ".2e"),
)


def _flagged(view: RunView) -> dict[str, bool]:
    """Metrics not to trust at the stored step: from the file's convergence study, else its step check."""
    return {name: True for name in untrusted(view)}


def metrics_table(view: RunView) -> Table:
    """One row per finished iteration; per-joint metrics get a column per joint.

    A metric that the file's step check flagged (it moved more than the
    tolerance when the step was halved) is marked with a dagger; with a
    convergence study the dagger marks a metric not ``converged`` somewhere,
    and rows under the iterations give the study's extrapolated value, GCI,
    order and verdict (:mod:`.convergence_study`).
    """
    flagged = _flagged(view)
    metrics = view.data.metrics
    headers: list[tuple[str, ...]] = [("iter",)]
    getters = []
    shown: list[tuple[str, int | None]] = []
    for col in METRIC_COLUMNS:
        if col.name not in metrics:
            continue
        values = np.asarray(metrics[col.name])
        mark = " †" if flagged.get(col.name) else ""
        if values.ndim == 2:
            for i in range(values.shape[1]):
                headers.append((col.header + mark, col.unit, view.joint(i)))
                getters.append((values[:, i], col.fmt))
                shown.append((col.name, i))
        else:
            headers.append((col.header + mark, col.unit, ""))
            getters.append((values, col.fmt))
            shown.append((col.name, None))
    rows = [[str(j + 1)] + [format(float(v[j]), fmt) for v, fmt in getters] for j in range(view.J)]
    rows += footer_rows(view, shown)
    notes: list[str] = []
    if view.J == 0:
        notes.append("No finished iteration in the file, so no metrics.")
    study = study_notes(view)
    if study:  # the study decides what to trust (it includes every two-level comparison)
        notes.extend(study)
    elif view.data.step_check:
        tol = view.data.step_check["attrs"].get("tolerance")
        if any(flagged.get(c.name) for c in METRIC_COLUMNS):
            notes.append(
                f"† step-sensitive: moved more than the tolerance ({float(tol):.2g} relative) when the step "
                "was halved (ailc run --check-step); do not report it at this step (spec section 9)."
            )
        else:
            notes.append(
                f"Every metric shown moved less than the tolerance ({float(tol):.2g} relative) "
                "when the step was halved."
            )
    else:
        notes.append(
            "No step check in this file: run with --check-step to learn which metrics "
            "are step-sensitive (spec section 9)."
        )
    notes.append(
        f"t_s = t_settle = {view.t_settle:g} s; u is the average over each record interval ({view.record_dt:g} s)."
    )
    return Table(headers, rows, notes)


def metrics_csv(view: RunView) -> str:
    """Every metric of every iteration as CSV text (one column per metric and joint)."""
    names = sorted(view.data.metrics)
    header = ["iteration"]
    cols = []
    for name in names:
        values = np.asarray(view.data.metrics[name])
        if values.ndim == 2:
            for i in range(values.shape[1]):
                header.append(f"{name}[{i + 1}]")
                cols.append(values[:, i])
        else:
            header.append(name)
            cols.append(values)
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(header)
    for j in range(view.J):
        w.writerow([j + 1] + [repr(float(c[j])) for c in cols])
    return buf.getvalue()


def _or_unknown(value: Any) -> str:
    return str(value) if value not in (None, "") else "unknown"


def provenance_table(view: RunView) -> Table:
    """Where the numbers come from: tool, config hash, commit, step, scheme, status."""
    a = view.data.attrs
    status = view.status + (f" — {a['message']}" if a.get("message") else "")
    planned = a.get("iterations_planned")
    rows = [
        ["results file", str(view.data.path)],
        ["run name", _or_unknown(a.get("name"))],
        ["status", status],
        ["iterations", f"{view.J}" + (f" of {planned} planned" if planned else "")],
        *(
            [
                [
                    "controller",
                    str(a["controller_kind"])
                    + (
                        " — ORACLE: it reads the true state (and a model of the plant), not the measured positions"
                        if a.get("oracle")
                        else ""
                    ),
                ]
            ]
            if "controller_kind" in a
            else []
        ),
        *([["scenarios (B4)", str(a["scenarios"])]] if a.get("scenarios") else []),
        ["tool", f"ailc {_or_unknown(a.get('ailc_version'))}"],
        ["config sha256", _or_unknown(a.get("config_sha256"))],
        ["git commit", _or_unknown(a.get("git_commit"))],
        ["created (UTC)", _or_unknown(a.get("created_utc"))],
        ["finished (UTC)", _or_unknown(a.get("finished_utc"))],
        ["trial length T", f"{float(a.get('T', float('nan'))):g} s"],
        ["step dt", f"{view.dt:g} s"],
        ["record interval record_dt", f"{view.record_dt:g} s"],
        ["scheme", _or_unknown(a.get("scheme"))],
        ["schema version", _or_unknown(a.get("schema_version"))],
    ]
    check = view.data.step_check
    if check:
        ca = check["attrs"]
        flagged = [k for k, v in check["flagged"].items() if v]
        rows.append(
            [
                "step check",
                f"dt/2 = {float(ca.get('dt_fine', float('nan'))):g} s, tolerance "
                f"{float(ca.get('tolerance', float('nan'))):g}, dt/2 run {ca.get('status_fine', '?')}; "
                f"step-sensitive: {', '.join(flagged) if flagged else 'none'}",
            ]
        )
    else:
        rows.append(["step check", "none (ailc run --check-step)"])
    conv = study_of(view)
    if conv is not None:
        info = conv.info
        rows.append(
            [
                "convergence study",
                f"{info.levels} levels dt = {', '.join(f'{d:g}' for d in info.dt)} s "
                f"(ratio {info.ratio:g}), levels {', '.join(info.level_status)}; signals and rows of the "
                "finest level (ailc run --converge)",
            ]
        )
    env = [
        f"{k.removesuffix('_version')} {a[k]}"
        for k in ("python_version", "numpy_version", "numba_version", "h5py_version", "hdf5_version")
        if k in a
    ]
    if env:
        rows.append(
            [
                "environment",
                ", ".join(env)
                + (f"; {a['platform']}" if a.get("platform") else "")
                + (f"; host {a['host']}" if a.get("host") else ""),
            ]
        )
    return Table([("item",), ("value",)], rows, numeric=False)


SETTINGS_SECTIONS = ("plant", "reference", "initial_conditions", "controller", "simulation")


def _text(value: Any) -> str:
    if isinstance(value, list):
        return yaml.safe_dump(value, default_flow_style=True, width=10_000).strip()
    if isinstance(value, float):
        return f"{value:g}"
    return str(value)


def _pairs(prefix: str, value: dict[str, Any]) -> list[str]:
    out: list[str] = []
    for k, v in value.items():
        key = f"{prefix}{k}"
        out.extend(_pairs(f"{key}.", v) if isinstance(v, dict) else [f"{key} = {_text(v)}"])
    return out


def _section_rows(section: str, value: Any) -> list[list[str]]:
    """One row for the section's own values, one per sub-block (e.g. controller.observer)."""
    if not isinstance(value, dict):
        return [[section, _text(value)]]
    own = {k: v for k, v in value.items() if not isinstance(v, dict)}
    rows = [[section, ", ".join(_pairs("", own))]] if own else []
    rows += [[f"{section}.{k}", ", ".join(_pairs("", v))] for k, v in value.items() if isinstance(v, dict)]
    return rows


def settings_table(view: RunView) -> Table:
    """The resolved controller, plant and simulation settings stored with the run."""
    cfg = view.config
    rows: list[list[str]] = []
    for section in SETTINGS_SECTIONS:
        if section in cfg:
            rows.extend(_section_rows(section, cfg[section]))
    return Table(
        [("setting",), ("value",)],
        rows,
        numeric=False,
        notes=["The resolved config stored in the results file (defaults filled in)."],
    )
