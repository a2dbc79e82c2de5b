"""Range-bearing measurements to known landmarks and their likelihood (Thrun Table 6.4).

The robot measures the range (and optionally the bearing) to landmarks whose positions and ids
are known (known correspondence). Each particle's weight is the product of one Gaussian per
measured landmark (Thrun, Burgard, Fox 2005, Table 6.4, ``landmark_model_known_correspondence``),
computed as a sum of log-likelihoods.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
from numba import njit, prange

from mcl.geometry import wrap_angle
from mcl.params import param
from mcl.particles import Particles
from mcl.types import F64, I64, Scan

if TYPE_CHECKING:
    from mcl.landmarks.map import LandmarkMap

__all__ = ["LandmarkModel", "LandmarkScan", "LandmarkSensorParams", "landmark_loglik"]


@dataclass(frozen=True)
class LandmarkScan(Scan):
    """One step's landmark measurements as a beamless ``Scan`` for ``ParticleFilter.update``.

    ``index`` int64 (K,) landmark positions in the LandmarkMap (not ids), ``range_m`` float64
    (K,), ``bearing_rad`` float64 (K,) (NaN: no bearing). ``ranges_m`` is empty (B = 0).
    """

    index: I64
    range_m: F64
    bearing_rad: F64

    @staticmethod
    def of(index: I64, range_m: F64, bearing_rad: F64) -> LandmarkScan:
        """Return the scan of measurements (K,) to the landmarks at ``index`` (K,)."""
        return LandmarkScan(
            np.zeros(0), np.zeros(3), np.ascontiguousarray(index, dtype=np.int64),
            np.ascontiguousarray(range_m, dtype=np.float64),
            np.ascontiguousarray(bearing_rad, dtype=np.float64),
        )  # fmt: skip


@dataclass(frozen=True)
class LandmarkSensorParams:
    """Gaussian range-bearing landmark model (Thrun Table 6.4, known correspondence)."""

    sigma_range_m: float = param(
        0.1, "Standard deviation of the range noise.", unit="m", source="sigma_r, Thrun Table 6.4"
    )
    sigma_bearing_rad: float = param(
        0.05, "Standard deviation of the bearing noise; used for measurements that carry a "
        "bearing when use_bearing.", unit="rad", source="sigma_phi, Thrun Table 6.4",
    )  # fmt: skip
    use_bearing: bool = param(
        True, "Score bearings where the measurement has them (false: ranges only).", unit="bool"
    )
    outside_free_penalty_nats: float = param(
        10.0, "Subtracted from the log-likelihood of a particle whose centre is not in a free "
        "cell of the map's grid (P(occupied) < free_max_occupancy), or is off the grid; 0 "
        "disables; no effect without a grid.", unit="nats",
    )  # fmt: skip
    free_max_occupancy: float = param(
        0.35, "A grid cell is free for the penalty when its P(occupied) is below this.",
        unit="probability 0..1",
    )  # fmt: skip
    tempering: float = param(
        1.0, "Exponent on the product of the landmark likelihoods (1 = plain Bayes).",
        unit="exponent",
    )  # fmt: skip

    def __post_init__(self) -> None:
        if not (self.sigma_range_m > 0 and self.sigma_bearing_rad > 0):
            raise ValueError("sigma_range_m and sigma_bearing_rad must be > 0")
        if not (self.outside_free_penalty_nats >= 0 and self.tempering > 0):
            raise ValueError("outside_free_penalty_nats >= 0 and tempering > 0 required")


@njit(cache=True, parallel=True)
def landmark_loglik(
    x: F64,
    y: F64,
    theta: F64,
    lx: F64,
    ly: F64,
    range_m: F64,
    bearing_rad: F64,
    sigma_range_m: float,
    sigma_bearing_rad: float,
    use_bearing: bool,
    free: np.ndarray,
    resolution_m: float,
    origin_x_m: float,
    origin_y_m: float,
    outside_penalty: float,
) -> F64:
    """Return sum_k log N(z_k; h_k(x_i), sigma^2) for particles (N,) and K measurements.

    ``lx``, ``ly`` (K,) are the measured landmarks' positions, ``range_m`` (K,) the ranges and
    ``bearing_rad`` (K,) the bearings (NaN: none); h is the range sqrt(dx^2 + dy^2) and the
    bearing atan2(dy, dx) - theta (wrapped). A particle whose cell in the uint8 (nx, ny)
    ``free`` mask is 0, or off it, loses ``outside_penalty`` nats (a (0, 0) mask: no check).
    """
    n = x.shape[0]
    k = lx.shape[0]
    out = np.empty(n)
    c_r = -math.log(sigma_range_m) - 0.5 * math.log(2.0 * math.pi)
    c_b = -math.log(sigma_bearing_rad) - 0.5 * math.log(2.0 * math.pi)
    inv_r = 1.0 / sigma_range_m
    inv_b = 1.0 / sigma_bearing_rad
    nx = free.shape[0]
    ny = free.shape[1]
    check = nx > 0 and ny > 0 and outside_penalty > 0.0
    for i in prange(n):
        s = 0.0
        for j in range(k):
            dx = lx[j] - x[i]
            dy = ly[j] - y[i]
            e = (range_m[j] - math.sqrt(dx * dx + dy * dy)) * inv_r
            s += c_r - 0.5 * e * e
            b = bearing_rad[j]
            if use_bearing and b == b:
                eb = wrap_angle(b - (math.atan2(dy, dx) - theta[i])) * inv_b
                s += c_b - 0.5 * eb * eb
        if check:
            cx = int(math.floor((x[i] - origin_x_m) / resolution_m))
            cy = int(math.floor((y[i] - origin_y_m) / resolution_m))
            if not (0 <= cx < nx and 0 <= cy < ny) or free[cx, cy] == 0:
                s -= outside_penalty
        out[i] = s
    return out


@dataclass
class LandmarkModel:
    """The landmark sensor model bound to a map (implements mcl.sensors.protocol.SensorModel)."""

    params: LandmarkSensorParams
    landmarks: LandmarkMap
    name: str = "landmarks"

    def __post_init__(self) -> None:
        g = self.landmarks.grid
        if g is None:
            self.free = np.zeros((0, 0), dtype=np.uint8)
            self.geometry = (1.0, 0.0, 0.0)
        else:
            mask = g.free_mask(self.params.free_max_occupancy)
            self.free = np.ascontiguousarray(mask, dtype=np.uint8)
            self.geometry = (g.resolution_m, g.origin_x_m, g.origin_y_m)

    def log_likelihood(self, particles: Particles, scan: Scan, converged: bool = True) -> F64:
        """Return tempering x sum_k log p(z_k | x) for N particles, float64 (N,).

        ``scan`` must be a LandmarkScan; measurements of unknown landmarks (index -1) are
        ignored; with no measurement every particle scores the same (0 plus any penalty).
        """
        if not isinstance(scan, LandmarkScan):
            raise TypeError("LandmarkModel needs a LandmarkScan")
        keep = scan.index >= 0
        idx = scan.index[keep]
        lm = self.landmarks
        p = particles
        res, ox, oy = self.geometry
        ll = landmark_loglik(
            p.x, p.y, p.theta, np.ascontiguousarray(lm.x_m[idx]),
            np.ascontiguousarray(lm.y_m[idx]), np.ascontiguousarray(scan.range_m[keep]),
            np.ascontiguousarray(scan.bearing_rad[keep]), self.params.sigma_range_m,
            self.params.sigma_bearing_rad, self.params.use_bearing, self.free, res, ox, oy,
            self.params.outside_free_penalty_nats,
        )  # fmt: skip
        out: F64 = self.params.tempering * ll
        return out

    def nats_per_measurement(self, scan: Scan) -> float:
        """Return 1 / (tempering x measurements of known landmarks) (1 / tempering for none)."""
        if not isinstance(scan, LandmarkScan):
            raise TypeError("LandmarkModel needs a LandmarkScan")
        k = max(int((scan.index >= 0).sum()), 1)
        return 1.0 / (self.params.tempering * k)

    def agreement(self, pose: F64, scan: LandmarkScan, n_sigma: float = 3.0) -> float:
        """Return the share of measured ranges within n_sigma sigma_range_m of the pose's (3,)."""
        keep = scan.index >= 0
        if not keep.any():
            return float("nan")
        idx = scan.index[keep]
        pred = np.hypot(self.landmarks.x_m[idx] - pose[0], self.landmarks.y_m[idx] - pose[1])
        ok = np.abs(scan.range_m[keep] - pred) <= n_sigma * self.params.sigma_range_m
        return float(ok.mean())
