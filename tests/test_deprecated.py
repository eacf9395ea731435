"""Old names keep working, warn with the new name, and are exactly the new objects.

Issue 11: names that do not collide.

No simulation runs here: an alias that *is* the new object returns what the new name returns.
"""

from __future__ import annotations

import importlib
import importlib.util
import sys
import warnings

import pytest

import ailc_cli
import ailc_cli.experiment
from ailc_cli._deprecated import MOVED_MODULES


def _only_deprecation(record) -> warnings.WarningMessage:
    """The one warning in ``record``. ``from package import name`` looks a missing name up twice (``hasattr``
    in the import system, then the import itself): the same warning on the same line, which Python's default
    filters show once."""
    assert len({(str(w.message), w.category, w.filename, w.lineno) for w in record}) == 1, [
        str(w.message) for w in record
    ]
    w = record[0]
    assert w.category is DeprecationWarning
    assert w.filename == __file__, f"the warning should name the line that used the old name, not {w.filename}"
    return w


@pytest.mark.parametrize(
    "module, new",
    [(ailc_cli, "ailc_cli.simulate_experiment"), (ailc_cli.experiment, "ailc_cli.experiment.simulate_experiment")],
)
def test_simulate_is_simulate_experiment_with_a_warning_naming_it(module, new):
    with warnings.catch_warnings(record=True) as record:
        warnings.simplefilter("always")
        alias = module.simulate
    w = _only_deprecation(record)
    assert f"{module.__name__}.simulate is deprecated: use {new}" in str(w.message)
    assert alias is ailc_cli.experiment.simulate_experiment


def test_from_import_of_the_old_name_warns_at_the_import_line():
    with warnings.catch_warnings(record=True) as record:
        warnings.simplefilter("always")
        from ailc_cli import simulate
    _only_deprecation(record)
    assert simulate is ailc_cli.simulate_experiment


def test_every_lookup_warns_not_only_the_first():
    for _ in range(2):
        with pytest.warns(DeprecationWarning, match="simulate_experiment"):
            ailc_cli.experiment.simulate  # noqa: B018  (the lookup is what is tested)


def test_other_missing_names_raise_attribute_error_without_a_warning():
    with warnings.catch_warnings(record=True) as record:
        warnings.simplefilter("always")
        for module in (ailc_cli, ailc_cli.experiment):
            with pytest.raises(AttributeError, match="simulat"):
                module.simulat  # noqa: B018  (the lookup is what is tested)
            assert not hasattr(module, "run_point")
    assert not record


def test_the_current_names_do_not_warn():
    with warnings.catch_warnings():
        warnings.simplefilter("error", DeprecationWarning)
        namespace: dict = {}
        exec("from ailc_cli import *", namespace)
        assert "simulate" not in namespace and namespace["simulate_experiment"] is ailc_cli.simulate_experiment
        for new in MOVED_MODULES.values():
            importlib.import_module(new)
        from ailc_cli.sweep import prepare_sweep, run_sweep  # noqa: F401


def test_the_finder_is_installed_once_and_leaves_other_names_alone():
    from ailc_cli._deprecated import MovedModules, install_moved_modules

    install_moved_modules()
    assert sum(isinstance(f, MovedModules) for f in sys.meta_path) == 1
    with pytest.raises(ModuleNotFoundError):
        importlib.import_module("ailc_cli.no_such_module")


@pytest.mark.parametrize("old", sorted(MOVED_MODULES))
def test_a_moved_module_warns_on_import_and_forwards_every_name(old, monkeypatch):
    assert importlib.util.find_spec(old) is not None
    new = importlib.import_module(MOVED_MODULES[old])
    monkeypatch.delitem(sys.modules, old, raising=False)  # import it afresh: a module warns once, when first imported
    with warnings.catch_warnings(record=True) as record:
        warnings.simplefilter("always")
        __import__(old)
    w = _only_deprecation(record)
    assert f"module {old} is deprecated: import {new.__name__} instead" in str(w.message)
    shim = sys.modules[old]
    assert shim.__all__ and shim.__spec__.origin is None  # made by the finder: no file at the old path
    for name in shim.__all__:
        assert getattr(shim, name) is getattr(new, name), name
    namespace: dict = {}
    exec(f"from {old} import *", namespace)
    assert {k for k in namespace if k != "__builtins__"} == set(shim.__all__)
    # names outside __all__, private ones too (older tests and notebooks import them), are the new module's
    private = sorted(k for k in vars(new) if k.startswith("_") and not k.startswith("__"))
    assert private and all(getattr(shim, k) is getattr(new, k) for k in private)
    with pytest.raises(AttributeError):
        shim.no_such_name  # noqa: B018  (the lookup is what is tested)
