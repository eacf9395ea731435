"""Design checks of a config that span several fields (spec 2, 5, 9).

:func:`diagnose` returns every error and warning at once, each naming its
field and its fix, together with the numbers ``ailc validate`` prints: the
poles of ``Ac`` and ``Ao``, the observer polynomial against ``l(s) L(s)``,
the FNN's rule count and the memory a run needs.
"""

from __future__ import annotations

import hashlib
import math
import platform
from collections.abc import Iterable, Iterator
from contextlib import contextmanager
from contextvars import ContextVar
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pydantic

from ..errors import ConfigError, ConfigIssue
from ..registry import CONTROLLERS, PLANTS
from .schema import BoundaryLayer, ExperimentConfig, MinJerk, Table
from .tables import table_samples

#: RK4's stability interval on the negative real axis is about [-2.785, 0];
#: the averaging filter 1/F(tau s) has a double pole at -1/tau (spec 9).
RK4_REAL_STABILITY = 2.7
#: Above this multiple of tau the filter is stable but resolved poorly.
RK4_ACCURACY_WARN = 0.5


def rk4_growth(z: complex | np.ndarray) -> np.ndarray:
    """``|R(z)|`` of RK4's stability function ``R(z) = 1 + z + z^2/2 + z^3/6 + z^4/24``; stable where ``<= 1``."""
    z = np.asarray(z, dtype=complex)
    return np.abs(1 + z + z**2 / 2 + z**3 / 6 + z**4 / 24)


#: ``|R(z)|`` may exceed 1 by this much and still count as stable: an undamped pole (``z`` on the
#: imaginary axis, where ``|R(iy)|^2 = 1 - y^6/72 + y^8/576 < 1`` for small ``y``) rounds to
#: ``1 + 2.2e-16``; a growth of 1e-12 per step is 1e-6 over a million steps.
RK4_ROUNDING = 1e-12


def rk4_stable(z: complex | np.ndarray) -> bool:
    """Every ``z`` (a pole times ``dt``) inside RK4's stability region, to :data:`RK4_ROUNDING`."""
    return bool(np.all(rk4_growth(z) <= 1.0 + RK4_ROUNDING))


def max_stable_step(poles: np.ndarray) -> float:
    """The largest ``dt`` with every ``pole * dt`` inside RK4's stability region (bisection on ``|R| <= 1``)."""
    lo, hi = 0.0, 3.0 / float(np.max(np.abs(poles)))  # beyond 2.83 / |pole| no direction is stable
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if rk4_stable(poles * mid) else (lo, mid)
    return lo


def round_down(x: float, digits: int = 3) -> str:
    """``x`` to ``digits`` significant digits, rounded down (a suggested bound must itself be inside it)."""
    scale = 10.0 ** (math.floor(math.log10(x)) - digits + 1)
    return f"{math.floor(x / scale) * scale:.{digits}g}"


N_COMMON_SIGNALS = 4
#: ``ailc validate`` and ``ailc run`` warn when a run needs more memory than this.
MEMORY_WARN_BYTES = 4 * 2**30


@dataclass
class Diagnostics:
    """What :func:`diagnose` found; plain data for ``ailc validate``."""

    errors: list[ConfigIssue] = field(default_factory=list)
    warnings: list[ConfigIssue] = field(default_factory=list)
    ac_poles: np.ndarray | None = None
    ao_poles: np.ndarray | None = None
    observer_polynomial: np.ndarray | None = None  #: s^2 + a1 s + a0 as [1, a1, a0]
    target_polynomial: np.ndarray | None = None  #: l(s) L(s) as [1, lam + l0, lam l0]
    matched_Ko: tuple[float, float] | None = None
    matching_holds: bool | None = None
    n_rules: int | None = None
    n_steps: int | None = None
    n_samples: int | None = None
    memory_bytes: int | None = None
    file_bytes_uncompressed: int | None = None
    #: what the controller kind adds to the memory and file estimates (its signals and profiles)
    kind_memory_bytes: int = 0
    kind_file_bytes: int = 0
    #: what ``ailc validate`` prints for the controller kind: (label, value) lines (e.g. B2's rho)
    kind_lines: list[tuple[str, str]] = field(default_factory=list)
    #: what ``ailc validate`` prints for the plant kind: (label, value) lines (a URDF robot's joints, issue 19)
    plant_lines: list[tuple[str, str]] = field(default_factory=list)

    @property
    def ok(self) -> bool:
        return not self.errors


