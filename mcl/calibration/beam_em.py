"""Learn the beam model's intrinsic parameters from data: EM of Thrun Table 6.2 (no I/O).

Expectation maximization of Probabilistic Robotics (Thrun, Burgard, Fox 2005), Table 6.2
``learn_intrinsic_parameters``, for the mixture of :mod:`mcl.calibration.beam_mixture`
(Table 6.1). The data are measured ranges ``z`` and the expected ranges ``z*`` ray-cast at
known poses, both in metres, flattened to (n,).

- Invalid readings (z NaN, mcl.types.ScanSequence) carry no evidence and are skipped: they are
  not measurements (``n_measurements`` counts the others) and have no responsibility.
- Max-range readings are handled exactly: a reading z >= z_max belongs to the max component
  with responsibility 1, any other reading has max responsibility 0, and the ML z_max weight
  is the share of max readings.
- The M-step is exact maximum likelihood for the truncated components (a generalized EM, so
  the log-likelihood never decreases): Table 6.2's closed forms ``sigma^2 = sum e (z - z*)^2 /
  sum e`` and ``lambda = sum e / sum e z`` ignore the renormalizations and are biased where
  z* is within a few sigma of 0 or z_max (sigma) or where lambda z* is not large (lambda: on a
  short z* the truncated exponential is nearly uniform). Here sigma solves the stationarity
  condition of the truncated Gaussian by fixed-point iteration (accepted only if it increases
  the expected complete log-likelihood) and lambda solves ``E_lambda[z | z <= z*] = z`` on the
  responsibility-weighted data by safeguarded Newton iteration.
- The E-step is a Numba kernel over measurements; sums are taken per fixed chunk and then in
  chunk order, so results do not depend on the thread count.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numba import njit, prange
from numpy.typing import NDArray

from mcl.calibration.beam_mixture import (
    INV_SQRT_2PI,
    TAIL_SIGMAS,
    BeamIntrinsics,
    component_densities,
    hit_mass,
)
from mcl.sensors.beam import BeamModelParams
from mcl.types import F64

__all__ = [
    "BeamEmResult",
    "beam_log_likelihood",
    "beam_responsibilities",
    "fit_beam_model",
]

_N_CHUNKS = 256  # fixed reduction chunks: sums do not depend on the number of threads


@dataclass(frozen=True)
class BeamEmResult:
    """Outcome of :func:`fit_beam_model`.

    - ``params``: the learned intrinsics; ``initial``: where EM started.
    - ``log_likelihood``: float64 (iterations + 1,), total log-likelihood (nats; densities in
      1/m, the max readings' point mass as a probability) at the start and after each iteration.
    - ``iterations``: EM iterations run; ``converged``: the mean log-likelihood per
      measurement rose by less than the tolerance in the last iteration.
    - ``n_measurements``, ``n_max_readings``: data used; ``range_max_m``: z_max, m.
    """

    params: BeamIntrinsics
    initial: BeamIntrinsics
    log_likelihood: F64
    iterations: int
    converged: bool
    n_measurements: int
    n_max_readings: int
    range_max_m: float

    @property
    def mean_log_likelihood(self) -> float:
        """Return the final log-likelihood per measurement (nats)."""
        return float(self.log_likelihood[-1]) / max(self.n_measurements, 1)


# ---------------------------------------------------------------------------------------------
# Beam model: E-step and sufficient statistics (Numba)
# ---------------------------------------------------------------------------------------------


@njit(cache=True)
def _chunk_bounds(n: int, n_chunks: int, c: int) -> tuple[int, int]:
    """Return [start, stop) of chunk ``c`` of ``n`` items split into ``n_chunks``."""
    step = (n + n_chunks - 1) // n_chunks
    start = min(c * step, n)
    return start, min(start + step, n)


@njit(cache=True, parallel=True)
def _e_step(
    z: F64, zstar: F64, z_max: float, zh: float, zsw: float, zm: float, zr: float,
    sigma: float, lam: float, n_chunks: int,
) -> tuple[F64, F64, F64]:  # fmt: skip
    """Return responsibilities e_hit, e_short (n,) and per-chunk sums (n_chunks, 5).

    Chunk columns: sum e_hit, sum e_short, sum e_rand, sum e_hit (z - z*)^2, log-likelihood.
    A reading z >= z_max is a max reading (responsibility 1 to the point mass, log-lik
    log z_max weight). Thrun Table 6.2, E-step.
    """
    n = z.shape[0]
    e_hit = np.zeros(n)
    e_short = np.zeros(n)
    stats = np.zeros((n_chunks, 5))
    log_zm = math.log(zm) if zm > 0.0 else -np.inf
    for c in prange(n_chunks):
        start, stop = _chunk_bounds(n, n_chunks, c)
        s_h = 0.0
        s_s = 0.0
        s_r = 0.0
        s_d2 = 0.0
        ll = 0.0
        for i in range(start, stop):
            zi = z[i]
            if zi >= z_max:
                ll += log_zm
                continue
            zs = zstar[i]
            p_hit, p_short, p_rand = component_densities(zi, zs, z_max, sigma, lam)
            a = zh * p_hit
            b = zsw * p_short
            r = zr * p_rand
            tot = a + b + r
            if tot <= 0.0:
                ll += -np.inf
                continue
            ll += math.log(tot)
            eh = a / tot
            es = b / tot
            e_hit[i] = eh
            e_short[i] = es
            s_h += eh
            s_s += es
            s_r += r / tot
            d = zi - zs
            s_d2 += eh * d * d
        stats[c, 0] = s_h
        stats[c, 1] = s_s
        stats[c, 2] = s_r
        stats[c, 3] = s_d2
        stats[c, 4] = ll
    return e_hit, e_short, stats


@njit(cache=True, parallel=True)
def _sigma_terms(z: F64, zstar: F64, e_hit: F64, z_max: float, sigma: float, n_chunks: int) -> F64:
    """Return per-chunk (n_chunks, 2): sum e c(sigma) and sum e log mass(sigma).

    c = (alpha phi(alpha) + beta phi(beta)) / mass with alpha = (z_max - z*) / sigma and
    beta = z* / sigma: the truncation's share in d/dsigma of the log-likelihood (times sigma).
    """
    n = z.shape[0]
    out = np.zeros((n_chunks, 2))
    for c in prange(n_chunks):
        start, stop = _chunk_bounds(n, n_chunks, c)
        s_c = 0.0
        s_lm = 0.0
        for i in range(start, stop):
            e = e_hit[i]
            if e <= 0.0:
                continue
            zs = zstar[i]
            al = (z_max - zs) / sigma
            be = zs / sigma
            if al > TAIL_SIGMAS and be > TAIL_SIGMAS:
                continue  # untruncated: c = 0, log mass = 0
            mass = hit_mass(zs, sigma, z_max)
            if mass <= 0.0:
                continue
            t = (al * math.exp(-0.5 * al * al) + be * math.exp(-0.5 * be * be)) * INV_SQRT_2PI
            s_c += e * t / mass
            s_lm += e * math.log(mass)
        out[c, 0] = s_c
        out[c, 1] = s_lm
    return out


@njit(cache=True)
def _trunc_exp_moments(lam: float, a: float) -> tuple[float, float]:
    """Return (mean, variance) of lam e^(-lam z) on [0, a], renormalized (series: small lam a)."""
    x = lam * a
    if x < 1e-2:
        return a * (0.5 - x / 12.0 + x * x * x / 720.0), a * a * (1.0 / 12.0 - x * x / 240.0)
    e = math.exp(-x)
    r = a * e / (1.0 - e)  # a / (e^x - 1)
    inv = 1.0 / lam
    return inv - r, max(inv * inv - a * a * e / ((1.0 - e) * (1.0 - e)), 0.0)


@njit(cache=True, parallel=True)
def _short_terms(zstar: F64, e_short: F64, lam: float, n_chunks: int) -> F64:
    """Return per-chunk (n_chunks, 2): sum e mean_lam(z*) and sum e var_lam(z*)."""
    n = zstar.shape[0]
    out = np.zeros((n_chunks, 2))
    for c in prange(n_chunks):
        start, stop = _chunk_bounds(n, n_chunks, c)
        s_m = 0.0
        s_v = 0.0
        for i in range(start, stop):
            e = e_short[i]
            if e <= 0.0:
                continue
            mean, var = _trunc_exp_moments(lam, zstar[i])
            s_m += e * mean
            s_v += e * var
        out[c, 0] = s_m
        out[c, 1] = s_v
    return out


def _chunk_sum(stats: F64) -> F64:
    """Return the column sums of per-chunk statistics, added in chunk order."""
    out = np.zeros(stats.shape[1])
    for row in stats:
        out = out + row
    return out


# ---------------------------------------------------------------------------------------------
# Beam model: M-step and EM driver
# ---------------------------------------------------------------------------------------------


def _sigma_objective(d2_sum: float, w_sum: float, log_mass_sum: float, sigma: float) -> float:
    """Return the hit part of the expected complete log-likelihood (constants dropped)."""
    return -w_sum * math.log(sigma) - d2_sum / (2.0 * sigma * sigma) - log_mass_sum


def _m_step_sigma(
    z: F64, zstar: F64, e_hit: F64, z_max: float, sigma0: float, w_sum: float, d2_sum: float,
    min_sigma: float,
) -> float:  # fmt: skip
    """Return sigma maximizing sum e_hit log N_[0,z_max](z; z*, sigma) (fixed-point iteration).

    Stationarity: sigma^2 = sum e (z - z*)^2 / sum e (1 - c_i(sigma)); started from the
    current sigma; the best of the iterates (never worse than ``sigma0``) is returned.
    """
    if w_sum <= 0.0 or d2_sum <= 0.0:
        return max(sigma0, min_sigma)
    best = sigma0
    terms = _chunk_sum(_sigma_terms(z, zstar, e_hit, z_max, sigma0, _N_CHUNKS))
    best_q = _sigma_objective(d2_sum, w_sum, terms[1], sigma0)
    sigma = sigma0
    for _ in range(4):
        denom = w_sum - terms[0]
        if denom <= 1e-12 * w_sum:
            break
        new = max(math.sqrt(d2_sum / denom), min_sigma)
        terms = _chunk_sum(_sigma_terms(z, zstar, e_hit, z_max, new, _N_CHUNKS))
        q = _sigma_objective(d2_sum, w_sum, terms[1], new)
        if q >= best_q:
            best, best_q = new, q
        if abs(new - sigma) <= 1e-9 * sigma:
            break
        sigma = new
    return best


def _m_step_lambda(
    zstar: F64, e_short: F64, lam0: float, w_sum: float, z_sum: float,
    lam_bounds: tuple[float, float],
) -> float:  # fmt: skip
    """Return lambda solving sum e mean_lambda(z*) = sum e z (truncated-exponential ML).

    The left side decreases in lambda (its derivative is -sum e var); safeguarded Newton in a
    bracket. Without a root in ``lam_bounds`` the nearer bound is returned.
    """
    lo, hi = lam_bounds
    lam = min(max(lam0, lo), hi)
    if w_sum <= 0.0:
        return lam
    for _ in range(100):
        t = _chunk_sum(_short_terms(zstar, e_short, lam, _N_CHUNKS))
        val, deriv = t[0] - z_sum, -t[1]
        if val > 0.0:
            lo = lam
        else:
            hi = lam
        step = lam - val / deriv if deriv < 0.0 else -1.0
        lam_new = step if lo < step < hi else math.sqrt(lo * hi)
        if abs(lam_new - lam) <= 1e-10 * lam or hi - lo <= 1e-12 * hi:
            return lam_new
        lam = lam_new
    return lam


def _prepare_beam_data(
    z_m: F64, zstar_m: F64, range_max_m: float
) -> tuple[F64, F64, NDArray[np.bool_]]:
    """Return contiguous float64 (m,) z and z* of the valid readings (z* clipped to [0, z_max])
    and bool (n,) which of the n readings are valid (z not NaN); validate those."""
    z = np.ascontiguousarray(np.asarray(z_m, dtype=np.float64).reshape(-1))
    zs = np.asarray(zstar_m, dtype=np.float64).reshape(-1)
    if z.shape != zs.shape:
        raise ValueError(f"z and z* must have the same size, got {z.shape} and {zs.shape}")
    if not range_max_m > 0:
        raise ValueError(f"range_max_m must be > 0, got {range_max_m}")
    valid = ~np.isnan(z)
    if not valid.all():
        z, zs = np.ascontiguousarray(z[valid]), zs[valid]
    if not (np.all(np.isfinite(z)) and np.all(np.isfinite(zs))):
        raise ValueError("z (where not NaN: invalid) and z* must be finite")
    if z.size and z.min() < 0:
        raise ValueError("measured ranges must be >= 0")
    return z, np.ascontiguousarray(np.clip(zs, 0.0, range_max_m)), valid


def beam_responsibilities(
    z_m: F64, zstar_m: F64, params: BeamIntrinsics, range_max_m: float
) -> F64:
    """Return float64 (n, 4) responsibilities of hit, short, max, rand per reading (E-step).

    An invalid (NaN) reading belongs to no component: its row is 0.
    """
    z, zs, valid = _prepare_beam_data(z_m, zstar_m, range_max_m)
    zh, zsw, zm, zr = params.weights()
    e_hit, e_short, _ = _e_step(
        z, zs, float(range_max_m), zh, zsw, zm, zr, params.sigma_hit_m,
        params.lambda_short_per_m, _N_CHUNKS,
    )  # fmt: skip
    is_max = z >= range_max_m
    e_max = is_max.astype(np.float64)
    e_rand = np.where(is_max, 0.0, 1.0 - e_hit - e_short)
    out = np.stack([e_hit, e_short, e_max, np.maximum(e_rand, 0.0)], axis=1)
    if valid.all():
        return out
    full = np.zeros((valid.shape[0], 4))
    full[valid] = out
    return full


def beam_log_likelihood(
    z_m: F64, zstar_m: F64, params: BeamIntrinsics, range_max_m: float
) -> float:
    """Return sum log p(z | z*) over readings (n,), max readings as point-mass probabilities.

    Invalid (NaN) readings are skipped.
    """
    z, zs, _ = _prepare_beam_data(z_m, zstar_m, range_max_m)
    zh, zsw, zm, zr = params.weights()
    _, _, stats = _e_step(
        z, zs, float(range_max_m), zh, zsw, zm, zr, params.sigma_hit_m,
        params.lambda_short_per_m, _N_CHUNKS,
    )  # fmt: skip
    return float(_chunk_sum(stats)[4])


def fit_beam_model(
    z_m: F64,
    zstar_m: F64,
    range_max_m: float,
    initial: BeamIntrinsics | None = None,
    *,
    max_iterations: int = 300,
    tolerance: float = 1e-7,
    min_sigma_m: float = 1e-3,
    lambda_bounds_per_m: tuple[float, float] = (1e-4, 100.0),
    on_iteration: Callable[[int, float], None] | None = None,
) -> BeamEmResult:
    """Return the ML beam-model intrinsics for readings z (n,) given expected ranges z* (n,).

    EM of Thrun Table 6.2 with the exact treatment of max readings and exact truncated
    M-steps (see the module docstring). Stops when the log-likelihood per measurement rises
    by less than ``tolerance`` (nats) in one iteration, or after ``max_iterations``.
    ``initial`` defaults to the shipped BeamModelParams. Deterministic for given inputs.
    ``on_iteration(k, log_likelihood)`` is called after each E-step (k = 0: the start).
    Invalid (NaN) readings are skipped (``n_measurements`` counts the valid ones).
    """
    z, zs, _ = _prepare_beam_data(z_m, zstar_m, range_max_m)
    n = int(z.size)
    if n == 0:
        raise ValueError("no measurements to fit (invalid NaN readings are not measurements)")
    if max_iterations < 1 or not tolerance > 0:
        raise ValueError("max_iterations >= 1 and tolerance > 0 required")
    z_max = float(range_max_m)
    start = initial if initial is not None else BeamIntrinsics.from_beam_params(BeamModelParams())
    n_max = int(np.count_nonzero(z >= z_max))
    params = start
    history: list[float] = []
    converged = False
    for it in range(max_iterations + 1):
        zh, zsw, zm, zr = params.weights()
        e_hit, e_short, stats = _e_step(
            z, zs, z_max, zh, zsw, zm, zr, params.sigma_hit_m, params.lambda_short_per_m,
            _N_CHUNKS,
        )  # fmt: skip
        tot = _chunk_sum(stats)
        history.append(float(tot[4]))  # log-likelihood of ``params``
        if on_iteration is not None:
            on_iteration(it, history[-1])
        if it > 0 and history[-1] - history[-2] < tolerance * n:
            converged = True
            break
        if it == max_iterations:
            break
        w_hit, w_short, w_rand, d2 = float(tot[0]), float(tot[1]), float(tot[2]), float(tot[3])
        sigma = _m_step_sigma(z, zs, e_hit, z_max, params.sigma_hit_m, w_hit, d2, min_sigma_m)
        lam = _m_step_lambda(
            zs, e_short, params.lambda_short_per_m, w_short, float(np.dot(e_short, z)),
            lambda_bounds_per_m,
        )  # fmt: skip
        w = np.array([w_hit, w_short, float(n_max), max(w_rand, 0.0)])
        w = w / w.sum()
        params = BeamIntrinsics(
            float(w[0]), float(w[1]), float(w[2]), float(w[3]), float(sigma), float(lam)
        )
    return BeamEmResult(
        params=params,
        initial=start,
        log_likelihood=np.asarray(history, dtype=np.float64),
        iterations=len(history) - 1,
        converged=converged,
        n_measurements=n,
        n_max_readings=n_max,
        range_max_m=z_max,
    )
