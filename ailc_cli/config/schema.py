"""The experiment config: a pydantic v2 schema whose defaults are the paper's.

Every block mirrors a section of ``spec/controller.md``; every **[choice]**
of the spec is a field here with the spec's default (the docstring of each
field says which). Unknown keys are errors (``extra="forbid"``). Checks that
involve several fields (Hurwitz gains, the matching condition, the step
against the averaging filter, the schedule's joint count, ...) live in
:mod:`ailc_cli.config.diagnostics`, so that each can name its field and its
fix.
"""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Any, Literal, get_args, get_origin

import numpy as np
from pydantic import (
    AfterValidator,
    BaseModel,
    BeforeValidator,
    ConfigDict,
    Field,
    NonNegativeFloat,
    PositiveFloat,
    PositiveInt,
    SerializeAsAny,
    ValidationError,
    ValidationInfo,
    field_validator,
    model_serializer,
    model_validator,
)

from ..errors import shortened
from ..pathnames import names_a_folder
from ..registry import CONTROLLERS, PLANTS
from .messages import assignment_error, shown
from .tables import table_digest

FloatList = list[float]


class NumbersNotBooleans(BaseModel):
    """Base of the config's and the sweep file's models: YAML's true/false is not a number.

    pydantic's lax mode reads ``true`` as 1 and ``false`` as 0, so
    ``iterations: true`` ran one iteration. A field whose type takes a
    number and no boolean refuses one (also NumPy's, and inside lists); a
    field of words (a kind, a mode) keeps pydantic's own "should be one of"
    message, and a switch keeps its booleans.
    """

    @field_validator("*", mode="before")
    @classmethod
    def _no_booleans_for_numbers(cls, value: Any, info: ValidationInfo) -> Any:
        if not holds_bool(value):  # first: the field is looked up only for a boolean (a config has ~80 fields)
            return value
        field = cls.model_fields.get(info.field_name or "")
        if field is None:
            return value
        takes, words = _accepted(field.annotation)
        if takes & {bool, object} or not takes & {int, float}:  # a switch, a nested block, or no number at all
            return value
        options = [repr(w) for w in words] + (["none"] if type(None) in takes else [])
        alternatives = f" or {', '.join(options)}" if options else ""
        raise ValueError(
            f"must be a number{alternatives}: true and false are not taken as 1 and 0 (got {shown(value)})"
        )


#: Types that are never a boolean and hold none: :func:`holds_bool` answers for them at once (issue 22: a
#: config's validation calls it for every field, so a small sweep point paid for the generic checks).
_NO_BOOL = frozenset({float, int, str, dict, type(None)})


def holds_bool(value: Any) -> bool:
    """A boolean (Python's or NumPy's), or a list, tuple or array holding one: what YAML's true/false gives."""
    kind = type(value)
    if kind in _NO_BOOL:  # exact types (type(True) is bool, not int): a subclass takes the checks below
        return False
    if kind is list and all(type(v) in _NO_BOOL for v in value):  # a list of plain numbers, the common case
        return False
    if isinstance(value, (bool, np.bool_)):
        return True
    if isinstance(value, np.ndarray):
        return bool(value.dtype == np.bool_) or (value.dtype == object and any(map(holds_bool, value.ravel())))
    return isinstance(value, (list, tuple)) and any(holds_bool(v) for v in value)


def _accepted(annotation: Any) -> tuple[set[Any], list[Any]]:
    """The scalar types a field's type accepts anywhere, and its literal words.

    ``object`` stands for ``Any``; a nested block takes no scalar (it checks its own values).
    """
    if annotation is Any:
        return {object}, []
    if isinstance(annotation, type) and issubclass(annotation, BaseModel):
        return set(), []
    if get_origin(annotation) is Literal:
        values = list(get_args(annotation))
        return {type(v) for v in values}, [v for v in values if isinstance(v, str)]
    args = get_args(annotation)
    if not args:
        return {annotation}, []
    takes: set[Any] = set()
    words: list[Any] = []
    for arg in args[:1] if get_origin(annotation) is Annotated else args:
        t, w = _accepted(arg)
        takes |= t
        words += w
    return takes, words


