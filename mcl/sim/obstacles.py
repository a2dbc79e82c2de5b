"""Person-sized dynamic obstacles: discs walking to and fro along the robot's route.

People walk along the planned routes (reflected at the ends), beside the centre line, and step
aside to keep their personal space from the robot; a beam that meets a disc first is
shortened to the disc (ray-circle intersection).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit, prange

from mcl.params import param
from mcl.sim.routes import Route
from mcl.types import F64

__all__ = ["ObstacleParams", "occlude_with_discs", "people_centres"]


@dataclass(frozen=True)
class ObstacleParams:
    """Person-sized dynamic obstacles: discs walking to and fro along the robot's route."""

    enabled: bool = param(False, "Add the people at all.", unit="bool")
    people_per_100m: float = param(6.0, "How many people per 100 m of route.", unit="count")
    radius_min_m: float = param(
        0.2, "Smallest disc radius; uniform in [min, max] (a person at leg height).", unit="m"
    )
    radius_max_m: float = param(
        0.3, "Largest disc radius; uniform in [min, max] (a person at leg height).", unit="m"
    )
    speed_max_mps: float = param(
        1.3, "Walking speed is uniform in [0.3, this], either direction.", unit="m/s"
    )
    standing_fraction: float = param(0.3, "Share of people who stand still.", unit="fraction 0..1")
    lateral_min_m: float = param(
        0.35,
        "Least distance of a person from the route's centre line (either side), so people pass "
        "beside the robot.",
        unit="m",
    )
    lateral_max_m: float = param(
        0.7, "Largest distance of a person from the route's centre line (either side).", unit="m"
    )
    personal_space_m: float = param(
        0.8,
        "People step aside to keep their centre at least this far from the robot's centre, as "
        "walkers do; a disc on the laser would hide half the scan.",
        unit="m",
    )

    def __post_init__(self) -> None:
        if self.personal_space_m < 0:
            raise ValueError("personal_space_m must be >= 0")
        if self.people_per_100m < 0 or not (0 < self.radius_min_m <= self.radius_max_m):
            raise ValueError("people_per_100m >= 0 and 0 < radius_min_m <= radius_max_m required")
        if not (0.0 <= self.standing_fraction <= 1.0) or self.speed_max_mps < 0.3:
            raise ValueError("standing_fraction in [0, 1] and speed_max_mps >= 0.3 required")
        if not (0.0 <= self.lateral_min_m <= self.lateral_max_m):
            raise ValueError("need 0 <= lateral_min_m <= lateral_max_m")


@njit(cache=True, parallel=True)
def occlude_with_discs(ranges_m, laser_poses, beam_angles_rad, centres, radii):  # type: ignore[no-untyped-def]
    """Return float64 (S, B): ranges shortened where a beam meets a disc first.

    ``ranges_m`` (S, B) map ranges, ``laser_poses`` (S, 3), ``centres`` (S, P, 2) disc centres
    per scan, ``radii`` (P,). A disc that contains the laser is ignored.
    """
    s_n, b_n = ranges_m.shape
    p_n = radii.shape[0]
    out = np.empty((s_n, b_n))
    for i in prange(s_n):
        lx = laser_poses[i, 0]
        ly = laser_poses[i, 1]
        lt = laser_poses[i, 2]
        for b in range(b_n):
            a = lt + beam_angles_rad[b]
            dx = math.cos(a)
            dy = math.sin(a)
            r = ranges_m[i, b]
            for j in range(p_n):
                ox = centres[i, j, 0] - lx
                oy = centres[i, j, 1] - ly
                rad2 = radii[j] * radii[j]
                o2 = ox * ox + oy * oy
                if o2 <= rad2:
                    continue
                tca = ox * dx + oy * dy
                if tca <= 0.0:
                    continue
                d2 = o2 - tca * tca
                if d2 > rad2:
                    continue
                t = tca - math.sqrt(rad2 - d2)
                if t < r:
                    r = t
            out[i, b] = r
    return out


def people_centres(
    routes: tuple[Route, ...], t_s: F64, robot_xy: F64, params: ObstacleParams,
    rng: np.random.Generator,
) -> tuple[F64, F64]:  # fmt: skip
    """Return (centres (S, P, 2), radii (P,)) of people walking along the routes at times t_s
    (S,), stepping aside from the robot at ``robot_xy`` (S, 2) to keep their personal space."""
    parts: list[F64] = []
    radii: list[F64] = []
    for route in routes:
        length = route.length_m
        n = int(round(params.people_per_100m * length / 100.0))
        if n == 0 or length <= 0:
            continue
        s0 = rng.random(n) * length
        speed = rng.uniform(0.3, params.speed_max_mps, n) * rng.choice([-1.0, 1.0], n)
        speed = np.where(rng.random(n) < params.standing_fraction, 0.0, speed)
        lateral = rng.uniform(params.lateral_min_m, params.lateral_max_m, n) * rng.choice(
            [-1.0, 1.0], n
        )
        radii.append(rng.uniform(params.radius_min_m, params.radius_max_m, n))
        # Walk to and fro: reflect the arc position at the route's ends (triangle wave).
        raw = s0[None, :] + speed[None, :] * t_s[:, None]
        period = 2.0 * length
        m = np.mod(raw, period)
        s = np.where(m > length, period - m, m)
        px = np.interp(s, route.arc_m, route.xy[:, 0])
        py = np.interp(s, route.arc_m, route.xy[:, 1])
        h = 0.5
        ax = np.interp(np.minimum(s + h, length), route.arc_m, route.xy[:, 0]) - np.interp(
            np.maximum(s - h, 0.0), route.arc_m, route.xy[:, 0]
        )
        ay = np.interp(np.minimum(s + h, length), route.arc_m, route.xy[:, 1]) - np.interp(
            np.maximum(s - h, 0.0), route.arc_m, route.xy[:, 1]
        )
        norm = np.maximum(np.hypot(ax, ay), 1e-9)
        parts.append(np.stack([px - lateral * ay / norm, py + lateral * ax / norm], axis=-1))
    if not parts:
        return np.zeros((t_s.shape[0], 0, 2)), np.zeros(0)
    centres = np.concatenate(parts, axis=1)
    away = centres - robot_xy[:, None, :]
    dist = np.hypot(away[..., 0], away[..., 1])
    near = dist < params.personal_space_m
    # Step straight away from the robot (sideways if exactly on it).
    unit = np.where(dist[..., None] > 1e-9, away / np.maximum(dist, 1e-9)[..., None], [0.0, 1.0])
    centres = np.where(near[..., None], robot_xy[:, None, :] + params.personal_space_m * unit,
                       centres)  # fmt: skip
    return np.ascontiguousarray(centres), np.concatenate(radii)
