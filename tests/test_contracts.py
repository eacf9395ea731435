"""Written contracts hold: plant kinds implement plants/base.py, controller kinds controllers/base.py; public code
is documented."""

from __future__ import annotations

import importlib
import inspect
import pkgutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import ailc_cli
from ailc_cli.config.schema import PlantConfig
from ailc_cli.controllers import CONTROLLERS
from ailc_cli.metrics import COMMON_METRICS
from ailc_cli.plants import PLANTS

ROOT = Path(__file__).resolve().parents[1]


#: What a kind's block cannot default: the urdf kind names a file (issue 19); the rest take their defaults.
REQUIRED = {"urdf": {"path": str(ROOT / "configs" / "robots" / "ur5.urdf")}}


@pytest.mark.parametrize("kind", sorted(PLANTS))
def test_plant_kinds_keep_the_contract(kind):
    # plants/base.py: a config block with its kind and n_joints, a flat float p,
    # and forward/inverse dynamics that are each other's inverse, writing only
    # their output (checked on random states, not by hasattr).
    k = PLANTS[kind]
    cfg = k.config(**REQUIRED.get(kind, {}))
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


#: Every registered controller kind's config block, metric info and headline, then whether numba was imported.
LOOK_UP_KINDS = """
import sys
from ailc_cli.registry import CONTROLLERS
assert [k.config.model_json_schema() for k in CONTROLLERS.values()]
assert [k.metric_info for k in CONTROLLERS.values()] and [k.headline for k in CONTROLLERS.values()]
print(sorted(m for m in sys.modules if m == "numba" or m.endswith(".kernel")))
"""

#: Runs what follows without the package root's ``__init__`` (a namespace of the package's folder).
WITHOUT_ROOT = """
import sys, types
root = types.ModuleType("ailc_cli")
root.__path__ = [sys.argv[1] + "/ailc_cli"]
sys.modules["ailc_cli"] = root
"""


def _python(code: str) -> str:
    res = subprocess.run([sys.executable, "-c", code, str(ROOT)], capture_output=True, text=True, cwd=ROOT)
    assert res.returncode == 0, res.stderr[-3000:]
    return res.stdout.strip().splitlines()[-1]


@pytest.mark.parametrize("root", ["as is", "bypassed"])
def test_looking_up_every_controller_kind_imports_no_numba_and_no_kernel(root):
    """A kind's registry entry (its config block, metric info, headline) loads without its compiled functions.

    ``ailc schema`` and ``ailc validate`` read every kind; the kernels come on first use (controllers/base.py).
    With the package root as it is, when the root itself imports nothing of numba; and with the root
    bypassed, which tests the kinds' modules alone whatever the root does.
    """
    if root == "as is" and _python("import sys, ailc_cli; print('numba' in sys.modules)") == "True":
        pytest.skip("the package root itself imports numba")
    assert _python((WITHOUT_ROOT if root == "bypassed" else "") + LOOK_UP_KINDS) == "[]"


@pytest.mark.parametrize("kind", sorted(CONTROLLERS))
def test_controller_kinds_keep_the_contract(kind):
    # controllers/base.py: a config block with its kind, a compiled rhs (given or in its kernels module),
    # and a headline that is a metric the kind produces
    k = CONTROLLERS[kind]
    assert k.config().kind == kind == k.name
    if k.kernels:  # a shipped kind: its compiled functions come from its kernel module, on first use
        assert k.rhs is None and k.compiled.rhs is not None
    else:
        assert k.compiled.rhs is k.rhs is not None
    produced = {m.name for m in COMMON_METRICS} | {m.name for m in k.metric_info}
    assert k.headline in produced
    assert k.headline == ("int_ephi_sq" if kind == "ailc_ffnn" else "sup_abs_e_settled") or kind.startswith("test_")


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
