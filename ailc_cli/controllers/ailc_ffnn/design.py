"""The Python side of the paper's blocks: the FNN's rule table (spec 4), the observer's gains (spec 2).

Plain numpy, no numba: :mod:`.kind` builds the loop's data from these and
:mod:`.diagnostics` checks the design with them, so that ``ailc validate``
runs without the compiler. The compiled blocks are :mod:`.fnn` (the rule
layer in the loop) and :mod:`.observer`.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass
from typing import Any

import numpy as np

from .config import FNN

# ------------------------------------------------------------------ the FNN (spec 4)
DIAGONAL, GRID = 0, 1


@dataclass(frozen=True)
class FNNLayout:
    """Membership grid and rule table of the filtered-FNN.

    Attributes
    ----------
    centers, sigmas : ndarray, shape (2n, K)
        ``m_ik`` and ``sigma_ik``; inputs ordered ``[qh_1..qh_n, qh'_1..qh'_n]``.
        Inputs with fewer memberships than K (grid only) are padded and never
        referenced by the rule table.
    n_memberships : ndarray of int, shape (2n,)
    rule_table : ndarray of int, shape (M, 2n)
        ``rule_table[k, i]`` is the membership of input ``i`` used by rule ``k``.
    structure : int
        ``DIAGONAL`` or ``GRID``.
    uniform : bool
        Every input has the same number (at least two) of equally spaced centres
        ``m_ik = m_i0 + k Delta_i`` and one width ``sigma_i`` (as in the paper):
        :func:`rule_layer` then uses exponential chains (:func:`_exp_chain`).
    chain : ndarray, shape (2n + 1, 3)
        When ``uniform`` (zeros otherwise): row ``i < 2n`` is
        ``(d_i, 1/d_i, exp(-2 d_i^2))`` with ``d_i = Delta_i / sigma_i``; the
        last row is ``(A, 1/A, exp(-2A))`` with ``A = sum_i d_i^2``.
    """

    centers: np.ndarray
    sigmas: np.ndarray
    n_memberships: np.ndarray
    rule_table: np.ndarray
    structure: int
    uniform: bool
    chain: np.ndarray

    @property
    def n_rules(self) -> int:
        return int(self.rule_table.shape[0])

    @property
    def n_inputs(self) -> int:
        return int(self.centers.shape[0])


def _per_input(value: Any, n_inputs: int, name: str) -> list[list[float]]:
    if isinstance(value, (int, float)):
        return [[float(value)]] * n_inputs  # broadcast later against centers
    if value and isinstance(value[0], (int, float)):
        return [list(map(float, value))] * n_inputs
    if len(value) != n_inputs:
        raise ValueError(f"{name} has {len(value)} rows; the FNN has {n_inputs} inputs (2 per joint)")
    return [list(map(float, row)) for row in value]


def build_layout(fnn: FNN, n_joints: int) -> FNNLayout:
    """Membership arrays and rule table from the config (spec 4).

    Raises
    ------
    ValueError
        If the lists do not fit the 2n inputs, or ``diagonal`` rules are asked
        for with inputs of different membership counts.
    """
    n_inputs = 2 * n_joints
    centers = _per_input(fnn.centers, n_inputs, "centers")
    sig_rows = _per_input(fnn.sigmas, n_inputs, "sigmas")
    counts = np.array([len(c) for c in centers], dtype=np.int64)
    sigmas: list[list[float]] = []
    for i, (c, s) in enumerate(zip(centers, sig_rows, strict=True)):
        if len(s) == 1:
            s = s * len(c)
        if len(s) != len(c):
            raise ValueError(f"input {i} has {len(c)} centers but {len(s)} sigmas")
        sigmas.append(s)
    K = int(counts.max())
    C = np.zeros((n_inputs, K))
    S = np.ones((n_inputs, K))
    for i in range(n_inputs):
        C[i, : counts[i]] = centers[i]
        S[i, : counts[i]] = sigmas[i]
    if fnn.rules == "diagonal":
        if np.any(counts != counts[0]):
            raise ValueError("diagonal rules need the same number of memberships on every input")
        table = np.tile(np.arange(K, dtype=np.int64)[:, None], (1, n_inputs))
        structure = DIAGONAL
    else:
        table = np.array(list(itertools.product(*[range(c) for c in counts])), dtype=np.int64)
        structure = GRID
    uniform, chain = _uniform_spacing(C, S, counts)
    return FNNLayout(C, S, counts, np.ascontiguousarray(table), structure, uniform, chain)


def _uniform_spacing(C: np.ndarray, S: np.ndarray, counts: np.ndarray) -> tuple[bool, np.ndarray]:
    """Whether every input's memberships are equally spaced with one width; ``(uniform, chain)``.

    "Equally spaced" allows 1e-12 of the spacing (``np.linspace`` grids are
    not exact in binary): the chain then differs from the direct formula by
    about ``1e-12 |z|`` relative, far below anything the loop resolves.
    """
    n_in, K = C.shape
    no = (False, np.zeros((n_in + 1, 3)))
    if np.any(counts != K) or K < 2:
        return no
    delta = C[:, 1] - C[:, 0]
    k = np.arange(K)
    if np.any(delta == 0.0) or np.any(np.abs(C - (C[:, :1] + k * delta[:, None])) > 1e-12 * np.abs(delta)[:, None]):
        return no
    if np.any(np.abs(S - S[:, :1]) > 1e-12 * S[:, :1]):
        return no
    d = delta / S[:, 0]
    A = float(d @ d)
    rows = np.column_stack([d, 1.0 / d, np.exp(-2.0 * d * d)])
    return True, np.ascontiguousarray(np.vstack([rows, [A, 1.0 / A, np.exp(-2.0 * A)]]))


def memberships(layout: FNNLayout, x: np.ndarray) -> np.ndarray:
    """Layer 2: ``mu[i, k] = exp(-((x_i - m_ik)/sigma_ik)^2)``, shape (2n, K)."""
    x = np.asarray(x, dtype=float)
    return np.asarray(np.exp(-(((x[:, None] - layout.centers) / layout.sigmas) ** 2)))


def rule_outputs(layout: FNNLayout, x: np.ndarray) -> np.ndarray:
    """Layer 3: ``O3_k = prod_i mu_{i, r(k,i)}(x_i)``, shape (M,)."""
    mu = memberships(layout, x)
    idx = np.arange(layout.n_inputs)
    return np.asarray(np.prod(mu[idx[None, :], layout.rule_table], axis=1))


def scratch_size(layout: FNNLayout) -> int:
    """Entries of the ``mu`` scratch :func:`rule_layer` needs: ``2n K + M1 + M2`` (grid; diagonal: ``2n K``)."""
    n_in, K = layout.centers.shape
    if layout.structure == DIAGONAL:
        return int(n_in * K)
    c = layout.n_memberships
    M1 = int(np.prod(c[: n_in // 2]))
    M2 = int(np.prod(c[n_in // 2 :]))
    return int(n_in * K + M1 + M2)


# ------------------------------------------------------------- the observer (spec 2)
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
