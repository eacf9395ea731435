"""Config blocks of the baseline kinds (baselines spec B1, B2) and their paper-arm defaults.

Every gain is one number for all joints or one per joint. The defaults of
B1 and B2 were chosen for the paper's arm only, so a gain left out
(``None``) is filled in by :func:`resolve` on that arm and is an error on
any other (:func:`missing_gains`, reported through the kind's ``check``).

**The paper's arm** is ``plant.kind: two_link_planar`` with every
parameter of the arm itself (``m1, m2, l1, l2, lc1, lc2, I1, I2,
gravity``) at its default, which are the paper's (spec 8). Friction and
the disturbance are conditions of an experiment, not of the arm, and do
not matter.
"""

from __future__ import annotations

from typing import Literal

import numpy as np
from pydantic import Field, PositiveFloat, PositiveInt, field_validator

from ...config.schema import ControllerConfig, ExperimentConfig, PlantConfig, holds_bool
from ...plants.two_link import TwoLinkPlanar

Gain = float | list[float] | None

#: B1 feedback defaults and B2 learning defaults, valid on the paper's arm only.
PAPER_DEFAULTS: dict[str, float | list[float]] = {
    "Kp": 100.0,
    "Kd": [60.0, 20.0],
    "tau_d": 0.005,
    "Lp": [60.0, 30.0],
    "Ld": [3.0, 0.15],
}
#: Parameters that make the two-link arm the paper's (spec 8), i.e. the schema's defaults.
PAPER_ARM_FIELDS = ("m1", "m2", "l1", "l2", "lc1", "lc2", "I1", "I2", "gravity")


def is_paper_arm(plant: PlantConfig) -> bool:
    """Whether ``plant`` is the paper's arm (module docstring): two-link planar with the paper's parameters."""
    if plant.kind != "two_link_planar" or not isinstance(plant, TwoLinkPlanar):
        return False
    defaults = TwoLinkPlanar()
    return all(float(getattr(plant, k)) == float(getattr(defaults, k)) for k in PAPER_ARM_FIELDS)


def describe_arm(plant: PlantConfig) -> str:
    """How ``plant`` differs from the paper's arm, for an error message."""
    if plant.kind != "two_link_planar" or not isinstance(plant, TwoLinkPlanar):
        return f"this arm is {plant.kind} with {plant.n_joints} joints"
    defaults = TwoLinkPlanar()
    diff = [
        f"{k} = {getattr(plant, k):g}, not {getattr(defaults, k):g}"
        for k in PAPER_ARM_FIELDS
        if float(getattr(plant, k)) != float(getattr(defaults, k))
    ]
    return "this two_link_planar arm has " + ", ".join(diff)


def _check_gain(value: Gain, *, positive: bool) -> Gain:
    if value is None:
        return value
    values = value if isinstance(value, list) else [value]
    if isinstance(value, list) and not value:
        raise ValueError("must be one number or a list of one number per joint, not an empty list")
    for v in values:
        if positive and not v > 0:
            raise ValueError(f"must be > 0 (got {v})")
        if not positive and v < 0:
            raise ValueError(f"must be >= 0 (got {v})")
    return value


class PdConfig(ControllerConfig):
    """``controller.kind: pd``: ``tau = Kp e_m + Kd ed`` (B1)."""

    kind: Literal["pd"] = "pd"
    Kp: Gain = Field(None, description="N m/rad, one value or one per joint; default 100 on the paper's arm only")
    Kd: Gain = Field(
        None, description="N m s/rad, one value or one per joint; default [60, 20] on the paper's arm only"
    )
    velocity: Literal["dirty_derivative", "measured"] = Field(
        "dirty_derivative", description="ed from a dirty derivative of e_m [choice], or measured: qd' - q' (an oracle)"
    )
    tau_d: PositiveFloat | None = Field(
        None, description="dirty-derivative time constant, s; default 0.005 on the paper's arm only"
    )

    @field_validator("Kp")
    @classmethod
    def _kp(cls, v: Gain) -> Gain:
        return _check_gain(v, positive=True)

    @field_validator("Kd")
    @classmethod
    def _kd(cls, v: Gain) -> Gain:
        return _check_gain(v, positive=False)


