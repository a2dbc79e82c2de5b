"""Simulate laser scans: exact map ranges, then the beam model's noise.

By default 180 beams over 180 degrees from a laser 25 cm ahead of the robot centre (the Wean
robot); any field of view, beam count and planar mount (offset, yaw, upside down) can be set.
Ranges are ray-cast exactly in the map (Amanatides & Woo 1987, ``mcl.raycast.exact``), then
corrupted per beam as the four-part beam model describes (Thrun, Burgard, Fox 2005, Sec. 6.3):
Gaussian noise on hits, short readings (truncated exponential), max-range failures and uniform
random readings, rounded to whole centimetres like the course logs; optionally a share of
invalid readings (NaN). A reading at ``range_max_m`` is a no-return.

An upside-down laser (rolled by pi about its x axis) sees its beam k at ``-angle_k`` in the
planar mount frame: ``mount_beam_angles_rad`` gives the angles the rays are cast along.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from mcl.params import param
from mcl.raycast.exact import cast_exact_many
from mcl.raycast.ray_map import prepare_ray_map
from mcl.types import F32, F64, OccupancyGrid

__all__ = ["LaserParams", "beam_noise", "true_ranges_m"]


@dataclass(frozen=True)
class LaserParams:
    """The laser and its beam-model noise (Thrun, Burgard, Fox 2005, Sec. 6.3).

    Beam k points at ``angle_min_rad + k * angle_increment_rad`` in the laser frame.
    """

    period_min_s: float = param(
        0.10,
        "Shortest gap between scans; the gap is uniform in [period_min, period_max] "
        "(Wean: 0.08-0.2 s).",
        unit="s",
    )
    period_max_s: float = param(
        0.16,
        "Longest gap between scans; the gap is uniform in [period_min, period_max].",
        unit="s",
    )
    n_beams: int = param(180, "Beams per scan (Wean: 180 at 1 degree).", unit="count")
    angle_min_rad: float = param(
        -math.pi / 2,
        "Angle of beam 0 in the laser frame (Wean: -90 degrees, right to left).",
        unit="rad",
    )
    angle_increment_rad: float = param(
        math.pi / 180, "Angle between consecutive beams (Wean: 1 degree).", unit="rad"
    )
    range_max_m: float = param(
        81.91, "The max-range reading (Wean logs: 81.91 m, 8191 cm).", unit="m"
    )
    offset_x_m: float = param(
        0.25, "The laser sits this far ahead of the robot centre (Wean: 0.25 m).", unit="m"
    )
    offset_y_m: float = param(
        0.0, "The laser sits this far left of the robot centre (Wean: 0).", unit="m"
    )
    offset_yaw_rad: float = param(
        0.0, "Yaw of the laser mount in the robot frame (Wean: 0, facing forward).", unit="rad"
    )
    upside_down: bool = param(
        False,
        "The laser is mounted upside down (rolled by pi): its beams sweep clockwise as seen "
        "from above, so beam k points at -angle_k in the mount frame.",
        unit="bool",
    )
    range_min_m: float = param(
        0.0,
        "Readings below this are invalid (REP 117); the simulator reports them as drawn and "
        "a reader drops them.",
        unit="m",
    )
    p_invalid: float = param(
        0.0,
        "Share of readings replaced by NaN (invalid: no measurement), drawn per beam after the "
        "noise; 0 draws nothing.",
        unit="probability 0..1",
    )
    occupied_threshold: float = param(
        0.35,
        "P(occupied) at or above which a cell stops a ray (the world the laser sees; unknown "
        "cells always stop rays).",
        unit="probability 0..1",
    )
    sigma_hit_m: float = param(
        0.10, "Std of the Gaussian on a hit.", unit="m", source="sigma_hit, Thrun Sec. 6.3"
    )
    p_short: float = param(
        0.05,
        "Probability of a short reading, drawn from the exponential of rate lambda_short_per_m "
        "truncated to [0, true range].",
        unit="probability 0..1",
        source="z_short, Thrun Sec. 6.3",
    )
    lambda_short_per_m: float = param(
        0.5,
        "Rate of the short readings' exponential.",
        unit="1/m",
        source="lambda_short, Thrun Sec. 6.3",
    )
    p_max: float = param(
        0.02,
        "Probability of a max-range failure.",
        unit="probability 0..1",
        source="z_max, Thrun Sec. 6.3",
    )
    p_rand: float = param(
        0.02,
        "Probability of a reading uniform in [0, range_max).",
        unit="probability 0..1",
        source="z_rand, Thrun Sec. 6.3",
    )
    range_resolution_m: float = param(
        0.01, "Readings are rounded to this (0.01 m: whole centimetres).", unit="m"
    )

    def __post_init__(self) -> None:
        if not (0.0 < self.period_min_s <= self.period_max_s):
            raise ValueError("need 0 < period_min_s <= period_max_s")
        if self.n_beams < 1 or self.range_max_m <= 0 or self.range_resolution_m <= 0:
            raise ValueError("n_beams >= 1, range_max_m > 0 and range_resolution_m > 0 required")
        probs = (self.p_short, self.p_max, self.p_rand)
        if min(probs) < 0 or sum(probs) > 1:
            raise ValueError(f"p_short, p_max, p_rand must be >= 0 with sum <= 1, got {probs}")
        if self.sigma_hit_m < 0 or self.lambda_short_per_m <= 0:
            raise ValueError("sigma_hit_m must be >= 0 and lambda_short_per_m > 0")
        if not (0.0 <= self.range_min_m < self.range_max_m):
            raise ValueError("need 0 <= range_min_m < range_max_m")
        if not (0.0 <= self.p_invalid < 1.0):
            raise ValueError(f"p_invalid must be in [0, 1), got {self.p_invalid}")
        if self.angle_increment_rad <= 0 or self.n_beams * self.angle_increment_rad > (
            2 * math.pi + 1e-9
        ):
            raise ValueError("need angle_increment_rad > 0 and a field of view of at most 360 deg")

    def beam_angles_rad(self) -> F64:
        """Return float64 (n_beams,) beam angles in the laser frame."""
        out: F64 = self.angle_min_rad + self.angle_increment_rad * np.arange(
            self.n_beams, dtype=np.float64
        )
        return out

    def mount_beam_angles_rad(self) -> F64:
        """Return float64 (n_beams,) beam angles in the mount frame (negated when upside down)."""
        angles = self.beam_angles_rad()
        out: F64 = -angles if self.upside_down else angles
        return out

    @property
    def mount_offset(self) -> F64:
        """Return float64 (3,) the planar laser mount in the robot frame (x_m, y_m, yaw_rad)."""
        return np.array([self.offset_x_m, self.offset_y_m, self.offset_yaw_rad])


def beam_noise(true_m: F64, params: LaserParams, rng: np.random.Generator) -> F32:
    """Return float32 (S, B) noisy readings of true ranges (S, B) (Thrun et al. 2005, Sec. 6.3).

    Per beam: max-range failure (p_max), uniform random reading (p_rand), short reading from
    the exponential truncated to [0, true] (p_short), else a hit with Gaussian noise; a true
    range at range_max stays a max-range reading on a hit. Rounded to ``range_resolution_m``.
    """
    zmax = params.range_max_m
    shape = true_m.shape
    u = rng.random(shape)
    gauss = rng.standard_normal(shape)
    u_short = rng.random(shape)
    u_rand = rng.random(shape)
    hit = np.where(true_m >= zmax, zmax, true_m + params.sigma_hit_m * gauss)
    lam = params.lambda_short_per_m
    short = -np.log1p(-u_short * (1.0 - np.exp(-lam * np.minimum(true_m, zmax)))) / lam
    rand = u_rand * zmax
    a, b, c = (
        params.p_max,
        params.p_max + params.p_rand,
        params.p_max + params.p_rand + params.p_short,
    )
    z = np.where(u < a, zmax, np.where(u < b, rand, np.where(u < c, short, hit)))
    q = params.range_resolution_m
    z = np.round(np.clip(z, 0.0, zmax) / q) * q
    z = np.minimum(z, zmax)
    if params.p_invalid > 0.0:
        z = np.where(rng.random(shape) < params.p_invalid, np.nan, z)
    out: F32 = z.astype(np.float32)
    return out


def true_ranges_m(grid: OccupancyGrid, laser_poses: F64, params: LaserParams) -> F64:
    """Return float64 (S, B) exact map ranges (A&W 1987) from laser poses (S, 3) in the map."""
    ray_map = prepare_ray_map(grid, params.occupied_threshold)
    out = cast_exact_many(
        ray_map.occupied, ray_map.resolution_m, ray_map.origin_x_m, ray_map.origin_y_m,
        np.ascontiguousarray(laser_poses, dtype=np.float64), params.mount_beam_angles_rad(),
        float(params.range_max_m),
    )  # fmt: skip
    return np.asarray(out, dtype=np.float64)
