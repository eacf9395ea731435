"""``ailc report``: the paper's figures and a one-page summary, from results files only.

The report reads an HDF5 results file one iteration at a time
(:func:`ailc_cli.storage.reader.open_run`; issue 20), or a sweep folder, and never re-runs the
simulation. Modules, one job each:

- ``context``: what a report needs to know about a run (name, config, iteration, status line);
- ``style``: palette (colour-blind and greyscale safe), caption line, saving;
- ``figures``: the eight figures of one run, as pure functions returning Figures;
- ``tables``: metrics, provenance and settings tables as plain data; metrics.csv;
- ``convergence_study``: what the tables and figures show of a run's step-convergence study;
- ``page``: the page (a report document), rendered as report.md and the self-contained report.html;
- ``build``: :func:`write_report`, the whole report of one file;
- ``compare``: :func:`write_compare`, several runs overlaid in one figure set;
- ``sweep``: the report of a sweep folder (its numbers and tables: ``sweep_tables``; the
  comparison of a sweep with axes: ``sweep_compare``);
- ``command``: the CLI glue of ``ailc report`` (parses options, calls the library, prints).

matplotlib is imported only in this package (practices: heavy dependencies at the edges),
and only by the modules that draw.
"""

from __future__ import annotations

from ..lazy import lazy_names

__all__ = ["ReportError", "ReportResult", "RunView", "default_out_dir", "write_compare", "write_report"]

_WHERE = {
    "ReportResult": "build",
    "default_out_dir": "build",
    "write_report": "build",
    "ReportError": "context",
    "RunView": "context",
    "write_compare": "compare",
}


__getattr__, __dir__ = lazy_names(__name__, _WHERE)
