"""Baseline controller kinds of the baselines spec: ``pd`` (B1), ``pd_ilc`` and ``p_ilc`` (B2).

:mod:`.config` holds their config blocks and the paper-arm defaults,
:mod:`.kernel` the compiled law (one set of functions for the three kinds),
:mod:`.learning` the between-trial update ``uff_(j+1) = Q[...]``,
:mod:`.criterion` the convergence criterion ``rho`` reported by ``ailc
validate``, :mod:`.kind` the registry entries.
"""