def resolve(cfg: ExperimentConfig) -> ExperimentConfig:
    """Return ``cfg`` with what its controller kind derives filled in (e.g. ``observer.Ko: auto``)."""
    return CONTROLLERS.get(cfg.controller.kind).resolve(cfg)


def check_per_joint(field: str, value: object, n: int, errors: list[ConfigIssue]) -> None:
    """A per-joint value is one number (for every joint) or a list of ``n``; anything else is an error."""
    if isinstance(value, list) and len(value) != n:
        errors.append(
            ConfigIssue(
                field,
                f"has {len(value)} entries; the arm has {n} joints.",
                f"give one value for all joints or {n} values, one per joint.",
            )
        )


def _check_lengths(cfg: ExperimentConfig, n: int, errors: list[ConfigIssue]) -> None:
    ref = cfg.reference
    for name in ("amplitude", "frequency", "phase", "offset", "start", "goal"):
        value = getattr(ref, name, None)
        if ref.kind == "multisine" and name in ("amplitude", "frequency", "phase"):
            for k, term in enumerate(value or []):
                check_per_joint(f"reference.{name}[{k}]", term, n, errors)
        elif value is not None:
            check_per_joint(f"reference.{name}", value, n, errors)
    check_per_joint("measurement.noise.sigma", cfg.measurement.noise.sigma, n, errors)
    for name in ("viscous", "coulomb"):
        check_per_joint(f"plant.friction.{name}", getattr(cfg.plant.friction, name), n, errors)
    for name in ("amplitude", "frequency", "phase"):
        check_per_joint(f"plant.disturbance.{name}", getattr(cfg.plant.disturbance, name), n, errors)
    if isinstance(cfg.plant.torque_limit, (int, float, list)):  # a kind's word (from_urdf) is resolved by then
        check_per_joint("plant.torque_limit", cfg.plant.torque_limit, n, errors)
    ic = cfg.initial_conditions
    if not ic.positions and ic.then != "random":
        errors.append(
            ConfigIssue(
                "initial_conditions.positions",
                f"is empty or not given; the paper's five initial positions are the default for 2 joints only, "
                f"and this arm has {n}.",
                f"list q_j(0) per iteration ({n} values each), or set initial_conditions.then: random.",
            )
        )
    for j, row in enumerate(ic.positions):
        if len(row) != n:
            errors.append(
                ConfigIssue(
                    f"initial_conditions.positions[{j}]",
                    f"has {len(row)} joints; the arm has {n}.",
                    f"give {n} positions per iteration.",
                )
            )
    b = ic.random.bound
    if isinstance(b, list) and len(b) not in (1, n):
        errors.append(
            ConfigIssue("initial_conditions.random.bound", f"needs 1 or {n} entries.", "give one bound per joint.")
        )
    layer = ic.boundary_layer
    if isinstance(layer, BoundaryLayer) and layer.width != "auto":
        rows = layer.width if layer.width and isinstance(layer.width[0], list) else [layer.width]
        for r in rows:
            if len(r) != n:
                errors.append(
                    ConfigIssue(
                        "initial_conditions.boundary_layer.width",
                        f"a row has {len(r)} entries; the arm has {n} joints.",
                        "give one width per joint.",
                    )
                )
                break


def _check_reference(cfg: ExperimentConfig, errors: list[ConfigIssue]) -> None:
    """B4: a reference that cannot be evaluated on the trial (a table that does not cover [0, T], ...)."""
    sim, ref = cfg.simulation, cfg.reference
    if isinstance(ref, Table):
        try:
            table_samples(ref.path, cfg.n_joints, sim.T)
        except ConfigError as exc:
            errors.extend(exc.issues)
    if isinstance(ref, MinJerk) and ref.duration < sim.dt:
        errors.append(
            ConfigIssue(
                "reference.duration",
                f"{ref.duration:g} s is shorter than the step simulation.dt = {sim.dt:g} s: the move from start "
                "to goal would be a jump inside one step, and its derivatives overflow.",
                f"give a duration of at least dt (a move of many steps, e.g. {1000 * sim.dt:g} s).",
            )
        )


