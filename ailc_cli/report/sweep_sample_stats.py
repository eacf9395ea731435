"""The numbers of a sampled sweep's report: which points count, quantiles, Spearman sensitivities (issue 22).

A sweep whose definition has a ``sample:`` block (:mod:`ailc_cli.sweep.sample`)
draws its points from distributions, so its report shows distributions,
not grids (:mod:`.sweep_sample` draws the figures). This module holds what
those figures and the page share, without matplotlib:

- :func:`sampled_points`: the points that enter the statistics. Those are the
  sampled points (manifest entries with a ``sample`` index) that
  **completed**. A diverged, failed, interrupted or unfinished point is left
  out, and so is a draw refused at plan time (the manifest's
  ``skipped_invalid``). The counts are kept to be stated on the page;
- :func:`quantiles`: the 5, 50 and 95 % quantiles of each final-iteration
  measure (:data:`~.sweep_tables.MEASURES`), by :func:`numpy.quantile`'s
  default (linear) method;
- :func:`sensitivity`: Spearman's rank correlation of each measure with each
  sampled parameter, with its two-sided p-value
  (:func:`scipy.stats.spearmanr`). A parameter whose values are not numbers
  (a ``choice`` of files or names) has no rank order and gets no
  correlation;
- :func:`sample_report`: both, with their page tables, and
  :func:`sweep_report_tables`: the tables ``ailc report DIR --table-only``
  prints (the points table, then these two).

The sweep's grid keys, if the samples cross a grid, are pooled: every
statistic is over all the sampled points together, and the page says so.
"""

from __future__ import annotations

import csv
import io
import math
import warnings
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ..sweep.manifest import Manifest
from ..sweep.summary_table import Row
from .sweep_tables import MEASURES, Measure, final_value, is_numeric, rows_points_table, short_key, sweep_rows
from .tables import Table

#: The quantiles marked on the ECDFs and listed in the quantiles table.
QUANTILES = (0.05, 0.5, 0.95)


@dataclass
class SampledPoints:
    """The sampled points of a sweep and what was left out of their statistics.

    Attributes
    ----------
    params : list of str
        The sampled parameters (dotted keys), in the order of the ``sample:`` block.
    dists : dict
        Each parameter's distribution, ``{name: args}`` as in the sweep file.
    rows : list of Row
        The completed sampled points: the statistics are over them.
    refused : int
        Draws refused at plan time (invalid configs, ``skipped_invalid``).
    left_out : dict
        Sampled points that did not complete, counted by status (``diverged``...).
    pooled : list of str
        Other swept keys (a grid the samples cross) pooled in the statistics.
    cross : bool
        The block's ``cross``: the samples cross the grid (else they stand beside it).
    """

    params: list[str]
    dists: dict[str, dict[str, Any]]
    rows: list[Row]
    refused: int = 0
    left_out: dict[str, int] = field(default_factory=dict)
    pooled: list[str] = field(default_factory=list)
    cross: bool = True

    @property
    def drawn(self) -> int:
        """Every sampled point planned, refused ones included."""
        return len(self.rows) + self.refused + sum(self.left_out.values())

    def numeric(self, key: str) -> bool:
        """``key``'s values are numbers (so they have ranks): every distribution but a ``choice`` of other things."""
        return is_numeric([r.values.get(key) for r in self.rows])

    def column(self, key: str) -> np.ndarray:
        """The values of a numeric parameter over :attr:`rows`."""
        return np.array([float(r.values[key]) for r in self.rows])

    def finals(self, m: Measure) -> np.ndarray:
        """The final-iteration ``m`` over :attr:`rows` (NaN where a point has none)."""
        return np.array([final_value(r, m) for r in self.rows])

    def note(self) -> str:
        """The sentence the page states: how many points the statistics are over and what was left out."""
        parts = []
        if self.refused:
            parts.append(f"{self.refused} refused at plan time (an invalid draw)")
        parts += [f"{n} {status}" for status, n in sorted(self.left_out.items())]
        text = f"Statistics over the {len(self.rows)} completed of {self.drawn} sampled points"
        text += f"; left out: {', '.join(parts)}." if parts else "; none was left out."
        if self.pooled:
            text += f" The other swept keys ({', '.join(self.pooled)}) are pooled."
        return text