class Strict(NumbersNotBooleans):
    """Base of every config block: unknown keys are errors, and assignments are validated.

    A bad assignment from Python (``cfg.controller.adaptation.beta1 = -5``)
    raises :class:`~ailc_cli.errors.ConfigError` naming the block and the
    field, as a bad file does, instead of pydantic's ``ValidationError``.
    True/false where a number belongs is refused (:class:`NumbersNotBooleans`).
    """

    model_config = ConfigDict(extra="forbid", validate_assignment=True, allow_inf_nan=False)

    def __setattr__(self, name: str, value: Any) -> None:
        try:
            super().__setattr__(name, value)
        except ValidationError as exc:
            raise assignment_error(type(self).__name__, exc) from None


# --------------------------------------------------------------------- plant
#: A per-joint value: one number for every joint, or a list of n.
PerJoint = float | FloatList


class Friction(Strict):
    """Viscous and Coulomb joint friction, ``F(q') = Fv q' + Fc sgn(q')`` (spec 1), joint-side."""

    viscous: PerJoint = Field(0.0, description="Fv, N m s/rad: one value for all joints or one per joint")
    coulomb: PerJoint = Field(0.0, description="Fc, N m: one value for all joints or one per joint")


class Disturbance(Strict):
    """Additive torque disturbance ``d_j(t)`` of spec 1 and B4; off by default.

    - ``sinusoid``: ``d_i(t) = amplitude_i sin(frequency_i t + phase_i)``, the same every iteration;
    - ``step``: ``d_i(t) = amplitude_i`` for ``t >= t0``, 0 before;
    - ``iteration_varying``: the sinusoid with its amplitude and phase drawn per
      iteration ``j``, uniformly: ``amplitude_i (1 + spread u1)`` and
      ``phase_i + spread pi u2`` with ``u1, u2 ~ U(-1, 1)`` from
      ``numpy.random.default_rng([seed, j, 2])`` (B4; ``seed`` is the config's).
    """

    kind: Literal["none", "sinusoid", "step", "iteration_varying"] = Field(
        "none", description="none (off), sinusoid, step or iteration_varying"
    )
    amplitude: PerJoint = Field(0.0, description="N m")
    frequency: PerJoint = Field(1.0, description="rad/s (sinusoid, iteration_varying)")
    phase: PerJoint = Field(0.0, description="rad (sinusoid, iteration_varying)")
    t0: NonNegativeFloat = Field(0.0, description="s: when the step starts (step)")
    spread: Annotated[float, Field(ge=0.0, le=1.0)] = Field(
        0.2,
        description="iteration_varying: the amplitude varies by +-spread (a fraction), the phase by +-spread pi rad",
    )


class Payload(Strict):
    """A point mass at the tip of the last link (B4), unknown to the controller; off when ``mass`` is 0.

    The tip is the origin of the last DH frame, or of ``serial_dh``'s
    ``tool`` when it has one (for ``two_link_planar`` the end of link 2).
    ``mode: step`` applies ``mass`` from iteration ``from_iteration`` on;
    ``mode: drift`` grows it linearly, ``mass (j - 1) / (J - 1)`` for
    iteration ``j`` of ``J``.
    """

    mass: NonNegativeFloat = Field(0.0, description="kg")
    mode: Literal["step", "drift"] = Field(
        "step", description="step: mass from from_iteration on; drift: mass (j - 1) / (J - 1) in iteration j"
    )
    from_iteration: PositiveInt = Field(1, description="first iteration with the payload (mode: step)")


def _none_word(value: Any) -> Any:
    """The word ``none`` (as YAML and ``--set`` give it) for ``None``: ``torque_limit: none`` is no limit."""
    return None if isinstance(value, str) and value.strip().lower() == "none" else value


