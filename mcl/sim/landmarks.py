"""The seed's landmark scenario, simulated: a 10 m x 10 m map, landmarks, commanded motion.

A robot drives a rectangular loop on a walled 10 m x 10 m grid by commanded motions
(turn towards the next waypoint, then drive ``step_m`` forward: the seed's "forward 15 cm").
Its odometry reports the commands exactly; its true motion is the command perturbed by the
odometry motion model (Thrun Table 5.6, the same kernel the filter samples from, so the
filter's motion model is matched when it uses the same alphas). At every step it measures the
range (and bearing) to every landmark within ``max_range_m`` with Gaussian noise. Pure: all
noise comes from the caller's Generator.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from mcl.geometry import wrap_angle, wrap_angles
from mcl.landmarks.filter import landmark_motion
from mcl.landmarks.map import LandmarkMap, LandmarkSequence
from mcl.motion.odometry import OdometryMotionParams, sample_odometry_motion
from mcl.params import param
from mcl.types import F64, OccupancyGrid

__all__ = [
    "LANDMARK_SITES_M",
    "ROUTE_M",
    "LandmarkScenario",
    "LandmarkScenarioParams",
    "scenario_grid",
    "simulate_landmarks",
]

# Candidate landmark positions (m): cell centres on the 0.1 m grid, off the route.
LANDMARK_SITES_M: tuple[tuple[float, float], ...] = (
    (1.05, 1.05), (8.95, 1.55), (8.45, 8.95), (1.55, 8.45),
    (5.05, 5.05), (5.05, 0.95), (9.05, 5.05), (0.95, 5.55),
)  # fmt: skip
ROUTE_M: tuple[tuple[float, float], ...] = ((7.5, 2.5), (7.5, 7.5), (2.5, 7.5), (2.5, 2.5))


@dataclass(frozen=True)
class LandmarkScenarioParams:
    """The simulated scenario, SI units; the robot visits ROUTE_M in a loop."""

    size_m: float = param(
        10.0, "Side of the square map; a one-cell wall runs round its border.", unit="m"
    )
    resolution_m: float = param(
        0.1, "Cell size of the map; each landmark's cell is an obstacle.", unit="m"
    )
    n_landmarks: int = param(6, "How many of LANDMARK_SITES_M to use (in order).", unit="count")
    start_pose: tuple[float, float, float] = param(
        (2.5, 2.5, 0.0), "True start pose (x_m, y_m, theta_rad).", unit="m, m, rad"
    )
    n_steps: int = param(200, "Measurement steps (the first one before any motion).", unit="count")
    step_period_s: float = param(0.5, "Time between measurement steps.", unit="s")
    step_m: float = param(0.15, "Commanded forward motion per step.", unit="m")
    max_turn_rad: float = param(0.6, "Largest commanded turn per step.", unit="rad")
    motion: OdometryMotionParams = param(
        doc="The true motion's noise about the command.",
        source="alpha1..4, Thrun Table 5.6",
        factory=landmark_motion,
    )
    sigma_range_m: float = param(0.1, "Std of the range measurement noise.", unit="m")
    sigma_bearing_rad: float = param(0.05, "Std of the bearing measurement noise.", unit="rad")
    with_bearing: bool = param(
        False, "Record bearings (else NaN: range-only, as the seed).", unit="bool"
    )
    max_range_m: float | None = param(
        None, "Landmarks farther than this are not measured (None: all are).", unit="m"
    )

    def __post_init__(self) -> None:
        if not 1 <= self.n_landmarks <= len(LANDMARK_SITES_M):
            raise ValueError(f"n_landmarks must be in 1..{len(LANDMARK_SITES_M)}")
        if self.n_steps < 1 or not self.step_period_s > 0 or not self.step_m >= 0:
            raise ValueError("need n_steps >= 1, step_period_s > 0, step_m >= 0")
        if not (self.sigma_range_m >= 0 and self.sigma_bearing_rad >= 0):
            raise ValueError("noise std must be >= 0")
        if not self.size_m > 2 * self.resolution_m > 0:
            raise ValueError("the map must be more than two cells wide")


@dataclass(frozen=True)
class LandmarkScenario:
    """A simulated run: the landmark map (with grid) and the measurement sequence (with truth)."""

    landmarks: LandmarkMap
    sequence: LandmarkSequence
    params: LandmarkScenarioParams


def scenario_grid(params: LandmarkScenarioParams, xy: F64) -> OccupancyGrid:
    """Return the walled square grid with the landmark cells (L, 2) as obstacles."""
    n = round(params.size_m / params.resolution_m)
    occ = np.zeros((n, n))
    occ[0, :] = occ[-1, :] = occ[:, 0] = occ[:, -1] = 1.0
    ij = np.floor(xy / params.resolution_m).astype(np.int64)
    ok = (ij >= 0).all(axis=1) & (ij < n).all(axis=1)
    occ[ij[ok, 0], ij[ok, 1]] = 1.0
    return OccupancyGrid(occ, np.zeros((n, n), dtype=np.bool_), params.resolution_m)


def simulate_landmarks(
    params: LandmarkScenarioParams, rng: np.random.Generator
) -> LandmarkScenario:
    """Return the simulated scenario; every draw comes from ``rng`` (same seed, same result).

    Per step the draws are, in order: motion noise (3,) (not on step 0), range noise (L,),
    bearing noise (L,), so the ranges do not depend on ``with_bearing``.
    """
    xy = np.array(LANDMARK_SITES_M[: params.n_landmarks], dtype=np.float64)
    lmap = LandmarkMap.from_positions(xy, grid=scenario_grid(params, xy))
    s, n_lm = params.n_steps, params.n_landmarks
    alphas = params.motion.as_array()
    truth = np.zeros((s, 3))
    odom = np.zeros((s, 3))
    truth[0] = params.start_pose
    ranges = np.zeros((s, n_lm))
    bearings = np.full((s, n_lm), np.nan)
    seen = np.zeros((s, n_lm), dtype=np.bool_)
    waypoint = 0
    for k in range(s):
        if k > 0:
            x, y, th = truth[k - 1]
            tx, ty = ROUTE_M[waypoint]
            if math.hypot(tx - x, ty - y) < params.step_m:
                waypoint = (waypoint + 1) % len(ROUTE_M)
                tx, ty = ROUTE_M[waypoint]
            turn = max(
                -params.max_turn_rad,
                min(params.max_turn_rad, wrap_angle(math.atan2(ty - y, tx - x) - th)),
            )
            o = odom[k - 1]
            heading = o[2] + turn
            odom[k] = (
                o[0] + params.step_m * math.cos(heading),
                o[1] + params.step_m * math.sin(heading),
                wrap_angle(heading),
            )
            noise = rng.standard_normal((1, 3))
            nx, ny, nt = sample_odometry_motion(
                truth[k - 1, :1], truth[k - 1, 1:2], truth[k - 1, 2:3], odom[k - 1], odom[k],
                alphas, noise,
            )  # fmt: skip
            truth[k] = (nx[0], ny[0], nt[0])
        dx = xy[:, 0] - truth[k, 0]
        dy = xy[:, 1] - truth[k, 1]
        d = np.hypot(dx, dy)
        ranges[k] = np.maximum(d + params.sigma_range_m * rng.standard_normal(n_lm), 0.0)
        b_noise = params.sigma_bearing_rad * rng.standard_normal(n_lm)
        if params.with_bearing:
            b = np.arctan2(dy, dx) - truth[k, 2] + b_noise
            bearings[k] = wrap_angles(b)
        seen[k] = True if params.max_range_m is None else d <= params.max_range_m
    counts = seen.sum(axis=1)
    start = np.concatenate([[0], np.cumsum(counts)]).astype(np.int64)
    ids = np.broadcast_to(lmap.ids, (s, n_lm))[seen]
    seq = LandmarkSequence(
        t_ns=np.rint(np.arange(s) * params.step_period_s * 1e9).astype(np.int64),
        odom=odom,
        start=start,
        ids=np.ascontiguousarray(ids, dtype=np.int64),
        range_m=np.ascontiguousarray(ranges[seen]),
        bearing_rad=np.ascontiguousarray(bearings[seen]),
        truth=truth,
    )
    return LandmarkScenario(lmap, seq, params)
