"""Filtered fuzzy neural network, spec section 4.

Layer 2 (Gaussian memberships)::

    mu_ik(x_i) = exp(-((x_i - m_ik) / sigma_ik)^2)

Layer 3 (rule nodes) ``O3_k = prod_i mu_{i, r(k, i)}(x_i)`` where the rule
table ``r`` says which membership of input ``i`` rule ``k`` uses:
``diagonal`` (``r(k, i) = k``) or ``grid`` (every combination). The basis is
filtered, ``xi = (1/L(s))[O3(Xh)]``, inside the compiled loop
(:mod:`ailc_cli.engine.closed_loop`); this module builds the plain arrays
that describe the network and evaluates ``O3`` for tests and notebooks.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass, field

import numpy as np

from ..jit import stage_block
from ..config.schema import FNN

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
        Every input has at least two equally spaced centres ``m_ik = m_i0 + k Delta_i``
        and one width ``sigma_i`` (as in the paper): :func:`rule_layer` may then
        use the exponential chain (:func:`_uniform_diagonal`).
    steps : ndarray, shape (2n,)
        ``d_i = Delta_i / sigma_i`` when ``uniform`` (zeros otherwise).
    chain : ndarray, shape (3,)
        ``(A, 1/A, exp(-2A))`` with ``A = sum_i d_i^2`` when ``uniform``.
    """

    centers: np.ndarray
    sigmas: np.ndarray
    n_memberships: np.ndarray
    rule_table: np.ndarray
    structure: int
    uniform: bool = False
    steps: np.ndarray = field(default_factory=lambda: np.zeros(0))
    chain: np.ndarray = field(default_factory=lambda: np.zeros(3))

    @property
    def n_rules(self) -> int:
        return int(self.rule_table.shape[0])

    @property
    def n_inputs(self) -> int:
        return int(self.centers.shape[0])


def _per_input(value, n_inputs: int, name: str) -> list[list[float]]:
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
    for i, (c, s) in enumerate(zip(centers, sig_rows)):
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
    uniform, steps, chain = _uniform_spacing(C, S, counts)
    return FNNLayout(C, S, counts, np.ascontiguousarray(table), structure, uniform, steps, chain)


def _uniform_spacing(C: np.ndarray, S: np.ndarray, counts: np.ndarray) -> tuple[bool, np.ndarray, np.ndarray]:
    """Whether every input's memberships are equally spaced with one width; ``(uniform, steps, chain)``.

    "Equally spaced" allows 1e-12 of the spacing (``np.linspace`` grids are
    not exact in binary): the chain then differs from the direct formula by
    about ``1e-12 |z|`` relative, far below anything the loop resolves.
    """
    n_in, K = C.shape
    zeros = (False, np.zeros(n_in), np.zeros(3))
    if np.any(counts != K) or K < 2:
        return zeros
    delta = C[:, 1] - C[:, 0]
    k = np.arange(K)
    if np.any(np.abs(C - (C[:, :1] + k * delta[:, None])) > 1e-12 * np.abs(delta)[:, None]):
        return zeros
    if np.any(np.abs(S - S[:, :1]) > 1e-12 * S[:, :1]) or np.any(delta == 0.0):
        return zeros
    steps = np.ascontiguousarray(delta / S[:, 0])
    A = float(steps @ steps)
    return True, steps, np.array([A, 1.0 / A, np.exp(-2.0 * A)])


def memberships(layout: FNNLayout, x: np.ndarray) -> np.ndarray:
    """Layer 2: ``mu[i, k] = exp(-((x_i - m_ik)/sigma_ik)^2)``, shape (2n, K)."""
    x = np.asarray(x, dtype=float)
    return np.exp(-(((x[:, None] - layout.centers) / layout.sigmas) ** 2))


def rule_outputs(layout: FNNLayout, x: np.ndarray) -> np.ndarray:
    """Layer 3: ``O3_k = prod_i mu_{i, r(k,i)}(x_i)``, shape (M,)."""
    mu = memberships(layout, x)
    idx = np.arange(layout.n_inputs)
    return np.prod(mu[idx[None, :], layout.rule_table], axis=1)


