"""Simulate a robot in an occupancy map: a planned route, drifting odometry, noisy laser scans.

Ground truth for MCL (the Wean logs have none). Pure compute: a grid and parameters in, arrays
out; the caller's ``np.random.Generator`` draws every random number, so a seed fixes the log.

The pieces, in the order ``simulate`` runs them:

- Route: random waypoints in the map's well-known free space, at least ``clearance_m`` from
  any cell that is not free (Euclidean distance transform, Felzenszwalb & Huttenlocher 2012),
  joined by A* on the 8-connected grid (Hart, Nilsson, Raphael 1968) whose cost grows near
  walls, then shortcut-smoothed by line of sight and resampled every 5 cm.
- Drive: a unicycle follows the route by pure pursuit (Coulter 1992) at a cruise speed drawn
  per leg from [speed_min, speed_max] m/s, with acceleration and turn-rate limits, turns in
  place when the route doubles back, and random pauses at waypoints. Integrated every
  ``dt_s`` (midpoint rule).
- Kidnap (optional): at ``kidnap_at_s`` the true pose jumps to a random free pose at least
  ``kidnap_min_jump_m`` away and a new route starts there; odometry is not told.
- Odometry: the true per-step increments (translation, rotation) corrupted by a systematic
  drift drawn once per log (translation scale error, rotation scale error, heading bias per
  metre driven) plus per-step Gaussian noise whose variance grows linearly with the motion
  (a random walk, so it does not depend on ``dt_s``), integrated in an odometry frame whose
  origin is an unknown rigid transform away from the map frame.
- Laser: 180 beams over 180 degrees from a laser 25 cm ahead of the robot centre (the Wean
  robot), ray-cast exactly in the map (Amanatides & Woo 1987, ``mcl.raycast``), optionally
  shortened by person-sized discs walking along the route, then corrupted per beam as the
  four-part beam model describes (Thrun, Burgard, Fox 2005, Sec. 6.3): Gaussian noise on hits,
  short readings (truncated exponential), max-range failures and uniform random readings,
  and rounded to whole centimetres like the course logs.

Frames: the map frame is the grid's world frame (``OccupancyGrid`` origin and axes, as the
filter and ``mcl run --trajectory`` use). Times are integer nanoseconds from 0.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from numba import njit, prange

from mcl.distance import distance_transform_m
from mcl.raycast import cast_exact_many, prepare_ray_map
from mcl.types import B1, F32, F64, I64, OccupancyGrid

__all__ = [
    "DriveParams",
    "LaserParams",
    "ObstacleParams",
    "OdometryParams",
    "Route",
    "RouteParams",
    "SimulatedLog",
    "SimulationParams",
    "drivable_mask",
    "plan_route",
    "simulate",
]

_PATH_STEP_M = 0.05  # resampling step of the smoothed route polyline


# ---------------------------------------------------------------------------------------------
# Parameters
# ---------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class RouteParams:
    """Where the robot may drive and how its route is drawn.

    - ``free_max_occupancy``: a known cell with P(occupied) below this is free (probability).
    - ``clearance_m``: the route keeps at least this distance (m) from every cell that is not
      free (occupied, uncertain or unknown); only the largest connected region counts.
    - ``comfort_m``, ``wall_cost``: A* pays ``1 + wall_cost * (1 - d / comfort_m)`` per metre
      where the wall distance ``d`` is below ``comfort_m`` (m), so routes keep to corridor
      centres.
    - ``waypoint_min_separation_m``: consecutive waypoints are at least this far apart (m,
      straight line; relaxed if the region is too small).
    - ``kidnap_min_jump_m``: a kidnapping moves the robot at least this far (m).
    """

    free_max_occupancy: float = 0.1
    clearance_m: float = 0.4
    comfort_m: float = 1.0
    wall_cost: float = 3.0
    waypoint_min_separation_m: float = 8.0
    kidnap_min_jump_m: float = 10.0

    def __post_init__(self) -> None:
        if not (0.0 < self.free_max_occupancy <= 1.0):
            raise ValueError(f"free_max_occupancy must be in (0, 1], got {self.free_max_occupancy}")
        if self.clearance_m < 0 or self.comfort_m <= 0 or self.wall_cost < 0:
            raise ValueError("clearance_m, wall_cost must be >= 0 and comfort_m > 0")


@dataclass(frozen=True)
class DriveParams:
    """The unicycle and its route follower (SI units).

    - ``speed_min_mps`` / ``speed_max_mps``: each leg's cruise speed is uniform in this range.
    - ``turn_rate_max_rad_s``: angular speed limit; ``accel_max_mps2`` and
      ``turn_accel_max_rad_s2``: acceleration limits.
    - ``lookahead_m``: pure-pursuit lookahead distance (Coulter 1992).
    - ``turn_in_place_rad``: above this heading error the robot stops and turns in place.
    - ``pause_probability`` / ``pause_max_s``: chance of a pause at a waypoint and its longest
      duration (uniform); ``start_pause_max_s``: the robot stands still at first for up to this.
    - ``dt_s``: integration step (s); every timestamp is a multiple of it.
    """

    speed_min_mps: float = 0.2
    speed_max_mps: float = 0.5
    turn_rate_max_rad_s: float = 0.8
    accel_max_mps2: float = 0.5
    turn_accel_max_rad_s2: float = 2.0
    lookahead_m: float = 0.6
    turn_in_place_rad: float = math.radians(50.0)
    pause_probability: float = 0.3
    pause_max_s: float = 3.0
    start_pause_max_s: float = 2.0
    dt_s: float = 0.01

    def __post_init__(self) -> None:
        if not (0.0 < self.speed_min_mps <= self.speed_max_mps):
            raise ValueError("need 0 < speed_min_mps <= speed_max_mps")
        if min(self.turn_rate_max_rad_s, self.accel_max_mps2, self.turn_accel_max_rad_s2) <= 0:
            raise ValueError("turn rate and acceleration limits must be > 0")
        if self.lookahead_m <= 0 or self.dt_s <= 0 or self.dt_s > 0.1:
            raise ValueError("lookahead_m must be > 0 and dt_s in (0, 0.1]")
        if round(self.dt_s * 1e9) % 1000:
            raise ValueError("dt_s must be a whole number of microseconds (course log stamps)")


@dataclass(frozen=True)
class OdometryParams:
    """Odometry: record timing, per-step noise and systematic drift.

    - ``period_min_s`` / ``period_max_s``: the gap between odometry records is uniform in this
      range (the Wean logs: ~0.07-0.08 s, 11-13 Hz).
    - ``sigma_trans_m_per_sqrt_m``: translation noise std per sqrt(metre driven).
    - ``sigma_rot_rad_per_sqrt_rad``: rotation noise std per sqrt(radian turned).
    - ``sigma_rot_rad_per_sqrt_m``: rotation noise std per sqrt(metre driven).
    - ``scale_error_sd``: std of the per-log translation scale error (measured = true * (1+e)).
    - ``rot_scale_error_sd``: std of the per-log rotation scale error.
    - ``heading_bias_sd_rad_per_m``: std of the per-log heading drift (rad per metre driven).
    - ``frame_offset_max_m``: the odometry frame's origin is placed uniformly within this
      distance (per axis, m) of the map's, at a uniform random rotation.
    """

    period_min_s: float = 0.06
    period_max_s: float = 0.10
    sigma_trans_m_per_sqrt_m: float = 0.01
    sigma_rot_rad_per_sqrt_rad: float = 0.01
    sigma_rot_rad_per_sqrt_m: float = 0.005
    scale_error_sd: float = 0.02
    rot_scale_error_sd: float = 0.02
    heading_bias_sd_rad_per_m: float = 0.005
    frame_offset_max_m: float = 50.0

    def __post_init__(self) -> None:
        if not (0.0 < self.period_min_s <= self.period_max_s):
            raise ValueError("need 0 < period_min_s <= period_max_s")
        noise = (
            self.sigma_trans_m_per_sqrt_m, self.sigma_rot_rad_per_sqrt_rad,
            self.sigma_rot_rad_per_sqrt_m, self.scale_error_sd, self.rot_scale_error_sd,
            self.heading_bias_sd_rad_per_m, self.frame_offset_max_m,
        )  # fmt: skip
        if min(noise) < 0:
            raise ValueError("odometry noise and drift parameters must be >= 0")

    def scaled(self, factor: float) -> OdometryParams:
        """Return these parameters with every noise and drift std multiplied by ``factor``."""
        if factor < 0:
            raise ValueError(f"odometry noise factor must be >= 0, got {factor}")
        return OdometryParams(
            self.period_min_s, self.period_max_s, self.sigma_trans_m_per_sqrt_m * factor,
            self.sigma_rot_rad_per_sqrt_rad * factor, self.sigma_rot_rad_per_sqrt_m * factor,
            self.scale_error_sd * factor, self.rot_scale_error_sd * factor,
            self.heading_bias_sd_rad_per_m * factor, self.frame_offset_max_m,
        )  # fmt: skip


@dataclass(frozen=True)
class LaserParams:
    """The laser and its beam-model noise (Thrun, Burgard, Fox 2005, Sec. 6.3).

    - ``period_min_s`` / ``period_max_s``: gap between scans, uniform (Wean: 0.08-0.2 s).
    - ``n_beams``, ``angle_min_rad``, ``angle_increment_rad``: beam k at
      ``angle_min_rad + k * angle_increment_rad`` in the laser frame (Wean: 180 at 1 degree
      from -90 degrees, right to left).
    - ``range_max_m``: the max-range reading (Wean logs: 81.91 m, 8191 cm).
    - ``offset_x_m``: the laser sits this far ahead of the robot centre (Wean: 0.25 m).
    - ``occupied_threshold``: P(occupied) at or above which a cell stops a ray (the world
      the laser sees; unknown cells always stop rays).
    - ``sigma_hit_m``: std of the Gaussian on a hit ("sigma_hit").
    - ``p_short`` with ``lambda_short_per_m``: probability of a short reading, drawn from the
      exponential of rate lambda truncated to [0, true range] ("z_short", "lambda_short").
    - ``p_max``: probability of a max-range failure ("z_max").
    - ``p_rand``: probability of a reading uniform in [0, range_max) ("z_rand").
    - ``range_resolution_m``: readings are rounded to this (0.01 m: whole centimetres).
    """

    period_min_s: float = 0.10
    period_max_s: float = 0.16
    n_beams: int = 180
    angle_min_rad: float = -math.pi / 2
    angle_increment_rad: float = math.pi / 180
    range_max_m: float = 81.91
    offset_x_m: float = 0.25
    occupied_threshold: float = 0.35
    sigma_hit_m: float = 0.10
    p_short: float = 0.05
    lambda_short_per_m: float = 0.5
    p_max: float = 0.02
    p_rand: float = 0.02
    range_resolution_m: float = 0.01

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

    def beam_angles_rad(self) -> F64:
        """Return float64 (n_beams,) beam angles in the laser frame."""
        out: F64 = self.angle_min_rad + self.angle_increment_rad * np.arange(
            self.n_beams, dtype=np.float64
        )
        return out


@dataclass(frozen=True)
class ObstacleParams:
    """Person-sized dynamic obstacles: discs walking to and fro along the robot's route.

    - ``enabled``: add them at all.
    - ``people_per_100m``: how many per 100 m of route.
    - ``radius_min_m`` / ``radius_max_m``: disc radius, uniform (a person at leg height).
    - ``speed_max_mps``: walking speed, uniform in [0.3, this] m/s, either direction.
    - ``standing_fraction``: share of people who stand still.
    - ``lateral_min_m`` / ``lateral_max_m``: distance from the route's centre line (m, either
      side), so people pass beside the robot.
    - ``personal_space_m``: people step aside to keep their centre at least this far from the
      robot's centre (m), as walkers do; a disc on the laser would hide half the scan.
    """

    enabled: bool = False
    people_per_100m: float = 6.0
    radius_min_m: float = 0.2
    radius_max_m: float = 0.3
    speed_max_mps: float = 1.3
    standing_fraction: float = 0.3
    lateral_min_m: float = 0.35
    lateral_max_m: float = 0.7
    personal_space_m: float = 0.8

    def __post_init__(self) -> None:
        if self.personal_space_m < 0:
            raise ValueError("personal_space_m must be >= 0")
        if self.people_per_100m < 0 or not (0 < self.radius_min_m <= self.radius_max_m):
            raise ValueError("people_per_100m >= 0 and 0 < radius_min_m <= radius_max_m required")
        if not (0.0 <= self.standing_fraction <= 1.0) or self.speed_max_mps < 0.3:
            raise ValueError("standing_fraction in [0, 1] and speed_max_mps >= 0.3 required")
        if not (0.0 <= self.lateral_min_m <= self.lateral_max_m):
            raise ValueError("need 0 <= lateral_min_m <= lateral_max_m")


@dataclass(frozen=True)
class SimulationParams:
    """Everything ``simulate`` takes: duration (s), optional kidnap time (s), and the parts."""

    duration_s: float = 120.0
    kidnap_at_s: float | None = None
    route: RouteParams = field(default_factory=RouteParams)
    drive: DriveParams = field(default_factory=DriveParams)
    odometry: OdometryParams = field(default_factory=OdometryParams)
    laser: LaserParams = field(default_factory=LaserParams)
    obstacles: ObstacleParams = field(default_factory=ObstacleParams)

    def __post_init__(self) -> None:
        if not (1.0 <= self.duration_s <= 24 * 3600):
            raise ValueError(f"duration_s must be in [1 s, 24 h], got {self.duration_s}")
        k = self.kidnap_at_s
        if k is not None and not (0.0 < k < self.duration_s):
            raise ValueError(f"kidnap_at_s must be in (0, duration_s), got {k}")


# ---------------------------------------------------------------------------------------------
# Results
# ---------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Route:
    """A planned route: a polyline ``xy`` (P, 2) in the map frame (m) every ~5 cm, its arc length
    ``arc_m`` (P,), and ``leg_end`` int64 (L,), the index of each leg's last point."""

    xy: F64
    arc_m: F64
    leg_end: I64

    @property
    def length_m(self) -> float:
        """Return the route's length in metres."""
        return float(self.arc_m[-1]) if self.arc_m.size else 0.0


