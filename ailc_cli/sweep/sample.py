"""The draws of a sweep's ``sample:`` block: Monte Carlo and quasi-Monte Carlo points (issue 22).

All ``n`` samples are drawn up front as one ``n`` x ``d`` array of unit
numbers in (0, 1), one column per parameter (``d`` of them), never as ``n``
configs:

- ``random``: :meth:`numpy.random.Generator.random` of ``default_rng(seed)``;
- ``sobol``, ``halton``: the scrambled sequences of :mod:`scipy.stats.qmc`
  (scrambled by ``seed``); Sobol's balance needs ``n`` a power of two, so a
  sweep of another ``n`` warns, as scipy does;
- ``latin_hypercube``: :class:`scipy.stats.qmc.LatinHypercube`, one draw in
  each of ``n`` strata per column. Its draws depend on ``n`` as a whole: a
  sweep of 2 ``n`` samples does not begin with the ``n`` of a sweep of ``n``
  (the random, Sobol and Halton sequences do).

Each column ``u`` becomes its parameter's values by the inverse CDF:
``uniform [lo, hi]`` is ``lo + u (hi - lo)``, ``loguniform`` the same in
``log``, ``normal`` and ``truncnormal`` :func:`scipy.stats.norm.ppf` and
:func:`scipy.stats.truncnorm.ppf`, ``choice [a, b, ...]`` the element at
``floor(u k)``. So the same sweep file and seed draw the same values on
every machine, and the values are a plain function of the unit draws.
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass
from typing import Any

import numpy as np

from .spec import Sample


def unit_draws(method: str, n: int, d: int, seed: int) -> np.ndarray:
    """``n`` x ``d`` numbers in (0, 1) of ``method`` (the module docstring), seeded by ``seed``."""
    if method == "random":
        u = np.random.default_rng(seed).random((n, d))
    else:
        # deferred: scipy.stats loads in about 0.3 s, and only a sweep with a sample block needs it
        from scipy.stats import qmc

        kind = {"sobol": qmc.Sobol, "halton": qmc.Halton, "latin_hypercube": qmc.LatinHypercube}[method]
        try:
            engine = kind(d, rng=np.random.default_rng(seed))
        except TypeError:  # scipy before 1.15 names the generator ``seed``
            engine = kind(d, seed=np.random.default_rng(seed))
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", UserWarning)  # Sobol's n: sobol_warning says it once, in the sweep's words
            u = engine.random(n)
    tiny = np.finfo(float).tiny
    return np.clip(u, tiny, 1.0 - np.finfo(float).epsneg)  # a scrambled sequence may give 0.0: ppf(0) is -inf


def transform(dist: dict[str, Any], u: np.ndarray) -> np.ndarray | list[Any]:
    """Values of the distribution ``dist`` (one ``{name: args}``) at the unit draws ``u`` (inverse CDF)."""
    name, args = next(iter(dist.items()))
    if name == "uniform":
        lo, hi = args
        return lo + u * (hi - lo)
    if name == "loguniform":
        lo, hi = math.log(args[0]), math.log(args[1])
        return np.exp(lo + u * (hi - lo))
    if name == "choice":
        k = len(args)
        return [args[i] for i in np.minimum((u * k).astype(np.int64), k - 1)]
    # deferred: as in unit_draws
    from scipy import stats

    if name == "normal":
        return stats.norm.ppf(u, loc=args[0], scale=args[1])
    if name == "truncnormal":
        mean, std, lo, hi = args
        return stats.truncnorm.ppf(u, (lo - mean) / std, (hi - mean) / std, loc=mean, scale=std)
    raise ValueError(f"unknown distribution {name!r}")


@dataclass
class Draws:
    """The ``n`` samples of a sweep: one column of values per parameter, by dotted key.

    ``values(j)`` is sample ``j`` as ``{dotted key: value}`` (a float, or
    the chosen element of a ``choice``).
    """

    keys: list[str]
    columns: list[np.ndarray | list[Any]]
    n: int

    def values(self, j: int) -> dict[str, Any]:
        out: dict[str, Any] = {}
        for key, col in zip(self.keys, self.columns, strict=True):
            v = col[j]
            out[key] = float(v) if isinstance(v, np.floating) else v
        return out


def draw(sample: Sample) -> Draws:
    """Every sample of ``sample`` (:func:`unit_draws`, then :func:`transform` per column)."""
    keys = list(sample.params)
    u = unit_draws(sample.method, sample.n, len(keys), sample.seed)
    return Draws(keys, [transform(sample.params[k], u[:, i]) for i, k in enumerate(keys)], sample.n)


def sobol_warning(sample: Sample | None) -> str | None:
    """The warning of a Sobol sample whose ``n`` is not a power of two (its balance properties need one)."""
    if sample is None or sample.method != "sobol" or sample.n & (sample.n - 1) == 0:
        return None
    lower = 1 << (sample.n.bit_length() - 1)
    return (
        f"sample.n = {sample.n} is not a power of two, and the balance properties of Sobol' points need one "
        f"(scipy.stats.qmc.Sobol). Fix: n: {lower} or n: {2 * lower}."
    )


__all__ = ["Draws", "draw", "sobol_warning", "transform", "unit_draws"]