def _check_scenarios(cfg: ExperimentConfig, errors: list[ConfigIssue]) -> None:
    """B4: what the scenarios need from the rest of the config (noise on the step grid, a payload that applies, ...)."""
    sim = cfg.simulation
    noise = cfg.measurement.noise
    if noise.dt is not None:
        r = noise.dt / sim.dt
        if abs(r - round(r)) > 1e-9 * max(1.0, r) or round(r) < 1:
            errors.append(
                ConfigIssue(
                    "measurement.noise.dt",
                    f"{noise.dt:g} s is not a whole multiple of the step "
                    f"dt = {sim.dt:g} s: the noise is held from one step boundary to another.",
                    f"use e.g. {max(1, round(r)) * sim.dt:g}, or omit it (record_dt).",
                )
            )
    if noise.sigma != 0.0 and any(s < 0 for s in (noise.sigma if isinstance(noise.sigma, list) else [noise.sigma])):
        errors.append(ConfigIssue("measurement.noise.sigma", "is negative.", "give a standard deviation >= 0."))
    pl = cfg.plant.payload
    if pl.mass > 0.0:
        if PLANTS.get(cfg.plant.kind).with_payload is None:
            errors.append(
                ConfigIssue(
                    "plant.payload",
                    f"plant kind {cfg.plant.kind!r} cannot carry a payload.",
                    "use two_link_planar, planar, serial_dh or urdf, or remove plant.payload.",
                )
            )
        if pl.mode == "step" and pl.from_iteration > sim.iterations:
            errors.append(
                ConfigIssue(
                    "plant.payload.from_iteration",
                    f"{pl.from_iteration} is after the last "
                    f"iteration ({sim.iterations}): the payload would never apply.",
                    "choose an iteration of the run, or remove plant.payload.",
                )
            )
        if pl.mode == "drift" and sim.iterations < 2:
            errors.append(
                ConfigIssue(
                    "plant.payload.mode",
                    f"drift grows the payload as mass (j - 1) / (J - 1) over the J iterations (B4), but "
                    f"simulation.iterations is {sim.iterations}: the payload would never apply.",
                    "run at least 2 iterations, or use mode: step (with from_iteration: 1 the mass applies at once).",
                )
            )
    d = cfg.plant.disturbance
    if d.kind == "step" and d.t0 >= sim.T:
        errors.append(
            ConfigIssue(
                "plant.disturbance.t0", f"{d.t0:g} s is not inside the trial [0, {sim.T:g}) s.", "choose t0 < T."
            )
        )


#: Inside :func:`diagnosed_once`: the diagnoses made so far, by the config's values (its JSON).
_ONCE: ContextVar[dict[str, Diagnostics] | None] = ContextVar("ailc_diagnosed_once", default=None)


@contextmanager
def diagnosed_once() -> Iterator[None]:
    """Within the block, :func:`diagnose` of configs with the same values runs once and is shared (read-only).

    One run checks its config twice (the resource estimate, then the
    loop's :func:`~ailc_cli.config.loader.check_runnable` on a re-validated
    copy with the same values): a run of a few milliseconds, a small sweep
    point, paid for both (issue 22). Outside such a block every call
    diagnoses afresh, so a file the checks read (a table, a URDF) is read
    again by the next run.
    """
    token = _ONCE.set({})
    try:
        yield
    finally:
        _ONCE.reset(token)


@dataclass(frozen=True)
class Checked:
    """A config this ailc validated and diagnosed, handed on with its diagnosis (issue 22).

    A sweep's coordinator validates and diagnoses each point as ``ailc run``
    would (:func:`~ailc_cli.config.loader.load_checked`); the point's worker,
    running the same code (:attr:`code`, the sweep's fingerprint of its ailc),
    runs it inside :func:`already_checked`, so that the run's own checks take
    the coordinator's diagnosis instead of making it again.

    Attributes
    ----------
    values : str
        ``cfg.model_dump_json()`` of the config checked: a config is taken as
        checked only when its values dump to exactly this.
    diagnostics : Diagnostics
        :func:`diagnose` of that config (read it, do not change it).
    code : str
        The code that checked it, :func:`code_fingerprint` (``""``: unknown, never trusted).
    sha256 : str
        Its :func:`~ailc_cli.config.loader.config_hash` as the worker just
        checked it (``""``: not known; the run hashes the config itself).
    """

    values: str
    diagnostics: Diagnostics
    code: str = ""
    sha256: str = ""