@dataclass(frozen=True)
class SimulatedLog:
    """A simulated log and its ground truth (struct of arrays, SI units).

    - ``odom_t_ns`` int64 (M,), ``odom_pose`` float64 (M, 3): odometry records, the robot pose
      x_m, y_m, theta_rad in the odometry frame.
    - ``scan_t_ns`` int64 (S,), ``scan_odom`` float64 (S, 3): scan times and the odometry pose
      at each; ``ranges_m`` float32 (S, B); ``truth_pose`` float64 (S, 3): the true robot pose
      in the map frame at each scan (one per scan).
    - ``laser_offset`` (3,): the laser pose in the robot frame (x_m, y_m, theta_rad).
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

    @property
    def n_scans(self) -> int:
        """Return S, the number of scans."""
        return int(self.scan_t_ns.shape[0])

    @property
    def route_length_m(self) -> float:
        """Return the total length of the planned routes (m)."""
        return float(sum(r.length_m for r in self.routes))


# ---------------------------------------------------------------------------------------------
# Pose algebra
# ---------------------------------------------------------------------------------------------


def _wrap(a: F64) -> F64:
    """Return angles wrapped to [-pi, pi) (array)."""
    out: F64 = (a + math.pi) % (2.0 * math.pi) - math.pi
    return out


def compose(a: F64, b: F64) -> F64:
    """Return the SE(2) composition a (+) b of poses (..., 3): b expressed in a's frame."""
    a = np.asarray(a, dtype=np.float64)
    b = np.asarray(b, dtype=np.float64)
    c, s = np.cos(a[..., 2]), np.sin(a[..., 2])
    x = a[..., 0] + c * b[..., 0] - s * b[..., 1]
    y = a[..., 1] + s * b[..., 0] + c * b[..., 1]
    out: F64 = np.stack([x, y, _wrap(a[..., 2] + b[..., 2])], axis=-1)
    return out