def _takes_none_word(schema: dict[str, Any]) -> None:
    """The editors' JSON Schema of a field read through :func:`_none_word`: the word ``none`` is valid too."""
    schema.setdefault("anyOf", []).append({"const": "none"})


#: A torque limit, N m: one positive number for every joint, or a list of n (issue 19).
TorqueLimit = PositiveFloat | list[PositiveFloat]


class PlantConfig(Strict):
    """Base of every plant kind's config block (contract in :mod:`ailc_cli.plants.base`).

    A kind adds ``kind: Literal[...]``, its parameters and ``n_joints``.
    Friction, the additive disturbance and the torque limit are joint-side
    and common to all kinds; the engine applies them.

    ``torque_limit`` (issue 19) clips the controller's torque per joint to
    ``[-limit_i, limit_i]`` after the law and before the plant, its friction
    and the disturbance; ``None`` (``none``, the default) is no limit. The
    engine reads numbers only (:func:`ailc_cli.engine.layout.torque_limits`):
    a kind that takes a word more (``from_urdf``) widens the field's type in
    its block and resolves the word to a list of n numbers before the config
    is hashed.
    """

    kind: str
    friction: Friction = Field(default_factory=Friction, description="joint friction (spec 1); off by default")
    disturbance: Disturbance = Field(
        default_factory=Disturbance, description="additive torque disturbance (spec 1, B4); off by default"
    )
    payload: Payload = Field(default_factory=Payload, description="tip payload unknown to the controller (B4)")
    torque_limit: Annotated[TorqueLimit | None, BeforeValidator(_none_word)] = Field(
        None,
        description=(
            "N m: clip the torque to [-limit, limit] after the law, before the plant and its friction; "
            "none (no limit, the paper's), one value for all joints or one per joint (issue 19)"
        ),
        json_schema_extra=_takes_none_word,
    )

    @property
    def n_joints(self) -> int:  # pragma: no cover - every kind overrides it
        raise TypeError(f"plant kind {self.kind!r} does not say how many joints it has")


#: The kind of a block whose config does not name one (the loader's and the sweep's default).
DEFAULT_KINDS = {"plant": "two_link_planar", "controller": "ailc_ffnn", "reference": "sinusoid"}


def _kind_name(block: dict[str, Any], default: str, where: str) -> str:
    """A block's ``kind``, which must be a name (a list or mapping there is a clear error, not a crash)."""
    kind = block.get("kind", default)
    if not isinstance(kind, str):
        raise ValueError(f"{where}.kind must be the name of a kind, e.g. {default}, not {kind!r}")
    return kind


def _plant_block(value: Any) -> Any:
    """Validate a ``plant:`` mapping as the block of its ``kind`` (default ``two_link_planar``)."""
    if isinstance(value, dict):
        return PLANTS.get(_kind_name(value, DEFAULT_KINDS["plant"], "plant")).config.model_validate(value)
    return value


# ----------------------------------------------------------------- reference
class Sinusoid(Strict):
    """``qd_i(t) = offset_i + amplitude_i sin(frequency_i t + phase_i)`` (spec 8 [choice])."""

    kind: Literal["sinusoid"] = "sinusoid"
    amplitude: PerJoint = Field(1.0, description="rad; one value for all joints or one per joint")
    frequency: PerJoint = Field(1.0, description="rad/s; one value for all joints or one per joint")
    phase: PerJoint = Field(0.0, description="rad; one value for all joints or one per joint")
    offset: PerJoint = Field(0.0, description="rad; one value for all joints or one per joint")


class MinJerk(Strict):
    """Rest to rest from ``start`` to ``goal`` over ``duration``, then hold (B4).

    ``qd(t) = start + (goal - start)(10 s^3 - 15 s^4 + 6 s^5)``, ``s = t / duration``.
    """

    kind: Literal["min_jerk"]
    start: PerJoint = Field(0.0, description="rad")
    goal: PerJoint = Field(..., description="rad")
    duration: PositiveFloat = Field(..., description="s; the reference holds the goal after it")


