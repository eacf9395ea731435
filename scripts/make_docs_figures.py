"""Regenerate the docs figures: docs/figures/*.png from the paper experiment.

Runs ``configs/paper.yaml`` (10 iterations of T = 15 s, about 15 s on one
core) into a temporary results file and writes the ``ailc report`` figures
of it, at the paper's iteration 5, to ``docs/figures/``::

    .venv/bin/python scripts/make_docs_figures.py
    .venv/bin/python scripts/make_docs_figures.py --results outputs/paper.h5   # reuse a run

Only the PNG figures are kept (report.md/html stay in the temporary folder).
PNGs carry no date stamp, so an unchanged run regenerates identical files.
"""

from __future__ import annotations

import argparse
import shutil
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from ailc_cli import load_config, run_experiment  # noqa: E402
from ailc_cli.report import write_report  # noqa: E402

CONFIG = ROOT / "configs" / "paper.yaml"
TARGET = ROOT / "docs" / "figures"
ITERATION = 5  # the iteration the paper's Figures 2-5 show


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--results", type=Path, help="use this results file instead of running the paper config")
    parser.add_argument("--out", type=Path, default=TARGET, help=f"folder for the PNGs (default {TARGET})")
    args = parser.parse_args(argv)
    with tempfile.TemporaryDirectory(prefix="ailc-docs-") as tmp:
        results = args.results
        if results is None:
            results = Path(tmp) / "paper.h5"
            cfg = load_config(CONFIG)
            print(f"running {CONFIG.relative_to(ROOT)} ({cfg.simulation.iterations} iterations) ...", flush=True)
            summary = run_experiment(cfg, results)
            if summary.status != "complete":
                print(f"the paper run ended '{summary.status}': {summary.message}", file=sys.stderr)
                return 1
        report = write_report(results, Path(tmp) / "report", "png", ITERATION)
        args.out.mkdir(parents=True, exist_ok=True)
        for path in report.figures.values():
            shutil.copy(path, args.out / path.name)
            print(f"wrote {(args.out / path.name)} ({path.stat().st_size // 1024} KiB)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