def inverse(a: F64) -> F64:
    """Return the SE(2) inverse of poses (..., 3)."""
    a = np.asarray(a, dtype=np.float64)
    c, s = np.cos(a[..., 2]), np.sin(a[..., 2])
    x = -(c * a[..., 0] + s * a[..., 1])
    y = s * a[..., 0] - c * a[..., 1]
    out: F64 = np.stack([x, y, _wrap(-a[..., 2])], axis=-1)
    return out


# ---------------------------------------------------------------------------------------------
# Free space and route planning
# ---------------------------------------------------------------------------------------------


@njit(cache=True)
def _largest_component(mask):  # type: ignore[no-untyped-def]
    """Return uint8 (nx, ny): the largest 4-connected component of the nonzero cells of mask."""
    nx, ny = mask.shape
    label = np.zeros((nx, ny), dtype=np.int32)
    stack = np.empty(nx * ny, dtype=np.int64)
    best_label = 0
    best_size = 0
    cur = 0
    for sx in range(nx):
        for sy in range(ny):
            if mask[sx, sy] == 0 or label[sx, sy] != 0:
                continue
            cur += 1
            label[sx, sy] = cur
            top = 0
            stack[0] = sx * ny + sy
            top = 1
            size = 0
            while top > 0:
                top -= 1
                c = stack[top]
                cx = c // ny
                cy = c - cx * ny
                size += 1
                for k in range(4):
                    qx = cx + (1 if k == 0 else (-1 if k == 1 else 0))
                    qy = cy + (1 if k == 2 else (-1 if k == 3 else 0))
                    if 0 <= qx < nx and 0 <= qy < ny and mask[qx, qy] != 0:
                        if label[qx, qy] == 0:
                            label[qx, qy] = cur
                            stack[top] = qx * ny + qy
                            top += 1
            if size > best_size:
                best_size = size
                best_label = cur
    out = np.zeros((nx, ny), dtype=np.uint8)
    for ix in range(nx):
        for iy in range(ny):
            if best_label != 0 and label[ix, iy] == best_label:
                out[ix, iy] = 1
    return out


