"""State tracking error observer, spec section 3.

Per joint, with ``Eh = [eh; eh']``::

    Eh' = Ac Eh + Ko (e - eh),   Ac = [[0, 1], [-k2c, -k1c]],   Ko = [k1o; k2o]

so ``eh' = eh_dot + k1o et`` and ``eh_dot' = -k2c eh - k1c eh_dot + k2o et``
with ``et = e - eh``; ``Eh_j(0) = 0`` [choice]. Gains as the paper prints
them (spec 2): ``Kc = [k2c, k1c]``, ``Ko = [k1o, k2o]``; the matching
condition ``C^T (sI - Ao)^-1 B = 1 / (l(s) L(s))`` is checked in
:mod:`ailc_cli.config.diagnostics`.
"""

from __future__ import annotations

import numpy as np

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


def observer_gains(Kc: list[float]) -> tuple[float, float]:
    """``(k1c, k2c)`` from ``Kc = [k2c, k1c]`` as the paper prints it (spec 2)."""
    return float(Kc[1]), float(Kc[0])


def matched_observer_gains(Kc: list[float], lam: float, l0: float) -> tuple[float, float]:
    """``Ko = [k1o, k2o]`` solving the matching condition of spec 2.

    ``k1o = lam + l0 - k1c`` and ``k2o = lam l0 - k1o k1c - k2c``, so that
    ``C^T (sI - Ao)^-1 B = 1 / ((s + lam)(s + l0))``.
    """
    k1c, k2c = observer_gains(Kc)
    k1o = lam + l0 - k1c
    return k1o, lam * l0 - k1o * k1c - k2c


def joint_matrices(Kc: list[float], Ko: list[float]) -> tuple[np.ndarray, np.ndarray]:
    """Per-joint ``Ac = [[0, 1], [-k2c, -k1c]]`` and ``Ao = Ac - Ko C^T`` (spec 2).

    The full ``2n x 2n`` matrices are these blocks on every joint.
    """
    k1c, k2c = observer_gains(Kc)
    k1o, k2o = float(Ko[0]), float(Ko[1])
    Ac = np.array([[0.0, 1.0], [-k2c, -k1c]])
    Ao = Ac - np.array([[k1o], [k2o]]) @ np.array([[1.0, 0.0]])
    return Ac, Ao
