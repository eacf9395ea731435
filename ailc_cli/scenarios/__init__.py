"""Scenarios of spec B4: references, measurement, disturbances and payloads.

Every scenario is off by default and then leaves a run bit-identical to one
without it. Each module turns its config block into plain arrays, once per
run or once per trial, that the compiled engine reads
(:mod:`ailc_cli.engine.stepper`); nothing here runs per step.

- :mod:`.references`: every reference kind as one generic form, a sum of
  sinusoids plus a piecewise polynomial, evaluated by one compiled function;
- :mod:`.trial`: what changes from one trial to the next (measurement noise,
  an iteration-varying disturbance, a payload), drawn from
  ``numpy.random.default_rng([seed, j, stream])``.
"""

from __future__ import annotations


def scenario_summary(cfg) -> str:
    """One line naming the scenarios that are on (empty when none is): for ``ailc validate`` and reports."""
    parts = []
    if cfg.reference.kind != "sinusoid":
        parts.append(f"reference {cfg.reference.kind}")
    noise, quant = cfg.measurement.noise, cfg.measurement.quantization
    sigma = noise.sigma if isinstance(noise.sigma, list) else [noise.sigma]
    if any(s != 0.0 for s in sigma):
        held = noise.dt or cfg.simulation.record_dt
        parts.append(f"measurement noise sigma {', '.join(f'{s:g}' for s in sigma)} rad held {held:g} s")
    if quant.counts_per_rev is not None:
        parts.append(f"quantization {quant.counts_per_rev} counts/rev")
    dist = cfg.plant.disturbance
    if dist.kind != "none":
        parts.append(f"disturbance {dist.kind}")
    pl = cfg.plant.payload
    if pl.mass > 0.0:
        parts.append(
            f"payload {pl.mass:g} kg " + (f"from iteration {pl.from_iteration}" if pl.mode == "step" else "drifting in")
        )
    if parts:
        parts.append(f"seed {cfg.seed}")
    limit = getattr(cfg.plant, "torque_limit", None)
    if isinstance(limit, (int, float, list)):  # not drawn, so after the seed (issue 19)
        values = limit if isinstance(limit, list) else [limit]
        parts.append(f"torque limit {', '.join(f'{v:g}' for v in values)} N m")
    return "; ".join(parts)