def wall_distance_m(grid: OccupancyGrid, free_max_occupancy: float) -> F64:
    """Return float64 (nx, ny): metres from each cell centre to the nearest non-free cell."""
    not_free = ~grid.free_mask(free_max_occupancy)
    out: F64 = distance_transform_m(not_free.astype(np.uint8), grid.resolution_m)
    return out


def drivable_mask(grid: OccupancyGrid, params: RouteParams) -> B1:
    """Return bool (nx, ny): cells at least ``clearance_m`` from non-free cells, largest region."""
    dist = wall_distance_m(grid, params.free_max_occupancy)
    ok = (dist >= max(params.clearance_m, 0.5 * grid.resolution_m)).astype(np.uint8)
    out: B1 = _largest_component(ok).astype(bool)
    return out


@njit(cache=True)
def _heap_push(hf, hn, size, f, node):  # type: ignore[no-untyped-def]
    """Push (f, node) on the binary min-heap held in hf / hn; return the new size."""
    i = size
    hf[i] = f
    hn[i] = node
    while i > 0:
        p = (i - 1) // 2
        if hf[p] <= hf[i]:
            break
        hf[p], hf[i] = hf[i], hf[p]
        hn[p], hn[i] = hn[i], hn[p]
        i = p
    return size + 1


@njit(cache=True)
def _heap_pop(hf, hn, size):  # type: ignore[no-untyped-def]
    """Pop the smallest entry of the heap; return (f, node, new size)."""
    f = hf[0]
    node = hn[0]
    size -= 1
    hf[0] = hf[size]
    hn[0] = hn[size]
    i = 0
    while True:
        lft = 2 * i + 1
        rgt = lft + 1
        m = i
        if lft < size and hf[lft] < hf[m]:
            m = lft
        if rgt < size and hf[rgt] < hf[m]:
            m = rgt
        if m == i:
            break
        hf[m], hf[i] = hf[i], hf[m]
        hn[m], hn[i] = hn[i], hn[m]
        i = m
    return f, node, size