def code_fingerprint() -> str:
    """SHA-256 of the code whose checks a :class:`Checked` stands for: ailc's modules, Python, NumPy, pydantic.

    Computed once per process (about 20 ms: the bytes of every module of the
    package). Two processes of one installation agree; a worker of another
    ailc (another version, or an edited checkout on a cluster node) does not,
    and checks every point itself (:func:`already_checked`).
    """
    global _FINGERPRINT
    if _FINGERPRINT is None:
        root = Path(__file__).resolve().parents[1]
        h = hashlib.sha256(f"{platform.python_version()} {np.__version__} {pydantic.VERSION}".encode())
        for path in sorted(root.rglob("*.py")):
            h.update(str(path.relative_to(root)).encode() + b"\0")
            h.update(path.read_bytes())
        _FINGERPRINT = h.hexdigest()
    return _FINGERPRINT


_FINGERPRINT: str | None = None

#: Inside :func:`already_checked`: the config checked before (its values and its diagnosis).
_CHECKED: ContextVar[Checked | None] = ContextVar("ailc_already_checked", default=None)


@contextmanager
def already_checked(checked: Checked | None) -> Iterator[None]:
    """Within the block, a config whose values are ``checked.values`` is taken as validated and diagnosed.

    :func:`diagnose` of such a config returns ``checked.diagnostics`` and
    :func:`~ailc_cli.config.loader.check_runnable` does not validate it again
    (at its own step): the values are exactly those of a config that passed
    both (issue 22: a sweep point checked by its coordinator is not checked
    again by its worker). A config with any other value (changed in Python,
    another step) gets every check as outside the block, and so does every
    config when ``checked`` was made by other code (its :attr:`Checked.code`
    is not this process's :func:`code_fingerprint`). ``None``: no effect.
    """
    if checked is not None and checked.code != code_fingerprint():
        checked = None  # checked by other code (another ailc on a cluster worker): every check is made here
    token = _CHECKED.set(checked)
    try:
        yield
    finally:
        _CHECKED.reset(token)


def checked_diagnosis(cfg: ExperimentConfig, values: str | None = None) -> Diagnostics | None:
    """The diagnosis :func:`already_checked` holds for the values of ``cfg`` (``values``: their JSON), else ``None``."""
    checked = _CHECKED.get()
    if checked is None:
        return None
    return checked.diagnostics if (values or cfg.model_dump_json()) == checked.values else None


def checked_hash(cfg: ExperimentConfig) -> str:
    """The config hash :func:`already_checked` holds for the values of ``cfg`` (``""``: none held, or not theirs)."""
    checked = _CHECKED.get()
    if checked is None or not checked.sha256 or cfg.model_dump_json() != checked.values:
        return ""
    return checked.sha256


def diagnose(cfg: ExperimentConfig) -> Diagnostics:
    """Check every design condition of the spec; never raises.

    Inside :func:`diagnosed_once` a config with the same values as one
    diagnosed before in the block gets that diagnosis (the same object:
    read it, do not change it); inside :func:`already_checked`, a config
    with the values checked gets their diagnosis.

    Parameters
    ----------
    cfg : ExperimentConfig

    Returns
    -------
    Diagnostics
        ``errors`` make the config unrunnable; ``warnings`` are printed.
    """
    memo = _ONCE.get()
    if memo is None and _CHECKED.get() is None:
        return _diagnose(cfg)
    key = cfg.model_dump_json()
    checked = checked_diagnosis(cfg, key)
    if checked is not None:
        return checked
    if memo is None:
        return _diagnose(cfg)
    found = memo.get(key)
    if found is None:
        found = memo[key] = _diagnose(cfg)
    return found


