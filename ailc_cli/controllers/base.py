"""The contract of a controller kind: a config block, ``build`` and one compiled ``rhs``; the rest is optional.

A controller kind is **one module plus one registry entry**
(:func:`ailc_cli.controllers.register_controller`): a :class:`ControllerKind`.
The engine supplies a default for everything optional, so that a kind that
needs none of it defines three things (``tests/test_plugins.py`` has a
complete PD controller in 33 lines, ``docs/extending.md`` explains it):

1. **Its config block**, a subclass of
   :class:`ailc_cli.config.schema.ControllerConfig` with
   ``kind: Literal["<name>"]``. ``controller.kind`` picks it; the default is
   ``ailc_ffnn``, the paper's controller.
2. **A build step** in Python, run once per run::

       build(cfg, base, *, dt, profile_dt, aligned, fuse) -> ControllerSetup

   ``base`` (:class:`Offsets`) says where the controller's blocks start in
   the engine's flat arrays (state, time signals, recorded columns); the
   controller lays its blocks out from there and returns plain data
   (:class:`ControllerSetup`): a namedtuple of scalars and absolute offsets
   (``params``), and, when it has them, a tuple or namedtuple of read-only
   arrays (``arrays``) and of scratch arrays (``work``, allocated here, once,
   with ``aligned(shape)`` for cache-line aligned zeros), the sizes it uses
   and the names of what it records and carries (:class:`SignalInfo`,
   :class:`CarryInfo`). ``dt`` and ``profile_dt`` are the step and the
   profile grid (s); ``fuse`` says whether a kind with the fused extension
   may use it. A kind takes the keywords it needs and ``**_`` for the rest.
3. **One compiled right-hand side** (decorated with
   :data:`ailc_cli.jit.stage_block`: inlined into the loop, compiled without
   numba's runtime, so it cannot allocate)::

       rhs(ts, y, x, CP, CA, CW, dx, u) -> None

   the controller's part of ``f(t, x)``. In: the time-signal row ``ts``, the
   **measured** positions ``y`` (length n), the state vector ``x`` and its own
   ``CP, CA, CW`` (``params, arrays, work``). Out: the derivatives of its
   states into ``dx`` (same indices as ``x``; entries it does not own are not
   its business) and the torque into ``u`` (length n). **The reference**
   opens the time-signal row: joint ``i``'s ``qd`` is ``ts[i]``, ``qd'`` is
   ``ts[n + i]``, ``qd''`` is ``ts[2 n + i]`` (``base.reference`` is that
   0). Its own states are ``x[base.state:]`` up to ``n_states`` entries (keep
   ``base.state`` in ``params``). It must not read the plant's states in
   ``x`` unless the kind is an ``oracle``.

Everything else has a default that does nothing (the field of
:class:`ControllerKind` it is):

- ``time_signals(t, CP, CA, CW, carry_prev, ts)`` (compiled): what depends on
  time only (a boundary layer, the previous trial's profile at ``t``) into
  its entries of ``ts`` (``base.time_signal`` on, ``n_time_signals`` of
  them); evaluated twice per RK4 step, not four times. Default: none.
- ``record(k, x, CP, CA, CW, row)`` (compiled): its recorded signals at
  sample ``k`` into its columns of the record row (``base.record`` on, as
  its ``signals`` say); it runs after the stage that evaluated ``rhs`` at
  ``t_k``, so values ``rhs`` left in ``CW`` are those at ``t_k``. Default:
  records nothing (then ``signals`` is empty).
- ``record_carry(x, CP, CA, CW, row)`` (compiled): what it hands to the next
  trial, sampled on the profile grid, into ``row`` (``carry_width``
  entries). Needed with a ``carry``; default: none.
- ``initial_state(setup, j, x0, y0, e0, carry_prev)``: its states at
  ``t = 0`` of trial ``j`` into ``x0`` (the whole state, plant's set), from
  the measured position ``y0`` and error ``e0 = qd(0) - y0``. Default: its
  states start at 0.
- ``initial_carry(setup, n_profile) -> (n_profile, carry_width)``: what the
  first trial reads. Default: zeros.
- ``hand_over(setup, carry_profile) -> carry_profile``: from one trial's
  carry to what the next one reads (a Q filter for PD-type ILC). Default:
  the identity.
- ``carry_arrays(setup, rows) -> dict`` and ``carry_from_arrays(setup,
  arrays) -> rows``: the carry rows as named arrays for the results file,
  and back for ``--resume``. Default: the columns of each :class:`CarryInfo`
  in turn, shaped ``(..., *shape)`` (:func:`carry_by_name`).
- ``metrics(setup, time, signals, carry_T, x_final, sim) -> dict`` and
  ``metric_info``: its own metrics (the common ones of B5 are the
  engine's). Default: none.
- ``headline``: the name of the metric a study reads first (the sweep's
  threshold, the convergence study's, the report's). Default
  ``"sup_abs_e_settled"``, the common metric of B5 that a learning law
  drives down and a feedback law holds (the settled window leaves out the
  transient from ``q_j(0)``); the paper's controller names its
  ``int_ephi_sq``.
- ``check(cfg, d)`` appends the kind's design checks to ``d.errors`` /
  ``d.warnings`` of a :class:`ailc_cli.config.diagnostics.Diagnostics` and
  its own lines for ``ailc validate`` to ``d.kind_lines``; ``resolve(cfg) ->
  cfg`` fills in what it derives from other fields (``Ko: auto``). Default:
  none, the config as is.
- ``oracle=True`` for a kind that may read the true plant state, with
  ``uses_true_state(cfg)`` saying whether a given config does (``pd`` reads
  ``q'`` only with ``velocity: measured``);
  :func:`ailc_cli.controllers.is_oracle` combines the two, and ``ailc
  validate`` and the results file (attribute ``oracle``) label it.
  ``Offsets.q`` and ``Offsets.q_dot`` say where the plant's state is.
- ``model_torque=True`` with ``model_parameters(cfg)`` (oracles): the ``u``
  that ``rhs`` writes is a commanded acceleration, which the engine turns
  into the torque ``inverse_dynamics(q, q', u)`` of the plant kind at the
  model's parameters (computed torque, B3).
- **The fused extension**, which only the paper's controller uses (grid
  rules): a compiled ::

      fused_rhs(ts, y, x, CP, CA, CW, dx, u, rk_stage, rk_coef, x_base, ksum, xs_next)

  that the engine calls instead of ``rhs``. ``rk_stage = 0`` asks for the
  plain derivative (``f(t, x)``, what ``rhs`` does). From the stepper,
  ``rk_stage`` is the RK4 stage (1-4) and ``rk_coef`` its coefficient; when
  the setup's ``fused_from`` is an index, the kind takes its states from
  there on through the stage itself, with the stepper's ``x_base, ksum,
  xs_next`` (:func:`ailc_cli.controllers.ailc_ffnn.kernel.fused_rhs` has the
  table), and the stepper updates only the entries before it. With
  ``fused_from = None`` (the default) the stepper updates every state and
  ``fused_rhs`` must not.

**Where the compiled functions live.** A kind's registry entry must load
without numba (``ailc schema`` and ``ailc validate`` read every kind's config
block and metric info), so a shipped kind names the module that holds its
compiled functions, ``kernels="package.module"``, imported the first time the
engine needs them: it defines ``rhs`` and any of ``time_signals``,
``record``, ``record_carry``, ``fused_rhs``, under those names. A kind
defined in a test or a notebook may pass the functions themselves instead
(``rhs=...``).

The engine composes a kind with a plant kind into one compiled stepper
(:mod:`ailc_cli.engine.compose`); nothing else changes when a kind is added.

**Signatures.** :data:`PYTHON_SIDE` and :data:`COMPILED_SIDE` list every
function's parameters as the engine passes them; :class:`ControllerKind`
refuses a function that cannot take them (:func:`check_signatures`), and
``docs/extending.md`` shows the same list (a test holds the two together).
A kind in a file of one's own reaches the command line when a config names
the file under ``plugins:`` (:mod:`ailc_cli.config.plugins`, issue 21).
"""