@njit(cache=True)
def astar_cells(cost, sx, sy, gx, gy):  # type: ignore[no-untyped-def]
    """Return int64 (K, 2) cells of the cheapest 8-connected path from (sx, sy) to (gx, gy).

    ``cost`` float64 (nx, ny) is the cost per cell step length (>= 1 where passable, inf where
    not); a move costs its length (1 or sqrt 2) times the mean cost of its two cells. A* with
    the (admissible) Euclidean heuristic (Hart, Nilsson, Raphael 1968). Empty if unreachable.
    """
    nx, ny = cost.shape
    n = nx * ny
    g = np.full(n, np.inf)
    parent = np.full(n, -1, dtype=np.int64)
    closed = np.zeros(n, dtype=np.uint8)
    cap = 16
    for ix in range(nx):
        for iy in range(ny):
            if cost[ix, iy] < np.inf:
                cap += 8
    hf = np.empty(cap)
    hn = np.empty(cap, dtype=np.int64)
    start = sx * ny + sy
    goal = gx * ny + gy
    g[start] = 0.0
    size = _heap_push(hf, hn, 0, math.hypot(gx - sx, gy - sy), start)
    found = False
    while size > 0:
        _, c, size = _heap_pop(hf, hn, size)
        if closed[c]:
            continue
        closed[c] = 1
        if c == goal:
            found = True
            break
        cx = c // ny
        cy = c - cx * ny
        for dx in range(-1, 2):
            for dy in range(-1, 2):
                if dx == 0 and dy == 0:
                    continue
                qx = cx + dx
                qy = cy + dy
                if qx < 0 or qx >= nx or qy < 0 or qy >= ny:
                    continue
                if cost[qx, qy] == np.inf:
                    continue
                # No corner cutting: a diagonal move needs both side cells passable.
                if (
                    dx != 0
                    and dy != 0
                    and (cost[cx + dx, cy] == np.inf or cost[cx, cy + dy] == np.inf)
                ):
                    continue
                q = qx * ny + qy
                if closed[q]:
                    continue
                step = 1.4142135623730951 if (dx != 0 and dy != 0) else 1.0
                ng = g[c] + step * 0.5 * (cost[cx, cy] + cost[qx, qy])
                if ng < g[q]:
                    g[q] = ng
                    parent[q] = c
                    if size < cap:
                        size = _heap_push(hf, hn, size, ng + math.hypot(gx - qx, gy - qy), q)
    if not found:
        return np.zeros((0, 2), dtype=np.int64)
    k = 0
    c = goal
    while c != -1:
        k += 1
        c = parent[c]
    out = np.empty((k, 2), dtype=np.int64)
    c = goal
    for i in range(k - 1, -1, -1):
        out[i, 0] = c // ny
        out[i, 1] = c - (c // ny) * ny
        c = parent[c]
    return out


@njit(cache=True)
def _line_of_sight(mask, x0, y0, x1, y1, step):  # type: ignore[no-untyped-def]
    """Return whether every sample (every ``step`` cells) of the segment lies on mask cells."""
    nx, ny = mask.shape
    length = math.hypot(x1 - x0, y1 - y0)
    n = int(math.ceil(length / step)) + 1
    for k in range(n + 1):
        t = k / n
        ix = int(math.floor(x0 + t * (x1 - x0)))
        iy = int(math.floor(y0 + t * (y1 - y0)))
        if ix < 0 or ix >= nx or iy < 0 or iy >= ny or mask[ix, iy] == 0:
            return False
    return True


@njit(cache=True)
def shortcut_path(mask, cells, max_segment_cells):  # type: ignore[no-untyped-def]
    """Return float64 (K, 2) corner points (cell units, cell centres) of a path shortened by line
    of sight on the uint8 mask: from each corner, jump to the farthest visible path cell."""
    n = cells.shape[0]
    out = np.empty((n, 2))
    out[0, 0] = cells[0, 0] + 0.5
    out[0, 1] = cells[0, 1] + 0.5
    k = 1
    i = 0
    while i < n - 1:
        j = i + 1
        while j + 1 < n:
            x0 = cells[i, 0] + 0.5
            y0 = cells[i, 1] + 0.5
            x1 = cells[j + 1, 0] + 0.5
            y1 = cells[j + 1, 1] + 0.5
            if math.hypot(x1 - x0, y1 - y0) > max_segment_cells:
                break
            if not _line_of_sight(mask, x0, y0, x1, y1, 0.25):
                break
            j += 1
        out[k, 0] = cells[j, 0] + 0.5
        out[k, 1] = cells[j, 1] + 0.5
        k += 1
        i = j
    return out[:k].copy()


def _resample_polyline(points: F64, step_m: float) -> tuple[F64, F64]:
    """Return (xy (P, 2), arc (P,)): the polyline (K, 2) resampled every ~``step_m`` metres."""
    seg = np.hypot(*np.diff(points, axis=0).T)
    arc = np.concatenate([[0.0], np.cumsum(seg)])
    total = float(arc[-1])
    n = max(2, int(math.ceil(total / step_m)) + 1)
    s = np.linspace(0.0, total, n)
    xy = np.stack([np.interp(s, arc, points[:, 0]), np.interp(s, arc, points[:, 1])], axis=1)
    return xy, s


def _cost_map(grid: OccupancyGrid, drivable: B1, params: RouteParams) -> F64:
    """Return the A* cost per step: 1 + wall_cost * (1 - d / comfort_m)+ on drivable cells."""
    dist = wall_distance_m(grid, params.free_max_occupancy)
    near = np.clip(1.0 - dist / params.comfort_m, 0.0, 1.0)
    cost: F64 = np.where(drivable, 1.0 + params.wall_cost * near, np.inf)
    return np.ascontiguousarray(cost)


def _pick_far_cell(
    cells: I64, from_xy: F64, min_dist_m: float, grid: OccupancyGrid, rng: np.random.Generator
) -> int:
    """Return the index of a random cell (K, 2) at least ``min_dist_m`` from ``from_xy`` (map
    frame), or the farthest of 64 candidates if none is that far."""
    cand = rng.integers(0, cells.shape[0], size=64)
    res = grid.resolution_m
    dx = grid.origin_x_m + (cells[cand, 0] + 0.5) * res - from_xy[0]
    dy = grid.origin_y_m + (cells[cand, 1] + 0.5) * res - from_xy[1]
    d = np.hypot(dx, dy)
    far = np.flatnonzero(d >= min_dist_m)
    return int(cand[far[0]]) if far.size else int(cand[int(np.argmax(d))])


def plan_route(
    grid: OccupancyGrid,
    start_xy: F64,
    min_length_m: float,
    params: RouteParams,
    rng: np.random.Generator,
    *,
    drivable: B1 | None = None,
) -> Route:
    """Return a route from ``start_xy`` (2,) (map frame, on a drivable cell) through random
    waypoints until it is at least ``min_length_m`` long."""
    if drivable is None:
        drivable = drivable_mask(grid, params)
    cost = _cost_map(grid, drivable, params)
    # Shortcuts need more room than the route's cells, so that they do not hug corners.
    roomy = wall_distance_m(grid, params.free_max_occupancy) >= min(
        params.comfort_m, params.clearance_m + 0.3
    )
    mask = np.ascontiguousarray(drivable & roomy, dtype=np.uint8)
    cells = np.argwhere(drivable).astype(np.int64)
    res = grid.resolution_m
    ox, oy = grid.origin_x_m, grid.origin_y_m
    cur = np.array(
        [int(math.floor((start_xy[0] - ox) / res)), int(math.floor((start_xy[1] - oy) / res))]
    )
    if not drivable[cur[0], cur[1]]:
        raise ValueError(f"route start {start_xy} is not on a drivable cell")
    pieces: list[F64] = [np.asarray(start_xy, dtype=np.float64).reshape(1, 2)]
    leg_lengths: list[int] = []
    total = 0.0
    max_seg = 15.0 / res
    for _ in range(1000):
        if total >= min_length_m:
            break
        here = np.array([ox, oy]) + (cur + 0.5) * res
        k = _pick_far_cell(cells, here, params.waypoint_min_separation_m, grid, rng)
        goal = cells[k]
        path = astar_cells(cost, int(cur[0]), int(cur[1]), int(goal[0]), int(goal[1]))
        if path.shape[0] < 2:
            continue
        corners = shortcut_path(mask, path, max_seg)
        corners_m = np.stack([ox + corners[:, 0] * res, oy + corners[:, 1] * res], axis=1)
        corners_m[0] = pieces[-1][-1]
        xy, arc = _resample_polyline(corners_m, _PATH_STEP_M)
        pieces.append(xy[1:])
        leg_lengths.append(xy.shape[0] - 1)
        total += float(arc[-1])
        cur = goal
    xy = np.concatenate(pieces, axis=0)
    seg = np.hypot(*np.diff(xy, axis=0).T)
    arc = np.concatenate([[0.0], np.cumsum(seg)])
    leg_end = np.cumsum(np.asarray(leg_lengths, dtype=np.int64))
    return Route(np.ascontiguousarray(xy), arc, leg_end.astype(np.int64))


# ---------------------------------------------------------------------------------------------
# Driving
# ---------------------------------------------------------------------------------------------


@njit(cache=True)
def _wrap1(a: float) -> float:
    """Return ``a`` wrapped to [-pi, pi)."""
    return (a + math.pi) % (2.0 * math.pi) - math.pi


@njit(cache=True)
def drive_route(  # type: ignore[no-untyped-def]
    xy, arc, leg_end, cruise_mps, pause_s, start_pose, start_pause_s, n_steps, dt_s,
    lookahead_m, turn_rate_max, accel_max, turn_accel_max, turn_in_place_rad,
):  # fmt: skip
    """Return (pose (n+1, 3), d_trans (n,), d_rot (n,)): a unicycle following a route.

    ``xy`` (P, 2) / ``arc`` (P,) the route, ``leg_end`` (L,) each leg's last index,
    ``cruise_mps`` / ``pause_s`` (L,) per leg; pure pursuit (Coulter 1992) with speed and
    acceleration limits, turning in place above ``turn_in_place_rad``. ``d_trans`` / ``d_rot``
    are the true per-step motion (m, rad) in the robot frame (midpoint integration).
    """
    p = xy.shape[0]
    n_legs = leg_end.shape[0]
    pose = np.empty((n_steps + 1, 3))
    d_trans = np.zeros(n_steps)
    d_rot = np.zeros(n_steps)
    x, y, th = start_pose[0], start_pose[1], start_pose[2]
    pose[0, 0], pose[0, 1], pose[0, 2] = x, y, th
    v = 0.0
    w = 0.0
    idx = 0
    leg = 0
    pause = start_pause_s
    done = False
    for k in range(n_steps):
        # Progress: nearest route point a little ahead of the current one.
        best = idx
        best_d = 1e300
        # Do not look past the current leg's end (a route that doubles back would skip it).
        hi = min(p, idx + 60, (leg_end[leg] if leg < n_legs else p - 1) + 1)
        for j in range(idx, hi):
            d = (xy[j, 0] - x) ** 2 + (xy[j, 1] - y) ** 2
            if d < best_d:
                best_d = d
                best = j
        idx = best
        v_t = 0.0
        w_t = 0.0
        if pause > 0.0:
            pause -= dt_s
        elif not done:
            end = leg_end[leg] if leg < n_legs else p - 1
            stop_at_end = leg >= n_legs - 1 or pause_s[leg] > 0.0
            # Leg finished: start its pause, move on to the next leg.
            if idx >= end or math.hypot(xy[end, 0] - x, xy[end, 1] - y) < 0.15:
                if leg < n_legs:
                    pause = pause_s[leg]
                leg += 1
                if leg >= n_legs:
                    done = True
            if not done and pause <= 0.0:
                end = leg_end[leg]
                limit = end  # aim at most at the leg's end: waypoints are visited
                target = idx
                while target < limit and arc[target] - arc[idx] < lookahead_m:
                    target += 1
                tx = xy[target, 0]
                ty = xy[target, 1]
                dist = math.hypot(tx - x, ty - y)
                e = _wrap1(math.atan2(ty - y, tx - x) - th)
                cruise = cruise_mps[leg]
                if dist < 0.05:
                    e = 0.0  # the bearing of a target this close is noise
                if abs(e) > turn_in_place_rad:
                    v_t = 0.0
                    w_t = turn_rate_max if e > 0 else -turn_rate_max
                else:
                    ld = max(dist, 0.05)
                    kappa = 2.0 * math.sin(e) / ld
                    v_t = cruise * max(math.cos(e), 0.0)
                    if stop_at_end:
                        remaining = arc[end] - arc[idx]
                        v_t = min(v_t, math.sqrt(2.0 * accel_max * max(remaining, 0.0)) + 0.02)
                    w_t = v_t * kappa
                    if abs(w_t) > turn_rate_max:
                        v_t = turn_rate_max / abs(kappa)
                        w_t = turn_rate_max if w_t > 0 else -turn_rate_max
        dv = min(max(v_t - v, -accel_max * dt_s), accel_max * dt_s)
        dw = min(max(w_t - w, -turn_accel_max * dt_s), turn_accel_max * dt_s)
        v += dv
        w += dw
        if abs(v) < 1e-9:
            v = 0.0
        if abs(w) < 1e-9:
            w = 0.0
        dt_tr = v * dt_s
        dt_rot = w * dt_s
        mid = th + 0.5 * dt_rot
        x += dt_tr * math.cos(mid)
        y += dt_tr * math.sin(mid)
        th = _wrap1(th + dt_rot)
        pose[k + 1, 0], pose[k + 1, 1], pose[k + 1, 2] = x, y, th
        d_trans[k] = dt_tr
        d_rot[k] = dt_rot
    return pose, d_trans, d_rot


@njit(cache=True)
def integrate_odometry(  # type: ignore[no-untyped-def]
    start, d_trans, d_rot, noise, scale, rot_scale, bias_per_m, s_trans, s_rot_rot, s_rot_trans
):  # fmt: skip
    """Return float64 (n+1, 3) odometry poses: the increments (n,) with drift and noise (n, 2).

    Measured translation ``d (1 + scale) + s_trans sqrt|d| n0``; rotation
    ``r (1 + rot_scale) + bias_per_m |d| + sqrt(s_rot_rot^2 |r| + s_rot_trans^2 |d|) n1``;
    ``noise`` holds standard normal draws; midpoint integration as the truth.
    """
    n = d_trans.shape[0]
    out = np.empty((n + 1, 3))
    x, y, th = start[0], start[1], start[2]
    out[0, 0], out[0, 1], out[0, 2] = x, y, th
    for k in range(n):
        d = d_trans[k]
        r = d_rot[k]
        ad = abs(d)
        md = d * (1.0 + scale) + s_trans * math.sqrt(ad) * noise[k, 0]
        sd_r = math.sqrt(s_rot_rot * s_rot_rot * abs(r) + s_rot_trans * s_rot_trans * ad)
        mr = r * (1.0 + rot_scale) + bias_per_m * ad + sd_r * noise[k, 1]
        mid = th + 0.5 * mr
        x += md * math.cos(mid)
        y += md * math.sin(mid)
        th = _wrap1(th + mr)
        out[k + 1, 0], out[k + 1, 1], out[k + 1, 2] = x, y, th
    return out


# ---------------------------------------------------------------------------------------------
# Laser
# ---------------------------------------------------------------------------------------------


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
    out: F32 = z.astype(np.float32)
    return out


def _people_centres(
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


def true_ranges_m(grid: OccupancyGrid, laser_poses: F64, params: LaserParams) -> F64:
    """Return float64 (S, B) exact map ranges (A&W 1987) from laser poses (S, 3) in the map."""
    ray_map = prepare_ray_map(grid, params.occupied_threshold)
    out = cast_exact_many(
        ray_map.occupied, ray_map.resolution_m, ray_map.origin_x_m, ray_map.origin_y_m,
        np.ascontiguousarray(laser_poses, dtype=np.float64), params.beam_angles_rad(),
        float(params.range_max_m),
    )  # fmt: skip
    return np.asarray(out, dtype=np.float64)


# ---------------------------------------------------------------------------------------------
# The whole simulation
# ---------------------------------------------------------------------------------------------


def _record_steps(
    n_steps: int, lo_s: float, hi_s: float, dt_s: float, first: int, rng: np.random.Generator
) -> I64:
    """Return int64 step indices from ``first`` with gaps uniform in [lo_s, hi_s] (>= 1 step)."""
    n_max = int(n_steps * dt_s / lo_s) + 2
    gaps = np.maximum(np.round(rng.uniform(lo_s, hi_s, n_max) / dt_s).astype(np.int64), 1)
    steps = first + np.concatenate([[0], np.cumsum(gaps)])
    out: I64 = steps[steps <= n_steps].astype(np.int64)
    return out


def _drive(
    route: Route, start_pose: F64, start_pause_s: float, n_steps: int, params: DriveParams,
    rng: np.random.Generator,
) -> tuple[F64, F64, F64]:  # fmt: skip
    """Return (pose (n+1, 3), d_trans (n,), d_rot (n,)) following ``route`` (random leg speeds)."""
    n_legs = max(route.leg_end.shape[0], 1)
    cruise = rng.uniform(params.speed_min_mps, params.speed_max_mps, n_legs)
    pause = np.where(
        rng.random(n_legs) < params.pause_probability,
        rng.uniform(0.0, params.pause_max_s, n_legs), 0.0,
    )  # fmt: skip
    leg_end = route.leg_end if route.leg_end.size else np.array([route.xy.shape[0] - 1])
    out: tuple[F64, F64, F64] = drive_route(
        route.xy, route.arc_m, leg_end.astype(np.int64), cruise, pause,
        np.asarray(start_pose, dtype=np.float64), float(start_pause_s), int(n_steps),
        params.dt_s, params.lookahead_m, params.turn_rate_max_rad_s, params.accel_max_mps2,
        params.turn_accel_max_rad_s2, params.turn_in_place_rad,
    )  # fmt: skip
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
    start_pause = float(rng.uniform(0.0, dp.start_pause_max_s))
    k_kid = n_steps if params.kidnap_at_s is None else int(round(params.kidnap_at_s / dp.dt_s))
    k_kid = min(max(k_kid, 1), n_steps)
    need_a = dp.speed_max_mps * k_kid * dp.dt_s * 1.05 + 5.0
    route_a = plan_route(grid, start_xy, need_a, params.route, rng, drivable=drivable)
    pose_a, dtr_a, drot_a = _drive(route_a, start_pose, start_pause, k_kid, dp, rng)
    routes = [route_a]
    jump = 0.0
    if k_kid < n_steps:
        here = pose_a[-1, :2]
        k = _pick_far_cell(cells, here, params.route.kidnap_min_jump_m, grid, rng)
        new_xy = cell_xy(k)
        new_pose = np.array([new_xy[0], new_xy[1], rng.uniform(-math.pi, math.pi)])
        jump = float(np.hypot(*(new_xy - here)))
        need_b = dp.speed_max_mps * (n_steps - k_kid) * dp.dt_s * 1.05 + 5.0
        route_b = plan_route(grid, new_xy, need_b, params.route, rng, drivable=drivable)
        pose_b, dtr_b, drot_b = _drive(route_b, new_pose, 0.0, n_steps - k_kid, dp, rng)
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
    offset = np.array([lp.offset_x_m, 0.0, 0.0])
    laser_map = compose(truth_scan, offset)
    ranges = true_ranges_m(grid, laser_map, lp)
    n_people = 0
    if params.obstacles.enabled:
        t_s = scan_steps.astype(np.float64) * dp.dt_s
        centres, radii = _people_centres(
            tuple(routes), t_s, truth_scan[:, :2], params.obstacles, rng
        )
        n_people = int(radii.shape[0])
        if n_people:
            ranges = occlude_with_discs(
                np.ascontiguousarray(ranges), np.ascontiguousarray(laser_map),
                lp.beam_angles_rad(), centres, radii,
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
    )
