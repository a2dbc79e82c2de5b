"""Drive a unicycle along a route: pure pursuit with speed, acceleration and turn limits.

The follower is pure pursuit (Coulter 1992) at a cruise speed drawn per leg from
[speed_min, speed_max] m/s, with acceleration and turn-rate limits; it turns in place when the
route doubles back and pauses at random at waypoints. The motion is integrated every ``dt_s``
(midpoint rule); the per-step increments (translation, rotation) are the true motion that the
odometry then corrupts.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit

from mcl.geometry import wrap_angle
from mcl.params import param
from mcl.sim.routes import Route
from mcl.types import F64

__all__ = ["DriveParams", "drive", "drive_route"]


@dataclass(frozen=True)
class DriveParams:
    """The unicycle and its route follower (SI units)."""

    speed_min_mps: float = param(
        0.2,
        "Lowest cruise speed; each leg's speed is uniform in [speed_min, speed_max].",
        unit="m/s",
    )
    speed_max_mps: float = param(
        0.5,
        "Highest cruise speed; each leg's speed is uniform in [speed_min, speed_max].",
        unit="m/s",
    )
    turn_rate_max_rad_s: float = param(0.8, "Angular speed limit.", unit="rad/s")
    accel_max_mps2: float = param(0.5, "Linear acceleration limit.", unit="m/s^2")
    turn_accel_max_rad_s2: float = param(2.0, "Angular acceleration limit.", unit="rad/s^2")
    lookahead_m: float = param(
        0.6, "Pure-pursuit lookahead distance.", unit="m", source="Coulter 1992"
    )
    turn_in_place_rad: float = param(
        math.radians(50.0),
        "Above this heading error the robot stops and turns in place.",
        unit="rad",
    )
    pause_probability: float = param(
        0.3, "Chance of a pause at a waypoint.", unit="probability 0..1"
    )
    pause_max_s: float = param(
        3.0, "Longest pause at a waypoint (its duration is uniform in [0, this]).", unit="s"
    )
    start_pause_min_s: float = param(
        0.0,
        "The robot stands still at first for at least this; the time is uniform in "
        "[start_pause_min, start_pause_max].",
        unit="s",
    )
    start_pause_max_s: float = param(
        2.0, "The robot stands still at first for up to this (uniform).", unit="s"
    )
    dt_s: float = param(0.01, "Integration step; every timestamp is a multiple of it.", unit="s")

    def __post_init__(self) -> None:
        if not (0.0 < self.speed_min_mps <= self.speed_max_mps):
            raise ValueError("need 0 < speed_min_mps <= speed_max_mps")
        if min(self.turn_rate_max_rad_s, self.accel_max_mps2, self.turn_accel_max_rad_s2) <= 0:
            raise ValueError("turn rate and acceleration limits must be > 0")
        if self.lookahead_m <= 0 or self.dt_s <= 0 or self.dt_s > 0.1:
            raise ValueError("lookahead_m must be > 0 and dt_s in (0, 0.1]")
        if not (0.0 <= self.start_pause_min_s <= self.start_pause_max_s):
            raise ValueError("need 0 <= start_pause_min_s <= start_pause_max_s")
        if round(self.dt_s * 1e9) % 1000:
            raise ValueError("dt_s must be a whole number of microseconds (course log stamps)")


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
                e = wrap_angle(math.atan2(ty - y, tx - x) - th)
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
        th = wrap_angle(th + dt_rot)
        pose[k + 1, 0], pose[k + 1, 1], pose[k + 1, 2] = x, y, th
        d_trans[k] = dt_tr
        d_rot[k] = dt_rot
    return pose, d_trans, d_rot


def drive(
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
