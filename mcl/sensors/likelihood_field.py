"""The likelihood-field (end-point) model of range finders (Thrun, Burgard & Fox 2005, Table 6.3).

Each beam's end point scores ``z_hit N(d; 0, sigma_hit) + z_rand / z_max`` where d is its
distance to the nearest obstacle, from a distance map (m) of the grid.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit, prange

from mcl.geometry import laser_pose
from mcl.params import param
from mcl.particles import Particles
from mcl.sensors.beam_model import Admissible
from mcl.sensors.scan_geometry import ScanGeometry, beam_selection, valid_beams
from mcl.types import F64, Scan

__all__ = ["LikelihoodFieldModel", "LikelihoodFieldParams", "likelihood_field_loglik"]


@dataclass(frozen=True)
class LikelihoodFieldParams:
    """Likelihood-field (end-point) model, Thrun Table 6.3; max-range and invalid readings are
    skipped."""

    z_hit: float = param(
        0.9,
        "Weight of the Gaussian on the end point's obstacle distance.",
        source="z_hit, Thrun Table 6.3",
    )
    z_rand: float = param(
        0.1,
        "Weight of the uniform random-reading component (> 0).",
        source="z_rand, Thrun Table 6.3",
    )
    sigma_hit_m: float = param(
        0.2,
        "Standard deviation of the Gaussian on the end point's distance to the nearest obstacle.",
        unit="m",
        source="sigma_hit, Thrun Table 6.3",
    )
    max_distance_m: float = param(
        2.0,
        "End point distances beyond this are clamped.",
        unit="m",
        source="AMCL laser_likelihood_max_dist",
    )
    n_beams_used: int = param(
        90,
        "Beams per scan used by the model, spread evenly over the field of view: every "
        "(n // n_beams_used)-th of a scan's n beams, from the first (at least n_beams_used "
        "of them; 0 = all beams). Max-range and invalid (NaN) readings among them are skipped.",
        unit="count",
    )
    tempering: float = param(0.1, "Exponent on the product of beam likelihoods (1 = plain Bayes).")

    def __post_init__(self) -> None:
        if self.z_hit < 0 or self.z_rand <= 0:
            raise ValueError("z_hit >= 0 and z_rand > 0 required")
        if not self.sigma_hit_m > 0 or self.n_beams_used < 0 or not self.tempering > 0:
            raise ValueError("sigma_hit_m > 0, n_beams_used >= 0, tempering > 0 required")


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
    (nx, ny); end points off the map use ``max_distance_m``; max-range and invalid (NaN)
    readings are skipped.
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
            if not z < range_max_m:  # max-range, or NaN: invalid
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


@dataclass
class LikelihoodFieldModel:
    """Likelihood-field model (Thrun Table 6.3) on a distance map (m), float64 (nx, ny)."""

    params: LikelihoodFieldParams
    geometry: ScanGeometry
    admissible: Admissible
    dist_m: F64
    resolution_m: float
    origin_x_m: float
    origin_y_m: float
    name: str = "likelihood_field"

    def __post_init__(self) -> None:
        k = beam_selection(self.geometry.n_beams, self.params.n_beams_used)
        self.beam_idx = k
        self.beam_angles = self.geometry.beam_angles_rad()[k]
        s = self.params.z_hit + self.params.z_rand
        self.z_hit = self.params.z_hit / s
        self.z_rand = self.params.z_rand / s
        self.dist = np.ascontiguousarray(self.dist_m, dtype=np.float64)

    def log_likelihood(self, particles: Particles, scan: Scan, converged: bool = True) -> F64:
        """Return tempering x sum_k log p(z_k | x) for N particles, float64 (N,).

        The sum runs over the used beams with a valid (not NaN) reading below range_max.
        """
        p = particles
        ll = likelihood_field_loglik(
            p.x, p.y, p.theta, np.ascontiguousarray(scan.offset, dtype=np.float64),
            self.beam_angles, np.ascontiguousarray(scan.ranges_m[self.beam_idx], dtype=np.float64),
            self.geometry.range_max_m, self.dist, self.resolution_m, self.origin_x_m,
            self.origin_y_m, self.z_hit, self.z_rand, self.params.sigma_hit_m,
            self.params.max_distance_m,
        )  # fmt: skip
        floor = np.log(self.z_rand / self.geometry.range_max_m) - 1.0
        n_valid = valid_beams(scan.ranges_m, self.beam_idx).shape[0]
        ll[~self.admissible.contains(p.x, p.y)] = floor * n_valid
        out: F64 = self.params.tempering * ll
        return out

    def nats_per_measurement(self, scan: Scan) -> float:
        """Return 1 / (tempering x valid beams used): tempered log-likelihood -> nats per beam.

        0 when no used beam of ``scan`` is valid (its log-likelihood is 0: no evidence).
        """
        n = valid_beams(scan.ranges_m, self.beam_idx).shape[0]
        return 1.0 / (self.params.tempering * n) if n else 0.0
