"""Resamplers as pure registered functions with one signature (after nchopin/particles).

Every resampler is ``fn(weights, m, rng) -> indices``: ``weights`` float64 (N,) normalized,
``m`` the number of draws, ``rng`` a seeded ``np.random.Generator``; it returns int64 (m,)
ancestor indices in non-decreasing order. Douc, Cappe and Moulines (2005) compare them.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
from numba import njit

from mcl.types import F64, I64

__all__ = [
    "RESAMPLERS",
    "Resampler",
    "guarded_cumsum",
    "inverse_cdf",
    "multinomial",
    "register",
    "residual",
    "stratified",
    "systematic",
]

Resampler = Callable[[F64, int, np.random.Generator], I64]

RESAMPLERS: dict[str, Resampler] = {}


def register(name: str) -> Callable[[Resampler], Resampler]:
    """Register a resampler under ``name`` in RESAMPLERS."""

    def deco(fn: Resampler) -> Resampler:
        RESAMPLERS[name] = fn
        return fn

    return deco


def guarded_cumsum(weights: F64) -> F64:
    """Return the cumulative sum of ``weights`` (N,) with the last entry exactly 1.0."""
    c = np.cumsum(weights)
    c /= c[-1]
    c[-1] = 1.0
    return c


@njit(cache=True)
def inverse_cdf(cumsum: F64, u_sorted: F64) -> I64:
    """Return int64 (M,) indices j with cumsum[j-1] <= u < cumsum[j] for sorted u (M,), O(N+M)."""
    m = u_sorted.shape[0]
    n = cumsum.shape[0]
    out = np.empty(m, dtype=np.int64)
    j = 0
    for i in range(m):
        while j < n - 1 and cumsum[j] <= u_sorted[i]:
            j += 1
        out[i] = j
    return out


def _check(weights: F64, m: int) -> None:
    if weights.ndim != 1 or weights.shape[0] == 0:
        raise ValueError("weights must be a non-empty 1D array")
    if m < 1:
        raise ValueError(f"m must be >= 1, got {m}")


@register("multinomial")
def multinomial(weights: F64, m: int, rng: np.random.Generator) -> I64:
    """Draw m i.i.d. ancestors from the categorical distribution ``weights`` (sorted uniforms)."""
    _check(weights, m)
    # Sorted uniforms from normalized exponential spacings, O(M) (Devroye 1986, V.3).
    e = rng.exponential(size=m + 1)
    u = np.cumsum(e[:-1]) / e.sum()
    return inverse_cdf(guarded_cumsum(weights), u)


@register("systematic")
def systematic(weights: F64, m: int, rng: np.random.Generator) -> I64:
    """Draw ancestors at u0 + k/m for one uniform u0 (low variance, Thrun Table 4.4)."""
    _check(weights, m)
    u = (rng.random() + np.arange(m)) / m
    return inverse_cdf(guarded_cumsum(weights), u)


@register("stratified")
def stratified(weights: F64, m: int, rng: np.random.Generator) -> I64:
    """Draw one ancestor per stratum [k/m, (k+1)/m) (Kitagawa 1996)."""
    _check(weights, m)
    u = (rng.random(m) + np.arange(m)) / m
    return inverse_cdf(guarded_cumsum(weights), u)


@register("residual")
def residual(weights: F64, m: int, rng: np.random.Generator) -> I64:
    """Keep floor(m w) copies, draw the rest multinomially from the residuals (Liu & Chen 1998)."""
    _check(weights, m)
    w = weights / weights.sum()
    mw = m * w
    # m * (1/N) can round to just below an integer: floor with a tolerance, unless that
    # would keep more than m copies.
    counts = np.floor(mw + 1e-9).astype(np.int64)
    if counts.sum() > m:
        counts = np.floor(mw).astype(np.int64)
    rest = m - int(counts.sum())
    idx = np.repeat(np.arange(w.shape[0], dtype=np.int64), counts)
    if rest > 0:
        r = np.maximum(mw - counts, 0.0)
        extra = multinomial(r / r.sum(), rest, rng)
        idx = np.sort(np.concatenate([idx, extra]))
    return idx
