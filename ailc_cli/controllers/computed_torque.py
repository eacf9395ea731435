"""Computed torque (spec B3): the model-based reference, an **oracle**.

::

    tau = M^(q) (qd'' + Kd (qd' - q') + Kp e) + C^(q, q') q' + G^(q)

It reads the true ``q`` and ``q'`` (also when a measurement scenario is on:
it is an oracle by definition, and ``ailc validate``, the results file and
the report say so) and a model of the plant: the plant's parameters with
every mass, inertia and motor inertia scaled by ``1 + model_error``
(``PlantKind.scale_inertia``). The model never sees a payload or the
friction and disturbance; with ``model_error = 0`` and none of those the
error obeys ``e'' + Kd e' + Kp e = 0`` exactly.

How it runs: :func:`rhs` writes the commanded acceleration
``a = qd'' + Kd (qd' - q') + Kp e`` into ``u`` and the kind declares
``model_torque``; the engine then turns it into a torque with the plant
kind's compiled ``inverse_dynamics`` at the model's parameters
(:mod:`ailc_cli.engine.stepper`). It has no states and carries nothing from
one trial to the next: computed torque does not learn.
"""

from __future__ import annotations

from collections import namedtuple
from collections.abc import Callable
from typing import Literal

import numpy as np
from pydantic import Field

from ..config.diagnostics import Diagnostics, max_stable_step, rk4_stable, round_down
from ..config.schema import ControllerConfig, ExperimentConfig, PerJoint
from ..errors import ConfigIssue
from ..jit import stage_block
from ..numerics import per_joint
from .base import ControllerKind, ControllerSetup, Offsets, SignalInfo
from .baselines.config import describe_arm, is_paper_arm  # the paper's arm, as B1-B2's defaults define it

#: B3's defaults: the error polynomial s^2 + 40 s + 400, critically damped at 20 rad/s (for the paper's arm).
DEFAULT_KP, DEFAULT_KD = 400.0, 40.0


class ComputedTorque(ControllerConfig):
    """Computed torque (B3), an oracle: ``controller.kind: computed_torque``.

    The gains default to B3's on the paper's arm (``two_link_planar`` with
    the paper's parameters, :func:`~ailc_cli.controllers.baselines.config.is_paper_arm`,
    as for B1-B2); on any other arm give them.
    """

    kind: Literal["computed_torque"] = "computed_torque"
    Kp: PerJoint | None = Field(None, description="1/s^2; default 400 on the paper's arm, else required")
    Kd: PerJoint | None = Field(None, description="1/s; default 40 on the paper's arm, else required")
    model_error: float = Field(
        0.0, gt=-1.0, description="the model's masses and inertias are the plant's times (1 + model_error) [choice: 0]"
    )


Params = namedtuple("Params", ["n", "iq", "iqd", "ts_qd", "ts_qd_dot", "ts_qd_ddot", "rec"])
Arrays = namedtuple("Arrays", ["Kp", "Kd"])
Work = namedtuple("Work", ["a_cmd"])


def block(cfg: ExperimentConfig) -> ComputedTorque:
    """``cfg.controller`` as this kind's block (the registry picked this kind by its ``kind``)."""
    ctl = cfg.controller
    if not isinstance(ctl, ComputedTorque):
        raise TypeError(f"controller.kind {ctl.kind!r} is not computed_torque")
    return ctl


def gains(cfg: ExperimentConfig) -> tuple[np.ndarray, np.ndarray]:
    """``Kp, Kd`` per joint: the given ones, or B3's defaults on the paper's arm."""
    c, n = block(cfg), cfg.n_joints
    kp = c.Kp if c.Kp is not None else DEFAULT_KP
    kd = c.Kd if c.Kd is not None else DEFAULT_KD
    return per_joint(kp, n), per_joint(kd, n)