class PdIlcConfig(PdConfig):
    """``controller.kind: pd_ilc``: B1 feedback plus ``uff_(j+1) = Q[uff_j + Lp e_m + Ld ed]`` (B2)."""

    kind: Literal["pd_ilc"] = "pd_ilc"  # type: ignore[assignment]
    Lp: Gain = Field(None, description="N m/rad, one value or one per joint; default [60, 30] on the paper's arm only")
    Ld: Gain = Field(
        None, description="N m s/rad, one value or one per joint; default [3, 0.15] on the paper's arm only"
    )
    lead: int = Field(0, ge=0, description="samples of the profile grid by which e_m and ed are advanced [choice: 0]")
    q_order: PositiveInt = Field(2, description="order of the Butterworth Q filter [choice: 2]")
    q_cutoff: PositiveFloat | Literal["none"] = Field(
        20.0, description="cutoff of Q, Hz, or none (Q = identity) [choice: 20]"
    )

    @field_validator("Lp", "Ld")
    @classmethod
    def _learning(cls, v: Gain) -> Gain:
        return _check_gain(v, positive=False)


class PIlcConfig(PdIlcConfig):
    """``controller.kind: p_ilc``: ``pd_ilc`` with ``Ld = 0`` fixed (B2)."""

    kind: Literal["p_ilc"] = "p_ilc"  # type: ignore[assignment]
    Ld: Literal[0] = Field(0, description="fixed at 0 for p_ilc (a P-type law); use pd_ilc for a D term")

    @field_validator("Ld", mode="before")
    @classmethod
    def _zero(cls, v: object) -> Literal[0]:
        if holds_bool(v) or not _is_zero(v):  # false == 0 in Python (NumPy's too), but it is not a gain
            raise ValueError("is fixed at 0 for p_ilc; use controller.kind: pd_ilc for a D-type term")
        return 0


def _is_zero(v: object) -> bool:
    """0, 0.0 or a NumPy zero scalar (0-d arrays too); a list or a 1-d array is not the scalar 0.

    ``v in (0, 0.0)`` took ``np.array([0.0])`` for 0, since its ``== 0`` is truthy.
    """
    if isinstance(v, np.ndarray) and v.ndim == 0:
        v = v.item()
    return isinstance(v, (int, float, np.integer, np.floating)) and v == 0


def block(cfg: ExperimentConfig) -> PdConfig:
    """``cfg.controller`` as the baseline block it is (the registry picked this kind by its ``kind``)."""
    ctl = cfg.controller
    if not isinstance(ctl, PdConfig):
        raise TypeError(f"controller.kind {ctl.kind!r} is not a baseline kind (pd, pd_ilc, p_ilc)")
    return ctl


def learning_block(cfg: ExperimentConfig) -> PdIlcConfig:
    """``cfg.controller`` as the block of a learning kind (``pd_ilc``, ``p_ilc``)."""
    ctl = cfg.controller
    if not isinstance(ctl, PdIlcConfig):
        raise TypeError(f"controller.kind {ctl.kind!r} is not a learning kind (pd_ilc, p_ilc)")
    return ctl


def tau_d(ctl: PdConfig) -> float:
    """``tau_d`` of a resolved block (:func:`resolve` fills it in on the paper's arm; ``check`` asks for it)."""
    if ctl.tau_d is None:
        raise ValueError("controller.tau_d is not set: resolve and check the config first (ailc_cli.config.diagnose)")
    return float(ctl.tau_d)


def gain_fields(ctl: PdConfig) -> tuple[str, ...]:
    """The fields of ``ctl`` that have a paper-arm default."""
    names = ["Kp", "Kd", "tau_d"]
    if isinstance(ctl, PdIlcConfig):
        names += ["Lp"] if isinstance(ctl, PIlcConfig) else ["Lp", "Ld"]
    return tuple(names)


def missing_gains(cfg: ExperimentConfig) -> list[str]:
    """The defaulted gains (``None``) of ``cfg.controller`` that only the paper's arm may leave out."""
    if is_paper_arm(cfg.plant):
        return []
    ctl = block(cfg)
    return [
        name
        for name in gain_fields(ctl)
        if getattr(ctl, name) is None and not (name == "tau_d" and ctl.velocity == "measured")
    ]


def resolve(cfg: ExperimentConfig) -> ExperimentConfig:
    """``cfg`` with the paper-arm defaults filled in where a gain is left out (only on the paper's arm)."""
    ctl = block(cfg)
    fill = {name: PAPER_DEFAULTS[name] for name in gain_fields(ctl) if getattr(ctl, name) is None}
    if not fill or not is_paper_arm(cfg.plant):
        return cfg
    out = cfg.model_copy(deep=True)
    for name, value in fill.items():
        setattr(out.controller, name, value)
    return out
