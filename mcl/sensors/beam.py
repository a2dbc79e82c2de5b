"""The beam model of range finders (Thrun, Burgard & Fox 2005, Table 6.1) and its kernels.

A mixture of a Gaussian hit truncated to [0, z_max], an exponential short reading, a max-range
point mass and a uniform random reading. Beams are combined as a tempered sum of
log-likelihoods, ``tempering * sum_k log p(z_k | x)``, over ``n_beams_used`` beams spread over
the field of view (mcl.sensors.scan_geometry.beam_selection), invalid (NaN) readings skipped. The
fast path tabulates log p(z | z*) (:class:`BeamTable`) and, with a range table, fuses the ray
lookup and the model in one kernel (:func:`beam_loglik_range_table`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit, prange

from mcl.geometry import laser_pose
from mcl.params import param
from mcl.raycast.prefetch import prefetch_bins
from mcl.raycast.table import TABLE_MAX_RANGE_M
from mcl.types import F32, F64

__all__ = [
    "BeamModelParams",
    "BeamTable",
    "beam_loglik_expected",
    "beam_loglik_range_table",
    "beam_probability",
    "build_beam_table",
]


@dataclass(frozen=True)
class BeamModelParams:
    """Four-part beam model (Thrun Table 6.1) and how beams are combined.

    The defaults come from ``mcl calibrate`` (EM, Thrun Table 6.2) on the bundled logs
    (docs/experiments.md).
    """

    z_hit: float = param(
        0.88,
        "Weight of the hit Gaussian in the beam mixture (normalized with the others).",
        source="z_hit, Thrun Table 6.1",
    )
    z_short: float = param(
        0.005,
        "Weight of the short-reading exponential (unexpected obstacles).",
        source="z_short, Thrun Table 6.1",
    )
    z_max: float = param(
        0.02, "Weight of the max-range point mass (no return).", source="z_max, Thrun Table 6.1"
    )
    z_rand: float = param(
        0.09,
        "Weight of the uniform random-reading component (> 0).",
        source="z_rand, Thrun Table 6.1",
    )
    sigma_hit_m: float = param(
        0.52,
        "Standard deviation of the hit Gaussian, once the filter has converged (tracking).",
        unit="m",
        source="sigma_hit, Thrun Table 6.1",
    )
    sigma_hit_global_m: float = param(
        0.52,
        "Standard deviation of the hit Gaussian while the filter has not converged: a broad "
        "model during global localization, a sharp one for tracking; equal to sigma_hit_m: off.",
        unit="m",
        source="coarse-to-fine annealing, Gall et al. 2007",
    )
    lambda_short_per_m: float = param(
        0.1,
        "Rate of the short-reading exponential.",
        unit="1/m",
        source="lambda_short, Thrun Table 6.1",
    )
    n_beams_used: int = param(
        90,
        "Beams per scan used by the model, spread evenly over the field of view: every "
        "(n // n_beams_used)-th of a scan's n beams, from the first (at least n_beams_used "
        "of them; 0 = all beams). Invalid (NaN) readings among them are skipped.",
        unit="count",
    )
    tempering: float = param(
        0.1,
        "Exponent on the product of beam likelihoods (1 = plain Bayes; smaller flattens the "
        "posterior so one ambiguous scan cannot collapse the cloud).",
    )
    table_resolution_m: float = param(
        0.04, "Bin width of the tabulated log p(z | z*) of the fast path.", unit="m"
    )

    def __post_init__(self) -> None:
        w = (self.z_hit, self.z_short, self.z_max, self.z_rand)
        if min(w) < 0 or sum(w) <= 0:
            raise ValueError(f"mixture weights must be >= 0 with a positive sum, got {w}")
        if self.z_rand <= 0:
            raise ValueError("z_rand must be > 0 so that no reading has zero likelihood")
        if min(self.sigma_hit_m, self.sigma_hit_global_m, self.lambda_short_per_m) <= 0:
            raise ValueError("sigma_hit_m, sigma_hit_global_m and lambda_short_per_m must be > 0")
        if not all(math.isfinite(v) for v in (*w, self.sigma_hit_m, self.sigma_hit_global_m)):
            raise ValueError("mixture weights and sigmas must be finite")
        if not (math.isfinite(self.lambda_short_per_m) and math.isfinite(self.tempering)):
            raise ValueError("lambda_short_per_m and tempering must be finite")
        if self.n_beams_used < 0 or not self.tempering > 0 or not self.table_resolution_m >= 1e-3:
            raise ValueError(
                "n_beams_used >= 0, tempering > 0, table_resolution_m >= 0.001 m required"
            )

    def weights(self) -> tuple[float, float, float, float]:
        """Return the normalized mixture weights (z_hit, z_short, z_max, z_rand)."""
        s = self.z_hit + self.z_short + self.z_max + self.z_rand
        return (self.z_hit / s, self.z_short / s, self.z_max / s, self.z_rand / s)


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
        p_short = np.where((z >= 0) & (z <= zs_) & (denom > 0), lam * np.exp(-lam * z) / denom, 0.0)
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
        """Return int32 z-bin indices (B,) of measured ranges; max readings map to the last bin.

        Invalid (NaN) readings have no bin: skip them first (scan_geometry.valid_beams).
        """
        r = np.asarray(ranges_m, dtype=np.float64)
        if np.isnan(r).any():
            raise ValueError("NaN (invalid) readings have no z bin: skip them first")
        b = np.floor(r / self.resolution_m + 0.5).astype(np.int64)
        b = np.clip(b, 0, self.n_bins - 2)
        b[r >= self.range_max_m] = self.n_bins - 1
        out: np.ndarray = b.astype(np.int32)
        return out


def build_beam_table(params: BeamModelParams, range_max_m: float) -> BeamTable:
    """Tabulate log p(z | z*) of the beam model on a (n_bins, n_bins) grid (Thrun Table 6.1).

    The grid covers [0, range_max_m], the sensor's declared maximum (at most
    ``TABLE_MAX_RANGE_M``), never a reading: a reading beyond it falls in the max-range bin.
    """
    from math import erf

    if not 0.0 < range_max_m <= TABLE_MAX_RANGE_M:
        raise ValueError(
            f"range_max_m must be in (0, {TABLE_MAX_RANGE_M}] m, got {range_max_m}: the table is "
            "sized by the sensor's declared maximum; longer readings are max readings"
        )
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
    zstar: F64,
    eta: F64,
    q: float,
    z_max: float,
    zh: float,
    zs: float,
    zm: float,
    zr: float,
    sigma: float,
    lam: float,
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