def sample_block(manifest: Manifest) -> dict[str, Any] | None:
    """The definition's ``sample:`` block (``None`` for a sweep without one)."""
    block = manifest.definition.get("sample")
    return block if isinstance(block, dict) and block.get("params") else None


def sampled_points(manifest: Manifest, rows: list[Row]) -> SampledPoints | None:
    """The sampled points of ``rows`` that completed, and the counts of the others (module docstring).

    ``rows`` are :func:`~ailc_cli.sweep.summary_table.build_rows` of
    ``manifest.points``, in order. ``None`` without a ``sample:`` block.
    """
    block = sample_block(manifest)
    if block is None:
        return None
    params = list(block["params"])
    sampled = [r for r, e in zip(rows, manifest.points, strict=True) if e.get("sample") is not None]
    done = [r for r in sampled if r.status == "complete"]
    left_out: dict[str, int] = {}
    for r in sampled:
        if r.status != "complete":
            left_out[r.status] = left_out.get(r.status, 0) + 1
    refused = sum(1 for s in manifest.skipped_invalid if s.get("sample") is not None)
    pooled = [k for k in manifest.keys if k not in params and len({repr(r.values.get(k)) for r in done}) > 1]
    return SampledPoints(params, dict(block["params"]), done, refused, left_out, pooled, bool(block.get("cross", True)))


# --------------------------------------------------------------- numbers
@dataclass(frozen=True)
class QuantileRow:
    """One measure's distribution over the sampled points."""

    measure: str
    n: int
    q: tuple[float, ...]
    lo: float
    hi: float


def quantiles(points: SampledPoints) -> list[QuantileRow]:
    """Per measure: the finite values' count, :data:`QUANTILES` (:func:`numpy.quantile`), min and max."""
    out = []
    for m in MEASURES:
        y = points.finals(m)
        y = y[np.isfinite(y)]
        if y.size:
            qs = tuple(float(v) for v in np.quantile(y, QUANTILES))
            out.append(QuantileRow(m.name, int(y.size), qs, float(y.min()), float(y.max())))
        else:
            out.append(QuantileRow(m.name, 0, tuple(math.nan for _ in QUANTILES), math.nan, math.nan))
    return out


@dataclass(frozen=True)
class Sensitivity:
    """Spearman's rank correlation of a measure with a parameter, over ``n`` points."""

    measure: str
    param: str
    n: int
    rho: float
    p: float


def spearman(x: np.ndarray, y: np.ndarray) -> tuple[int, float, float]:
    """``(n, rho, p)`` over the pairs where both are finite; NaN when fewer than 3 or either is constant."""
    ok = np.isfinite(x) & np.isfinite(y)
    x, y = x[ok], y[ok]
    n = int(x.size)
    if n < 3 or np.ptp(x) == 0 or np.ptp(y) == 0:
        return n, math.nan, math.nan
    # deferred: scipy.stats loads in about 0.3 s, and only a sampled sweep's report ranks anything (the points
    # table of ailc report DIR --table-only, which imports this module, does not)
    from scipy import stats

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # ties: spearmanr handles them (average ranks)
        res = stats.spearmanr(x, y)
    return n, float(res.statistic), float(res.pvalue)


def sensitivity(points: SampledPoints) -> list[Sensitivity]:
    """Per measure and numeric parameter, :func:`spearman` of the measure with the parameter."""
    out = []
    for m in MEASURES:
        y = points.finals(m)
        for key in points.params:
            if not points.numeric(key):
                continue
            out.append(Sensitivity(m.name, key, *spearman(points.column(key), y)))
    return out


# ---------------------------------------------------------------- tables
def _g(v: float) -> str:
    return "" if not math.isfinite(v) else f"{v:.4g}"


def _pct(q: float) -> str:
    return f"{100 * q:g} %"


def quantiles_table(points: SampledPoints, qrows: list[QuantileRow]) -> Table:
    """The quantiles as a page table."""
    headers: list[tuple[str, ...]] = [("metric",), ("n",), *[(_pct(q),) for q in QUANTILES], ("min",), ("max",)]
    body = [[r.measure, str(r.n), *[_g(v) for v in r.q], _g(r.lo), _g(r.hi)] for r in qrows]
    notes = [
        "Final iteration of each point, joints reduced as in the figures; quantiles by numpy.quantile (linear).",
        points.note(),
    ]
    return Table(headers, body, notes)


