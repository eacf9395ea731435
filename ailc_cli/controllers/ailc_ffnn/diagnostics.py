"""Design checks of the paper's controller for ``ailc validate`` (spec 2-7, 9).

Run by :func:`ailc_cli.config.diagnostics.diagnose` through the kind's
``check`` hook, so only configs of this kind get them: the observer's
Hurwitz and matching conditions (spec 2, one gain pair for all joints or one
per joint), the boundary layer (spec 5), the FNN grid (spec 4), the
normalization signal (spec 5), RK4's bound against the averaging filter
(spec 9), and the memory of the weights' profiles.
"""

from __future__ import annotations

import os
from typing import Any

import numpy as np

from ...config.diagnostics import (
    RK4_ACCURACY_WARN,
    RK4_REAL_STABILITY,
    Diagnostics,
    _flatten,
    _fmt,
    _fmt_list,
    format_polynomial,
)
from ...config.schema import BoundaryLayer, ExperimentConfig
from ...errors import ConfigIssue
from ...schedule import boundary_widths, initial_positions, reference_at
from .config import AilcFfnn
from .design import build_layout, joint_matrices, matched_observer_gains, observer_gains

#: per-joint signals this controller records (for the memory estimate)
SIGNALS = ("e_hat", "e_tilde", "ea", "phi", "ephi", "v", "fnn", "robust", "stab")


def block(cfg: ExperimentConfig) -> AilcFfnn:
    """``cfg.controller`` as the paper controller's block (the registry picked this kind by its ``kind``)."""
    ctl = cfg.controller
    if not isinstance(ctl, AilcFfnn):
        raise TypeError(f"controller.kind {ctl.kind!r} is not ailc_ffnn")
    return ctl


def per_joint_pairs(value: Any, n: int) -> np.ndarray:
    """A gain pair given once, or one pair per joint, as an (n, 2) array."""
    a = np.asarray(value, dtype=float)
    return np.tile(a, (n, 1)) if a.ndim == 1 else a


