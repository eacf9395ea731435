"""ailc: observer-based adaptive iterative learning control with a filtered
fuzzy neural network, for robot manipulators (spec: ``spec/controller.md``).

The CLI (``ailc``) is a thin shell over this library::

    from ailc_cli import load_config, run_experiment, load_results
    cfg = load_config("configs/paper.yaml", ["simulation.iterations=3"])
    summary = run_experiment(cfg, "outputs/paper.h5", overwrite=True)
    data = load_results("outputs/paper.h5")

Flow: config -> plants, controller -> engine -> iteration loop (iterations) -> storage -> report, sweep -> cli.
"""

from ._deprecated import install_moved_modules as _install_moved_modules, renamed_attributes as _renamed
from .config import ExperimentConfig, config_hash, diagnose, load_config
from .errors import AilcUserError, ConfigError, ResultsFileError
from .experiment import RunOutcome, RunSummary, run_experiment, simulate_experiment, write_outcome
from .iterations import IterationResult, iterate, prepare
from .storage.provenance import ailc_version
from .storage.results import RunData, load_results

__version__ = ailc_version()

#: Deprecated names (issue 11), still resolved with a ``DeprecationWarning`` that names the new one.
__getattr__ = _renamed(__name__, {"simulate": "ailc_cli:simulate_experiment"})
_install_moved_modules()  # ailc_cli.runner, ailc_cli.sweep.runner

__all__ = [
    "AilcUserError",
    "ConfigError",
    "ExperimentConfig",
    "IterationResult",
    "ResultsFileError",
    "RunData",
    "RunOutcome",
    "RunSummary",
    "config_hash",
    "diagnose",
    "iterate",
    "load_config",
    "load_results",
    "prepare",
    "run_experiment",
    "simulate_experiment",
    "write_outcome",
]
