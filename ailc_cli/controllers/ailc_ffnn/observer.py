"""State tracking error observer, spec section 3.

Per joint, with ``Eh = [eh; eh']``::

    Eh' = Ac Eh + Ko (e - eh),   Ac = [[0, 1], [-k2c, -k1c]],   Ko = [k1o; k2o]

so ``eh' = eh_dot + k1o et`` and ``eh_dot' = -k2c eh - k1c eh_dot + k2o et``
with ``et = e - eh``; ``Eh_j(0) = 0`` [choice]. Gains as the paper prints
them (spec 2): ``Kc = [k2c, k1c]``, ``Ko = [k1o, k2o]``; the matching
condition ``C^T (sI - Ao)^-1 B = 1 / (l(s) L(s))`` is checked in
:mod:`.diagnostics`; the gains and matrices in Python are :mod:`.design`'s.
"""

from __future__ import annotations

from ...jit import scalar_block


@scalar_block
def observer_derivative(
    eh: float, eh_dot: float, et: float, k1c: float, k2c: float, k1o: float, k2o: float
) -> tuple[float, float]:
    """``(eh', eh_dot')`` of one joint's observer (spec 3).

    Parameters
    ----------
    eh, eh_dot : float
        Observer state: estimated position error (rad) and its rate (rad/s).
    et : float
        Output observation error ``e - eh`` (rad).
    k1c, k2c, k1o, k2o : float
        ``Kc = [k2c, k1c]``, ``Ko = [k1o, k2o]`` as configured.
    """
    return eh_dot + k1o * et, -k2c * eh - k1c * eh_dot + k2o * et
