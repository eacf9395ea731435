"""Filtered fuzzy neural network, spec section 4.

Layer 2 (Gaussian memberships)::

    mu_ik(x_i) = exp(-((x_i - m_ik) / sigma_ik)^2)

Layer 3 (rule nodes) ``O3_k = prod_i mu_{i, r(k, i)}(x_i)`` where the rule
table ``r`` says which membership of input ``i`` rule ``k`` uses:
``diagonal`` (``r(k, i) = k``) or ``grid`` (every combination). The basis is
filtered, ``xi = (1/L(s))[O3(Xh)]``, inside the compiled loop
(:mod:`.kernel`). This module is the compiled rule layer; the plain arrays
that describe the network (:class:`~.design.FNNLayout`) and ``O3`` in numpy,
for tests and notebooks, are :mod:`.design`'s.
"""

from __future__ import annotations

import numpy as np

from ...jit import stage_block
from .design import DIAGONAL


@stage_block
def rule_layer(
    xin: np.ndarray,
    centers: np.ndarray,
    inv_sigmas: np.ndarray,
    rule_table: np.ndarray,
    structure: int,
    mu: np.ndarray,
    O3: np.ndarray,
    uniform: bool,
    chain: np.ndarray,
) -> None:
    """Layers 2-3 into ``O3`` (shape (M,)), without allocating (spec 4).

    ``inv_sigmas`` is ``1 / sigma_ik`` (shape (2n, K)): the loop multiplies
    where the formula divides.

    ``diagonal`` needs one ``exp`` per rule (``O3_k = exp(-sum_i z_ik^2)``),
    two in all when the memberships are ``uniform`` (``chain`` of
    :class:`FNNLayout`, :func:`_exp_chain`).

    ``grid`` computes the 2n K memberships into ``mu[:2n K]`` (one ``exp``
    each; when ``uniform``, one chain per input relative to its largest
    membership, and one ``exp`` for the product of those largest, applied in
    the last product: 2n + 1 calls in all), then the products of the first
    n inputs' memberships (``H1``) and of the last n (``H2``), each as an outer
    product built in place, and finally ``O3 = H1 (x) H2``: rules are in the
    rule table's order (last input fastest, as :func:`build_layout` makes it),
    so rule ``a M2 + b`` is ``H1_a H2_b``. That is about M multiplications in
    loops of length ``M2`` over contiguous memory, which vectorise. ``mu``
    needs ``2n K + M1 + M2`` entries (:func:`scratch_size`).
    """
    n_in = xin.shape[0]
    M = O3.shape[0]
    if structure == DIAGONAL:
        if uniform:
            _uniform_diagonal(xin, centers, inv_sigmas, chain, O3)
            return
        for k in range(M):
            acc = 0.0
            for i in range(n_in):
                z = (xin[i] - centers[i, k]) * inv_sigmas[i, k]
                acc += z * z
            O3[k] = np.exp(-acc)
        return
    K = centers.shape[1]
    zz = 0.0  # uniform: sum of the inputs' smallest z^2; each row is relative to its largest membership
    for i in range(n_in):
        row = mu[i * K : (i + 1) * K]
        if uniform:
            d, inv_d, q = chain[i, 0], chain[i, 1], chain[i, 2]
            u = (xin[i] - centers[i, 0]) * inv_sigmas[i, 0]
            kstar = _nearest(u * inv_d, K)
            z = u - kstar * d
            zz += z * z
            _exp_chain(1.0, d * z, d * d, q, kstar, row)
        else:
            for k in range(K):
                z = (xin[i] - centers[i, k]) * inv_sigmas[i, k]
                row[k] = np.exp(-z * z)
    counts = rule_table[M - 1]  # the last rule uses the last membership of every input
    half = n_in // 2
    M1 = 1
    for i in range(half):
        M1 *= counts[i] + 1
    M2 = M // M1
    H1 = mu[n_in * K : n_in * K + M1]
    H2 = mu[n_in * K + M1 : n_in * K + M1 + M2]
    _outer_in_place(mu, K, counts, 0, half, H1)
    _outer_in_place(mu, K, counts, half, n_in, H2)
    scale = np.exp(-zz)  # the product of the rows' largest memberships (1 unless uniform)
    for a in range(M1):
        h = H1[a] * scale
        dst = O3[a * M2 : (a + 1) * M2]
        for b in range(M2):
            dst[b] = h * H2[b]


