"""Laser sensor models behind one interface: the beam model and the likelihood field.

Both follow Probabilistic Robotics (Thrun, Burgard, Fox 2005): the beam model of Table 6.1
(Gaussian hit truncated to [0, z_max], exponential short, max-range point mass, uniform) and
the likelihood field of Table 6.3. Beams are combined as a tempered sum of log-likelihoods,
``tempering * sum_k log p(z_k | x)``, over every ``beam_step``-th beam.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Protocol

import numpy as np
from numba import njit, prange

from mcl.raycast import prefetch_bins
from mcl.types import F32, F64


@dataclass(frozen=True)
class BeamModelParams:
    """Four-part beam model (Thrun Table 6.1) and how beams are combined.

    - ``z_hit``, ``z_short``, ``z_max``, ``z_rand``: mixture weights (normalized on use).
    - ``sigma_hit_m``: standard deviation of the hit Gaussian, metres ("sigma_hit"), used once
      the filter has converged (tracking).
    - ``sigma_hit_global_m``: the hit Gaussian's std while the filter has not converged: a
      broad model during global localization, a sharp one for tracking (coarse-to-fine
      annealing, as in Gall et al. 2007's annealed particle filter). Equal to sigma_hit_m: off.
    - ``lambda_short_per_m``: rate of the short-reading exponential, 1/m ("lambda_short").
    - ``beam_step``: use every ``beam_step``-th beam (1 = all).
    - ``tempering``: exponent applied to the product of beam likelihoods (1 = plain Bayes;
      smaller flattens the posterior so one ambiguous scan cannot collapse the cloud).
    - ``table_resolution_m``: bin width of the tabulated log p(z | z*) used by the fast path.

    The defaults are the median, rounded, of what ``mcl calibrate`` (EM, Table 6.2) learned on
    the five Wean logs (README, Calibration): z_hit 0.88, z_short 0.005, z_max 0.02, z_rand
    0.09, sigma_hit 0.52 m. EM drove lambda_short to its floor on four logs (hardly any
    reading falls short there), so it keeps the hand-set 0.1 1/m; with z_short 0.005 it
    barely matters. The hand-set model it replaced (0.7 / 0.1 / 0.05 / 0.15, 0.5 m) left the
    seeds of robotdata2 and robotdata3 in two aliased paths (16 and 15 of 20 agreeing); each
    log's calibrated model made all 20 agree.
    """

    z_hit: float = 0.88
    z_short: float = 0.005
    z_max: float = 0.02
    z_rand: float = 0.09
    sigma_hit_m: float = 0.52
    sigma_hit_global_m: float = 0.52
    lambda_short_per_m: float = 0.1
    beam_step: int = 2
    tempering: float = 0.1
    table_resolution_m: float = 0.04

    def __post_init__(self) -> None:
        w = (self.z_hit, self.z_short, self.z_max, self.z_rand)
        if min(w) < 0 or sum(w) <= 0:
            raise ValueError(f"mixture weights must be >= 0 with a positive sum, got {w}")
        if self.z_rand <= 0:
            raise ValueError("z_rand must be > 0 so that no reading has zero likelihood")
        if min(self.sigma_hit_m, self.sigma_hit_global_m, self.lambda_short_per_m) <= 0:
            raise ValueError("sigma_hit_m, sigma_hit_global_m and lambda_short_per_m must be > 0")
        if self.beam_step < 1 or not self.tempering > 0 or not self.table_resolution_m > 0:
            raise ValueError("beam_step >= 1, tempering > 0, table_resolution_m > 0 required")

    def weights(self) -> tuple[float, float, float, float]:
        """Return the normalized mixture weights (z_hit, z_short, z_max, z_rand)."""
        s = self.z_hit + self.z_short + self.z_max + self.z_rand
        return (self.z_hit / s, self.z_short / s, self.z_max / s, self.z_rand / s)


@dataclass(frozen=True)
class LikelihoodFieldParams:
    """Likelihood-field (end-point) model, Thrun Table 6.3.

    - ``z_hit``, ``z_rand``: mixture weights (normalized on use).
    - ``sigma_hit_m``: std of the Gaussian on the end point's distance to the nearest obstacle, m.
    - ``max_distance_m``: distances beyond this are clamped (AMCL's laser_likelihood_max_dist).
    - ``beam_step``, ``tempering``: as for the beam model. Max-range readings are skipped.
    """

    z_hit: float = 0.9
    z_rand: float = 0.1
    sigma_hit_m: float = 0.2
    max_distance_m: float = 2.0
    beam_step: int = 2
    tempering: float = 0.1

    def __post_init__(self) -> None:
        if self.z_hit < 0 or self.z_rand <= 0:
            raise ValueError("z_hit >= 0 and z_rand > 0 required")
        if not self.sigma_hit_m > 0 or self.beam_step < 1 or not self.tempering > 0:
            raise ValueError("sigma_hit_m > 0, beam_step >= 1, tempering > 0 required")


def beam_probability(z_m: F64, zstar_m: F64, params: BeamModelParams, range_max_m: float) -> F64:
    """Return p(z | z*) of the beam model (Thrun Table 6.1) for broadcastable arrays, in 1/m.

    The max-range component is a point mass: it adds ``z_max`` (not a density) where
    z >= range_max_m. The hit Gaussian is truncated to [0, range_max_m] and renormalized.
    """
    from math import erf

    zh, zs, zm, zr = params.weights()
    sig = params.sigma_hit_m
    lam = params.lambda_short_per_m
    z = np.asarray(z_m, dtype=np.float64)
    zs_ = np.minimum(np.asarray(zstar_m, dtype=np.float64), range_max_m)
    z, zs_ = np.broadcast_arrays(z, zs_)
    # The truncation constant depends on z* only: evaluate erf once per distinct z*.
    uz, inv = np.unique(zs_, return_inverse=True)
    s2 = sig * math.sqrt(2.0)
    mass = np.array([0.5 * (erf((range_max_m - v) / s2) - erf(-v / s2)) for v in uz.tolist()])
    eta = (1.0 / np.maximum(mass, 1e-300))[inv].reshape(zs_.shape)
    inside = (z >= 0) & (z <= range_max_m)
    p_hit = np.where(
        inside, eta * np.exp(-0.5 * ((z - zs_) / sig) ** 2) / (sig * math.sqrt(2 * math.pi)), 0.0
    )
    denom = 1.0 - np.exp(-lam * zs_)
    with np.errstate(divide="ignore", invalid="ignore"):
        p_short = np.where(
            (z >= 0) & (z <= zs_) & (denom > 0), lam * np.exp(-lam * z) / denom, 0.0
        )
    p_max = (z >= range_max_m).astype(np.float64)
    p_rand = np.where((z >= 0) & (z < range_max_m), 1.0 / range_max_m, 0.0)
    out: F64 = zh * p_hit + zs * p_short + zm * p_max + zr * p_rand
    return out


@dataclass(frozen=True)
class BeamTable:
    """Tabulated log p(z | z*): ``log_p`` float32 (n_bins, n_bins) indexed [z bin, z* bin].

    Bin ``k`` is centred on ``k * resolution_m``; the last z bin stands for max-range readings.
    """

    log_p: F32
    resolution_m: float
    range_max_m: float

    @property
    def n_bins(self) -> int:
        """Return the number of bins along each axis."""
        return int(self.log_p.shape[0])

    def z_bins(self, ranges_m: F32 | F64) -> np.ndarray:
        """Return int32 z-bin indices (B,) of measured ranges; max readings map to the last bin."""
        r = np.asarray(ranges_m, dtype=np.float64)
        b = np.floor(r / self.resolution_m + 0.5).astype(np.int64)
        b = np.clip(b, 0, self.n_bins - 2)
        b[r >= self.range_max_m] = self.n_bins - 1
        out: np.ndarray = b.astype(np.int32)
        return out


def build_beam_table(params: BeamModelParams, range_max_m: float) -> BeamTable:
    """Tabulate log p(z | z*) of the beam model on a (n_bins, n_bins) grid (Thrun Table 6.1)."""
    from math import erf

    q = params.table_resolution_m
    n_regular = int(math.floor(range_max_m / q + 0.5)) + 1
    n = n_regular + 1
    zstar = np.minimum(np.arange(n, dtype=np.float64) * q, range_max_m)
    s2 = params.sigma_hit_m * math.sqrt(2.0)
    # Truncation constant of the hit Gaussian on [0, z_max], per z* (erf once per column).
    mass = np.array([0.5 * (erf((range_max_m - v) / s2) - erf(-v / s2)) for v in zstar.tolist()])
    eta = 1.0 / np.maximum(mass, 1e-300)
    zh, zs, zm, zr = params.weights()
    log_p = _beam_table_kernel(
        zstar, eta, q, float(range_max_m), zh, zs, zm, zr, params.sigma_hit_m,
        params.lambda_short_per_m,
    )  # fmt: skip
    return BeamTable(log_p, q, float(range_max_m))


@njit(cache=True, parallel=True)
def _beam_table_kernel(
    zstar: F64, eta: F64, q: float, z_max: float, zh: float, zs: float, zm: float, zr: float,
    sigma: float, lam: float,
) -> F32:
    """Return float32 (n, n) log p(z | z*): rows are z bins (the last one: max readings)."""
    n = zstar.shape[0]
    out = np.empty((n, n), dtype=np.float32)
    norm = 1.0 / (sigma * math.sqrt(2.0 * math.pi))
    for r in prange(n):
        is_max = r == n - 1
        z = z_max if is_max else min(r * q, z_max - 1e-9)
        for c in range(n):
            zs_ = zstar[c]
            d = (z - zs_) / sigma
            p = zh * eta[c] * norm * math.exp(-0.5 * d * d)
            if z <= zs_:
                denom = 1.0 - math.exp(-lam * zs_)
                if denom > 0.0:
                    p += zs * lam * math.exp(-lam * z) / denom
            if is_max:
                p += zm
            else:
                p += zr / z_max
            out[r, c] = math.log(p)
    return out


@njit(cache=True)
def laser_pose(x: float, y: float, theta: float, offset: F64) -> tuple[float, float, float]:
    """Return the laser pose (x_m, y_m, theta_rad) of a robot pose with laser ``offset`` (3,)."""
    c = math.cos(theta)
    s = math.sin(theta)
    return (x + c * offset[0] - s * offset[1], y + s * offset[0] + c * offset[1], theta + offset[2])


_PREFETCH_AHEAD = 2  # particles: fetch a later particle's table row while scoring this one
_CHUNK = 16  # particles per parallel task of the fused beam kernel


@njit(cache=True)
def _z_bin_of_cm(inv_q_cm: np.float32, max_bin: int) -> np.ndarray:
    """Return int32 (L + 1,) z* bins of ranges 0..L cm; every range >= L cm is in bin ``max_bin``.

    Entry c is ``min(int(c * inv_q_cm + 0.5), max_bin)`` in the same float arithmetic as a
    direct conversion (bit-identical bins); L is the first range in the last bin, so the table
    stays small (8 k entries at 4 cm bins and 82 m) whatever the dtype's range.
    """
    out = np.empty(65536, dtype=np.int32)
    n = 65536
    for c in range(65536):
        zb = int(np.uint16(c) * inv_q_cm + 0.5)  # uint16 * float32: the old kernel's arithmetic
        if zb >= max_bin:
            out[c] = max_bin
            n = c + 1
            break
        out[c] = zb
    return out[:n]


@njit(cache=True, parallel=True)  # no fastmath: reassociated sums differed fresh vs cached
def beam_loglik_range_table(
    x: F64,
    y: F64,
    theta: F64,
    offset: F64,
    angle_min_rad: float,
    angle_increment_rad: float,
    beam_idx: np.ndarray,
    z_bins: np.ndarray,
    cell_index: np.ndarray,
    ranges_cm: np.ndarray,
    n_angles: int,
    resolution_m: float,
    origin_x_m: float,
    origin_y_m: float,
    log_p: F32,
    table_resolution_m: float,
    off_map_log_p: float,
    admissible: np.ndarray,
) -> F64:
    """Return the sum over beams of log p(z | z*) for N particles, z* from a range table.

    x, y, theta: (N,); beam_idx, z_bins: int (K,) used beams and their z bins; ranges_cm: uint16
    (n_free, n_angles) with rows from cell_index (nx, ny) (-1 = not free). A particle whose
    laser sits outside free space scores ``off_map_log_p`` per beam. Fused ray lookup + tabulated
    beam model (Thrun Table 6.1), one pass per particle. A particle whose own cell is not
    ``admissible`` (uint8 (nx, ny), same grid) scores ``off_map_log_p`` per beam as well.

    Speed without changing a bit of the result: the table row of every particle is found
    first, so that the scoring pass can prefetch a later particle's row (random rows of a
    large table otherwise stall on memory); each particle's angle bins are computed in one
    branch-free (vectorized) pass before its lookups; cm -> z* bin is a small lookup table.
    The per-particle sum runs over beams in order in float32, as before (no fastmath:
    reassociated sums compiled differently fresh and cached).
    """
    n = x.shape[0]
    k = beam_idx.shape[0]
    nx = cell_index.shape[0]
    ny = cell_index.shape[1]
    out = np.empty(n)
    bin_per_rad = n_angles / (2.0 * math.pi)
    inv_q_cm = np.float32(1.0 / (table_resolution_m * 100.0))
    n_cols = log_p.shape[1]
    zb_of_cm = _z_bin_of_cm(inv_q_cm, n_cols - 2)
    last_cm = zb_of_cm.shape[0] - 1
    # Beam offsets from the first beam in (fractional) bins, each in [0, n_angles), and the
    # start of each beam's z-bin row in the flat log_p.
    beam_bins = np.empty(k)
    row_start = np.empty(k, dtype=np.int64)
    for j in range(k):
        beam_bins[j] = (beam_idx[j] * angle_increment_rad * bin_per_rad) % n_angles
        row_start[j] = z_bins[j] * n_cols
    lo = beam_bins.min() if k > 0 else 0.0
    span = min(int(beam_bins.max() - lo) + 2, n_angles - 1) if k > 0 else 0
    lp = log_p.reshape(log_p.size)
    flat = ranges_cm.reshape(ranges_cm.size)
    # Pass 1: each particle's table row (-1: scores the floor) and first beam's angle in bins.
    rows = np.empty(n, dtype=np.int64)
    first_bin = np.empty(n)
    for i in prange(n):
        rows[i] = -1
        first_bin[i] = 0.0
        rx = int(math.floor((x[i] - origin_x_m) / resolution_m))
        ry = int(math.floor((y[i] - origin_y_m) / resolution_m))
        if not (0 <= rx < nx and 0 <= ry < ny and admissible[rx, ry]):
            continue
        lx, ly, lt = laser_pose(x[i], y[i], theta[i], offset)
        ix = int(math.floor((lx - origin_x_m) / resolution_m))
        iy = int(math.floor((ly - origin_y_m) / resolution_m))
        if 0 <= ix < nx and 0 <= iy < ny:
            rows[i] = cell_index[ix, iy]
        # Reduced to [0, n_angles) so that int() is floor below.
        a0 = (lt + angle_min_rad) * bin_per_rad
        first_bin[i] = a0 - math.floor(a0 / n_angles) * n_angles
    # Pass 2: score, a few particles per task (scratch per task). Per particle: its bins and
    # flat table positions first (independent, branch-free: vectorized), then the lookups.
    for c in prange((n + _CHUNK - 1) // _CHUNK):
        pos = np.empty(k, dtype=np.int64)
        for i in range(c * _CHUNK, min(n, (c + 1) * _CHUNK)):
            ahead = i + _PREFETCH_AHEAD
            if ahead < n and rows[ahead] >= 0:
                f = int(first_bin[ahead] + lo) % n_angles
                prefetch_bins(flat, rows[ahead] * n_angles, f, span, n_angles)
            row = rows[i]
            if row < 0:
                out[i] = off_map_log_p * k
                continue
            base = row * n_angles
            a0 = first_bin[i]
            for j in range(k):
                a = int(a0 + beam_bins[j] + 0.5)  # in [0, 2 n_angles]
                a = a - n_angles if a >= n_angles else a
                a = a - n_angles if a >= n_angles else a
                pos[j] = base + a
            s = np.float32(0.0)
            for j in range(k):
                cm = flat[pos[j]]
                s += lp[row_start[j] + zb_of_cm[cm if cm < last_cm else last_cm]]
            out[i] = s
    return out


@njit(cache=True, parallel=True)
def beam_loglik_expected(expected_m: F32, z_bins: np.ndarray, log_p: F32, q_m: float) -> F64:
    """Return the sum over beams of log p(z | z*) for expected ranges (N, K) and z bins (K,)."""
    n = expected_m.shape[0]
    k = expected_m.shape[1]
    max_bin = log_p.shape[1] - 2
    out = np.empty(n)
    for i in prange(n):
        s = 0.0
        for j in range(k):
            zb = int(expected_m[i, j] / q_m + 0.5)
            if zb > max_bin:
                zb = max_bin
            s += log_p[z_bins[j], zb]
        out[i] = s
    return out


@njit(cache=True, parallel=True)
def likelihood_field_loglik(
    x: F64,
    y: F64,
    theta: F64,
    offset: F64,
    beam_angles_rad: F64,
    ranges_m: F64,
    range_max_m: float,
    dist_m: F64,
    resolution_m: float,
    origin_x_m: float,
    origin_y_m: float,
    z_hit: float,
    z_rand: float,
    sigma_hit_m: float,
    max_distance_m: float,
) -> F64:
    """Return sum over beams of log(z_hit N(d; 0, sigma) + z_rand / z_max), Thrun Table 6.3.

    d is the distance (m) from each beam end point to the nearest obstacle, from ``dist_m``
    (nx, ny); end points off the map use ``max_distance_m``; max-range readings are skipped.
    """
    n = x.shape[0]
    k = beam_angles_rad.shape[0]
    nx = dist_m.shape[0]
    ny = dist_m.shape[1]
    norm = z_hit / (sigma_hit_m * math.sqrt(2.0 * math.pi))
    floor = z_rand / range_max_m
    inv2s2 = 0.5 / (sigma_hit_m * sigma_hit_m)
    out = np.empty(n)
    for i in prange(n):
        lx, ly, lt = laser_pose(x[i], y[i], theta[i], offset)
        s = 0.0
        for j in range(k):
            z = ranges_m[j]
            if z >= range_max_m:
                continue
            a = lt + beam_angles_rad[j]
            ex = lx + z * math.cos(a)
            ey = ly + z * math.sin(a)
            ix = int(math.floor((ex - origin_x_m) / resolution_m))
            iy = int(math.floor((ey - origin_y_m) / resolution_m))
            d = max_distance_m
            if 0 <= ix < nx and 0 <= iy < ny:
                d = min(dist_m[ix, iy], max_distance_m)
            s += math.log(norm * math.exp(-d * d * inv2s2) + floor)
        out[i] = s
    return out


@njit(cache=True, parallel=True)
def likelihood_field_table(
    dist_m: F64,
    range_max_m: float,
    z_hit: float,
    z_rand: float,
    sigma_hit_m: float,
    max_distance_m: float,
) -> F64:
    """Return float64 (nx, ny) per-cell log(z_hit N(d; 0, sigma) + z_rand / z_max), Thrun Table 6.3.

    d = min(dist_m[cell], max_distance_m), the cell's distance (m) to the nearest obstacle, as
    in :func:`likelihood_field_loglik` (same float64 arithmetic, so the same per-beam terms):
    the end-point model then costs one lookup per beam. Build once per map and parameters.
    """
    nx = dist_m.shape[0]
    ny = dist_m.shape[1]
    norm = z_hit / (sigma_hit_m * math.sqrt(2.0 * math.pi))
    floor = z_rand / range_max_m
    inv2s2 = 0.5 / (sigma_hit_m * sigma_hit_m)
    out = np.empty((nx, ny))
    for ix in prange(nx):
        for iy in range(ny):
            d = min(dist_m[ix, iy], max_distance_m)
            out[ix, iy] = math.log(norm * math.exp(-d * d * inv2s2) + floor)
    return out


@njit(cache=True)
def likelihood_field_off_map(
    range_max_m: float, z_hit: float, z_rand: float, sigma_hit_m: float, max_distance_m: float
) -> float:
    """Return the log-likelihood term of an end point off the map (d = max_distance_m)."""
    norm = z_hit / (sigma_hit_m * math.sqrt(2.0 * math.pi))
    inv2s2 = 0.5 / (sigma_hit_m * sigma_hit_m)
    d = max_distance_m
    return math.log(norm * math.exp(-d * d * inv2s2) + z_rand / range_max_m)


@njit(cache=True, parallel=True)
def likelihood_field_loglik_table(
    x: F64,
    y: F64,
    theta: F64,
    offset: F64,
    beam_angles_rad: F64,
    ranges_m: F64,
    range_max_m: float,
    log_p_cell: F64,
    off_map_log_p: float,
    resolution_m: float,
    origin_x_m: float,
    origin_y_m: float,
) -> F64:
    """Return the sum over beams of the end points' log p (Thrun Table 6.3) for N particles.

    ``log_p_cell`` is :func:`likelihood_field_table` (nx, ny); an end point off the map
    scores ``off_map_log_p`` (:func:`likelihood_field_off_map`); max-range readings are
    skipped. The same model as :func:`likelihood_field_loglik`, about 10x faster: no exp/log
    per beam (the per-cell terms are the same float64 values), and the beam direction is the
    laser heading's cos/sin rotated by the beam's precomputed cos/sin rather than cos/sin of
    the summed angle. So an end point within rounding (~1e-13 m) of a cell edge may land in
    the neighbouring cell; on 10.8 M robotdata1 end points none did and the sums were
    bit-identical, but that is not guaranteed.
    """
    n = x.shape[0]
    nx = log_p_cell.shape[0]
    ny = log_p_cell.shape[1]
    # The beams that count (not max range), with the cos/sin of their angle.
    k = 0
    for j in range(ranges_m.shape[0]):
        if ranges_m[j] < range_max_m:
            k += 1
    z = np.empty(k)
    bc = np.empty(k)
    bs = np.empty(k)
    k = 0
    for j in range(ranges_m.shape[0]):
        if ranges_m[j] < range_max_m:
            z[k] = ranges_m[j]
            bc[k] = math.cos(beam_angles_rad[j])
            bs[k] = math.sin(beam_angles_rad[j])
            k += 1
    inv_res = 1.0 / resolution_m
    flat = log_p_cell.reshape(nx * ny)
    out = np.empty(n)
    for i in prange(n):
        lx, ly, lt = laser_pose(x[i], y[i], theta[i], offset)
        c = math.cos(lt)
        s_ = math.sin(lt)
        fx = (lx - origin_x_m) * inv_res
        fy = (ly - origin_y_m) * inv_res
        acc = 0.0
        for j in range(k):
            zc = z[j] * inv_res
            ix = int(math.floor(fx + zc * (c * bc[j] - s_ * bs[j])))
            iy = int(math.floor(fy + zc * (s_ * bc[j] + c * bs[j])))
            if 0 <= ix < nx and 0 <= iy < ny:
                acc += flat[ix * ny + iy]
            else:
                acc += off_map_log_p
        out[i] = acc
    return out


@njit(cache=True)
def end_point_distances(
    pose: F64,
    offset: F64,
    beam_angles_rad: F64,
    ranges_m: F64,
    range_max_m: float,
    dist_m: F64,
    resolution_m: float,
    origin_x_m: float,
    origin_y_m: float,
) -> F64:
    """Return float64 (B,) distance (m) from each beam end point to the nearest obstacle.

    NaN for max-range readings; +inf for end points off the map.
    """
    lx, ly, lt = laser_pose(pose[0], pose[1], pose[2], offset)
    k = beam_angles_rad.shape[0]
    nx = dist_m.shape[0]
    ny = dist_m.shape[1]
    out = np.empty(k)
    for j in range(k):
        z = ranges_m[j]
        if z >= range_max_m:
            out[j] = np.nan
            continue
        a = lt + beam_angles_rad[j]
        ix = int(math.floor((lx + z * math.cos(a) - origin_x_m) / resolution_m))
        iy = int(math.floor((ly + z * math.sin(a) - origin_y_m) / resolution_m))
        if 0 <= ix < nx and 0 <= iy < ny:
            out[j] = dist_m[ix, iy]
        else:
            out[j] = np.inf
    return out


@njit(cache=True)
def end_point_near_mask(
    pose: F64,
    offset: F64,
    beam_angles_rad: F64,
    ranges_m: F64,
    range_max_m: float,
    occupied: np.ndarray,
    resolution_m: float,
    origin_x_m: float,
    origin_y_m: float,
    tolerance_m: float,
) -> np.ndarray:
    """Return int8 (B,): 1 where a beam's end point lies within tolerance_m of an occupied cell.

    0 where it does not (or lies off the map), -1 for max-range readings. The distance is
    exact: from the end point to the nearest occupied cell's square of the uint8 (nx, ny)
    grid, searched over the window of cells the tolerance can reach.
    """
    lx, ly, lt = laser_pose(pose[0], pose[1], pose[2], offset)
    nx = occupied.shape[0]
    ny = occupied.shape[1]
    w = int(math.ceil(tolerance_m / resolution_m))
    tol2 = tolerance_m * tolerance_m
    out = np.zeros(beam_angles_rad.shape[0], dtype=np.int8)
    for j in range(beam_angles_rad.shape[0]):
        z = ranges_m[j]
        if z >= range_max_m:
            out[j] = -1
            continue
        a = lt + beam_angles_rad[j]
        px = (lx + z * math.cos(a) - origin_x_m) / resolution_m
        py = (ly + z * math.sin(a) - origin_y_m) / resolution_m
        cx = int(math.floor(px))
        cy = int(math.floor(py))
        if not (0 <= cx < nx and 0 <= cy < ny):
            continue
        for ix in range(max(cx - w, 0), min(cx + w + 1, nx)):
            dx = max(ix - px, 0.0, px - (ix + 1)) * resolution_m
            for iy in range(max(cy - w, 0), min(cy + w + 1, ny)):
                if occupied[ix, iy]:
                    dy = max(iy - py, 0.0, py - (iy + 1)) * resolution_m
                    if dx * dx + dy * dy <= tol2:
                        out[j] = 1
                        break
            if out[j] == 1:
                break
    return out


class SensorModel(Protocol):
    """A laser sensor model: scores particles against one scan."""

    name: str

    def log_likelihood(
        self, x: F64, y: F64, theta: F64, ranges_m: F64, offset: F64, scan_geometry: ScanGeometry
    ) -> F64:
        """Return tempered log p(scan | particle) for N particles, float64 (N,)."""
        ...


@dataclass(frozen=True)
class ScanGeometry:
    """Beam layout of a scan: beam k at angle_min_rad + k * angle_increment_rad, n_beams beams."""

    angle_min_rad: float
    angle_increment_rad: float
    n_beams: int
    range_max_m: float

    def beam_angles_rad(self) -> F64:
        """Return float64 (n_beams,) beam angles in the laser frame."""
        out = np.asarray(
            self.angle_min_rad + self.angle_increment_rad * np.arange(self.n_beams), np.float64
        )
        return out
