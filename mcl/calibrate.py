"""Learn the beam model's intrinsic parameters and the odometry noise from data (no I/O).

Beam model: expectation maximization of Probabilistic Robotics (Thrun, Burgard, Fox 2005),
Table 6.2 ``learn_intrinsic_parameters``, for the model of :mod:`mcl.sensor` (Table 6.1): a hit
Gaussian truncated to [0, z_max] and renormalized, an exponential short component truncated
to [0, z*] and renormalized, a point mass at the maximum range, and a uniform density on
[0, z_max). The data are measured ranges ``z`` and the expected ranges ``z*`` ray-cast at known
poses, both in metres, flattened to (n,).

- Max-range readings are handled exactly: the likelihood is taken with respect to Lebesgue
  measure on [0, z_max) plus a unit point mass at z_max, so a reading z >= z_max belongs to the
  max component with responsibility 1, any other reading has max responsibility 0, and the ML
  z_max weight is the share of max readings.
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

Odometry noise: maximum likelihood of the alphas of the rot1-trans-rot2 model (Thrun Table
5.6, as sampled by :func:`mcl.motion.sample_odometry_motion`) from the residuals between the
odometry's motion and a trajectory's motion over the filter's update segments (the motion
gate composes odometry across scans until the robot has moved, as the filter does). The
variances use the odometry deltas, with rotations folded by ``min(|r|, pi - |r|)`` as the
sampler does. Where the translation is too short for its bearing to be observable the two
rotation residuals are combined into one (their sum, variance the sum of both).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numba import njit, prange

from mcl.motion import OdometryMotionParams, odometry_delta, wrap_angle
from mcl.sensor import BeamModelParams
from mcl.types import B1, F64, I64

__all__ = [
    "AlphaFit",
    "BeamEmResult",
    "BeamIntrinsics",
    "ModelSlice",
    "MotionResiduals",
    "beam_component_densities",
    "beam_log_likelihood",
    "beam_responsibilities",
    "fit_beam_model",
    "fit_motion_alphas",
    "model_slice",
    "motion_residuals",
    "motion_segments",
    "sample_beam_model",
    "sample_motion_residuals",
]

_N_CHUNKS = 256  # fixed reduction chunks: sums do not depend on the number of threads
_SQRT2 = math.sqrt(2.0)
_INV_SQRT_2PI = 1.0 / math.sqrt(2.0 * math.pi)
_TAIL = 8.5  # standard deviations beyond which a Gaussian tail is below float64 resolution
MIN_WEIGHT = 1e-6  # floor on mixture weights written to configs (z_rand must be > 0)


# ---------------------------------------------------------------------------------------------
# Parameters and results
# ---------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class BeamIntrinsics:
    """The intrinsic parameters Theta of the beam model (Thrun Table 6.2), SI units.

    - ``z_hit``, ``z_short``, ``z_max``, ``z_rand``: mixture weights, summing to 1.
    - ``sigma_hit_m``: std of the hit Gaussian before truncation, m ("sigma_hit").
    - ``lambda_short_per_m``: rate of the short-reading exponential, 1/m ("lambda_short").
    """

    z_hit: float
    z_short: float
    z_max: float
    z_rand: float
    sigma_hit_m: float
    lambda_short_per_m: float

    def __post_init__(self) -> None:
        w = self.weights()
        if min(w) < 0 or not math.isclose(sum(w), 1.0, rel_tol=1e-9, abs_tol=1e-9):
            raise ValueError(f"mixture weights must be >= 0 and sum to 1, got {w}")
        if not (self.sigma_hit_m > 0 and self.lambda_short_per_m > 0):
            raise ValueError("sigma_hit_m and lambda_short_per_m must be > 0")

    def weights(self) -> tuple[float, float, float, float]:
        """Return (z_hit, z_short, z_max, z_rand)."""
        return (self.z_hit, self.z_short, self.z_max, self.z_rand)

    @classmethod
    def from_beam_params(cls, params: BeamModelParams) -> BeamIntrinsics:
        """Return the intrinsics of a BeamModelParams (weights normalized, tracking sigma)."""
        zh, zs, zm, zr = params.weights()
        return cls(zh, zs, zm, zr, params.sigma_hit_m, params.lambda_short_per_m)

    def to_beam_params(self, base: BeamModelParams) -> BeamModelParams:
        """Return ``base`` with these intrinsics (weights floored at MIN_WEIGHT, renormalized).

        ``sigma_hit_global_m`` (the broad model used before convergence) is kept unless it is
        narrower than the learned sigma, in which case it becomes the learned sigma.
        """
        w = np.maximum(np.array(self.weights()), MIN_WEIGHT)
        w = w / w.sum()
        return BeamModelParams(
            z_hit=float(w[0]),
            z_short=float(w[1]),
            z_max=float(w[2]),
            z_rand=float(w[3]),
            sigma_hit_m=self.sigma_hit_m,
            sigma_hit_global_m=max(base.sigma_hit_global_m, self.sigma_hit_m),
            lambda_short_per_m=self.lambda_short_per_m,
            beam_step=base.beam_step,
            tempering=base.tempering,
            table_resolution_m=base.table_resolution_m,
        )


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


@njit(cache=True)
def _hit_mass(zstar: float, sigma: float, z_max: float) -> float:
    """Return the N(z*, sigma^2) probability of [0, z_max] (the truncation constant's inverse).

    Exactly 1.0 in float64 when both ends are more than 8.5 sigma away (the tails are
    below 1e-17), which skips the two erf calls for most readings.
    """
    if zstar > _TAIL * sigma and z_max - zstar > _TAIL * sigma:
        return 1.0
    s2 = sigma * _SQRT2
    return 0.5 * (math.erf((z_max - zstar) / s2) - math.erf(-zstar / s2))


@njit(cache=True)
def _component_densities(
    z: float, zs: float, z_max: float, sigma: float, lam: float
) -> tuple[float, float, float]:
    """Return (p_hit, p_short, p_rand) densities (1/m) of a reading z < z_max given z*."""
    d = (z - zs) / sigma
    mass = _hit_mass(zs, sigma, z_max)
    p_hit = 0.0
    if mass > 0.0:
        p_hit = math.exp(-0.5 * d * d) * _INV_SQRT_2PI / (sigma * mass)
    p_short = 0.0
    if zs > 0.0 and z <= zs:
        p_short = lam * math.exp(-lam * z) / (-math.expm1(-lam * zs))
    return p_hit, p_short, 1.0 / z_max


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
            p_hit, p_short, p_rand = _component_densities(zi, zs, z_max, sigma, lam)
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
def _sigma_terms(
    z: F64, zstar: F64, e_hit: F64, z_max: float, sigma: float, n_chunks: int
) -> F64:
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
            if al > _TAIL and be > _TAIL:
                continue  # untruncated: c = 0, log mass = 0
            mass = _hit_mass(zs, sigma, z_max)
            if mass <= 0.0:
                continue
            t = (al * math.exp(-0.5 * al * al) + be * math.exp(-0.5 * be * be)) * _INV_SQRT_2PI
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


def _prepare_beam_data(z_m: F64, zstar_m: F64, range_max_m: float) -> tuple[F64, F64]:
    """Return contiguous float64 (n,) z and z* (z* clipped to [0, z_max]); validate."""
    z = np.ascontiguousarray(np.asarray(z_m, dtype=np.float64).reshape(-1))
    zs = np.asarray(zstar_m, dtype=np.float64).reshape(-1)
    if z.shape != zs.shape:
        raise ValueError(f"z and z* must have the same size, got {z.shape} and {zs.shape}")
    if not range_max_m > 0:
        raise ValueError(f"range_max_m must be > 0, got {range_max_m}")
    if not (np.all(np.isfinite(z)) and np.all(np.isfinite(zs))):
        raise ValueError("z and z* must be finite")
    if z.size and z.min() < 0:
        raise ValueError("measured ranges must be >= 0")
    return z, np.ascontiguousarray(np.clip(zs, 0.0, range_max_m))


def beam_responsibilities(
    z_m: F64, zstar_m: F64, params: BeamIntrinsics, range_max_m: float
) -> F64:
    """Return float64 (n, 4) responsibilities of hit, short, max, rand per reading (E-step)."""
    z, zs = _prepare_beam_data(z_m, zstar_m, range_max_m)
    zh, zsw, zm, zr = params.weights()
    e_hit, e_short, _ = _e_step(
        z, zs, float(range_max_m), zh, zsw, zm, zr, params.sigma_hit_m,
        params.lambda_short_per_m, _N_CHUNKS,
    )  # fmt: skip
    is_max = z >= range_max_m
    e_max = is_max.astype(np.float64)
    e_rand = np.where(is_max, 0.0, 1.0 - e_hit - e_short)
    return np.stack([e_hit, e_short, e_max, np.maximum(e_rand, 0.0)], axis=1)


def beam_log_likelihood(
    z_m: F64, zstar_m: F64, params: BeamIntrinsics, range_max_m: float
) -> float:
    """Return sum log p(z | z*) over readings (n,), max readings as point-mass probabilities."""
    z, zs = _prepare_beam_data(z_m, zstar_m, range_max_m)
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
    """
    z, zs = _prepare_beam_data(z_m, zstar_m, range_max_m)
    n = int(z.size)
    if n == 0:
        raise ValueError("no measurements to fit")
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


def sample_beam_model(
    zstar_m: F64, params: BeamIntrinsics, range_max_m: float, rng: np.random.Generator
) -> F64:
    """Return float64 (n,) readings drawn from p(z | z*) for expected ranges z* (n,).

    Draws the component, then: a Gaussian truncated to [0, z_max) (rejection), an exponential
    truncated to [0, z*] (inverse CDF), z_max, or a uniform on [0, z_max). Thrun Table 6.1.
    """
    zs = np.clip(np.asarray(zstar_m, dtype=np.float64).reshape(-1), 0.0, range_max_m)
    n = zs.size
    w = np.array(params.weights())
    comp = np.searchsorted(np.cumsum(w), rng.random(n) * w.sum(), side="right")
    comp = np.minimum(comp, 3)
    out = np.empty(n)
    hit = np.flatnonzero(comp == 0)
    draw = zs[hit] + params.sigma_hit_m * rng.standard_normal(hit.size)
    bad = np.flatnonzero((draw < 0.0) | (draw >= range_max_m))
    while bad.size:
        draw[bad] = zs[hit[bad]] + params.sigma_hit_m * rng.standard_normal(bad.size)
        bad = bad[(draw[bad] < 0.0) | (draw[bad] >= range_max_m)]
    out[hit] = draw
    short = np.flatnonzero(comp == 1)
    lam = params.lambda_short_per_m
    u = rng.random(short.size)
    out[short] = -np.log1p(u * np.expm1(-lam * zs[short])) / lam
    out[comp == 2] = range_max_m
    rand = np.flatnonzero(comp == 3)
    out[rand] = rng.random(rand.size) * range_max_m
    return out


# ---------------------------------------------------------------------------------------------
# The model next to the data: p(z | z*) for a window of expected ranges
# ---------------------------------------------------------------------------------------------


def beam_component_densities(
    z_m: F64, zstar_m: F64, params: BeamIntrinsics, range_max_m: float
) -> F64:
    """Return float64 (3, G): weighted hit, short, rand densities (1/m) on a grid z (G,).

    Averaged over the expected ranges z* (K,) (one value: p(z | z*) itself); readings at or
    beyond range_max have density 0 (the max component is a point mass of weight z_max).
    """
    z = np.asarray(z_m, dtype=np.float64).reshape(1, -1)
    zs = np.clip(np.asarray(zstar_m, dtype=np.float64).reshape(-1, 1), 0.0, range_max_m)
    sig = params.sigma_hit_m
    lam = params.lambda_short_per_m
    inside = (z >= 0.0) & (z < range_max_m)
    s2 = sig * _SQRT2
    mass = np.array(
        [0.5 * (math.erf((range_max_m - v) / s2) - math.erf(-v / s2)) for v in zs[:, 0]]
    ).reshape(-1, 1)
    hit = np.exp(-0.5 * ((z - zs) / sig) ** 2) * _INV_SQRT_2PI / (sig * np.maximum(mass, 1e-300))
    denom = -np.expm1(-lam * zs)
    with np.errstate(divide="ignore", invalid="ignore"):
        short = np.where((z <= zs) & (denom > 0), lam * np.exp(-lam * z) / denom, 0.0)
    out = np.stack([
        params.z_hit * np.where(inside, hit, 0.0).mean(axis=0),
        params.z_short * np.where(inside, short, 0.0).mean(axis=0),
        np.where(inside[0], params.z_rand / range_max_m, 0.0),
    ])  # fmt: skip
    return out


@dataclass(frozen=True)
class ModelSlice:
    """The beam model next to the data for expected ranges near one z*.

    - ``z_star_m``, ``half_width_m``: the window [z* - w, z* + w] of expected ranges (m).
    - ``z_m``: float64 (G,) grid over [0, range_max_m) where the densities are evaluated.
    - ``hit``, ``short``, ``rand``: float64 (G,) weighted component densities (1/m),
      averaged over the expected ranges of the window's readings (at z* itself when there are
      none); ``max_mass``: the max-range point mass (probability, weight z_max).
    - ``readings_m``: float64 (n,) measured ranges whose expected range is in the window.
    - ``range_max_m``: z_max (m); ``params``: the model drawn.
    """

    z_star_m: float
    half_width_m: float
    z_m: F64
    hit: F64
    short: F64
    rand: F64
    max_mass: float
    readings_m: F64
    range_max_m: float
    params: BeamIntrinsics

    @property
    def total(self) -> F64:
        """Return float64 (G,) the model density below range_max (1/m)."""
        out: F64 = self.hit + self.short + self.rand
        return out

    @property
    def n_readings(self) -> int:
        """Return the number of readings in the window."""
        return int(self.readings_m.shape[0])

    @property
    def max_fraction(self) -> float:
        """Return the share of the window's readings at max range (nan without readings)."""
        if self.n_readings == 0:
            return float("nan")
        return float(np.mean(self.readings_m >= self.range_max_m))

    def histogram(self, edges_m: F64) -> F64:
        """Return float64 (H,) density (1/m) of the readings below range_max in bins (H + 1,).

        Normalized by all readings of the window (max readings included), so that it sums
        with the max fraction to one, as the model's densities do with its point mass.
        """
        e = np.asarray(edges_m, dtype=np.float64)
        r = self.readings_m[self.readings_m < self.range_max_m]
        counts, _ = np.histogram(r, bins=e)
        n = max(self.n_readings, 1)
        out: F64 = counts / (n * np.diff(e))
        return out


def model_slice(
    params: BeamIntrinsics,
    range_max_m: float,
    z_star_m: float,
    z_m: F64,
    readings_z_m: F64 | None = None,
    readings_zstar_m: F64 | None = None,
    half_width_m: float | None = None,
    max_average: int = 400,
) -> ModelSlice:
    """Return the model for z* and the readings z (n,) whose expected ranges (n,) are near it.

    The window half-width defaults to max(0.15 m, 2.5% of z*). The model is averaged over at
    most ``max_average`` of the window's expected ranges (evenly spaced in sorted order).
    """
    w = half_width_m if half_width_m is not None else max(0.15, 0.025 * z_star_m)
    readings = np.zeros(0)
    zs_avg = np.array([z_star_m], dtype=np.float64)
    if readings_z_m is not None and readings_zstar_m is not None:
        zr = np.asarray(readings_z_m, dtype=np.float64).reshape(-1)
        zsr = np.asarray(readings_zstar_m, dtype=np.float64).reshape(-1)
        sel = np.abs(zsr - z_star_m) <= w
        readings = zr[sel]
        if readings.size:
            srt = np.sort(zsr[sel])
            pick = np.linspace(0, srt.size - 1, min(max_average, srt.size)).round()
            zs_avg = srt[pick.astype(np.int64)]
    dens = beam_component_densities(z_m, zs_avg, params, range_max_m)
    return ModelSlice(
        z_star_m=float(z_star_m), half_width_m=float(w),
        z_m=np.asarray(z_m, dtype=np.float64), hit=dens[0], short=dens[1], rand=dens[2],
        max_mass=params.z_max, readings_m=readings, range_max_m=float(range_max_m),
        params=params,
    )  # fmt: skip


# ---------------------------------------------------------------------------------------------
# Odometry noise: residuals and maximum likelihood of the alphas
# ---------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class MotionResiduals:
    """Odometry deltas and residuals per motion segment, float64 (M,) each (Thrun 5.5/5.6).

    ``rot1_rad``, ``trans_m``, ``rot2_rad``: the odometry's rot1-trans-rot2 motion;
    ``e_rot1_rad``, ``e_trans_m``, ``e_rot2_rad``: odometry minus trajectory motion;
    ``split``: bool (M,), the translation is long enough (both) for rot1 and rot2 to be
    observed separately; ``start``, ``stop``: int64 (M,) scan indices of each segment.
    """

    rot1_rad: F64
    trans_m: F64
    rot2_rad: F64
    e_rot1_rad: F64
    e_trans_m: F64
    e_rot2_rad: F64
    split: B1
    start: I64
    stop: I64

    def __len__(self) -> int:
        return int(self.trans_m.shape[0])


@dataclass(frozen=True)
class AlphaFit:
    """Outcome of :func:`fit_motion_alphas`.

    - ``params``: ``base`` OdometryMotionParams with the ML alphas (Thrun Table 5.6, SI).
    - ``floor_rot_rad2``, ``floor_trans_m2``: constant variance per residual absorbing the
      trajectory's own noise (0 unless fitted); not part of the motion model.
    - ``log_likelihood``: of the residuals at the optimum (nats); ``iterations``;
      ``n_segments``: motion segments used.
    """

    params: OdometryMotionParams
    floor_rot_rad2: float
    floor_trans_m2: float
    log_likelihood: float
    iterations: int
    n_segments: int
    n_outliers_rot: int = 0
    n_outliers_trans: int = 0


@njit(cache=True)
def _gate_indices(odom: F64, min_d: float, min_a: float) -> I64:
    """Return int64 indices of the scans where the filter's motion gate lets an update through."""
    s = odom.shape[0]
    out = np.empty(s, dtype=np.int64)
    if s == 0:
        return out[:0]
    out[0] = 0
    k = 1
    ref = 0
    for i in range(1, s):
        _, trans, _ = odometry_delta(odom[ref], odom[i])
        dth = abs(wrap_angle(odom[i, 2] - odom[ref, 2]))
        if trans >= min_d or dth >= min_a:
            out[k] = i
            k += 1
            ref = i
    return out[:k]


def motion_segments(
    odom: F64, valid: B1 | None = None, params: OdometryMotionParams | None = None
) -> tuple[I64, I64]:
    """Return (start, stop) int64 (M,) scan indices of the filter's update segments.

    The motion gate of ``params`` (update_min_d_m / update_min_a_rad) composes odometry
    (S, 3) across scans from scan 0 until the robot has moved, as
    ``mcl.filter.ParticleFilter.update`` does, so the segments end on the scans the filter
    updated on. Only segments whose both ends are ``valid`` (bool (S,); default all) are kept.
    """
    p = params if params is not None else OdometryMotionParams()
    od = np.ascontiguousarray(odom, dtype=np.float64)
    idx = _gate_indices(od, p.update_min_d_m, p.update_min_a_rad)
    start, stop = idx[:-1], idx[1:]
    if valid is not None:
        ok = np.asarray(valid, dtype=bool)
        keep = ok[start] & ok[stop]
        start, stop = start[keep], stop[keep]
    return start.astype(np.int64), stop.astype(np.int64)


@njit(cache=True)
def _deltas(poses: F64, start: I64, stop: I64) -> F64:
    """Return float64 (M, 3) rot1, trans, rot2 from poses[start] to poses[stop]."""
    m = start.shape[0]
    out = np.empty((m, 3))
    for k in range(m):
        r1, t, r2 = odometry_delta(poses[start[k]], poses[stop[k]])
        out[k, 0] = r1
        out[k, 1] = t
        out[k, 2] = r2
    return out


def motion_residuals(
    odom: F64, pose: F64, start: I64, stop: I64, bearing_min_trans_m: float = math.inf
) -> MotionResiduals:
    """Return the residuals of odometry (S, 3) against trajectory poses (S, 3) per segment.

    Residuals are odometry minus trajectory rot1, trans, rot2 (angles wrapped), with the
    trajectory's motion read as reversed (rot1 + pi, -trans, rot2 - pi) where that gives the
    smaller rotation residuals; a segment is ``split`` when both translations are at least
    ``bearing_min_trans_m``. By default none is: a trajectory estimated by a filter jitters by
    centimetres, which turns the bearing of a 5 cm step (rot1 against rot2) into noise, while
    their sum (the heading change) stays sharp; ground-truth trajectories may split.
    """
    od = np.ascontiguousarray(odom, dtype=np.float64)
    ps = np.ascontiguousarray(pose, dtype=np.float64)
    a = np.ascontiguousarray(start, dtype=np.int64)
    b = np.ascontiguousarray(stop, dtype=np.int64)
    u = _deltas(od, a, b)
    x = _deltas(ps, a, b)
    split = (u[:, 1] >= bearing_min_trans_m) & (x[:, 1] >= bearing_min_trans_m)
    # A pose change (rot1, trans, rot2) is also (rot1 + pi, -trans, rot2 - pi): the noise may
    # have reversed a short translation. Take the reading with the smaller rotation residuals.
    e1, e3 = _wrap(u[:, 0] - x[:, 0]), _wrap(u[:, 2] - x[:, 2])
    f1, f3 = _wrap(u[:, 0] - x[:, 0] - np.pi), _wrap(u[:, 2] - x[:, 2] + np.pi)
    flip = np.abs(f1) + np.abs(f3) < np.abs(e1) + np.abs(e3)
    return MotionResiduals(
        rot1_rad=u[:, 0], trans_m=u[:, 1], rot2_rad=u[:, 2],
        e_rot1_rad=np.where(flip, f1, e1), e_trans_m=u[:, 1] - np.where(flip, -x[:, 1], x[:, 1]),
        e_rot2_rad=np.where(flip, f3, e3), split=split, start=a, stop=b,
    )  # fmt: skip


def _fold(r: F64) -> F64:
    """Return min(|r|, pi - |r|) of wrapped angles (mcl.motion._min_turn, vectorized)."""
    a = np.abs((r + np.pi) % (2.0 * np.pi) - np.pi)
    return np.minimum(a, np.pi - a)


def _design(res: MotionResiduals, fit_floor: bool) -> tuple[F64, F64, F64, F64]:
    """Return (y_rot, X_rot, y_trans, X_trans): residuals and variance regressors.

    Rotation rows: [r^2, t^2 (, 1)] per split rot1/rot2, [r1^2 + r2^2, 2 t^2 (, 2)] for the
    combined rotation of an unsplit segment. Translation rows: [t^2, r1^2 + r2^2 (, 1)].
    """
    r1 = _fold(res.rot1_rad) ** 2
    r2 = _fold(res.rot2_rad) ** 2
    t2 = res.trans_m**2
    s = res.split
    y_rot = np.concatenate([res.e_rot1_rad[s], res.e_rot2_rad[s],
                            _wrap(res.e_rot1_rad[~s] + res.e_rot2_rad[~s])])  # fmt: skip
    cols = [
        np.concatenate([r1[s], r2[s], r1[~s] + r2[~s]]),
        np.concatenate([t2[s], t2[s], 2.0 * t2[~s]]),
    ]
    if fit_floor:
        cols.append(np.concatenate([np.ones(2 * int(s.sum())), np.full(int((~s).sum()), 2.0)]))
    x_rot = np.stack(cols, axis=1)
    cols_t = [t2, r1 + r2] + ([np.ones_like(t2)] if fit_floor else [])
    return y_rot, x_rot, res.e_trans_m.copy(), np.stack(cols_t, axis=1)


def _wrap(a: F64) -> F64:
    """Return angles (any shape) wrapped to [-pi, pi)."""
    out: F64 = (a + np.pi) % (2.0 * np.pi) - np.pi
    return out


def _gauss_ll(y2: F64, v: F64) -> float:
    """Return sum log N(y; 0, v) given y^2 and variances v."""
    return float(-0.5 * np.sum(np.log(2.0 * np.pi * v) + y2 / v))


def _nnls_small(a: F64, b: F64) -> F64:
    """Return argmin ||a theta - b|| over theta >= 0 for a few columns (active-set search)."""
    p = a.shape[1]
    best = np.zeros(p)
    best_r = float(np.sum(b * b))
    for mask in range(1, 1 << p):
        cols = [j for j in range(p) if mask >> j & 1]
        sol, *_ = np.linalg.lstsq(a[:, cols], b, rcond=None)
        if np.any(sol < 0):
            continue
        theta = np.zeros(p)
        theta[cols] = sol
        r = float(np.sum((a @ theta - b) ** 2))
        if r < best_r:
            best, best_r = theta, r
    return best


def _fit_variance_components(
    y: F64, x: F64, min_var: float, max_iterations: int, tol: float
) -> tuple[F64, float, int]:
    """Return (theta >= 0, log-lik, iterations) maximizing sum log N(y_j; 0, x_j . theta).

    Fisher scoring: each step is the non-negative weighted least squares fit of y^2 on x with
    weights 1 / v^2 at the current variances, followed by a backtracking line search so that
    the log-likelihood never decreases.
    """
    y2 = y * y
    if y.size == 0:
        return np.zeros(x.shape[1]), 0.0, 0
    scale = np.maximum(np.abs(x).max(axis=0), 1e-300)
    xs = x / scale  # well-conditioned columns; theta is scaled back at the end
    theta = _nnls_small(xs, y2)
    theta = np.maximum(theta, 1e-6 * max(float(y2.mean()), min_var))

    def ll(th: F64) -> float:
        return _gauss_ll(y2, np.maximum(xs @ th, min_var))

    cur = ll(theta)
    it = 0
    while it < max_iterations:
        it += 1
        v = np.maximum(xs @ theta, min_var)
        w = 1.0 / v
        prop = _nnls_small(xs * w[:, None], y2 * w)
        step = 1.0
        new_ll = ll(prop)
        while new_ll < cur and step > 1e-6:
            step *= 0.5
            new_ll = ll(theta + step * (prop - theta))
        if new_ll < cur:
            break
        new_theta = theta + step * (prop - theta)
        done = new_ll - cur <= tol * max(1.0, abs(cur))
        theta, cur = new_theta, new_ll
        if done:
            break
    return theta / scale, cur, it


def _fit_clipped(
    y: F64, x: F64, min_var: float, max_iterations: int, tol: float, outlier_sigma: float
) -> tuple[F64, float, int, int]:
    """Return (theta, log-lik, iterations, outliers): the fit without rows beyond k sigma.

    Refits until the set of rows with |y| <= outlier_sigma * sqrt(x . theta) is stable (at
    most 20 rounds); inf keeps every row.
    """
    keep = np.ones(y.shape[0], dtype=bool)
    theta, ll, it = _fit_variance_components(y, x, min_var, max_iterations, tol)
    for _ in range(20):
        if not math.isfinite(outlier_sigma):
            break
        v = np.maximum(x @ theta, min_var)
        new_keep = y * y <= outlier_sigma**2 * v
        if np.array_equal(new_keep, keep) or not new_keep.any():
            break
        keep = new_keep
        theta, ll, k = _fit_variance_components(y[keep], x[keep], min_var, max_iterations, tol)
        it += k
    return theta, ll, it, int((~keep).sum())


def fit_motion_alphas(
    res: MotionResiduals,
    base: OdometryMotionParams | None = None,
    *,
    fit_floor: bool = False,
    outlier_sigma: float = 4.0,
    max_iterations: int = 500,
    tolerance: float = 1e-12,
    min_var: float = 1e-14,
) -> AlphaFit:
    """Return the ML alphas (Thrun Table 5.6, motion.py's variances) of motion residuals.

    The rotation alphas (alpha1, alpha2) and the translation alphas (alpha3, alpha4) separate
    into two independent variance-component problems; with ``fit_floor`` each also gets a
    constant variance (the trajectory's own noise), reported but not part of the model.
    Residuals beyond ``outlier_sigma`` standard deviations of the fit (a filter estimate that
    jumped) are left out and the fit repeated (a 4-sigma cut biases Gaussian variances by
    about 0.1%).
    """
    b = base if base is not None else OdometryMotionParams()
    if len(res) == 0:
        raise ValueError("no motion segments to fit")
    y_r, x_r, y_t, x_t = _design(res, fit_floor)
    th_r, ll_r, it_r, out_r = _fit_clipped(
        y_r, x_r, min_var, max_iterations, tolerance, outlier_sigma
    )
    th_t, ll_t, it_t, out_t = _fit_clipped(
        y_t, x_t, min_var, max_iterations, tolerance, outlier_sigma
    )
    params = OdometryMotionParams(
        alpha1=float(th_r[0]), alpha2=float(th_r[1]), alpha3=float(th_t[0]),
        alpha4=float(th_t[1]), update_min_d_m=b.update_min_d_m,
        update_min_a_rad=b.update_min_a_rad,
    )  # fmt: skip
    return AlphaFit(
        params=params,
        floor_rot_rad2=float(th_r[2]) if fit_floor else 0.0,
        floor_trans_m2=float(th_t[2]) if fit_floor else 0.0,
        log_likelihood=ll_r + ll_t,
        iterations=max(it_r, it_t),
        n_segments=len(res),
        n_outliers_rot=out_r,
        n_outliers_trans=out_t,
    )


def sample_motion_residuals(
    odom: F64, start: I64, stop: I64, params: OdometryMotionParams, rng: np.random.Generator
) -> F64:
    """Return float64 (M, 3) rot1, trans, rot2 of true motions drawn for odometry segments.

    The draw is that of :func:`mcl.motion.sample_odometry_motion`: hat = odometry delta minus
    Gaussian noise with motion.py's variances. For tests and benchmarks of the alpha fit.
    """
    u = _deltas(np.ascontiguousarray(odom, dtype=np.float64), start, stop)
    r1 = _fold(u[:, 0])
    r2 = _fold(u[:, 2])
    t = u[:, 1]
    a1, a2, a3, a4 = params.as_array()
    sd = np.stack(
        [
            np.sqrt(a1 * r1**2 + a2 * t**2),
            np.sqrt(a3 * t**2 + a4 * (r1**2 + r2**2)),
            np.sqrt(a1 * r2**2 + a2 * t**2),
        ],
        axis=1,
    )
    out: F64 = u - sd * rng.standard_normal(u.shape)
    return out
