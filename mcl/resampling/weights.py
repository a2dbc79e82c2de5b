"""Importance weights: normalization, effective sample size and adaptive tempering.

The sensor update multiplies each particle's prior weight by its likelihood (Thrun, Burgard,
Fox 2005, Table 8.2, line 5); here in log space, with adaptive tempering of the likelihood
(Jasra et al. 2011) and a floor for particles whose weight became zero.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np
from numba import njit

from mcl.types import B1, F64, Scan

if TYPE_CHECKING:
    from mcl.particles import Particles
    from mcl.sensors.protocol import SensorModel

__all__ = [
    "adaptive_tempering",
    "alive_mask",
    "effective_sample_size",
    "log_likelihoods",
    "mean_log_likelihood",
    "normalized_weights",
    "posterior",
    "tempered_ess",
]


def normalized_weights(log_w: F64) -> tuple[F64, float]:
    """Return (weights (N,), log of the sum of exp(log_w)) from log weights, overflow-safe."""
    mx = float(np.max(log_w))
    w = np.exp(log_w - mx)
    s = float(w.sum())
    return w / s, mx + float(np.log(s))


@njit(cache=True)
def tempered_ess(log_w: F64, ll: F64, scale: float) -> float:
    """Return the ESS of weights proportional to exp(log_w + scale * ll), log_w and ll (N,).

    Serial on purpose: the bisection calls it ~30 times per update, more often than a
    parallel region pays for itself.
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
    # np.sum, not np.dot: BLAS threads would compete with Numba's for the cores.
    return float(1.0 / np.sum(weights * weights))


def log_likelihoods(sensor: SensorModel, p: Particles, scan: Scan, converged: bool) -> F64:
    """Return the sensor's log-likelihoods of ``scan`` for particles (N,), NaN read as -inf."""
    ll = sensor.log_likelihood(p, scan, converged)
    out: F64 = np.where(np.isnan(ll), -np.inf, ll)
    return out


def alive_mask(log_w: F64, ll: F64) -> B1:
    """Return bool (N,): particles whose prior x likelihood is positive (weight-0 particles,
    log_w = -1e300, and -inf likelihoods do not count); ``ll`` has no NaN."""
    post = log_w + ll
    out: B1 = np.isfinite(post) & (post > -1e299)
    return out


def posterior(log_w: F64, ll: F64, alive: B1, ess_ratio: float | None) -> tuple[F64, float]:
    """Return (normalized log weights (N,), tempering scale) after weighting by ``ll`` (N,).

    The scale is adaptive tempering's (Jasra et al. 2011) when ``ess_ratio`` is set, else 1;
    particles not ``alive`` get the floor -1e300.
    """
    scale = 1.0
    if ess_ratio is not None:
        scale = adaptive_tempering(log_w, np.where(alive, ll, -1e300), ess_ratio)
    post = np.where(alive, log_w + scale * ll, -np.inf)
    out = post - normalized_weights(post)[1]
    return np.where(np.isfinite(out), out, -1e300), scale


def mean_log_likelihood(log_w: F64, ll: F64, alive: B1) -> float:
    """Return log of the prior-weighted average likelihood sum_i w_i exp(ll_i) (Table 8.3,
    line 6) of the ``alive`` particles (N,)."""
    return normalized_weights(np.where(alive, log_w + ll, -np.inf))[1]
