"""The contract of a plant kind (spec section 1; issue "Open the engine").

A plant kind is **one module plus one registry entry**
(:func:`ailc_cli.plants.register_plant`); a module of one's own reaches the
command line when a config or a robot file names it under ``plugins:``
(:mod:`ailc_cli.config.plugins`, issue 21). The module defines:

1. **A config block**: a subclass of :class:`ailc_cli.config.schema.PlantConfig`
   with ``kind: Literal["<name>"]``, its parameters in SI units, and an
   ``n_joints`` property. ``friction`` and ``disturbance`` are inherited:
   they are joint-side and handled by the engine, not by the plant.
2. ``parameters(cfg) -> ndarray``: the block as one flat float64 array ``p``
   (any layout the kind likes; the compiled functions are its only readers).
   The iteration loop asks for ``p`` once per iteration, so a scenario may change the
   plant between iterations (a payload) without the compiled code knowing.
3. ``work_size(cfg) -> int``: how many float64 entries of scratch the compiled
   functions need (0 is fine). The engine allocates it once per run.
4. Two compiled functions (``numba``, decorated with
   :data:`ailc_cli.jit.stage_block` or :data:`ailc_cli.jit.loop_kernel`, so
   that they are compiled without numba's runtime and cannot allocate):

    - ``forward_dynamics(q, qd, tau, p, work, qdd)``: write
      ``q'' = M(q)^-1 (tau - C(q, q') q' - G(q))`` into ``qdd``;
    - ``inverse_dynamics(q, qd, qdd, p, work, tau)``: write
      ``tau = M(q) q'' + C(q, q') q' + G(q)`` into ``tau``.

   All arguments but ``p``/``work`` are 1-D float64 arrays of length n
   (possibly views into the engine's state). ``tau`` already holds the net
   torque ``u + d - F(q')``; ``M`` includes the motor inertia ``G^2 Jm`` on
   its diagonal where the kind has one. Neither function may keep state
   between calls except in ``work``.

The engine calls ``forward_dynamics`` at every RK4 stage; oracle controllers
(computed torque) may call ``inverse_dynamics`` with a model's ``p``. The
numpy verbs of :class:`ailc_cli.plants.robot.Robot` (``inertia``,
``coriolis``, ``gravload``, ``rne``, ``accel``) are derived from these two
functions, so a kind gets them for free.

Two optional config transforms serve the scenarios of spec B4 and B3
(a kind without them refuses those scenarios with a clear error):

- ``with_payload(cfg, mass) -> cfg``: the same arm with a point mass (kg) at
  the tip of its last link (the origin of the last DH frame, or of
  ``serial_dh``'s ``tool`` when it has one);
- ``scale_inertia(cfg, factor) -> cfg``: every mass, inertia and motor
  inertia scaled by ``factor`` (the model error of computed torque).

A kind may also give ``check(cfg, d)``: its design checks of a whole
experiment config, appending to ``d.errors`` / ``d.warnings`` (a
:class:`~ailc_cli.config.diagnostics.Diagnostics`) and the lines ``ailc
validate`` prints about the arm to ``d.plant_lines`` (the ``urdf`` kind's
robot, issue 19).

The controller never reads a plant's parameters unless it declares itself
an oracle: the plant is unknown to it.
"""

from __future__ import annotations

import importlib
from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from ..registry import source_file

if TYPE_CHECKING:  # the config schema imports the registries: no import cycle at run time
    from ..config.schema import PlantConfig


class CompiledFunction:
    """A kind's compiled function: given to the kind directly, or looked up by name in its ``kernels`` module.

    A descriptor-typed dataclass field. Looking the function up imports the
    kernels module (and so numba) only when the engine or the numpy verbs
    first need it, never when the kind is registered or its config validated.
    """

    def __set_name__(self, owner: type, name: str) -> None:
        self.name = name

    def __get__(self, kind: Any, owner: type | None = None) -> Any:
        if kind is None:
            return None  # the field's default: take it from ``kernels``
        f = kind.__dict__.get(self.name)
        if f is None:
            if not kind.kernels:
                raise TypeError(f"plant kind {kind.name!r} has no {self.name}: give it, or kernels='module'")
            f = getattr(importlib.import_module(kind.kernels), self.name)
            kind.__dict__[self.name] = f
        return f

    def __set__(self, kind: Any, value: Any) -> None:
        kind.__dict__[self.name] = value


@dataclass(frozen=True, eq=False, repr=False)
class PlantKind:
    """One registered plant kind: its config block and the functions of the contract above.

    Attributes
    ----------
    name : str
        The ``plant.kind`` value.
    config : type
        Its config block (a :class:`~ailc_cli.config.schema.PlantConfig` subclass).
    parameters : callable
        ``parameters(cfg) -> ndarray`` (float64, 1-D).
    work_size : callable
        ``work_size(cfg) -> int``.
    forward_dynamics, inverse_dynamics : numba dispatcher
        The compiled functions of the contract: given here, or (the shipped
        kinds) found by these names in the module ``kernels`` on first use.
    kernels : str
        The module that defines the compiled functions not given (e.g.
        ``"ailc_cli.plants.two_link_dynamics"``), so that the config block
        and the registry entry load without numba.
    description : str
        One line for ``ailc validate`` and the docs.
    with_payload, scale_inertia : callable, optional
        The config transforms of B4 and B3 (module docstring).
    check : callable, optional
        ``check(cfg, d)``: the kind's design checks and ``ailc validate`` lines (module docstring).
    """

    name: str
    config: type[PlantConfig]
    parameters: Callable[[Any], np.ndarray]
    work_size: Callable[[Any], int]
    forward_dynamics: CompiledFunction = CompiledFunction()
    inverse_dynamics: CompiledFunction = CompiledFunction()
    kernels: str = ""
    description: str = ""
    with_payload: Callable[[Any, float], Any] | None = None
    scale_inertia: Callable[[Any, float], Any] | None = None
    check: Callable[[Any, Any], None] | None = None

    def __repr__(self) -> str:  # without the compiled functions, which a repr must not import
        return f"PlantKind(name={self.name!r}, config={self.config.__name__})"

    @property
    def source_files(self) -> tuple[str, ...]:
        """Source files of the compiled functions: the engine keys its compile cache on them."""
        return tuple(sorted({source_file(f) for f in (self.forward_dynamics, self.inverse_dynamics)}))
