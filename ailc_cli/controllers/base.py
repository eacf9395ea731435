"""The contract of a controller kind (issue "Open the engine").

A controller kind is **one package or module plus one registry entry**
(:func:`ailc_cli.controllers.register_controller`). It declares, in one
:class:`ControllerKind`:

1. **Its config block**, a subclass of
   :class:`ailc_cli.config.schema.ControllerConfig` with
   ``kind: Literal["<name>"]``. ``controller.kind`` picks it; the default is
   ``ailc_ffnn``, the paper's controller.
2. **A build step** in Python, ``build(cfg, base) -> ControllerSetup``, run
   once per run. ``base`` (:class:`Offsets`) says where the controller's
   blocks start in the engine's flat arrays (state, time signals, recorded
   columns); the controller lays its blocks out from there and returns plain
   data: a namedtuple of scalars and offsets (``params``), a namedtuple of
   arrays (``arrays``), its scratch (``work``, allocated here, once), the
   sizes it uses, and the names of what it records and carries
   (:class:`SignalInfo`, :class:`CarryInfo`).
3. **Five compiled functions** (decorated with :data:`ailc_cli.jit.stage_block`
   or :data:`~ailc_cli.jit.loop_kernel`: no numba runtime, no allocation),
   each taking ``(CP, CA, CW)`` = ``params, arrays, work``:

    - ``time_signals(t, CP, CA, CW, carry_prev, ts)``: what depends on time
      only (e.g. a boundary layer, the previous iteration's profile at ``t``)
      into its entries of the time-signal row ``ts``; the engine evaluates it
      twice per RK4 step, not four times;
    - ``rhs(ts, y, x, CP, CA, CW, dx, u, rk_stage, rk_coef, x_base, ksum, xs_next)``:
      the controller's part of ``f(t, x)``. It reads the time signals ``ts``
      (the engine's reference ``qd, qd', qd''`` at ``EP.ts_qd...``, its own
      entries), the **measured positions** ``y`` and its own states in ``x``;
      it writes its states' derivatives into ``dx`` and the torque into ``u``
      (length n). It must not read the plant's states in ``x`` unless the kind
      is an ``oracle`` (computed torque, measured-velocity PD), which may also
      read the plant model's parameters (``CA`` may hold a copy).
      ``rk_stage = 0`` asks for the plain derivative (every entry written,
      ``x`` untouched): that is ``f(t, x)``. A kind may fuse the RK4
      bookkeeping of a tail of its states into this call (see ``fused_start``);
      it then gets the RK4 stage (1-4) and coefficient and the stepper's
      ``x_base, ksum, xs_next`` buffers;
    - ``record(k, x, CP, CA, CW, row)``: its recorded signals at sample ``k``
      into its columns of the record row;
    - ``record_carry(x, CP, CA, CW, row)``: what it hands to the next
      iteration, sampled on the profile grid, into ``row`` (``carry_width``
      entries; not called when that is 0);
    - ``fused_start(CP) -> int``: the first state entry whose RK4 update
      ``rhs`` does itself (the state size when none: the plain path).

4. **The Python side of the iteration domain**: ``initial_state(setup, j,
   x0, y0, e0, carry_prev)`` (its states at ``t = 0`` of trial ``j`` into
   ``x0``, from the measured position ``y0`` and error ``e0``), ``initial_carry`` (the profile the
   first trial's law reads), ``hand_over`` (from one trial's carry profile to
   what the next trial reads: the identity for the paper's controller, a Q
   filter for PD-type ILC), ``carry_arrays`` / ``carry_from_arrays`` (the
   carry as named arrays for the results file and back, for ``--resume``),
   and ``metrics`` (its own metrics; the common ones are the engine's).
5. **Diagnostics**: ``check(cfg, d)`` appends the kind's own design checks
   to ``d.errors`` / ``d.warnings`` of a
   :class:`ailc_cli.config.diagnostics.Diagnostics` and fills what ``ailc
   validate`` prints for it (its own lines go to ``d.kind_lines``, e.g. B2's ``rho``) (the observer and
   matching checks are the paper controller's: other kinds do not run them); ``resolve(cfg) -> cfg``
   fills in what the kind derives from other fields (``Ko: auto``).
6. **Oracles**: ``oracle=True`` for a kind that may read the true plant
   state, with ``uses_true_state(cfg)`` saying whether a given config does
   (``pd`` reads ``q'`` only with ``velocity: measured``);
   :func:`ailc_cli.controllers.is_oracle` combines the two, and ``ailc
   validate`` and the results file (attribute ``oracle``) label it.

7. **A model of the plant** (oracles only): with ``model_torque = True``
   the ``u`` that ``rhs`` writes is a commanded acceleration, which the
   engine turns into the torque ``inverse_dynamics(q, q', u)`` of the plant
   kind at the parameters ``model_parameters(cfg)`` (computed torque, B3).

The engine composes a kind with a plant kind into one compiled stepper
(:mod:`ailc_cli.engine.compose`); nothing else changes when a kind is added.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np

from ..registry import source_file

if TYPE_CHECKING:  # the config schema imports the registries: no import cycle at run time
    from ..config.diagnostics import Diagnostics
    from ..config.schema import ControllerConfig, ExperimentConfig
    from ..metrics import MetricInfo


@dataclass(frozen=True)
class SignalInfo:
    """A recorded signal: its name, width (columns per sample), meaning and units."""

    name: str
    width: int
    description: str
    units: str = ""


@dataclass(frozen=True)
class CarryInfo:
    """A named part of what a controller carries from one trial to the next.

    ``shape`` is the shape of one profile sample (e.g. ``(M, n)`` for the
    weights); its entries are ``width = prod(shape)`` consecutive columns of
    the carry row, in the order the kind's ``carry_arrays`` unpacks them.
    """

    name: str
    shape: tuple[int, ...]
    description: str


@dataclass(frozen=True)
class Offsets:
    """Where a controller's blocks start in the engine's flat arrays (absolute indices).

    ``reference`` is where the engine's ``qd`` starts in the time-signal row
    (``qd'`` and ``qd''`` follow, n entries each). ``q`` and ``q_dot`` are
    where the plant's true state lives in ``x``: only oracles may read it.
    """

    state: int
    time_signal: int
    record: int
    reference: int = 0
    q: int = 0
    q_dot: int = 0


@dataclass
class ControllerSetup:
    """What :attr:`ControllerKind.build` returns: plain data for the compiled functions.

    Attributes
    ----------
    params : namedtuple
        Scalars and absolute offsets (one numba specialisation per kind).
    arrays : namedtuple
        Read-only arrays.
    work : namedtuple
        Scratch arrays, allocated once per run (cache-line aligned if it matters).
    n_states, n_time_signals : int
        Entries of the state vector and of the time-signal row it uses,
        from ``Offsets.state`` and ``Offsets.time_signal`` on.
    signals : tuple of SignalInfo
        Recorded, in column order from ``Offsets.record`` on.
    carry : tuple of CarryInfo
        Carried to the next trial, in column order; empty when nothing is.
    reads_carry : bool
        Whether ``time_signals`` reads ``carry_prev`` (else it may be a dummy).
    """

    params: Any
    arrays: Any
    work: Any
    n_states: int
    n_time_signals: int
    signals: tuple[SignalInfo, ...]
    carry: tuple[CarryInfo, ...] = ()
    reads_carry: bool = False
    extra: dict[str, Any] = field(default_factory=dict)

    @property
    def record_width(self) -> int:
        return int(sum(s.width for s in self.signals))

    @property
    def carry_width(self) -> int:
        return int(sum(int(np.prod(c.shape)) for c in self.carry))


@dataclass(frozen=True)
class ControllerKind:
    """One registered controller kind: the contract of the module docstring in one place."""

    name: str
    config: type[ControllerConfig]
    build: Callable[..., ControllerSetup]
    time_signals: Any
    rhs: Any
    record: Any
    record_carry: Any
    fused_start: Any
    initial_state: Callable[..., None]
    initial_carry: Callable[..., np.ndarray]
    hand_over: Callable[..., np.ndarray]
    carry_arrays: Callable[..., dict[str, np.ndarray]]
    carry_from_arrays: Callable[..., np.ndarray]
    metrics: Callable[..., Mapping[str, np.ndarray | np.float64]]
    metric_info: tuple[MetricInfo, ...] = ()
    check: Callable[[ExperimentConfig, Diagnostics], None] = lambda cfg, d: None
    resolve: Callable[[ExperimentConfig], ExperimentConfig] = lambda cfg: cfg
    oracle: bool = False
    #: for an ``oracle`` kind: whether a given config reads the true state (e.g. ``pd`` only with
    #: ``velocity: measured``); :func:`ailc_cli.controllers.is_oracle` combines the two
    uses_true_state: Callable[[ExperimentConfig], bool] = lambda cfg: True
    description: str = ""
    model_torque: bool = False
    model_parameters: Callable[..., np.ndarray] | None = None

    def __post_init__(self) -> None:
        if self.model_torque != (self.model_parameters is not None):
            raise ValueError(
                f"controller kind {self.name!r}: model_torque and model_parameters go together (the "
                "engine applies the model's inverse dynamics to the kind's u)"
            )

    @property
    def compiled(self) -> tuple[Any, ...]:
        """The compiled functions the stepper calls."""
        return (self.time_signals, self.rhs, self.record, self.record_carry, self.fused_start)

    @property
    def source_files(self) -> tuple[str, ...]:
        """Source files of the compiled functions: the engine keys its compile cache on them."""
        return tuple(sorted({source_file(f) for f in self.compiled}))


def carry_columns(carry: tuple[CarryInfo, ...]) -> dict[str, slice]:
    """Column range of each carried part in a carry row."""
    out, pos = {}, 0
    for c in carry:
        w = int(np.prod(c.shape))
        out[c.name] = slice(pos, pos + w)
        pos += w
    return out
