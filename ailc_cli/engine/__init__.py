"""The compiled closed loop: layout (state, time signals, records), stepper (f(t, x) and RK4, a template),
compose (one cached stepper per plant x controller), defaults (what a controller kind leaves out).

The loop from Python, one call at a time, is :mod:`ailc_cli.closed_loop` (it stands on the iteration
loop's layer, which starts each trial).
"""
