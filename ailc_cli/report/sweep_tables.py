"""The sweep report's numbers and tables: each point's final-iteration measures, the points and failures tables.

What the sweep's figures (:mod:`.sweep`) and ``ailc report DIR --table-only``
share; it reads the manifest and the point files only
(:func:`~ailc_cli.sweep.summary_table.build_rows`) and imports no matplotlib,
so the table alone does not pay for it. The points table's first-below
columns are of each point's controller kind's headline metric
(:mod:`ailc_cli.sweep.summary_columns`): one per headline present.
"""

from __future__ import annotations

import json
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import AilcUserError
from ..sweep.manifest import Manifest, load_manifest
from ..sweep.plan import format_values
from ..sweep.summary_columns import first_below_column, headline_label
from ..sweep.summary_table import Row, build_rows
from .tables import Table


@dataclass(frozen=True)
class Measure:
    """A final-iteration number of a point, reduced over joints."""

    name: str
    label: str
    reduce: Callable[[np.ndarray], float]
    metric: str

    def per_iteration(self, arr: np.ndarray) -> np.ndarray:
        """(J, n) or (J,) -> (J,)."""
        a = np.asarray(arr, dtype=float)
        return a if a.ndim == 1 else np.apply_along_axis(self.reduce, 1, a)


def _max(a: np.ndarray) -> float:
    return float(np.max(a))


def _sum(a: np.ndarray) -> float:
    return float(np.sum(a))


#: The paper's dead-zone error energy, summed over joints as its kind's first-below threshold is
#: (:func:`~ailc_cli.sweep.summary_columns.first_below`).
HEADLINE = Measure("int_ephi_sq", "sum_i int ephi_i^2 dt", _sum, "int_ephi_sq")
MEASURES = (
    Measure("sup_abs_e_settled", "max_i sup|e_i| t>=t_settle (rad)", _max, "sup_abs_e_settled"),
    Measure("rms_e", "max_i rms(e_i) (rad)", _max, "rms_e"),
    HEADLINE,
    Measure("sup_abs_u", "max_i sup|u_i| (N m)", _max, "sup_abs_u"),
    Measure("norm_theta", "||theta(T)||", _max, "norm_theta"),
    Measure("norm_W", "||W(T)||_F", _max, "norm_W"),
)
HEATMAP_MEASURES = MEASURES[:4]
CONVERGENCE_MEASURES = (MEASURES[0], HEADLINE)


def final_value(row: Row, m: Measure) -> float:
    """The point's final-iteration ``m`` (NaN when it has no finished iteration of it)."""
    arr = row.metrics.get(m.metric)
    if arr is None or not np.size(arr) or row.iterations_completed == 0:
        return float("nan")
    return float(m.per_iteration(arr)[-1])


def hashable(v: Any) -> Any:
    """A swept value as a dictionary key (its JSON text)."""
    return json.dumps(v, sort_keys=True)


def is_numeric(vals: list[Any]) -> bool:
    """Every value a number (not a boolean)."""
    return all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in vals)


def distinct(rows: list[Row], key: str) -> list[Any]:
    """The values of ``key`` over ``rows``, each once; sorted when they are numbers."""
    seen: dict[str, Any] = {}
    for r in rows:
        seen.setdefault(hashable(r.values.get(key)), r.values.get(key))
    vals = list(seen.values())
    if is_numeric(vals):
        return sorted(vals)
    return vals


def short_key(key: str, keys: list[str]) -> str:
    """``key``'s last part when no other of ``keys`` ends alike, else ``key``."""
    last = key.rsplit(".", 1)[-1]
    return last if [k.rsplit(".", 1)[-1] for k in keys].count(last) == 1 else key


def _fmt(v: float) -> str:
    return "" if not np.isfinite(v) else f"{v:.3e}"


def _first_iter(r: Row, column: str) -> str:
    """A point's first-below cell: its iteration, ``never``, or empty for another kind's headline."""
    if r.first_below_column != column:
        return ""
    return "never" if r.first_below < 0 else str(r.first_below)