class Multisine(Strict):
    """``qd_i(t) = offset_i + sum_k amplitude_ki sin(frequency_ki t + phase_ki)`` (B4).

    ``amplitude``, ``frequency`` and ``phase`` list the K terms; each term is
    one value for every joint or a list of n.
    """

    kind: Literal["multisine"]
    amplitude: list[PerJoint] = Field(..., min_length=1, description="rad, one entry per term")
    frequency: list[PerJoint] = Field(..., min_length=1, description="rad/s, one entry per term")
    phase: list[PerJoint] | None = Field(None, description="rad, one entry per term (default 0)")
    offset: PerJoint = Field(0.0, description="rad")

    @model_validator(mode="after")
    def _terms_agree(self) -> Multisine:
        k = len(self.amplitude)
        for name in ("frequency", "phase"):
            v = getattr(self, name)
            if v is not None and len(v) != k:
                raise ValueError(
                    f"reference.{name} lists {len(v)} terms but reference.amplitude lists {k}: give one entry per term"
                )
        return self


class Table(Strict):
    """Samples ``t, q_1..q_n`` from a CSV or NPY file, interpolated by a cubic spline (B4).

    ``path`` is relative to the config's folder. ``scipy.interpolate.CubicSpline``
    gives ``qd``, ``qd'`` and ``qd''``. The samples must cover ``[0, T]``.
    """

    kind: Literal["table"]
    path: str = Field(..., description="CSV (header optional) or NPY file, columns t, q_1..q_n")
    sha256: str | None = Field(
        None,
        validate_default=True,
        description="the SHA-256 of the table's samples: filled in when validated (the resolved config and the "
        "results file record it); a config that gives one is refused when the file's samples differ",
    )
    bc_type: Literal["not-a-knot", "clamped", "natural"] = Field(
        "not-a-knot", description="spline end conditions [choice]; clamped suits rest-to-rest data"
    )

    @field_validator("sha256")
    @classmethod
    def _same_samples(cls, value: str | None, info: ValidationInfo) -> str | None:
        """The digest of the samples read now; a recorded one that differs is another experiment."""
        path = info.data.get("path")
        if not isinstance(path, str):
            return value
        digest = table_digest(path)
        if digest == "unreadable":  # the reference checks refuse the file with the reason
            return value
        if value is not None and value != digest:
            raise ValueError(
                f"the table '{shortened(path)}' is not the one this config was made with: its samples hash to "
                f"{digest[:12]}..., the config records {value[:12]}... (an edited table is another experiment). "
                "Fix: restore the table, or remove reference.sha256 to take the table as it is now (a new experiment)"
            )
        return digest


REFERENCE_KINDS: dict[str, type[Strict]] = {
    "sinusoid": Sinusoid,
    "min_jerk": MinJerk,
    "multisine": Multisine,
    "table": Table,
}
Reference = Sinusoid | MinJerk | Multisine | Table


def _reference_block(value: Any) -> Any:
    """Validate a ``reference:`` mapping as the block of its ``kind`` (default ``sinusoid``)."""
    if isinstance(value, dict):
        kind = _kind_name(value, DEFAULT_KINDS["reference"], "reference")
        if kind not in REFERENCE_KINDS:
            raise ValueError(f"reference.kind {kind!r} is not one of {', '.join(REFERENCE_KINDS)}")
        return REFERENCE_KINDS[kind].model_validate(value)
    return value


# --------------------------------------------------------------- measurement
class Noise(Strict):
    """``q_m = q + n``, ``n ~ N(0, sigma^2)`` per joint, drawn every ``dt`` and held (B4)."""

    sigma: PerJoint = Field(0.0, description="rad; one value for all joints or one per joint")
    dt: PositiveFloat | None = Field(None, description="s between draws, a multiple of the step [choice: record_dt]")