def _physical_memory() -> int:
    try:
        return int(os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES"))
    except (ValueError, OSError, AttributeError):
        return 0


def resolve(cfg: ExperimentConfig) -> ExperimentConfig:
    """``cfg`` with ``observer.Ko: auto`` replaced by the matched gains (one pair, or one per joint)."""
    ctl = block(cfg)
    obs = ctl.observer
    if obs.Ko != "auto":
        return cfg
    rows = [list(matched_observer_gains(list(r), ctl.lam, ctl.l0)) for r in per_joint_pairs(obs.Kc, cfg.n_joints)]
    out = cfg.model_copy(deep=True)
    block(out).observer.Ko = rows[0] if np.asarray(obs.Kc).ndim == 1 else rows
    return out


def check(cfg: ExperimentConfig, d: Diagnostics) -> None:
    """Append the paper controller's design checks to ``d`` (see the module docstring)."""
    errors, warnings = d.errors, d.warnings
    n = cfg.n_joints
    ctl, sim = block(cfg), cfg.simulation
    for name in ("Kc", "Ko"):
        value = getattr(ctl.observer, name)
        if value != "auto" and isinstance(value[0], list) and len(value) != n:
            errors.append(
                ConfigIssue(
                    f"controller.observer.{name}",
                    f"has {len(value)} pairs; the arm has {n} joints.",
                    "give one pair for all joints, or one pair per joint.",
                )
            )
    if errors:
        return
    th = ctl.robust.theta0
    per_joint = ctl.robust.per_joint
    if isinstance(th, list):
        if th and isinstance(th[0], list):
            if not per_joint:
                errors.append(
                    ConfigIssue(
                        "controller.robust.theta0",
                        "is a 2 x n matrix but per_joint is false.",
                        "set controller.robust.per_joint: true, or give [theta_1, theta_m].",
                    )
                )
            elif len(th) != 2 or any(len(r) != n for r in th):
                errors.append(
                    ConfigIssue(
                        "controller.robust.theta0",
                        f"must be 2 x {n} (rows: constant term, m term).",
                        "give two rows of one value per joint.",
                    )
                )
        elif len(th) != 2:
            errors.append(
                ConfigIssue(
                    "controller.robust.theta0",
                    f"has {len(th)} entries; theta multiplies Y = [1, m].",
                    "give one value or [theta_1, theta_m].",
                )
            )

    # ---- spec 2: gains, one pair for all joints or one per joint
    obs = ctl.observer
    Kc_rows = per_joint_pairs(obs.Kc, n)
    matched = [matched_observer_gains(list(r), ctl.lam, ctl.l0) for r in Kc_rows]
    d.matched_Ko = matched[0]
    Ko_rows = np.array(matched) if obs.Ko == "auto" else per_joint_pairs(obs.Ko, n)
    d.target_polynomial = np.array([1.0, ctl.lam + ctl.l0, ctl.lam * ctl.l0])
    d.matching_holds = True
    for i in range(n):
        Kc, Ko = list(Kc_rows[i]), list(Ko_rows[i])
        if i > 0 and Kc == list(Kc_rows[0]) and Ko == list(Ko_rows[0]):
            continue
        joint = (
            f" (joint {i + 1})"
            if n > 1 and not (np.all(Kc_rows == Kc_rows[0]) and np.all(Ko_rows == Ko_rows[0]))
            else ""
        )
        k1c, k2c = observer_gains(Kc)
        Ac, Ao = joint_matrices(Kc, Ko)
        ac_poles = np.sort_complex(np.linalg.eigvals(Ac))
        ao_poles = np.sort_complex(np.linalg.eigvals(Ao))
        poly = np.array([1.0, Ko[0] + k1c, Ko[0] * k1c + k2c + Ko[1]])
        if i == 0:
            d.ac_poles, d.ao_poles, d.observer_polynomial = ac_poles, ao_poles, poly
        if not np.all(ac_poles.real < 0):
            errors.append(
                ConfigIssue(
                    "controller.observer.Kc",
                    f"Ac = A - B Kc^T is not Hurwitz{joint} (poles {_fmt(ac_poles)}).",
                    "both entries [k2c, k1c] must be positive, e.g. [4.0, 4.0].",
                )
            )
        if not np.all(ao_poles.real < 0):
            errors.append(
                ConfigIssue(
                    "controller.observer.Ko",
                    f"Ao = Ac - Ko C^T is not Hurwitz{joint} (poles {_fmt(ao_poles)}).",
                    f"use Ko: auto, or the matched gains {_fmt_list(matched[i])}.",
                )
            )
        if not np.allclose(poly, d.target_polynomial, rtol=1e-9, atol=1e-9):
            d.matching_holds = False
            issue = ConfigIssue(
                "controller.observer.Ko",
                f"violates the matching condition{joint}: C^T (sI - Ao)^-1 B has denominator "
                f"{format_polynomial(poly)}, "
                f"not l(s) L(s) = {format_polynomial(d.target_polynomial)}.",
                f"use Ko: auto or {_fmt_list(matched[i])}"
                + (
                    ", or matching: warn to run anyway."
                    if obs.matching == "strict"
                    else " (running anyway: matching is 'warn')."
                ),
            )
            (errors if obs.matching == "strict" else warnings).append(issue)

    # ---- spec 5: boundary layer
    layer = cfg.initial_conditions.boundary_layer
    if isinstance(layer, BoundaryLayer) and layer.rate is not None and not np.isclose(layer.rate, ctl.lam, rtol=1e-12):
        errors.append(
            ConfigIssue(
                "initial_conditions.boundary_layer.rate",
                f"is {layer.rate}, but the boundary layer must decay at lam = {ctl.lam} "
                "(the error model of spec 5 needs it).",
                "remove rate (it defaults to controller.lam) or set it equal to controller.lam.",
            )
        )
    if not errors:
        q0 = initial_positions(cfg.initial_conditions, cfg.reference, n, sim.iterations)
        e0 = np.abs(reference_at(cfg.reference, 0.0, n)[0] - q0)
        eps = boundary_widths(cfg.initial_conditions, cfg.reference, n, sim.iterations)

        if np.any(eps < 0):
            errors.append(
                ConfigIssue("initial_conditions.boundary_layer.width", "has a negative width.", "widths are >= 0.")
            )
        bad = np.argwhere(eps < e0 * (1 - 1e-12))
        if bad.size:
            j, i = bad[0]
            errors.append(
                ConfigIssue(
                    "initial_conditions.boundary_layer.width",
                    f"eps = {eps[j, i]:g} at iteration {j + 1}, joint {i + 1} is below |e(0)| = {e0[j, i]:g}; "
                    "ea(0) would start outside the layer.",
                    "use width: auto, or widths >= |qd(0) - q(0)|.",
                )
            )

    # ---- spec 4: FNN
    fnn = ctl.fnn
    for name in ("sigmas",):
        vals = np.asarray(_flatten(getattr(fnn, name)), dtype=float)
        if vals.size and np.any(vals <= 0):
            errors.append(
                ConfigIssue(
                    f"controller.fnn.{name}",
                    "every sigma must be > 0 (it divides x - m).",
                    "give positive widths, e.g. 0.25.",
                )
            )
    rows = fnn.centers if fnn.centers and isinstance(fnn.centers[0], list) else [fnn.centers] * (2 * n)
    if any(len(r) == 0 for r in rows):
        errors.append(
            ConfigIssue(
                "controller.fnn.centers",
                "has an input with no membership function (an empty list).",
                "give at least one centre per input, e.g. [-1, -0.5, 0, 0.5, 1].",
            )
        )
    elif fnn.rules == "grid" and len(rows) == 2 * n:
        M_grid = int(np.prod([float(len(r)) for r in rows]))
        n_prof = int(round(sim.T / (sim.profile_dt or sim.record_dt))) + 1
        need = 3 * n_prof * M_grid * n * 8
        available = _physical_memory()
        if available and need > 0.8 * available:
            errors.append(
                ConfigIssue(
                    "controller.fnn.rules",
                    f"grid rules give {M_grid:.3g} rules for {2 * n} inputs; their weight profiles need about "
                    f"{need / 2**30:.3g} GiB, more than this machine's {available / 2**30:.1f} GiB.",
                    "use rules: diagonal, or fewer memberships per input.",
                )
            )
    if not any(e.field.startswith("controller.fnn") for e in errors):
        try:
            layout = build_layout(fnn, n)
            d.n_rules = layout.n_rules
        except ValueError as exc:
            errors.append(
                ConfigIssue(
                    "controller.fnn",
                    f"{exc}.",
                    "give centers/sigmas once for all inputs or one row per input (2 per joint).",
                )
            )
    if d.n_rules is not None and d.n_rules > 5000:
        warnings.append(
            ConfigIssue(
                "controller.fnn.rules",
                f"the network has {d.n_rules} rules; each step costs O(M n).",
                "expect a slow run, or use rules: diagonal.",
            )
        )

    # ---- spec 5: normalization
    if ctl.normalization.signal == "u":
        warnings.append(
            ConfigIssue(
                "controller.normalization.signal",
                "driving m by |u| diverges in the first iteration on the paper case (spec 5): each switch of v "
                "is a torque pulse of about dv/tau.",
                "use signal: ubar (default) or v.",
            )
        )

    if sim.dt > RK4_REAL_STABILITY * ctl.tau:
        errors.append(
            ConfigIssue(
                "simulation.dt",
                f"{sim.dt:g} s is beyond RK4's stability bound for the averaging filter 1/F(tau s) "
                f"(about {RK4_REAL_STABILITY} tau = {RK4_REAL_STABILITY * ctl.tau:g} s).",
                f"use dt <= {RK4_ACCURACY_WARN * ctl.tau:g} s (tau/2; the default 2.5e-5 is tau/4).",
            )
        )
    elif sim.dt > RK4_ACCURACY_WARN * ctl.tau:
        warnings.append(
            ConfigIssue(
                "simulation.dt",
                f"{sim.dt:g} s is above tau/2 = {RK4_ACCURACY_WARN * ctl.tau:g} s: stable, but the filter is "
                "poorly resolved.",
                "use dt <= tau/2 and check with --check-step.",
            )
        )

    if not errors:
        n_samples = int(round(sim.T / sim.record_dt)) + 1
        M = d.n_rules or 0
        n_theta = 2 * (n if ctl.robust.per_joint else 1)
        per_iter_signals = (len(SIGNALS) * n + (n if ctl.normalization.per_joint else 1)) * n_samples * 8
        n_prof = int(round(sim.T / (sim.profile_dt or sim.record_dt))) + 1
        profile = n_prof * (M * n + n_theta) * 8
        # peak of a run: the iteration being computed and the one just handed
        # out (signals), the previous, current and next W/theta profiles
        d.kind_memory_bytes = 2 * per_iter_signals + 3 * profile
        d.kind_file_bytes = sim.iterations * per_iter_signals + profile
        available = _physical_memory()
        if available and d.kind_memory_bytes > 0.8 * available:
            errors.append(
                ConfigIssue(
                    "controller.fnn.rules",
                    f"the controller needs about {d.kind_memory_bytes / 2**30:.1f} GiB ({M} rules x {n} joints, "
                    f"profiles on {n_prof} samples), more than this machine's {available / 2**30:.1f} GiB.",
                    "use rules: diagonal, fewer memberships per input, or a coarser simulation.profile_dt.",
                )
            )
