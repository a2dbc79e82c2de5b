"""Resamplers as pure registered functions with one signature (after nchopin/particles).

Every resampler is ``fn(weights, m, rng) -> indices``: ``weights`` float64 (N,) normalized,
``m`` the number of draws, ``rng`` a seeded ``np.random.Generator``; it returns int64 (m,)
ancestor indices in non-decreasing order. Douc, Cappe and Moulines (2005) compare them.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np
from numba import njit

from mcl.types import F64, I64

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


def normalized_weights(log_w: F64) -> tuple[F64, float]:
    """Return (weights (N,), log of the sum of exp(log_w)) from log weights, overflow-safe."""
    mx = float(np.max(log_w))
    w = np.exp(log_w - mx)
    s = float(w.sum())
    return w / s, mx + float(np.log(s))


@njit(cache=True)
def tempered_ess(log_w: F64, ll: F64, scale: float) -> float:
    """Return the ESS of weights proportional to exp(log_w + scale * ll), log_w and ll (N,).

    Serial on purpose: the bisection calls it ~30 times per update, and with the workqueue
    threading layer the mcl CLI uses, a parallel region per call cost more than it saved (the
    default robotdata1 run took 16.5 s of filter time instead of 8.2-9.0 s serial).
    """
    n = log_w.shape[0]
    mx = -np.inf
    for i in range(n):
        v = log_w[i] + scale * ll[i]
        if v > mx:
            mx = v
    if not np.isfinite(mx):
        return 0.0
    s1 = 0.0
    s2 = 0.0
    for i in range(n):
        e = math.exp(log_w[i] + scale * ll[i] - mx)
        s1 += e
        s2 += e * e
    return s1 * s1 / s2


def adaptive_tempering(
    log_w: F64, ll: F64, min_ess_ratio: float, min_scale: float = 1e-3, iters: int = 30
) -> float:
    """Return the largest scale in [min_scale, 1] with ESS(log_w + scale ll) >= ratio ESS(log_w).

    Adaptive tempering of SMC samplers (Jasra et al. 2011; Del Moral, Doucet, Jasra 2012):
    one scan can shrink the effective sample size at most by ``min_ess_ratio``, so a peaked
    likelihood cannot collapse the cloud on its first ambiguous scan. Bisection; ll finite.
    """
    base = tempered_ess(log_w, ll, 0.0)
    target = min_ess_ratio * base
    if tempered_ess(log_w, ll, 1.0) >= target:
        return 1.0
    if tempered_ess(log_w, ll, min_scale) < target:
        return min_scale
    lo, hi = min_scale, 1.0
    for _ in range(iters):
        mid = math.sqrt(lo * hi)
        if tempered_ess(log_w, ll, mid) >= target:
            lo = mid
        else:
            hi = mid
    return lo


def effective_sample_size(weights: F64) -> float:
    """Return Kish's ESS 1 / sum(w^2) of normalized weights (N,)."""
    # np.sum, not np.dot: BLAS threads fight Numba's for the cores (measured 6 ms vs 20 us).
    return float(1.0 / np.sum(weights * weights))