def _encoder_counts(value: Any) -> Any:
    """Refuse ``counts_per_rev`` below 2 (q_m only 0 or 2 pi) (B4); true/false are refused by every number field."""
    if isinstance(value, int) and not isinstance(value, bool) and value < 2:
        turns = " (1 rounds q_m to multiples of 2 pi: the controller would see only whole turns)" if value == 1 else ""
        raise ValueError(
            f"must be at least 2{turns}; give the encoder's counts per revolution (e.g. 4096), "
            "or none to switch quantization off"
        )
    return value


class Quantization(Strict):
    """An encoder: ``q_m`` rounded to multiples of ``2 pi / counts_per_rev``, after the noise (B4)."""

    counts_per_rev: Annotated[Annotated[int, Field(ge=2)] | None, BeforeValidator(_encoder_counts)] = Field(
        None, description="counts per revolution, >= 2; none is off"
    )


class Measurement(Strict):
    """What the controller measures (B4): the true positions unless noise or quantization is on.

    Oracle controllers read the true state anyway; the metrics always use the true positions.
    """

    noise: Noise = Field(default_factory=Noise, description="Gaussian noise on q_m, held for noise.dt (B4)")
    quantization: Quantization = Field(
        default_factory=Quantization, description="encoder rounding of q_m, after the noise (B4)"
    )

    @property
    def active(self) -> bool:
        s = self.noise.sigma
        noisy = any(v != 0.0 for v in (s if isinstance(s, list) else [s]))
        return noisy or self.quantization.counts_per_rev is not None


# -------------------------------------------------------- initial conditions
class RandomSchedule(Strict):
    """Positions drawn uniformly within ``qd(0) +- bound`` after the listed ones."""

    bound: float | FloatList = Field(0.1, description="rad, per joint or one for all")
    seed: int = Field(0, ge=0, description="seed of the drawn positions: numpy.random.default_rng(seed), >= 0")


class BoundaryLayer(Strict):
    """Widths ``eps_ij`` of ``phi_ij(t) = eps_ij exp(-rate t)`` (spec 5).

    ``width: auto`` is ``eps_ij = |e_ij(0)|``; a list gives one width per
    joint for every iteration, a list of lists one row per iteration (the
    last row repeats). ``rate`` defaults to ``controller.lam``; any other
    value is refused, since the error model needs the layer to decay at lam.
    """

    width: Literal["auto"] | FloatList | list[FloatList] = Field(
        "auto",
        description="eps_ij: auto (|e_ij(0)|), one per joint for every iteration, or one row per iteration "
        "(the last repeats)",
    )
    rate: PositiveFloat | None = Field(None, description="decay rate of the layer; only controller.lam is accepted")


class InitialConditions(Strict):
    """Initial state of each trial (spec 8)."""

    positions: list[FloatList] = Field(
        default_factory=lambda: [[0.05, 0.3], [0.25, 0.8], [0.14, 0.6], [0.09, 0.4], [-0.1, 0.5]],
        description="q_j(0) of iterations 1, 2, ... in rad (the paper's five are the default for 2 joints only)",
    )
    then: Literal["repeat_last", "cycle", "random"] = Field(
        "repeat_last", description="after the list: repeat the last one [choice], cycle, or random"
    )
    random: RandomSchedule = Field(
        default_factory=RandomSchedule, description="with then: random, the bound and seed of the drawn positions"
    )
    velocity: Literal["zero", "match_reference"] = Field("zero", description="q_j'(0) [choice]")
    boundary_layer: Literal["auto"] | BoundaryLayer = Field(
        "auto", description="widths eps_ij of the boundary layer phi_ij(t) (spec 5): auto, or width and rate"
    )


