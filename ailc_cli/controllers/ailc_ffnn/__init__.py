"""The paper's controller (spec 2-7), ``controller.kind: ailc_ffnn``: its registry entry and its blocks.

:mod:`.kind` is the registry entry (layout, carry, metrics), with
:mod:`.config` (the config block), :mod:`.params` (the plain data of the
kernel), :mod:`.design` (the FNN's rule table and the observer's gains in
numpy) and :mod:`.diagnostics` (the design checks): none imports numba.
:mod:`.kernel` is the compiled controller, loaded on first use, built from
one small compiled module per block of the spec: observer (3), fnn (4),
filters and boundary_layer and normalization (5), control_law (6),
adaptive_law (7).
"""
