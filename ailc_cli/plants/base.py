"""The contract of a plant kind (spec section 1).

A plant kind is one module in this package that provides, for an arm of
``n`` joints:

1. ``N_JOINTS`` (int) and ``PARAM_NAMES`` (tuple of str), SI units;
2. ``parameters(cfg) -> ndarray``: the config block as the flat array ``p``;
3. ``acceleration(x, iq, iqd, torque, p, out, iout)``: a ``numba.njit``
   function that reads ``q = x[iq:iq+n]``, ``q' = x[iqd:iqd+n]`` and writes
   ``q'' = D(q)^-1 (torque - C(q, q') q' - G(q))`` into ``out[iout:iout+n]``
   without allocating or slicing (``torque`` already holds ``u + d - F(q')``);
4. ``inertia(q, p)``, ``coriolis(q, qd, p)``, ``gravity(q, p)``: numpy
   versions of ``D``, ``C``, ``G`` so that tests can check ``D`` symmetric
   positive definite, ``D' - 2C`` skew-symmetric and energy conservation.

The controller never reads these: the plant is unknown to it. A new kind
also needs a ``kind:`` literal in :mod:`ailc_cli.config.schema` and an entry
in :data:`ailc_cli.plants.PLANTS`.

"""