def points_table(rows: list[Row], keys: list[str]) -> Table:
    """One line per point: its values of ``keys``, status, final measures and its first-below column(s)."""
    headlines = list(dict.fromkeys(r.headline for r in rows))
    firsts = [first_below_column(h) for h in headlines]
    labels = [headline_label(h) for h in headlines]
    headers = [
        ("point",),
        *[(short_key(k, keys),) for k in keys],
        ("status",),
        ("iterations",),
        *[(m.name, "final") for m in MEASURES[:4]],
        *[("first iter", f"{label} < thr") for label in labels],
    ]
    body = [
        [
            r.point_id,
            *[r.labels[k] if k in r.labels else json.dumps(r.values.get(k)) for k in keys],  # variants by name
            r.status,
            str(r.iterations_completed),
            *[_fmt(final_value(r, m)) for m in MEASURES[:4]],
            *[_first_iter(r, c) for c in firsts],
        ]
        for r in rows
    ]
    notes = [
        "Final iteration of each point; joints reduced as in the figure titles "
        f"(max, or sum for {headline_label(HEADLINE.metric)}).",
        f"Every metric per joint is in summary.csv and summary.h5 ({', '.join(firsts)}).",
    ]
    return Table(headers, body, notes)


def failures_table(rows: list[Row]) -> Table | None:
    """The points that did not complete, with their message (``None`` when every point did)."""
    bad = [r for r in rows if r.status != "complete"]
    if not bad:
        return None
    return Table(
        [("point",), ("values",), ("status",), ("message",)],
        [[r.point_id, format_values(r.values), r.status, r.message] for r in bad],
        numeric=False,
    )


def by_variants(rows: list[Row], manifest: Manifest) -> tuple[list[str], list[str]]:
    """A comparison's axes and the swept keys no variant sets; each row's values gain its variants.

    Returns ``([], manifest.keys)`` for a sweep without axes. With axes, the
    figures and the points table go by the variants' names and those other keys.
    """
    axes = list(dict.fromkeys(a for r in rows for a in r.labels))
    if not axes:
        return [], list(manifest.keys)
    for r in rows:
        r.values = {**r.values, **r.labels}
    return axes, [k for k in manifest.keys if k not in manifest.variant_keys]


def varying(rows: list[Row], keys: list[str]) -> list[str]:
    """The keys with more than one value over ``rows``."""
    return [k for k in keys if len(distinct(rows, k)) > 1]


def sweep_rows(sweep_dir: Path) -> tuple[Manifest, list[Row]]:
    """A sweep directory's manifest and its rows, a comparison's named by their variants; writes nothing.

    Raises
    ------
    AilcUserError
        An unreadable manifest.
    """
    manifest = load_manifest(Path(sweep_dir), with_metrics=True)
    rows = build_rows(manifest.points, Path(sweep_dir), manifest.threshold, manifest.iterations_to, manifest.base_kind)
    return manifest, rows


def rows_points_table(manifest: Manifest, rows: list[Row]) -> Table:
    """The points table of ``rows`` (those of :func:`sweep_rows`), as the report's page has it."""
    axes, others = by_variants(rows, manifest)
    return points_table(rows, varying(rows, [*axes, *others]) if axes else manifest.keys)


def sweep_table(sweep_dir: Path) -> Table:
    """The points table of a sweep directory (the first table of ``ailc report DIR --table-only``); writes nothing.

    Raises
    ------
    AilcUserError
        An unreadable manifest.
    """
    return rows_points_table(*sweep_rows(sweep_dir))


def iterations_to_threshold(manifest: Manifest, override: float | None = None) -> float:
    """The threshold of ``iterations_to``: the report's option, else the sweep file's, else 1e-3 rad (B5)."""
    if override is not None:
        if not (np.isfinite(override) and override > 0):
            raise AilcUserError(
                f"--iterations-to {override}: must be a positive finite error in rad. Fix: e.g. --iterations-to 1e-3."
            )
        return float(override)
    return float(manifest.iterations_to)
