"""The iteration loop: trials 1..J, hand-over between trials, divergence, for any plant and controller.

:func:`iterate` yields one :class:`IterationResult` per finished trial, so a
caller (the results writer, a notebook, a sweep worker) decides what to keep
and can stop between trials. Each trial runs in chunks, continuing the
state exactly (bit-identical to one call, wherever the chunks end), so that
progress can be shown and Ctrl-C or SIGTERM take effect between two compiled
calls: at most :data:`CHUNK_SECONDS` of simulated time per call, and fewer
steps when a call takes longer than :data:`CHUNK_WALL_SECONDS` of wall time
(a slow plant, grid rules, a loaded machine; :class:`ChunkSizer`).

The iteration domain is the controller kind's (contract in
:mod:`ailc_cli.controllers.base`): its initial carry (for the paper's
controller ``W_0(t) = W0``, ``theta_0(t) = theta0``), its hand-over from one
trial's carry profile to what the next one reads, its initial states. The
loop owns the schedule of initial conditions (spec 8), the plant's
parameters per trial, the recording and the divergence check.
"""

from __future__ import annotations

import time as _time
from collections.abc import Callable, Iterator
from contextlib import nullcontext
from dataclasses import dataclass, field

import numpy as np

from . import interrupts
from .config.loader import check_runnable
from .config.schema import ExperimentConfig
from .controllers import controller_kind
from .controllers.base import carry_columns
from .engine.compose import stepper_for
from .engine.layout import Engine, build_engine, make_scratch
from .engine.stepper import JP_DIST_A, JP_DIST_PH
from .metrics import MetricValue, common_metrics, order_metrics
from .scenarios import trial
from .schedule import initial_positions, initial_velocities, reference_at

#: Simulated seconds per compiled call at most (progress and interrupts are handled between calls).
CHUNK_SECONDS = 0.25

#: Wall seconds a compiled call aims at: longer calls make the next ones shorter (:class:`ChunkSizer`).
CHUNK_WALL_SECONDS = 0.1


