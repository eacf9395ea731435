"""Experiment configs: schema, YAML loading, design diagnostics."""

from .diagnostics import Diagnostics, diagnose, resolve
from .loader import apply_overrides, config_hash, config_to_yaml, load_config
from .schema import ExperimentConfig

__all__ = [
    "Diagnostics",
    "ExperimentConfig",
    "apply_overrides",
    "config_hash",
    "config_to_yaml",
    "diagnose",
    "load_config",
    "resolve",
]