# ---------------------------------------------------------------- controller
class ControllerConfig(Strict):
    """Base of every controller kind's config block (contract in :mod:`ailc_cli.controllers.base`)."""

    kind: str


def _controller_block(value: Any) -> Any:
    """Validate a ``controller:`` mapping as the block of its ``kind`` (default ``ailc_ffnn``)."""
    if isinstance(value, dict):
        return CONTROLLERS.get(_kind_name(value, DEFAULT_KINDS["controller"], "controller")).config.model_validate(
            value
        )
    return value


# ---------------------------------------------------------------- simulation
class Simulation(Strict):
    """Horizon, step and recording (spec 9-10)."""

    T: PositiveFloat = Field(15.0, description="trial length, s")
    dt: PositiveFloat = Field(2.5e-5, description="RK4 step, s")
    record_dt: PositiveFloat = Field(1.0e-3, description="recording interval, a multiple of dt, s")
    iterations: PositiveInt = Field(10, description="trials of the task, J")
    profile_dt: PositiveFloat | None = Field(
        None,
        description="grid on which W and theta profiles are stored for the next iteration's law; "
        "a multiple of dt, default record_dt (spec 7)",
    )
    t_settle: NonNegativeFloat = Field(5.0, description="start of the settled window of sup_abs_e_settled, s")
    in_layer_tol: NonNegativeFloat = Field(1.0e-4, description="tolerance of the ea_in_layer metric")
    divergence_bound: PositiveFloat = Field(100.0, description="|q| beyond this (rad) counts as divergence")
    step_tolerance: PositiveFloat = Field(
        0.02, description="relative change under dt/2 above which --check-step flags a metric"
    )


def _a_file(value: str | None) -> str | None:
    """Refuse an ``output.path`` that names a folder (ends in ``/``, ``.``, ...): a run writes one file."""
    if value is not None and not value.strip():
        raise ValueError(
            f"is {'empty' if not value else 'blank'}, but a run writes one results file; name the file, e.g. "
            f"run.h5, or leave output.path out for the default outputs/<name>.h5 (got '{value}')"
        )
    if value is not None and names_a_folder(value):
        raise ValueError(
            "names a folder, but a run writes one results file; name the file, e.g. "
            f"{value + 'run.h5' if value.endswith(('/', chr(92))) else Path(value) / 'run.h5'} (got '{value}')"
        )
    return value


class Output(Strict):
    """Where ``ailc run`` writes; ``None`` means ``outputs/<name>.h5``."""

    path: Annotated[str | None, AfterValidator(_a_file)] = Field(
        None, description="results file; default outputs/<name>.h5 (ailc run -o overrides)"
    )


#: Scenario seeds lie in [0, SEED_LIMIT): the draws take them as 32 bits (B4).
SEED_LIMIT = 2**32


def _seed_in_range(value: Any) -> Any:
    """Refuse a ``seed`` outside [0, 2**32): the draws mask it to 32 bits, so it would alias a seed inside (B4)."""
    if isinstance(value, int) and not isinstance(value, bool) and not 0 <= value < SEED_LIMIT:
        raise ValueError(
            f"must be an integer from 0 to 2**32 - 1 = {SEED_LIMIT - 1}: the scenarios' draws take it as 32 bits, "
            f"so {value} would draw the same noise as seed {value % SEED_LIMIT}"
        )
    return value


def _plain_name(value: str) -> str:
    """Refuse a ``name`` that is not a plain file name: it is the stem of the default ``outputs/<name>.h5``."""
    if not value.strip():
        raise ValueError("must not be blank: it is the stem of the default results file outputs/<name>.h5")
    if value in {".", ".."} or any(c in value for c in "/\\\0"):
        raise ValueError(
            f"must be a plain file name, without / or \\ and not . or .. (got '{value}'): it is the stem of the "
            "default results file outputs/<name>.h5, and a path would write outside outputs/; give output.path "
            "(or -o) to write elsewhere"
        )
    return value


