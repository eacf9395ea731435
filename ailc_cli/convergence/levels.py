"""The levels of a step-convergence study: their steps, configs and files.

Level 0 runs the config's own ``dt``, level k runs ``dt / r^k`` (the
finest is level L-1). Each level is an ordinary run of the config with
``simulation.dt`` replaced, written to its own results file in the study's
folder ``<output stem>.levels/`` (``level-0.h5`` ...), so that each level
can be resumed like any run and the levels can run in separate processes.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

from ..config.loader import config_hash, load_config
from ..config.schema import ExperimentConfig
from ..errors import AilcUserError

MAX_LEVELS = 8


@dataclass(frozen=True)
class Level:
    """One level: index (0 = coarsest), step, its config (``simulation.dt`` = step) and file."""

    index: int
    dt: float
    cfg: ExperimentConfig
    path: Path

    @property
    def sha256(self) -> str:
        return config_hash(self.cfg)


def levels_dir(output: Path) -> Path:
    """The folder of a study's level files: ``outputs/paper.h5`` -> ``outputs/paper.levels/``."""
    output = Path(output)
    return output.with_name(output.stem + ".levels")


def _whole(x: float) -> bool:
    return abs(x - round(x)) <= 1e-9 * max(1.0, abs(x))


def check_study(cfg: ExperimentConfig, levels: object, ratio: float) -> None:  # levels: checked to be an int
    """Refuse a study whose levels cannot run (exit code 2 in the CLI).

    Every level's step must divide ``record_dt`` (and ``profile_dt``), so that
    every level records the same instants.
    """
    if not isinstance(levels, int) or levels < 3 or levels > MAX_LEVELS:
        raise AilcUserError(
            f"--levels {levels}: a convergence study needs 3 to {MAX_LEVELS} levels (three give the "
            "observed order, more show whether it settles). Fix: e.g. --levels 3."
        )
    if not (math.isfinite(ratio) and ratio > 1.0):
        raise AilcUserError(
            f"--ratio {ratio}: the step is divided by the ratio from level to level, so it must "
            "exceed 1. Fix: e.g. --ratio 2."
        )
    sim = cfg.simulation
    for k in range(1, levels):
        dt = sim.dt / ratio**k
        for name, grid in (("record_dt", sim.record_dt), ("profile_dt", sim.profile_dt)):
            if grid is not None and not _whole(grid / dt):
                raise AilcUserError(
                    f"--ratio {ratio:g}: level {k} would step dt / {ratio:g}^{k} = {dt:.6g} s, which does not divide "
                    f"simulation.{name} = {grid:g} s, so the levels would not record the same instants. "
                    f"Fix: use a ratio for which every level's step divides {name} (2 does for the defaults), "
                    "or fewer --levels."
                )


def study_levels(cfg: ExperimentConfig, output: Path, levels: int = 3, ratio: float = 2.0) -> list[Level]:
    """The levels of the study of ``cfg`` (validated, resolved), coarsest first.

    Raises
    ------
    AilcUserError
        Bad ``levels`` or ``ratio`` (see :func:`check_study`).
    """
    check_study(cfg, levels, ratio)
    folder = levels_dir(output)
    data = cfg.model_dump(mode="json")
    out = []
    for k in range(levels):
        dt = cfg.simulation.dt / ratio**k
        d = {**data, "simulation": {**data["simulation"], "dt": dt}}
        out.append(Level(k, dt, load_config(data=d, check=False), folder / f"level-{k}.h5"))
    return out