class ChunkSizer:
    """Steps per compiled call: at most ``cap``, fewer when a call took longer than :data:`CHUNK_WALL_SECONDS`.

    The first call of a run is an eighth of the cap; each call that took
    more than the target shrinks the next in proportion, each that took less
    than half of it doubles the next (up to ``cap``). Where the chunks end
    does not change the results, only how soon a signal is seen.
    """

    def __init__(self, cap: int) -> None:
        self.cap = max(1, cap)
        self.steps = max(1, self.cap // 8)

    def update(self, wall: float) -> int:
        """The next call's steps, after a call of ``self.steps`` steps took ``wall`` seconds."""
        if wall > CHUNK_WALL_SECONDS:
            self.steps = max(1, int(self.steps * CHUNK_WALL_SECONDS / wall))
        elif wall < 0.5 * CHUNK_WALL_SECONDS:
            self.steps = min(self.cap, 2 * self.steps)
        return self.steps


#: ``progress(j, t)``: trial ``j`` has been simulated up to ``t`` seconds.
ProgressCallback = Callable[[int, float], None]


@dataclass
class IterationResult:
    """One finished (or diverged) trial.

    Attributes
    ----------
    j : int
        Iteration number, from 1.
    status : str
        ``"ok"`` or ``"diverged"``.
    signals : dict of ndarray, each (N, width)
        The engine's ``q, q_dot, e, u`` and the controller's own signals on
        the record grid (the paper's controller adds ``e_hat ... stab`` and
        ``m`` (N, n_m)). Which names exist depends on the controller kind.
    carry_T : dict of ndarray
        What the controller carries at ``T`` (the paper's: ``W`` (M, n),
        ``theta`` (2, n_theta)); empty for a controller that carries nothing.
    carry_profile : dict of ndarray
        The same on the profile grid, each (N_p, ...).
    metrics : dict of ndarray
        Common metrics and the kind's own (empty if diverged).
    wall_time : float
        Seconds spent in the compiled loop.
    diverged_at : float or None
        Time of the last healthy sample of a diverged trial, s.
    """

    j: int
    status: str
    signals: dict[str, np.ndarray]
    carry_T: dict[str, np.ndarray]
    carry_profile: dict[str, np.ndarray]
    metrics: dict[str, MetricValue] = field(default_factory=dict)
    wall_time: float = 0.0
    diverged_at: float | None = None

    # -- the paper controller's names, for code that predates controller kinds
    @property
    def m(self) -> np.ndarray:
        """The normalization signal (N, n_m) of the paper's controller."""
        return self.signals["m"]

    @property
    def W_T(self) -> np.ndarray:
        return self.carry_T["W"]

    @property
    def theta_T(self) -> np.ndarray:
        return self.carry_T["theta"]

    @property
    def W_profile(self) -> np.ndarray:
        return self.carry_profile["W"]

    @property
    def theta_profile(self) -> np.ndarray:
        return self.carry_profile["theta"]


@dataclass(frozen=True)
class Layout:
    """Sizes the results file states (rules, normalization and theta widths of the paper's controller)."""

    n: int
    M: int | None
    n_m: int | None
    n_theta: int | None


@dataclass(frozen=True)
class Setup:
    """Everything fixed before the first trial: engine, grid, reference, schedule, initial carry."""

    engine: Engine
    time: np.ndarray
    qd: np.ndarray
    qd_dot: np.ndarray
    qd_ddot: np.ndarray
    q0: np.ndarray
    qdot0: np.ndarray
    carry0: dict[str, np.ndarray]
    eps: np.ndarray | None = None

    @property
    def params(self):
        """The engine's parameters (``dt``, ``record_dt``, ``profile_dt``, ``n_samples``, ...)."""
        return self.engine.params

    @property
    def layout(self) -> Layout:
        P = self.engine.controller.params
        return Layout(self.engine.params.n, getattr(P, "M", None), getattr(P, "n_m", None), getattr(P, "n_theta", None))

    @property
    def W0(self) -> np.ndarray:
        return self.carry0["W"]

    @property
    def theta0(self) -> np.ndarray:
        return self.carry0["theta"]


def prepare(cfg: ExperimentConfig, dt: float | None = None, *, fuse: bool = True) -> Setup:
    """Check that the compiled loop can run ``cfg`` (at ``dt``), then build its plain data and schedule.

    Every entry point goes through here, so a config mutated in Python, one
    loaded with ``check=False`` or a step override is validated like a YAML
    file: a :class:`~ailc_cli.errors.ConfigError` names the field otherwise.
    """
    cfg = check_runnable(cfg, dt)
    engine = build_engine(cfg, dt, fuse=fuse)
    P = engine.params
    n, J = cfg.n_joints, cfg.simulation.iterations
    time = np.arange(P.n_samples) * cfg.simulation.record_dt
    qd, qd_dot, qd_ddot = reference_at(cfg.reference, time, n)
    ic = cfg.initial_conditions
    kind = controller_kind(cfg.controller.kind)
    ctl = engine.controller
    carry0 = kind.carry_arrays(ctl, kind.initial_carry(ctl, P.n_profile)[0]) if ctl.carry else {}
    return Setup(
        engine=engine,
        time=time,
        qd=qd,
        qd_dot=qd_dot,
        qd_ddot=qd_ddot,
        q0=initial_positions(ic, cfg.reference, n, J),
        qdot0=initial_velocities(ic, cfg.reference, n, J),
        carry0=carry0,
        eps=ctl.extra.get("eps"),
    )


@dataclass(frozen=True)
class Resume:
    """Where to pick up a run: the next iteration and the last finished one's carry profiles.

    ``carry_profile`` holds iteration ``next_iteration - 1``'s profiles on the
    profile grid, by name, exactly as the results file stores them; with
    them the continued run is bit-identical to one that was never stopped.
    """

    next_iteration: int
    carry_profile: dict[str, np.ndarray]

    @classmethod
    def from_profiles(cls, next_iteration: int, W_profile: np.ndarray, theta_profile: np.ndarray) -> Resume:
        """The paper controller's profiles by their former names."""
        return cls(next_iteration, {"W": W_profile, "theta": theta_profile})


def iterate(
    cfg: ExperimentConfig,
    *,
    dt: float | None = None,
    setup: Setup | None = None,
    resume: Resume | None = None,
    progress: ProgressCallback | None = None,
) -> Iterator[IterationResult]:
    """Run trials ``1..cfg.simulation.iterations``, yielding each when done.

    Stops after the first diverged trial (which is yielded with
    ``status="diverged"`` and no metrics).

    Parameters
    ----------
    cfg : ExperimentConfig
        Validated, resolved config.
    dt : float, optional
        Step override (used by ``--check-step``).
    setup : Setup, optional
        A :func:`prepare` result to reuse.
    resume : Resume, optional
        Start at ``resume.next_iteration`` from the stored carry profiles.
    progress : callable, optional
        ``progress(j, t)`` after every chunk of a trial.
    """
    s = setup or prepare(cfg, dt)
    eng = s.engine
    P, ctl = eng.params, eng.controller
    kind = controller_kind(cfg.controller.kind)
    N, Np = P.n_samples, P.n_profile
    sim = cfg.simulation
    step_module = stepper_for(cfg.plant.kind, cfg.controller.kind)
    cap_steps = max(1, int(round(CHUNK_SECONDS / P.dt)))
    cw = max(P.carry_width, 1)

    if resume is None:
        first = 1
        carry_prev = kind.initial_carry(ctl, Np) if ctl.carry else np.zeros((Np, cw))
    else:
        first = resume.next_iteration
        # the stored profiles are trial next_iteration - 1's own: hand them over as after that trial
        carry_prev = (
            kind.hand_over(ctl, kind.carry_from_arrays(ctl, resume.carry_profile)) if ctl.carry else np.zeros((Np, cw))
        )
    carry_prev = np.ascontiguousarray(carry_prev, dtype=float)
    B = make_scratch(eng)
    cols = _signal_columns(eng)
    chunks = ChunkSizer(cap_steps)  # one for the run: a trial starts from what the last one measured
    compiling = True
    for j in range(first, sim.iterations + 1):
        x0, plant_p = start_trial(cfg, s, j, carry_prev)
        B.x[:] = x0
        sig = np.full((N, P.rec_size), np.nan)
        carry_cur = np.full((Np, cw), np.nan)
        cursor = np.zeros(step_module.CURSOR_SIZE, dtype=np.int64)

        start = _time.perf_counter()
        while True:
            called = _time.perf_counter()
            # numba compiles (or loads) the loop at the run's first call, and a KeyboardInterrupt raised inside
            # its LLVM callbacks is dropped ("Exception ignored ..."): signals wait for that call to return
            with interrupts.deferred() if compiling else nullcontext():
                status = step_module.simulate_chunk(
                    P,
                    eng.arrays,
                    plant_p,
                    B,
                    ctl.params,
                    ctl.arrays,
                    ctl.work,
                    carry_prev,
                    cursor,
                    chunks.steps,
                    sig,
                    carry_cur,
                )
            compiling = False
            if status != step_module.STATUS_RUNNING:
                break
            chunks.update(_time.perf_counter() - called)
            if progress is not None:
                progress(j, float(cursor[0] * P.dt))
        wall = _time.perf_counter() - start

        signals = {name: np.ascontiguousarray(sig[:, c]) for name, c in cols.items()}
        profiles = kind.carry_arrays(ctl, carry_cur[:, : P.carry_width]) if ctl.carry else {}
        if status == step_module.STATUS_DIVERGED:
            k_last = max(int(cursor[1]) - 1, 0)
            kp = min(int(s.time[k_last] / P.profile_dt + 1e-9), Np - 1)
            carry_T = {k: v[kp].copy() for k, v in profiles.items()}
            yield IterationResult(
                j, "diverged", signals, carry_T, profiles, wall_time=wall, diverged_at=float(s.time[k_last])
            )
            return
        carry_T = {k: v[-1].copy() for k, v in profiles.items()}
        metrics: dict[str, MetricValue] = dict(
            common_metrics(s.time, signals, t_settle=sim.t_settle, record_dt=sim.record_dt)
        )
        metrics.update(kind.metrics(ctl, s.time, signals, carry_T, B.x, sim))
        yield IterationResult(j, "ok", signals, carry_T, profiles, metrics=order_metrics(metrics), wall_time=wall)
        carry_prev = np.ascontiguousarray(kind.hand_over(ctl, carry_cur), dtype=float)


def start_trial(cfg: ExperimentConfig, s: Setup, j: int, carry_prev: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Trial ``j``'s initial state and plant parameters; its scenario draws go into the engine's arrays.

    What the scenarios change per trial (B4, :mod:`ailc_cli.scenarios.trial`):
    the measurement noise (``EA.noise``), an iteration-varying disturbance's
    amplitude and phase (rows of ``EA.joint_p``) and the payload (the returned
    ``p``). The controller starts from the *measured* ``q_j(0)``.
    """
    eng = s.engine
    P, EA, ctl = eng.params, eng.arrays, eng.controller
    n = P.n
    if P.measured:
        EA.noise[:] = trial.noise_table(cfg, j)
    amp, phase = trial.disturbance(cfg, j)
    EA.joint_p[JP_DIST_A] = amp
    EA.joint_p[JP_DIST_PH] = phase
    plant_p = trial.plant_parameters(cfg, j)
    q0 = s.q0[j - 1]
    y0 = trial.measure(q0, EA.noise[0], P.quant_step) if P.measured else q0.copy()
    x0 = np.zeros(P.size)
    x0[P.iq : P.iq + n] = q0
    x0[P.iqd : P.iqd + n] = s.qdot0[j - 1]
    controller_kind(cfg.controller.kind).initial_state(ctl, j, x0, y0, s.qd[0] - y0, carry_prev)
    return x0, plant_p


def _signal_columns(eng: Engine) -> dict[str, slice]:
    """Column range of every recorded signal in the record row (engine's first, then the controller's)."""
    out, pos = {}, 0
    for sig in eng.signals:
        out[sig.name] = slice(pos, pos + sig.width)
        pos += sig.width
    return out


__all__ = [
    "CHUNK_SECONDS",
    "CHUNK_WALL_SECONDS",
    "ChunkSizer",
    "IterationResult",
    "Resume",
    "Setup",
    "carry_columns",
    "iterate",
    "prepare",
]
