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