class Plugin(Strict):
    """A plugin: the Python file or importable module that defines kinds of the config's own (issue 21).

    Written as a string (``pid.py``: a file, relative to the file that names
    it; ``my_lab.kinds``: a module) or as this mapping. The loader fills in
    the file's absolute path and SHA-256, or the module's version, when it
    loads it (:mod:`ailc_cli.config.plugins`); given ones are checked.
    Loading a plugin runs its code.
    """

    file: str | None = Field(None, description="a Python file, relative to the file that names it")
    module: str | None = Field(None, description="an importable module (instead of file)")
    sha256: str | None = Field(None, description="SHA-256 of the file's bytes (filled in on loading; checked if given)")
    version: str | None = Field(None, description="the module's distribution version (filled in; checked if given)")

    @model_validator(mode="after")
    def _one_of_file_and_module(self) -> Plugin:
        if (self.file is None) == (self.module is None):
            raise ValueError("give a file or a module, one of the two")
        return self

    @model_serializer(mode="wrap")
    def _without_unset(self, handler: Any) -> dict[str, Any]:
        return {k: v for k, v in handler(self).items() if v is not None}  # {file, sha256} or {module, version}


def _plugin_entry(value: Any) -> Any:
    """A string is a file (``.py``, or a path) or a module name."""
    if isinstance(value, str):
        return {"file": value} if value.endswith(".py") or "/" in value or "\\" in value else {"module": value}
    return value


PluginEntry = Annotated[Plugin, BeforeValidator(_plugin_entry, json_schema_input_type=str | Plugin)]


class ExperimentConfig(Strict):
    """One experiment: a plant, a reference, a schedule, a controller, a simulation."""

    name: Annotated[str, AfterValidator(_plain_name)] = Field(
        "experiment", description="the experiment's name (the default output file's stem)"
    )
    plant: Annotated[SerializeAsAny[PlantConfig], BeforeValidator(_plant_block)] = Field(
        default_factory=lambda: _plant_block({}), description="the arm: a plant kind's block (plant.kind)"
    )
    reference: Annotated[Reference, BeforeValidator(_reference_block)] = Field(
        default_factory=Sinusoid, description="qd(t): reference.kind sinusoid (default), min_jerk, multisine, table"
    )
    measurement: Measurement = Field(
        default_factory=Measurement, description="measurement noise and quantization (B4); off by default"
    )
    seed: Annotated[int, BeforeValidator(_seed_in_range)] = Field(
        0,
        ge=0,
        lt=SEED_LIMIT,
        description="seed of the scenarios' draws: numpy.random.default_rng([seed, j, stream]); "
        "0 to 2**32 - 1 (the draws take it as 32 bits: a seed outside would repeat another's noise)",
    )
    initial_conditions: InitialConditions = Field(
        default_factory=InitialConditions, description="q_j(0), q_j'(0) and boundary layer per iteration (spec 8)"
    )
    controller: Annotated[SerializeAsAny[ControllerConfig], BeforeValidator(_controller_block)] = Field(
        default_factory=lambda: _controller_block({}), description="the controller: a kind's block (controller.kind)"
    )
    simulation: Simulation = Field(
        default_factory=Simulation, description="horizon, step, recording, iterations (spec 9-10)"
    )
    output: Output = Field(default_factory=Output, description="where ailc run writes")
    plugins: list[PluginEntry] = Field(
        default_factory=list,
        description="Python files (relative to this config's folder) or modules defining kinds of your own; "
        "loading one runs its code (docs/extending.md)",
    )

    @property
    def n_joints(self) -> int:
        return self.plant.n_joints

    @model_validator(mode="after")
    def _defaults_follow_the_joint_count(self) -> ExperimentConfig:
        # the paper's five initial positions are two-joint rows: another arm lists its own
        ic = self.initial_conditions
        if self.plant.n_joints != 2 and "positions" not in ic.model_fields_set:
            ic.positions = []
        return self