@stage_block
def _outer_in_place(mu: np.ndarray, K: int, counts: np.ndarray, first: int, last: int, out: np.ndarray) -> None:
    """``out = mu_first (x) ... (x) mu_(last-1)`` (last input fastest), built in place.

    After input ``i``, ``out[:size]`` holds the products over inputs
    ``first..i``; each expansion runs from the back so that no entry is
    overwritten before it is read.
    """
    size = 1
    out[0] = 1.0
    for i in range(first, last):
        Ki = counts[i] + 1
        for r in range(size - 1, -1, -1):
            base = out[r]
            for k in range(Ki - 1, -1, -1):
                out[r * Ki + k] = base * mu[i * K + k]
        size *= Ki


@stage_block
def _nearest(kf: float, K: int) -> int:
    """The index in ``0..K-1`` nearest ``kf``; a NaN gives 0 (and propagates through the chain)."""
    if kf >= K - 1:
        return K - 1
    if kf > 0.0:
        return int(kf + 0.5)
    return 0


@stage_block
def _exp_chain(top: float, g: float, A: float, q: float, kstar: int, out: np.ndarray) -> None:
    """``out[k] = exp(-s(k))`` for a quadratic exponent, with one ``exp`` call (and ``top``) instead of K.

    ``top = exp(-s(k*))`` is given (1 for values relative to the largest);
    ``s(k)`` is a quadratic in ``k`` with slope term
    ``g_k = g - (k - k*) A`` and ``s(k+1) - s(k) = A - 2 g_k``. Hence the exact
    ratios

        out[k+1] / out[k] = exp(2 g_k - A),   out[k-1] / out[k] = exp(-2 g_k - A),

    each of which changes by the constant factor ``q = exp(-2A)`` from one
    index to the next. Started at the index ``k*`` nearest the minimum of ``s``
    (the largest value), every ratio walked is at most 1, so no value
    overflows, and far from the minimum the values underflow to 0 as the
    direct formula's do. (When ``k*`` is clipped to the last index, the
    unused upward ratio may be inf; the downward one, ``q / inf = 0``, then
    stands for values below the smallest subnormal.) Agrees with the direct formula to a few ulp per index
    (``tests/test_blocks.py``).

    Two uses (spec 4): a diagonal rule ``k`` of equally spaced memberships,
    ``s(k) = sum_i (u_i - k d_i)^2`` with ``A = sum_i d_i^2``, ``g = sum_i d_i z_i``
    (:func:`_uniform_diagonal`); and the memberships of one input,
    ``s(k) = (u - k d)^2`` with ``A = d^2``, ``g = d z``.
    """
    K = out.shape[0]
    out[kstar] = top
    r_up = np.exp(2.0 * g - A)
    o, r = top, r_up
    for k in range(kstar + 1, K):
        o *= r
        out[k] = o
        r *= q
    if kstar > 0:
        r = q / r_up if r_up > 0.0 else np.exp(-2.0 * g - A)
        o = top
        for k in range(kstar - 1, -1, -1):
            o *= r
            out[k] = o
            r *= q


@stage_block
def _uniform_diagonal(
    xin: np.ndarray, centers: np.ndarray, inv_sigmas: np.ndarray, chain: np.ndarray, O3: np.ndarray
) -> None:
    """Diagonal rules on equally spaced memberships: one :func:`_exp_chain` over the rules.

    With ``m_ik = m_i0 + k Delta_i`` and one ``sigma_i`` per input,
    ``z_ik = u_i - k d_i`` (``u_i = (x_i - m_i0) / sigma_i``, ``d_i = Delta_i / sigma_i``),
    so the exponent of ``O3_k = exp(-sum_i z_ik^2)`` is a quadratic in ``k``
    with curvature ``A = sum_i d_i^2`` and minimum at ``sum_i u_i d_i / A``.
    """
    n_in = xin.shape[0]
    A, inv_A, q = chain[n_in, 0], chain[n_in, 1], chain[n_in, 2]
    proj = 0.0
    for i in range(n_in):
        proj += (xin[i] - centers[i, 0]) * inv_sigmas[i, 0] * chain[i, 0]
    kstar = _nearest(proj * inv_A, O3.shape[0])
    s = 0.0
    g = 0.0
    for i in range(n_in):
        d = chain[i, 0]
        z = (xin[i] - centers[i, 0]) * inv_sigmas[i, 0] - kstar * d
        s += z * z
        g += d * z
    _exp_chain(np.exp(-s), g, A, q, kstar, O3)
