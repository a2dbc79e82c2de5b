"""Simulate a robot in an occupancy map: a planned route, drifting odometry, noisy laser scans.

Ground truth for MCL (the Wean logs have none). Pure compute: a grid and parameters in, arrays
out; the caller's ``np.random.Generator`` draws every random number, so a seed fixes the log.

The pieces, in the order ``simulate`` runs them:

- Route (``mcl.sim.routes``): random waypoints in the map's free space joined by A* and
  smoothed by line of sight.
- Drive (``mcl.sim.drive``): a unicycle follows the route by pure pursuit (Coulter 1992).
- Kidnap (optional): at ``kidnap_at_s`` the true pose jumps to a random free pose at least
  ``kidnap_min_jump_m`` away and a new route starts there; odometry is not told.
- Odometry (``mcl.sim.odometry``): the true increments with per-log drift and per-step noise,
  in an odometry frame an unknown rigid transform away from the map frame.
- Laser (``mcl.sim.laser``): exact map ranges, optionally shortened by people
  (``mcl.sim.obstacles``), then the beam model's noise (Thrun, Burgard, Fox 2005, Sec. 6.3).

Frames: the map frame is the grid's world frame (``OccupancyGrid`` origin and axes, as the
filter and ``mcl run --trajectory`` use). Times are integer nanoseconds from 0.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from mcl.geometry import compose, inverse
from mcl.params import param
from mcl.sim.drive import DriveParams, drive
from mcl.sim.laser import LaserParams, beam_noise, true_ranges_m
from mcl.sim.obstacles import ObstacleParams, occlude_with_discs, people_centres
from mcl.sim.odometry import OdometryParams, integrate_odometry
from mcl.sim.routes import Route, RouteParams, drivable_mask, pick_far_cell, plan_route
from mcl.types import F32, F64, I64, OccupancyGrid

__all__ = ["SimulatedLog", "SimulationParams", "simulate"]


@dataclass(frozen=True)
class SimulationParams:
    """Everything ``simulate`` takes: duration, optional kidnap time, and the parts."""

    duration_s: float = param(120.0, "Length of the simulated log.", unit="s")
    kidnap_at_s: float | None = param(
        None,
        "Time at which the robot is teleported to a random free pose (None: never).",
        unit="s",
    )
    route: RouteParams = param(
        doc="Where the robot drives: the route planner.", factory=RouteParams
    )
    drive: DriveParams = param(doc="The unicycle and its route follower.", factory=DriveParams)
    odometry: OdometryParams = param(
        doc="Odometry timing, noise and drift.", factory=OdometryParams
    )
    laser: LaserParams = param(doc="The laser and its beam-model noise.", factory=LaserParams)
    obstacles: ObstacleParams = param(doc="Person-sized dynamic obstacles.", factory=ObstacleParams)

    def __post_init__(self) -> None:
        if not (1.0 <= self.duration_s <= 24 * 3600):
            raise ValueError(f"duration_s must be in [1 s, 24 h], got {self.duration_s}")
        k = self.kidnap_at_s
        if k is not None and not (0.0 < k < self.duration_s):
            raise ValueError(f"kidnap_at_s must be in (0, duration_s), got {k}")


@dataclass(frozen=True)
class SimulatedLog:
    """A simulated log and its ground truth (struct of arrays, SI units).

    - ``odom_t_ns`` int64 (M,), ``odom_pose`` float64 (M, 3): odometry records, the robot pose
      x_m, y_m, theta_rad in the odometry frame.
    - ``scan_t_ns`` int64 (S,), ``scan_odom`` float64 (S, 3): scan times and the odometry pose
      at each; ``ranges_m`` float32 (S, B); ``truth_pose`` float64 (S, 3): the true robot pose
      in the map frame at each scan (one per scan).
    - ``laser_offset`` (3,): the planar laser mount in the robot frame (x_m, y_m, theta_rad);
      ``upside_down``: the laser is rolled by pi, its beam k at -angle_k in that frame.
    - ``angle_min_rad`` / ``angle_increment_rad`` / ``range_min_m`` / ``range_max_m``: the
      scan geometry in the laser's own frame; ``ranges_m`` at range_max are no-returns, NaN
      invalid.
    - ``odom_origin_in_map`` (3,): the odometry frame's origin as a map pose at t = 0 (before
      any drift): map_pose = odom_origin_in_map (+) odom_pose for noise-free odometry.
    - ``scale_error``, ``rot_scale_error``, ``heading_bias_rad_per_m``: the drift drawn.
    - ``kidnap_t_ns``: time of the teleport (first step at the new pose) or None;
      ``kidnap_jump_m``: how far it moved the robot.
    - ``routes``: the route driven (and the one after a kidnapping); ``n_people``.
    """

    odom_t_ns: I64
    odom_pose: F64
    scan_t_ns: I64
    scan_odom: F64
    ranges_m: F32
    truth_pose: F64
    laser_offset: F64
    angle_min_rad: float
    angle_increment_rad: float
    range_max_m: float
    odom_origin_in_map: F64
    scale_error: float
    rot_scale_error: float
    heading_bias_rad_per_m: float
    kidnap_t_ns: int | None
    kidnap_jump_m: float
    routes: tuple[Route, ...]
    n_people: int
    upside_down: bool = False
    range_min_m: float = 0.0

    @property
    def n_scans(self) -> int:
        """Return S, the number of scans."""
        return int(self.scan_t_ns.shape[0])

    @property
    def route_length_m(self) -> float:
        """Return the total length of the planned routes (m)."""
        return float(sum(r.length_m for r in self.routes))


def _record_steps(
    n_steps: int, lo_s: float, hi_s: float, dt_s: float, first: int, rng: np.random.Generator
) -> I64:
    """Return int64 step indices from ``first`` with gaps uniform in [lo_s, hi_s] (>= 1 step)."""
    n_max = int(n_steps * dt_s / lo_s) + 2
    gaps = np.maximum(np.round(rng.uniform(lo_s, hi_s, n_max) / dt_s).astype(np.int64), 1)
    steps = first + np.concatenate([[0], np.cumsum(gaps)])
    out: I64 = steps[steps <= n_steps].astype(np.int64)
    return out


def simulate(
    grid: OccupancyGrid, params: SimulationParams, rng: np.random.Generator
) -> SimulatedLog:
    """Return a simulated log in ``grid``: route, truth, odometry and laser scans (see module)."""
    dp, op, lp = params.drive, params.odometry, params.laser
    dt_ns = round(dp.dt_s * 1e9)
    n_steps = int(round(params.duration_s / dp.dt_s))
    drivable = drivable_mask(grid, params.route)
    cells = np.argwhere(drivable).astype(np.int64)
    if cells.shape[0] == 0:
        raise ValueError("the map has no free space with the requested clearance")
    res = grid.resolution_m
    origin = np.array([grid.origin_x_m, grid.origin_y_m])

    def cell_xy(k: int) -> F64:
        out: F64 = origin + (cells[k] + 0.5) * res
        return out

    start_xy = cell_xy(int(rng.integers(0, cells.shape[0])))
    start_pose = np.array([start_xy[0], start_xy[1], rng.uniform(-math.pi, math.pi)])
    start_pause = float(rng.uniform(dp.start_pause_min_s, dp.start_pause_max_s))
    k_kid = n_steps if params.kidnap_at_s is None else int(round(params.kidnap_at_s / dp.dt_s))
    k_kid = min(max(k_kid, 1), n_steps)
    need_a = dp.speed_max_mps * k_kid * dp.dt_s * 1.05 + 5.0
    route_a = plan_route(grid, start_xy, need_a, params.route, rng, drivable=drivable)
    pose_a, dtr_a, drot_a = drive(route_a, start_pose, start_pause, k_kid, dp, rng)
    routes = [route_a]
    jump = 0.0
    if k_kid < n_steps:
        here = pose_a[-1, :2]
        k = pick_far_cell(cells, here, params.route.kidnap_min_jump_m, grid, rng)
        new_xy = cell_xy(k)
        new_pose = np.array([new_xy[0], new_xy[1], rng.uniform(-math.pi, math.pi)])
        jump = float(np.hypot(*(new_xy - here)))
        need_b = dp.speed_max_mps * (n_steps - k_kid) * dp.dt_s * 1.05 + 5.0
        route_b = plan_route(grid, new_xy, need_b, params.route, rng, drivable=drivable)
        pose_b, dtr_b, drot_b = drive(route_b, new_pose, 0.0, n_steps - k_kid, dp, rng)
        routes.append(route_b)
        # Step k_kid is the first at the new pose; odometry reports route A's motion for the
        # step into it and route B's after: it does not see the teleport.
        truth = np.concatenate([pose_a[:-1], pose_b], axis=0)
        d_trans = np.concatenate([dtr_a, dtr_b])
        d_rot = np.concatenate([drot_a, drot_b])
    else:
        truth, d_trans, d_rot = pose_a, dtr_a, drot_a

    # Odometry frame: an unknown rigid transform away from the map.
    odom_start = np.array([
        rng.uniform(-op.frame_offset_max_m, op.frame_offset_max_m),
        rng.uniform(-op.frame_offset_max_m, op.frame_offset_max_m),
        rng.uniform(-math.pi, math.pi),
    ])  # fmt: skip
    origin_in_map = compose(start_pose, inverse(odom_start))
    scale = float(rng.standard_normal() * op.scale_error_sd)
    rot_scale = float(rng.standard_normal() * op.rot_scale_error_sd)
    bias = float(rng.standard_normal() * op.heading_bias_sd_rad_per_m)
    noise = rng.standard_normal((n_steps, 2))
    odom = integrate_odometry(
        odom_start, np.ascontiguousarray(d_trans), np.ascontiguousarray(d_rot), noise, scale,
        rot_scale, bias, op.sigma_trans_m_per_sqrt_m, op.sigma_rot_rad_per_sqrt_rad,
        op.sigma_rot_rad_per_sqrt_m,
    )  # fmt: skip

    odom_steps = _record_steps(n_steps, op.period_min_s, op.period_max_s, dp.dt_s, 0, rng)
    first_scan = int(rng.integers(1, max(2, int(round(lp.period_max_s / dp.dt_s)))))
    scan_steps = _record_steps(n_steps, lp.period_min_s, lp.period_max_s, dp.dt_s, first_scan, rng)
    truth_scan = truth[scan_steps]
    offset = lp.mount_offset
    laser_map = compose(truth_scan, offset)
    ranges = true_ranges_m(grid, laser_map, lp)
    n_people = 0
    if params.obstacles.enabled:
        t_s = scan_steps.astype(np.float64) * dp.dt_s
        centres, radii = people_centres(
            tuple(routes), t_s, truth_scan[:, :2], params.obstacles, rng
        )
        n_people = int(radii.shape[0])
        if n_people:
            ranges = occlude_with_discs(
                np.ascontiguousarray(ranges), np.ascontiguousarray(laser_map),
                lp.mount_beam_angles_rad(), centres, radii,
            )  # fmt: skip
    noisy = beam_noise(ranges, lp, rng)
    return SimulatedLog(
        odom_t_ns=(odom_steps * dt_ns).astype(np.int64),
        odom_pose=np.ascontiguousarray(odom[odom_steps]),
        scan_t_ns=(scan_steps * dt_ns).astype(np.int64),
        scan_odom=np.ascontiguousarray(odom[scan_steps]),
        ranges_m=np.ascontiguousarray(noisy),
        truth_pose=np.ascontiguousarray(truth_scan),
        laser_offset=offset,
        angle_min_rad=lp.angle_min_rad,
        angle_increment_rad=lp.angle_increment_rad,
        range_max_m=lp.range_max_m,
        odom_origin_in_map=origin_in_map,
        scale_error=scale,
        rot_scale_error=rot_scale,
        heading_bias_rad_per_m=bias,
        kidnap_t_ns=int(k_kid * dt_ns) if k_kid < n_steps else None,
        kidnap_jump_m=jump,
        routes=tuple(routes),
        n_people=n_people,
        upside_down=lp.upside_down,
        range_min_m=lp.range_min_m,
    )