def _diagnose(cfg: ExperimentConfig) -> Diagnostics:
    """:func:`diagnose`'s checks, always made."""
    d = Diagnostics()
    errors, warnings = d.errors, d.warnings
    n = cfg.n_joints
    ctl, sim = cfg.controller, cfg.simulation
    _check_lengths(cfg, n, errors)

    reference_errors: list[ConfigIssue] = []
    _check_reference(cfg, reference_errors)
    errors.extend(reference_errors)
    if not reference_errors:  # the controller's checks evaluate the reference
        CONTROLLERS.get(ctl.kind).check(cfg, d)
    plant_check = PLANTS.get(cfg.plant.kind).check
    if plant_check is not None and not reference_errors:  # a plant's checks evaluate the reference too (issue 19)
        plant_check(cfg, d)
    _check_scenarios(cfg, errors)

    # ---- spec 9: step and recording
    ratio = sim.record_dt / sim.dt
    if abs(ratio - round(ratio)) > 1e-9 * max(1.0, ratio) or round(ratio) < 1:
        errors.append(
            ConfigIssue(
                "simulation.record_dt",
                f"{sim.record_dt:g} s is not a whole multiple of dt = {sim.dt:g} s.",
                f"use e.g. record_dt = {max(1, round(ratio)) * sim.dt:g}.",
            )
        )
    if sim.profile_dt is not None:
        pr = sim.profile_dt / sim.dt
        ps = sim.T / sim.profile_dt
        if abs(pr - round(pr)) > 1e-9 * max(1.0, pr) or round(pr) < 1 or abs(ps - round(ps)) > 1e-9 * max(1.0, ps):
            errors.append(
                ConfigIssue(
                    "simulation.profile_dt",
                    f"{sim.profile_dt:g} s must be a whole multiple of dt = {sim.dt:g} s and divide T = {sim.T:g} s.",
                    "use e.g. the record_dt, or omit it.",
                )
            )
    samples = sim.T / sim.record_dt
    if abs(samples - round(samples)) > 1e-9 * max(1.0, samples) or round(samples) < 1:
        errors.append(
            ConfigIssue(
                "simulation.T",
                f"{sim.T:g} s is not a whole multiple of record_dt = {sim.record_dt:g} s.",
                "choose T and record_dt so that T / record_dt is an integer.",
            )
        )
    if sim.t_settle >= sim.T:
        errors.append(
            ConfigIssue(
                "simulation.t_settle", f"{sim.t_settle:g} s is not inside [0, T = {sim.T:g} s).", "choose t_settle < T."
            )
        )

    if not errors:
        d.n_samples = int(round(samples)) + 1
        d.n_steps = int(round(sim.T / sim.dt))
        common = N_COMMON_SIGNALS + (cfg.plant.torque_limit is not None)  # u_cmd beside u with a limit (issue 19)
        d.memory_bytes = 2 * common * d.n_samples * n * 8 + d.kind_memory_bytes
        if d.memory_bytes > MEMORY_WARN_BYTES:
            warnings.append(
                ConfigIssue(
                    "simulation",
                    f"the run needs about {d.memory_bytes / 2**30:.1f} GiB of memory.",
                    "raise simulation.record_dt or simulation.profile_dt, shorten T, or use a smaller controller.",
                )
            )
        d.file_bytes_uncompressed = sim.iterations * common * d.n_samples * n * 8 + d.kind_file_bytes
    return d


def _flatten(x: Any) -> list[float]:
    if isinstance(x, (int, float)):
        return [float(x)]
    out: list[float] = []
    for item in x:
        out.extend(_flatten(item))
    return out


def _fmt(z: np.ndarray) -> str:
    parts = []
    for v in z:
        parts.append(f"{v.real:.4g}" if abs(v.imag) < 1e-12 else f"{v.real:.4g}{v.imag:+.4g}j")
    return "[" + ", ".join(parts) + "]"


def _fmt_list(v: Iterable[float]) -> str:
    return "[" + ", ".join(f"{x:g}" for x in v) + "]"


def format_polynomial(p: np.ndarray) -> str:
    """``[1, a1, a0]`` as ``s^2 + a1 s + a0``, with the signs written as signs."""

    def term(c: float, suffix: str) -> str:
        return f" {'-' if c < 0 else '+'} {abs(c):g}{suffix}"

    return "s^2" + term(p[1], " s") + term(p[2], "")