@stage_block
def rule_layer(
    xin: np.ndarray, centers: np.ndarray, inv_sigmas: np.ndarray, rule_table: np.ndarray, structure: int,
    mu: np.ndarray, O3: np.ndarray, uniform: bool, steps: np.ndarray, chain: np.ndarray,
) -> None:
    """Layers 2-3 into ``O3`` (shape (M,)), without allocating (spec 4).

    ``inv_sigmas`` is ``1 / sigma_ik`` (shape (2n, K)): the loop multiplies
    where the formula divides, 2n K times per stage.

    ``diagonal`` needs one ``exp`` per rule (``O3_k = exp(-sum_i z_ik^2)``),
    or two in all when the memberships are ``uniform`` (:func:`_uniform_diagonal`,
    with ``steps`` and ``chain`` of :class:`FNNLayout`);
    ``grid`` computes the 2n K memberships once into ``mu`` (shape (2n K,))
    and builds the products input by input, as the outer product
    ``mu_1 (x) mu_2 (x) ... (x) mu_2n`` in the rule table's order (last input
    fastest, as :func:`build_layout` makes it): about M multiplications
    instead of M (2n - 1), and no table look-ups.
    """
    n_in = xin.shape[0]
    M = O3.shape[0]
    if structure == DIAGONAL:
        if uniform:
            _uniform_diagonal(xin, centers, inv_sigmas, steps, chain[0], chain[1], chain[2], O3)
            return
        for k in range(M):
            acc = 0.0
            for i in range(n_in):
                z = (xin[i] - centers[i, k]) * inv_sigmas[i, k]
                acc += z * z
            O3[k] = np.exp(-acc)
    else:
        K = centers.shape[1]
        for i in range(n_in):
            for k in range(K):
                z = (xin[i] - centers[i, k]) * inv_sigmas[i, k]
                mu[i * K + k] = np.exp(-z * z)
        # after input i, O3[:size] holds the products over inputs 0..i; expand in
        # place from the back so that no entry is overwritten before it is read
        counts = rule_table[M - 1]  # the last rule uses the last membership of every input
        size = 1
        O3[0] = 1.0
        for i in range(n_in):
            Ki = counts[i] + 1
            for r in range(size - 1, -1, -1):
                base = O3[r]
                for k in range(Ki - 1, -1, -1):
                    O3[r * Ki + k] = base * mu[i * K + k]
            size *= Ki


@stage_block
def _uniform_diagonal(xin, centers, inv_sigmas, steps, A, inv_A, q, O3) -> None:
    """Diagonal rules on equally spaced memberships with two ``exp`` calls instead of K.

    With ``m_ik = m_i0 + k Delta_i`` and one ``sigma_i`` per input,
    ``z_ik = u_i - k d_i`` (``u_i = (x_i - m_i0) / sigma_i``, ``d_i = Delta_i / sigma_i``),
    so the exponent ``s(k) = sum_i z_ik^2`` of ``O3_k = exp(-s(k))`` is a
    quadratic in ``k`` with ``s(k+1) - s(k) = A - 2 g_k`` (``A = sum_i d_i^2``,
    ``g_k = sum_i d_i z_ik``, ``g_(k+1) = g_k - A``). Hence the exact ratios

        O3_(k+1) / O3_k = exp(2 g_k - A),   O3_(k-1) / O3_k = exp(-2 g_k - A),

    each of which changes by the constant factor ``q = exp(-2A)`` from one rule
    to the next. The chain starts at the rule ``k*`` nearest the minimum of
    ``s`` (the largest output), so that every ratio walked is at most 1: nothing
    overflows, and far from the grid the outputs underflow to 0 as the direct
    formula's do. It agrees with the direct formula to a few ulp per rule
    (``tests/test_blocks.py``).
    """
    n_in = xin.shape[0]
    K = O3.shape[0]
    proj = 0.0
    for i in range(n_in):
        proj += (xin[i] - centers[i, 0]) * inv_sigmas[i, 0] * steps[i]
    kf = proj * inv_A  # the minimum of s(k); a NaN input falls to k* = 0 and propagates
    kstar = 0
    if kf >= K - 1:
        kstar = K - 1
    elif kf > 0.0:
        kstar = int(kf + 0.5)
    s = 0.0
    g = 0.0
    for i in range(n_in):
        z = (xin[i] - centers[i, 0]) * inv_sigmas[i, 0] - kstar * steps[i]
        s += z * z
        g += steps[i] * z
    top = np.exp(-s)
    O3[kstar] = top
    r_up = np.exp(2.0 * g - A)
    o, r = top, r_up
    for k in range(kstar + 1, K):
        o *= r
        O3[k] = o
        r *= q
    if kstar > 0:
        r = q / r_up if r_up > 0.0 else np.exp(-2.0 * g - A)
        o = top
        for k in range(kstar - 1, -1, -1):
            o *= r
            O3[k] = o
            r *= q