def sensitivity_table(points: SampledPoints, sens: list[Sensitivity]) -> Table:
    """The Spearman correlations as a page table: one row per measure, rho (p) per parameter."""
    params = [k for k in points.params if points.numeric(k)]
    by = {(s.measure, s.param): s for s in sens}
    headers: list[tuple[str, ...]] = [("metric",), *[(short_key(k, points.params), "rho (p)") for k in params]]
    body = []
    for m in MEASURES:
        cells = []
        for k in params:
            s = by[(m.name, k)]
            cells.append("" if not math.isfinite(s.rho) else f"{s.rho:+.3f} ({s.p:.2g})")
        body.append([m.name, *cells])
    notes = [
        "Spearman rank correlation (scipy.stats.spearmanr) of each final metric with each sampled "
        "parameter, two-sided p-value in brackets; empty: a constant column or fewer than 3 points.",
        points.note(),
    ]
    skipped = [k for k in points.params if k not in params]
    if skipped:
        notes.append(f"Not ranked (values are not numbers): {', '.join(skipped)}.")
    return Table(headers, body, notes)


#: The titles of the sampled report's sections (``report.md``), which ``--table-only`` prints too.
QUANTILES_TITLE = "Sampled parameters: distributions"
SENSITIVITY_TITLE = "Sensitivity: rank correlation with each sampled parameter"


@dataclass(frozen=True)
class SampleReport:
    """The numbers and tables of a sampled sweep's report: what the page, the CSV files and ``--table-only`` share."""

    points: SampledPoints
    quantiles: list[QuantileRow]
    sensitivity: list[Sensitivity]

    def tables(self) -> list[tuple[str, Table]]:
        """The quantiles and sensitivity tables, each with its section's title, in the page's order."""
        return [
            (QUANTILES_TITLE, quantiles_table(self.points, self.quantiles)),
            (SENSITIVITY_TITLE, sensitivity_table(self.points, self.sensitivity)),
        ]


def sample_report(manifest: Manifest, rows: list[Row]) -> SampleReport | None:
    """:func:`quantiles` and :func:`sensitivity` of :func:`sampled_points` (``None`` without a ``sample:`` block)."""
    points = sampled_points(manifest, rows)
    if points is None:
        return None
    return SampleReport(points, quantiles(points), sensitivity(points))


def sweep_report_tables(sweep_dir: Path) -> list[tuple[str, Table]]:
    """The tables ``ailc report DIR --table-only`` prints; reads the folder, writes nothing.

    The points table (:func:`~.sweep_tables.sweep_table`), then, for a sweep
    with a ``sample:`` block, the quantiles and the Spearman sensitivity
    tables of its report (the same :class:`~.tables.Table` the page holds and
    ``quantiles.md`` and ``sensitivity.md`` are written from), each with the
    title of its section of ``report.md``.

    Raises
    ------
    AilcUserError
        An unreadable manifest.
    """
    manifest, rows = sweep_rows(sweep_dir)
    out = [("Points", rows_points_table(manifest, rows))]
    report = sample_report(manifest, rows)
    return out + (report.tables() if report is not None else [])


def _csv(header: list[str], lines: list[list[Any]]) -> str:
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(header)
    for line in lines:
        w.writerow(
            [
                "" if isinstance(v, float) and not math.isfinite(v) else (repr(v) if isinstance(v, float) else v)
                for v in line
            ]
        )
    return buf.getvalue()


def quantiles_csv(qrows: list[QuantileRow]) -> str:
    """``quantiles.csv``: ``metric, n, q05, q50, q95, min, max`` (full precision; empty: no value)."""
    names = [f"q{round(100 * q):02d}" for q in QUANTILES]
    return _csv(["metric", "n", *names, "min", "max"], [[r.measure, r.n, *r.q, r.lo, r.hi] for r in qrows])


def sensitivity_csv(sens: list[Sensitivity]) -> str:
    """``sensitivity.csv``: ``metric, parameter, n, spearman_rho, p_value`` (full precision; empty: none)."""
    return _csv(
        ["metric", "parameter", "n", "spearman_rho", "p_value"], [[s.measure, s.param, s.n, s.rho, s.p] for s in sens]
    )
