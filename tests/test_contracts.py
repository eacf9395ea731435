"""Written contracts hold: plant kinds implement plants/base.py; public code is documented."""

from __future__ import annotations

import importlib
import inspect
import pkgutil

import pytest

import ailc_cli
from ailc_cli.plants import PLANTS, base

CONTRACT = ("N_JOINTS", "PARAM_NAMES", "parameters", "acceleration", "inertia", "coriolis", "gravity")


@pytest.mark.parametrize("kind", sorted(PLANTS))
def test_plant_kinds_implement_the_contract(kind):
    module = PLANTS[kind]
    missing = [name for name in CONTRACT if not hasattr(module, name)]
    assert not missing, f"{kind} lacks {missing} (see {base.__name__})"
    assert len(module.PARAM_NAMES) == len(set(module.PARAM_NAMES))


def _public_functions():
    for info in pkgutil.walk_packages(ailc_cli.__path__, prefix="ailc_cli."):
        module = importlib.import_module(info.name)
        yield module.__name__, module
        for name, obj in vars(module).items():
            if name.startswith("_") or getattr(obj, "__module__", None) != module.__name__:
                continue
            if inspect.isfunction(obj) or inspect.isclass(obj):
                yield f"{module.__name__}.{name}", obj
            elif hasattr(obj, "py_func"):  # numba dispatcher
                yield f"{module.__name__}.{name}", obj.py_func


def test_every_public_module_function_and_class_has_a_docstring():
    undocumented = [name for name, obj in _public_functions() if not (inspect.getdoc(obj) or "").strip()]
    assert not undocumented, undocumented