def build(
    cfg: ExperimentConfig,
    base: Offsets,
    *,
    dt: float,
    profile_dt: float,
    aligned: Callable[..., np.ndarray] = np.zeros,
    fuse: bool = True,
) -> ControllerSetup:
    """No states, no time signals; records the commanded acceleration."""
    n = cfg.n_joints
    kp, kd = gains(cfg)
    P = Params(
        n=n,
        iq=base.q,
        iqd=base.q_dot,
        ts_qd=base.reference,
        ts_qd_dot=base.reference + n,
        ts_qd_ddot=base.reference + 2 * n,
        rec=base.record,
    )
    return ControllerSetup(
        params=P,
        arrays=Arrays(np.ascontiguousarray(kp), np.ascontiguousarray(kd)),
        work=Work(aligned(n)),
        n_states=0,
        n_time_signals=0,
        signals=(SignalInfo("a_cmd", n, "commanded acceleration qd'' + Kd (qd' - q') + Kp e", "rad/s^2"),),
    )


@stage_block
def time_signals(t: float, CP: Params, CA: Arrays, CW: Work, carry_prev: np.ndarray, ts: np.ndarray) -> None:
    """Nothing of its own depends on time only (the engine provides qd, qd', qd'')."""
    return


@stage_block
def rhs(
    ts: np.ndarray,
    y: np.ndarray,
    x: np.ndarray,
    CP: Params,
    CA: Arrays,
    CW: Work,
    dx: np.ndarray,
    u: np.ndarray,
    rk_stage: int,
    rk_coef: float,
    x_base: np.ndarray,
    ksum: np.ndarray,
    xs_next: np.ndarray,
) -> None:
    """The commanded acceleration from the **true** state (an oracle), into ``u``; the engine applies the model."""
    for i in range(CP.n):
        e = ts[CP.ts_qd + i] - x[CP.iq + i]
        ed = ts[CP.ts_qd_dot + i] - x[CP.iqd + i]
        a = ts[CP.ts_qd_ddot + i] + CA.Kd[i] * ed + CA.Kp[i] * e
        CW.a_cmd[i] = a
        u[i] = a


@stage_block
def record(k: int, x: np.ndarray, CP: Params, CA: Arrays, CW: Work, row: np.ndarray) -> None:
    """``a_cmd`` into its columns."""
    for i in range(CP.n):
        row[CP.rec + i] = CW.a_cmd[i]


@stage_block
def record_carry(x: np.ndarray, CP: Params, CA: Arrays, CW: Work, row: np.ndarray) -> None:
    """Computed torque carries nothing."""
    return


@stage_block
def fused_start(CP: Params) -> int:
    """No fused states."""
    return -1


def initial_state(
    setup: ControllerSetup, j: int, x0: np.ndarray, y0: np.ndarray, e0: np.ndarray, carry_prev: np.ndarray
) -> None:
    """No states of its own."""
    return None


def check(cfg: ExperimentConfig, d: Diagnostics) -> None:
    """Gains on another arm than the paper's must be given; they must make ``s^2 + Kd s + Kp`` Hurwitz."""
    c = block(cfg)
    paper_arm = is_paper_arm(cfg.plant)
    for name in ("Kp", "Kd"):
        value = getattr(c, name)
        if value is None and not paper_arm:
            d.errors.append(
                ConfigIssue(
                    f"controller.{name}",
                    f"is not given; B3's default ({DEFAULT_KP if name == 'Kp' else DEFAULT_KD:g}) "
                    "is for the paper's arm (two_link_planar with the paper's parameters), and "
                    f"{describe_arm(cfg.plant)}.",
                    f"give controller.{name}, one value or one per joint (e.g. Kp: 400, Kd: 40 for an error "
                    "polynomial s^2 + 40 s + 400).",
                )
            )
        elif isinstance(value, list) and len(value) != cfg.n_joints:
            d.errors.append(
                ConfigIssue(
                    f"controller.{name}",
                    f"has {len(value)} entries; the arm has {cfg.n_joints} joints.",
                    "give one value or one per joint.",
                )
            )
    if d.errors:
        return
    kp, kd = gains(cfg)
    for i in range(cfg.n_joints):
        if not (kp[i] > 0.0 and kd[i] > 0.0):
            d.errors.append(
                ConfigIssue(
                    f"controller.{'Kp' if kp[i] <= 0 else 'Kd'}",
                    f"joint {i + 1}: s^2 + {kd[i]:g} s + {kp[i]:g} is not Hurwitz.",
                    "give Kp > 0 and Kd > 0.",
                )
            )
    if not d.errors:
        _check_step(cfg, kp, kd, d)
    from ..plants import plant_kind

    if plant_kind(cfg.plant.kind).scale_inertia is None and c.model_error != 0.0:
        d.errors.append(
            ConfigIssue(
                "controller.model_error",
                f"plant kind {cfg.plant.kind!r} cannot scale its masses and inertias.",
                "use model_error: 0 with this plant.",
            )
        )


