"""ailc: observer-based adaptive iterative learning control with a filtered
fuzzy neural network, for robot manipulators (spec: ``spec/controller.md``).

The CLI (``ailc``) is a thin shell over this library::

    from ailc_cli import load_config, run_experiment, load_results
    cfg = load_config("configs/paper.yaml", ["simulation.iterations=3"])
    summary = run_experiment(cfg, "outputs/paper.h5", overwrite=True)
    data = load_results("outputs/paper.h5")

Flow: config -> plants, controller -> engine -> iteration loop (iterations) -> storage -> report, sweep -> cli
(the layers: ``docs/architecture.md``).

The names below are imported on first use (PEP 562): ``import ailc_cli`` loads
nothing heavy, so a command that computes nothing (``ailc --version``,
``ailc schema``, ``ailc report``) never imports numba or compiles.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from .lazy import lazy_names
from .storage.provenance import ailc_version

if TYPE_CHECKING:  # what the lazy names are, for type checkers and editors
    from .config import (
        ExperimentConfig as ExperimentConfig,
        config_hash as config_hash,
        diagnose as diagnose,
        load_config as load_config,
    )
    from .errors import AilcUserError as AilcUserError, ConfigError as ConfigError, ResultsFileError as ResultsFileError
    from .experiment import (
        RunOutcome as RunOutcome,
        RunSummary as RunSummary,
        run_experiment as run_experiment,
        simulate_experiment as simulate_experiment,
        write_outcome as write_outcome,
    )
    from .iterations import IterationResult as IterationResult, iterate as iterate, prepare as prepare
    from .storage.reader import RunData as RunData, load_results as load_results, open_run as open_run

__version__ = ailc_version()

#: Public name -> the module that defines it.
_LAZY = {
    "AilcUserError": "errors",
    "ConfigError": "errors",
    "ResultsFileError": "errors",
    "ExperimentConfig": "config",
    "config_hash": "config",
    "diagnose": "config",
    "load_config": "config",
    "RunOutcome": "experiment",
    "RunSummary": "experiment",
    "run_experiment": "experiment",
    "simulate_experiment": "experiment",
    "write_outcome": "experiment",
    "IterationResult": "iterations",
    "iterate": "iterations",
    "prepare": "iterations",
    "RunData": "storage.reader",
    "load_results": "storage.reader",
    "open_run": "storage.reader",
}


__getattr__, __dir__ = lazy_names(__name__, _LAZY)


__all__ = sorted(_LAZY)
