"""Computed torque (B3) behind the controller contract: its config block, checks, model and registry entry.

The law and how the engine applies the model are in the package's
docstring (:mod:`ailc_cli.controllers.computed_torque`); the compiled
``rhs`` and ``record`` are :mod:`.kernel`'s, imported on first use. It has
no states, no time signals of its own and carries nothing: the contract's
defaults.
"""

from __future__ import annotations

from collections import namedtuple
from collections.abc import Callable
from typing import Any, Literal

import numpy as np
from pydantic import Field

from ...config.diagnostics import Diagnostics, max_stable_step, rk4_stable, round_down
from ...config.schema import ControllerConfig, ExperimentConfig, PerJoint
from ...errors import ConfigIssue
from ...numerics import per_joint
from ...plants import plant_kind
from ..base import ControllerKind, ControllerSetup, Offsets, SignalInfo
from ..baselines.config import describe_arm, is_paper_arm  # the paper's arm, as B1-B2's defaults define it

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


#: Offsets of the plant's true ``q``, ``q'`` (an oracle reads them), of the reference, and its record column.
Params = namedtuple("Params", ["n", "iq", "iqd", "ts_qd", "ts_qd_dot", "ts_qd_ddot", "rec"])
#: Per-joint gains.
Arrays = namedtuple("Arrays", ["Kp", "Kd"])
#: The commanded acceleration of the stage, for :func:`.kernel.record`.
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
    cfg: ExperimentConfig, base: Offsets, *, aligned: Callable[..., np.ndarray] = np.zeros, **_: Any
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
        signals=(SignalInfo("a_cmd", n, "commanded acceleration qd'' + Kd (qd' - q') + Kp e", "rad/s^2"),),
    )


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
    kind = plant_kind(cfg.plant.kind)
    e = block(cfg).model_error
    if e == 0.0:
        plant = cfg.plant
    elif kind.scale_inertia is None:  # check() refuses such a config
        raise ValueError(f"plant kind {cfg.plant.kind!r} cannot scale its masses and inertias (controller.model_error)")
    else:
        plant = kind.scale_inertia(cfg.plant, 1.0 + e)
    return np.ascontiguousarray(kind.parameters(plant), dtype=float)


#: The registry entry of computed torque (declared in :data:`ailc_cli.registry.CONTROLLERS`).
KIND = ControllerKind(
    name="computed_torque",
    config=ComputedTorque,
    build=build,
    kernels="ailc_cli.controllers.computed_torque.kernel",
    check=check,
    resolve=resolve,
    oracle=True,
    model_torque=True,
    model_parameters=model_parameters,
    description="computed torque with a model of the plant (B3): an oracle, the model-based upper bound",
)