def _check_step(cfg: ExperimentConfig, kp: np.ndarray, kd: np.ndarray, d: Diagnostics) -> None:
    """With the exact model the error obeys ``e'' + Kd e' + Kp e = 0`` (B3): its poles times ``dt`` must lie
    in RK4's stability region, or the run diverges by the step alone. An error with the exact model, a
    warning with ``model_error`` (the loop is then only close to that polynomial)."""
    dt = cfg.simulation.dt
    for i in range(cfg.n_joints):
        poles = np.roots([1.0, kd[i], kp[i]])
        if rk4_stable(poles * dt):
            continue
        issue = ConfigIssue(
            "controller.Kd" if kd[i] ** 2 >= 4 * kp[i] else "controller.Kp",
            f"joint {i + 1}: the error poles of s^2 + {kd[i]:g} s + {kp[i]:g} ({', '.join(f'{p:.4g}' for p in poles)})"
            f" times dt = {dt:g} s are outside RK4's stability region, so the run would diverge by the step alone.",
            f"lower Kp and Kd, or use simulation.dt <= {round_down(max_stable_step(poles))} s.",
        )
        (d.errors if block(cfg).model_error == 0.0 else d.warnings).append(issue)


def resolve(cfg: ExperimentConfig) -> ExperimentConfig:
    """B3's default gains written into the config on the paper's arm, so that files and reports show them."""
    c = block(cfg)
    if is_paper_arm(cfg.plant) and (c.Kp is None or c.Kd is None):
        cfg = cfg.model_copy(deep=True)
        c = block(cfg)
        if c.Kp is None:
            c.Kp = DEFAULT_KP
        if c.Kd is None:
            c.Kd = DEFAULT_KD
    return cfg


def model_parameters(cfg: ExperimentConfig) -> np.ndarray:
    """The controller's model ``p``: the plant's (without payload), masses and inertias times ``1 + model_error``."""
    from ..plants import plant_kind

    kind = plant_kind(cfg.plant.kind)
    e = block(cfg).model_error
    if e == 0.0:
        plant = cfg.plant
    elif kind.scale_inertia is None:  # check() refuses such a config
        raise ValueError(f"plant kind {cfg.plant.kind!r} cannot scale its masses and inertias (controller.model_error)")
    else:
        plant = kind.scale_inertia(cfg.plant, 1.0 + e)
    return np.ascontiguousarray(kind.parameters(plant), dtype=float)


KIND = ControllerKind(
    name="computed_torque",
    config=ComputedTorque,
    build=build,
    time_signals=time_signals,
    rhs=rhs,
    record=record,
    record_carry=record_carry,
    fused_start=fused_start,
    initial_state=initial_state,
    initial_carry=lambda setup, n_profile: np.zeros((n_profile, 0)),
    hand_over=lambda setup, c: c,
    carry_arrays=lambda setup, rows: {},
    carry_from_arrays=lambda setup, arrays: np.zeros((0, 0)),
    metrics=lambda setup, time, signals, carry_T, x_final, sim: {},
    check=check,
    resolve=resolve,
    oracle=True,
    model_torque=True,
    model_parameters=model_parameters,
    description="computed torque with a model of the plant (B3): an oracle, the model-based upper bound",
)
