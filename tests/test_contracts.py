"""Written contracts hold: plant kinds implement plants/base.py; public code is documented."""

from __future__ import annotations

import importlib
import inspect
import pkgutil

import numpy as np
import pytest

import ailc_cli
from ailc_cli.config.schema import PlantConfig
from ailc_cli.plants import PLANTS


@pytest.mark.parametrize("kind", sorted(PLANTS))
def test_plant_kinds_keep_the_contract(kind):
    # plants/base.py: a config block with its kind and n_joints, a flat float p,
    # and forward/inverse dynamics that are each other's inverse, writing only
    # their output (checked on random states, not by hasattr).
    k = PLANTS[kind]
    cfg = k.config()
    assert isinstance(cfg, PlantConfig) and cfg.kind == kind == k.name
    n = cfg.n_joints
    p = k.parameters(cfg)
    assert p.dtype == np.float64 and p.ndim == 1
    work = np.zeros(k.work_size(cfg))
    rng = np.random.default_rng(7)
    for _ in range(5):
        q, qd, qdd = rng.uniform(-2, 2, n), rng.uniform(-2, 2, n), rng.uniform(-5, 5, n)
        tau = np.full(n + 1, 99.0)  # one sentinel entry past the end
        k.inverse_dynamics(q, qd, qdd, p, work, tau[:n])
        assert tau[n] == 99.0 and np.all(np.isfinite(tau[:n]))
        back = np.full(n + 1, 99.0)
        k.forward_dynamics(q, qd, tau[:n], p, work, back[:n])
        assert back[n] == 99.0
        np.testing.assert_allclose(back[:n], qdd, rtol=1e-9, atol=1e-9)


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
