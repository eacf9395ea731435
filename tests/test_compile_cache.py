"""numba's disk cache never runs stale code: an edit in any file the loop calls recompiles it.

numba checks only the source file of the function it compiled. The engine
composes each (plant, controller) pair into a generated module whose name
hashes every source the loop depends on (ailc_cli.engine.compose). Tried on
a copy of the package, as an editable install would see an edit: change a
constant in a block the loop calls out of line from another file, run
again, and the result must change; run once more unchanged, and the
compiled stepper must come from the cache.
"""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
import textwrap
from pathlib import Path

import ailc_cli

# A small pair (pendulum, P-controller) keeps the two compiles short; the controller calls
# dead_zone from the package (a scalar block compiled out of line, in another file).
KIND = textwrap.dedent("""
    from collections import namedtuple
    from typing import Literal
    import numpy as np
    from ailc_cli.config.schema import ControllerConfig, PlantConfig
    from ailc_cli.controllers import ControllerKind, ControllerSetup, register_controller
    from ailc_cli.controllers.ailc_ffnn.boundary_layer import dead_zone
    from ailc_cli.jit import stage_block
    from ailc_cli.plants import PlantKind, register_plant

    class Arm(PlantConfig):
        kind: Literal["cache_arm"] = "cache_arm"
        @property
        def n_joints(self):
            return 1

    @stage_block
    def fd(q, qd, tau, p, work, qdd):
        qdd[0] = tau[0] - 0.5 * qd[0]

    @stage_block
    def inv(q, qd, qdd, p, work, tau):
        tau[0] = qdd[0] + 0.5 * qd[0]

    register_plant(PlantKind("cache_arm", Arm, lambda c: np.zeros(1), lambda c: 0, fd, inv))

    class P(ControllerConfig):
        kind: Literal["cache_p"] = "cache_p"

    CP = namedtuple("CP", ["n"])

    @stage_block
    def rhs(ts, y, x, CP, CA, CW, dx, u):
        u[0] = 10.0 * dead_zone(ts[0] - y[0], 0.01)

    register_controller(ControllerKind("cache_p", P, lambda cfg, base, **_: ControllerSetup(CP(1)), rhs))
""")

RUN = textwrap.dedent("""
    import json, sys
    import cache_kind  # registers the pair
    from ailc_cli import load_config, simulate_experiment
    from ailc_cli.engine.compose import stepper_for
    cfg = load_config(None, data={"plant": {"kind": "cache_arm"}, "controller": {"kind": "cache_p"},
                                  "initial_conditions": {"positions": [[0.0]]},
                                  "simulation": {"T": 0.2, "dt": 1e-3, "record_dt": 1e-2, "iterations": 1,
                                                 "t_settle": 0.1}})
    out = simulate_experiment(cfg)
    mod = stepper_for("cache_arm", "cache_p")
    hits = sum(mod.simulate_chunk.stats.cache_hits.values())
    print(json.dumps({"q_end": float(out.iterations[0].signals["q"][-1, 0]), "cache_hits": hits,
                      "module": mod.__name__}))
""")


def _run(root: Path) -> dict:
    env = {
        "PYTHONPATH": f"{root}:{root / 'pkg'}",
        "AILC_CACHE_DIR": str(root / "cache"),
        "PATH": "/usr/bin:/bin",
        "PYTHONDONTWRITEBYTECODE": "1",
    }
    proc = subprocess.run(
        [
            sys.executable,
            "-I",
            "-c",
            f"import sys; sys.path[:0] = {str(root)!r}.split(':') + "
            f"[{str(root / 'pkg')!r}]; exec(open({str(root / 'run.py')!r}).read())",
        ],
        capture_output=True,
        text=True,
        env=env,
        timeout=900,
    )
    assert proc.returncode == 0, proc.stderr[-3000:]
    return json.loads(proc.stdout.strip().splitlines()[-1])


def test_an_edit_in_a_callee_file_recompiles_and_an_unchanged_tree_loads_from_cache(tmp_path):
    src = Path(ailc_cli.__file__).resolve().parent
    shutil.copytree(src, tmp_path / "pkg" / "ailc_cli", ignore=shutil.ignore_patterns("__pycache__"))
    (tmp_path / "cache_kind.py").write_text(KIND)
    (tmp_path / "run.py").write_text(RUN)

    first = _run(tmp_path)
    assert abs(first["q_end"]) > 1e-3  # the arm moved

    # edit a constant in a block the loop calls, in another file than the stepper's
    block = tmp_path / "pkg" / "ailc_cli" / "controllers" / "ailc_ffnn" / "boundary_layer.py"
    text = block.read_text()
    assert "        return ea - phi\n" in text
    block.write_text(text.replace("        return ea - phi\n", "        return 3.0 * (ea - phi)\n"))
    second = _run(tmp_path)
    assert second["module"] != first["module"]  # a new key: a fresh compile
    assert second["q_end"] != first["q_end"]  # and the edit took effect
    assert second["cache_hits"] == 0

    third = _run(tmp_path)  # nothing edited: the same stepper, loaded from the disk cache
    assert third["module"] == second["module"] and third["q_end"] == second["q_end"]
    assert third["cache_hits"] >= 1


CELL = textwrap.dedent("""
    from ailc_cli.jit import stage_block

    @stage_block
    def fd(q, qd, tau, p, work, qdd):
        qdd[0] = tau[0] - DAMPING * qd[0]

    @stage_block
    def inv(q, qd, qdd, p, work, tau):
        tau[0] = qdd[0] + DAMPING * qd[0]
""")


def _cell_kind(damping: float, filename: str):
    """A plant kind whose functions come from a "notebook cell": code compiled under a file name that does not
    exist, its text kept in linecache (what IPython does), so that nothing can be read from disk."""
    import linecache

    import numpy as np

    from ailc_cli.config.schema import PlantConfig
    from ailc_cli.plants import PlantKind

    text = CELL.replace("DAMPING", repr(damping))
    linecache.cache[filename] = (len(text), None, text.splitlines(keepends=True), filename)
    ns: dict = {}
    exec(compile(text, filename, "exec"), ns)
    return PlantKind("cell_arm", PlantConfig, lambda c: np.zeros(1), lambda c: 0, ns["fd"], ns["inv"])


def test_a_kind_defined_in_a_notebook_cell_is_keyed_on_the_cell_text():
    # The cell's file does not exist: the key must come from the text linecache keeps (it raised
    # FileNotFoundError before), change when the text changes, and not when it does not.
    import linecache

    from ailc_cli.engine.compose import loop_sources, stepper_key
    from ailc_cli.plants import PLANTS, register_plant

    cell = "/nonexistent/ipykernel_0/1234.py"
    assert not Path(cell).exists()
    try:
        register_plant(_cell_kind(0.5, cell))
        assert Path(cell) in loop_sources("cell_arm", "pd")
        key = stepper_key("cell_arm", "pd")
        register_plant(_cell_kind(0.5, cell), replace=True)  # the same cell run again
        assert stepper_key("cell_arm", "pd") == key
        register_plant(_cell_kind(0.7, cell), replace=True)  # the cell edited
        assert stepper_key("cell_arm", "pd") != key
        register_plant(_cell_kind(0.5, "/nonexistent/ipykernel_1/1234.py"), replace=True)  # another kernel
        assert stepper_key("cell_arm", "pd") != key
    finally:
        PLANTS.pop("cell_arm", None)
        for name in (cell, "/nonexistent/ipykernel_1/1234.py"):
            linecache.cache.pop(name, None)
