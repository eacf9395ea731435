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

How it runs: :func:`.kernel.rhs` writes the commanded acceleration
``a = qd'' + Kd (qd' - q') + Kp e`` into ``u`` and the kind declares
``model_torque``; the engine then turns it into a torque with the plant
kind's compiled ``inverse_dynamics`` at the model's parameters
(:mod:`ailc_cli.engine.stepper`). It has no states and carries nothing from
one trial to the next: computed torque does not learn.

:mod:`.kind` holds the config block, the checks and the registry entry
(no numba); :mod:`.kernel` the compiled law, imported on first use.
"""
