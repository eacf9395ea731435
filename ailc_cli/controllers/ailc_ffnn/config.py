"""The config block of the paper's controller (spec 2-7): ``controller.kind: ailc_ffnn``, the default kind.

:class:`AilcFfnn` and its sub-blocks, used by this kind alone; the generic
blocks (the boundary layer of ``initial_conditions``, the simulation, ...)
are :mod:`ailc_cli.config.schema`'s. Every **[choice]** of the spec is a field
here with the spec's default (the description of each field says which).
"""

from __future__ import annotations

from typing import Annotated, Literal

from pydantic import Field, NonNegativeFloat, PositiveFloat

from ...config.schema import ControllerConfig, FloatList, Strict

GainPair = Annotated[FloatList, Field(min_length=2, max_length=2)]


class Observer(Strict):
    """Gains of spec 2-3: ``Kc = [k2c, k1c]``, ``Ko = [k1o, k2o]`` as printed.

    Each is one pair for all joints or one pair per joint (a list of n pairs).
    """

    Kc: GainPair | list[GainPair] = Field(
        default_factory=lambda: [4.0, 4.0], description="[k2c, k1c], or one pair per joint"
    )
    Ko: GainPair | list[GainPair] | Literal["auto"] = Field(
        default_factory=lambda: [16.0, 9.0],
        description="[k1o, k2o] (or one pair per joint), or auto to solve the matching condition",
    )
    matching: Literal["strict", "warn"] = Field("warn", description="what to do when Ko violates matching")
    initial_state: Literal["zero", "output"] = Field(
        "zero", description="Eh_j(0): zero [choice] (so et_j(0) = e_j(0)), or output: eh_j(0) = e_j(0), eh_j'(0) = 0"
    )


class Normalization(Strict):
    """``m' = -delta1 (m - 1) + delta2 ||s||``, ``m(0) = 1`` (spec 5 [choice])."""

    delta1: NonNegativeFloat = Field(0.01, description="decay of m towards 1, 1/s")
    delta2: NonNegativeFloat = Field(0.01, description="gain of ||s|| in m'")
    signal: Literal["ubar", "v", "u"] = Field("ubar", description="s: ubar [choice], v, or u (diverges)")
    per_joint: bool = Field(False, description="one m_i per joint driven by |s_i|")


class FNN(Strict):
    """Filtered-FNN of spec 4.

    ``centers`` and ``sigmas`` are given once for all 2n inputs or per input
    (a list of lists). Inputs are ordered ``[qh_1..qh_n, qh'_1..qh'_n]``.
    """

    centers: FloatList | list[FloatList] = Field(
        default_factory=lambda: [-1.0, -0.5, 0.0, 0.5, 1.0],
        description="membership centers m_ik: one list for all 2n inputs, or one list per input",
    )
    sigmas: float | FloatList | list[FloatList] = Field(
        0.25, description="membership widths sigma_ik: one for all, one per membership, or one list per input"
    )
    rules: Literal["diagonal", "grid"] = Field("diagonal", description="rule structure [choice]")
    W0: float = Field(0.0, description="initial weights W_0 (all entries) [choice]")


class Robust(Strict):
    """Robust learning term ``sgn(ephi) theta^T Y`` of spec 6."""

    theta0: float | FloatList | list[FloatList] = Field(
        0.1, description="theta_0: one value for all entries, [theta_1, theta_m], or 2 x n"
    )
    per_joint: bool = Field(False, description="theta in R^(2 x n) instead of R^2 [choice]")
    switching: Literal["sign", "sat", "tanh"] = Field("sign", description="sgn(x) [choice] or a smooth variant")
    width: PositiveFloat = Field(1.0e-3, description="width of sat(x/width) and tanh(x/width)")


class Adaptation(Strict):
    """Combined time/iteration-domain adaptive laws of spec 7."""

    gamma1: Annotated[float, Field(ge=0.0, le=1.0)] = Field(
        0.5, description="g1 of W's law: 0 time domain, 1 iteration domain (algebraic), between them both"
    )
    gamma2: Annotated[float, Field(ge=0.0, le=1.0)] = Field(0.5, description="g2 of theta's law, as gamma1")
    beta1: NonNegativeFloat = Field(500.0, description="b1: learning gain of the FNN weights W")
    beta2: NonNegativeFloat = Field(500.0, description="b2: learning gain of the robust term's theta")
    leakage: NonNegativeFloat = Field(0.0, description="sigma-modification; 0 is the paper's law")


class AilcFfnn(ControllerConfig):
    """Observer-based AILC with filtered-FNN (spec 2-7): ``controller.kind: ailc_ffnn``, the default."""

    kind: Literal["ailc_ffnn"] = "ailc_ffnn"
    observer: Observer = Field(default_factory=Observer, description="state tracking error observer (spec 2-3)")
    lam: PositiveFloat = Field(10.0, description="l(s) = s + lam, and the boundary layer's decay rate")
    l0: PositiveFloat = Field(10.0, description="L(s) = s + l0")
    tau: PositiveFloat = Field(1.0e-4, description="F(tau s) = (tau s + 1)^2")
    normalization: Normalization = Field(default_factory=Normalization, description="normalization signal m (spec 5)")
    fnn: FNN = Field(default_factory=FNN, description="filtered fuzzy neural network (spec 4)")
    robust: Robust = Field(default_factory=Robust, description="robust learning term (spec 6)")
    adaptation: Adaptation = Field(default_factory=Adaptation, description="adaptive laws of W and theta (spec 7)")