from __future__ import annotations

import importlib
import inspect
from collections.abc import Callable, Mapping
from dataclasses import KW_ONLY, dataclass, field
from functools import cached_property
from typing import TYPE_CHECKING, Any, NamedTuple

import numpy as np

from ..registry import source_file

if TYPE_CHECKING:  # the config schema imports the registries: no import cycle at run time
    from ..config.diagnostics import Diagnostics
    from ..config.schema import ControllerConfig, ExperimentConfig, Simulation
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

    ``reference`` is where the engine's ``qd`` starts in the time-signal row:
    0, the row opens with it (``qd'`` and ``qd''`` follow, n entries each).
    ``q`` and ``q_dot`` are where the plant's true state lives in ``x``: only
    oracles may read it.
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
    arrays : tuple or namedtuple
        Read-only arrays (default none).
    work : tuple or namedtuple
        Scratch arrays, allocated once per run (default none).
    n_states, n_time_signals : int
        Entries of the state vector and of the time-signal row it uses,
        from ``Offsets.state`` and ``Offsets.time_signal`` on (default 0).
    signals : tuple of SignalInfo
        Recorded, in column order from ``Offsets.record`` on (default none).
    carry : tuple of CarryInfo
        Carried to the next trial, in column order; empty when nothing is.
    reads_carry : bool
        Whether ``time_signals`` reads ``carry_prev`` (else it may be a dummy).
    fused_from : int or None
        With the fused extension: the first state entry (absolute) that
        ``fused_rhs`` takes through the RK4 stages itself; ``None``: none,
        the stepper updates every state.
    extra : dict
        Whatever the kind's Python side wants to keep (e.g. its initial profiles).
    """

    params: Any
    _: KW_ONLY
    arrays: Any = ()
    work: Any = ()
    n_states: int = 0
    n_time_signals: int = 0
    signals: tuple[SignalInfo, ...] = ()
    carry: tuple[CarryInfo, ...] = ()
    reads_carry: bool = False
    fused_from: int | None = None
    extra: dict[str, Any] = field(default_factory=dict)

    @property
    def record_width(self) -> int:
        return int(sum(s.width for s in self.signals))

    @property
    def carry_width(self) -> int:
        return int(sum(int(np.prod(c.shape)) for c in self.carry))


class Compiled(NamedTuple):
    """A kind's compiled functions (``None``: not defined; the engine then binds its default)."""

    rhs: Any
    time_signals: Any = None
    record: Any = None
    record_carry: Any = None
    fused_rhs: Any = None


# ----------------------------------------------------------- the defaults
def leave_states_at_zero(
    setup: ControllerSetup, j: int, x0: np.ndarray, y0: np.ndarray, e0: np.ndarray, carry_prev: np.ndarray
) -> None:
    """Default ``initial_state``: the controller's states start every trial at 0 (``x0`` is zero there)."""


def zero_carry(setup: ControllerSetup, n_profile: int) -> np.ndarray:
    """Default ``initial_carry``: the first trial reads zeros, ``(n_profile, carry_width)``."""
    return np.zeros((n_profile, setup.carry_width))


def same_carry(setup: ControllerSetup, carry_profile: np.ndarray) -> np.ndarray:
    """Default ``hand_over``: the next trial reads this trial's carry as it is."""
    return carry_profile


def carry_by_name(setup: ControllerSetup, rows: np.ndarray) -> dict[str, np.ndarray]:
    """Default ``carry_arrays``: rows ``(..., carry_width)`` as one array per :class:`CarryInfo`, ``(..., *shape)``."""
    lead = rows.shape[:-1]
    return {c.name: np.ascontiguousarray(rows[..., s].reshape(*lead, *c.shape)) for c, s in _columns(setup.carry)}


def carry_from_names(setup: ControllerSetup, arrays: Mapping[str, np.ndarray]) -> np.ndarray:
    """Default ``carry_from_arrays``: the inverse of :func:`carry_by_name` (``--resume``)."""
    parts = []
    for c in setup.carry:
        a = np.asarray(arrays[c.name], dtype=float)
        parts.append(a.reshape(*a.shape[: a.ndim - len(c.shape)], int(np.prod(c.shape))))
    return np.ascontiguousarray(np.concatenate(parts, axis=-1))


def no_metrics(
    setup: ControllerSetup,
    time: np.ndarray,
    signals: dict[str, np.ndarray],
    carry_T: dict[str, np.ndarray],
    x_final: np.ndarray,
    sim: Simulation,
) -> dict[str, np.ndarray | np.float64]:
    """Default ``metrics``: none of its own (the common metrics of B5 are the engine's)."""
    return {}


def no_checks(cfg: ExperimentConfig, d: Diagnostics) -> None:
    """Default ``check``: no design checks of its own."""


def as_given(cfg: ExperimentConfig) -> ExperimentConfig:
    """Default ``resolve``: the kind derives nothing; the config as it is."""
    return cfg


def always(cfg: ExperimentConfig) -> bool:
    """Default ``uses_true_state``: an oracle kind reads the true state in every config."""
    return True


#: The contract's functions and their parameters, as ``docs/extending.md`` shows them (a test holds the two
#: together): the Python side, then the compiled side. :class:`ControllerKind` checks that each function a kind
#: gives can be called so (by position; ``build`` with its keywords), so that a wrong signature is an error at
#: registration, not a failure deep in a run.
PYTHON_SIDE: dict[str, tuple[str, ...]] = {
    "build": ("cfg", "base", "*", "dt", "profile_dt", "aligned", "fuse"),
    "initial_state": ("setup", "j", "x0", "y0", "e0", "carry_prev"),
    "initial_carry": ("setup", "n_profile"),
    "hand_over": ("setup", "carry_profile"),
    "carry_arrays": ("setup", "rows"),
    "carry_from_arrays": ("setup", "arrays"),
    "metrics": ("setup", "time", "signals", "carry_T", "x_final", "sim"),
    "check": ("cfg", "d"),
    "resolve": ("cfg",),
    "uses_true_state": ("cfg",),
    "model_parameters": ("cfg",),
}
COMPILED_SIDE: dict[str, tuple[str, ...]] = {
    "rhs": ("ts", "y", "x", "CP", "CA", "CW", "dx", "u"),
    "time_signals": ("t", "CP", "CA", "CW", "carry_prev", "ts"),
    "record": ("k", "x", "CP", "CA", "CW", "row"),
    "record_carry": ("x", "CP", "CA", "CW", "row"),
    "fused_rhs": (
        "ts", "y", "x", "CP", "CA", "CW", "dx", "u", "rk_stage", "rk_coef", "x_base", "ksum", "xs_next",
    ),
}  # fmt: skip


def callable_as(f: Any, params: tuple[str, ...]) -> bool:
    """Whether ``f`` can be called with the contract's ``params`` (positional, then keywords after ``"*"``)."""
    f = getattr(f, "py_func", f)  # a numba dispatcher: its Python function
    try:
        sig = inspect.signature(f)
    except (TypeError, ValueError):  # a builtin or a callable object without one: not checked
        return True
    positional = params[: params.index("*")] if "*" in params else params
    keywords = params[len(positional) + 1 :] if "*" in params else ()
    try:
        sig.bind(*positional, **dict.fromkeys(keywords))
    except TypeError:
        return False
    return True


def check_signatures(name: str, functions: Mapping[str, Any], contract: Mapping[str, tuple[str, ...]]) -> None:
    """Raise ``ValueError`` naming each function of ``functions`` that its ``contract`` cannot call."""
    wrong = [
        f"{k}({', '.join(contract[k])})"
        for k, f in functions.items()
        if f is not None and not callable_as(f, contract[k])
    ]
    if wrong:
        raise ValueError(
            f"controller kind {name!r}: {' and '.join(wrong)} is how the engine calls "
            f"{'them' if len(wrong) > 1 else 'it'}, and the function given cannot take that (docs/extending.md)"
        )


#: The headline metric of a kind that names none: the settled tracking error, common to every kind (B5).
DEFAULT_HEADLINE = "sup_abs_e_settled"

_KERNEL_NAMES = Compiled._fields


@dataclass(frozen=True)
class ControllerKind:
    """One registered controller kind: the contract of the module docstring in one place.

    Required: ``name``, ``config``, ``build`` and the compiled ``rhs``, given
    as the function or found in the module ``kernels`` names (imported on
    first use). Everything else is optional, with the defaults above.
    """

    name: str
    config: type[ControllerConfig]
    build: Callable[..., ControllerSetup]
    rhs: Any = None
    _: KW_ONLY
    time_signals: Any = None
    record: Any = None
    record_carry: Any = None
    fused_rhs: Any = None
    kernels: str | None = None
    initial_state: Callable[..., None] = leave_states_at_zero
    initial_carry: Callable[..., np.ndarray] = zero_carry
    hand_over: Callable[..., np.ndarray] = same_carry
    carry_arrays: Callable[..., dict[str, np.ndarray]] = carry_by_name
    carry_from_arrays: Callable[..., np.ndarray] = carry_from_names
    metrics: Callable[..., Mapping[str, np.ndarray | np.float64]] = no_metrics
    metric_info: tuple[MetricInfo, ...] = ()
    headline: str = DEFAULT_HEADLINE
    check: Callable[[ExperimentConfig, Diagnostics], None] = no_checks
    resolve: Callable[[ExperimentConfig], ExperimentConfig] = as_given
    oracle: bool = False
    #: for an ``oracle`` kind: whether a given config reads the true state (e.g. ``pd`` only with
    #: ``velocity: measured``); :func:`ailc_cli.controllers.is_oracle` combines the two
    uses_true_state: Callable[[ExperimentConfig], bool] = always
    description: str = ""
    model_torque: bool = False
    model_parameters: Callable[..., np.ndarray] | None = None

    def __post_init__(self) -> None:
        given = [n for n in _KERNEL_NAMES if getattr(self, n) is not None]
        if self.kernels is not None and given:
            raise ValueError(
                f"controller kind {self.name!r}: give the compiled functions ({', '.join(given)}) or the module "
                f"that holds them (kernels={self.kernels!r}), not both"
            )
        if self.kernels is None and self.rhs is None:
            raise ValueError(
                f"controller kind {self.name!r} has no compiled rhs: pass rhs=..., or kernels='module' naming "
                "the module that defines it"
            )
        check_signatures(self.name, {k: getattr(self, k) for k in PYTHON_SIDE}, PYTHON_SIDE)
        check_signatures(self.name, {k: getattr(self, k) for k in COMPILED_SIDE}, COMPILED_SIDE)
        if self.model_torque != (self.model_parameters is not None):
            raise ValueError(
                f"controller kind {self.name!r}: model_torque and model_parameters go together (the "
                "engine applies the model's inverse dynamics to the kind's u)"
            )

    @cached_property
    def compiled(self) -> Compiled:
        """The compiled functions, from ``kernels`` (imported here, the first time) or as given."""
        if self.kernels is None:
            return Compiled(*(getattr(self, n) for n in _KERNEL_NAMES))
        module = importlib.import_module(self.kernels)
        if getattr(module, "rhs", None) is None:
            raise ValueError(f"controller kind {self.name!r}: its kernels module {self.kernels!r} defines no rhs")
        compiled = Compiled(*(getattr(module, n, None) for n in _KERNEL_NAMES))
        check_signatures(self.name, compiled._asdict(), COMPILED_SIDE)
        return compiled

    @property
    def source_files(self) -> tuple[str, ...]:
        """Source files of the compiled functions: the engine keys its compile cache on them."""
        return tuple(sorted({source_file(f) for f in self.compiled if f is not None}))


def _columns(carry: tuple[CarryInfo, ...]) -> list[tuple[CarryInfo, slice]]:
    out, pos = [], 0
    for c in carry:
        w = int(np.prod(c.shape))
        out.append((c, slice(pos, pos + w)))
        pos += w
    return out


def carry_columns(carry: tuple[CarryInfo, ...]) -> dict[str, slice]:
    """Column range of each carried part in a carry row."""
    return {c.name: s for c, s in _columns(carry)}
