"""Simulated logs in the bundled Wean map, shared by the simulator's tests (cached per call)."""

from __future__ import annotations

import functools

import numpy as np

from mcl.geometry import compose
from mcl.sim.laser import LaserParams
from mcl.sim.obstacles import ObstacleParams
from mcl.sim.odometry import OdometryParams
from mcl.sim.simulate import SimulatedLog, SimulationParams, simulate
from mcl.types import OccupancyGrid

NOISE_FREE_LASER = LaserParams(sigma_hit_m=0.0, p_short=0.0, p_max=0.0, p_rand=0.0)


@functools.cache
def wean() -> OccupancyGrid:
    from converters.bundled import bundled_map_path
    from converters.maps import read_map

    return read_map(bundled_map_path())


@functools.cache
def sim(seed: int, duration_s: float, noise_free: bool, kidnap_at_s: float | None = None,
        people: bool = False) -> SimulatedLog:  # fmt: skip
    params = SimulationParams(
        duration_s=duration_s,
        kidnap_at_s=kidnap_at_s,
        laser=NOISE_FREE_LASER if noise_free else LaserParams(),
        odometry=OdometryParams().scaled(0.0) if noise_free else OdometryParams(),
        obstacles=ObstacleParams(enabled=people),
    )
    return simulate(wean(), params, np.random.default_rng(seed))


def laser_poses_of(s: SimulatedLog) -> np.ndarray:
    """Return (S, 3) true laser poses of a simulated log."""
    out: np.ndarray = compose(s.truth_pose, np.broadcast_to(s.laser_offset, s.truth_pose.shape))
    return out
