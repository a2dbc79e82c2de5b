"""The route follower: a unicycle reaches the route's end within its speed limits."""

from __future__ import annotations

import numpy as np
import pytest

from mcl.sim.drive import DriveParams, drive
from mcl.sim.routes import Route


def straight_route(length_m: float) -> Route:
    """Return a one-leg route along +x from the origin, a point every 5 cm."""
    n = round(length_m / 0.05) + 1
    arc = np.linspace(0.0, length_m, n)
    xy = np.stack([arc, np.zeros(n)], axis=1)
    return Route(xy, arc, np.array([n - 1], dtype=np.int64))


def test_a_straight_route_is_driven_to_its_end_within_the_limits() -> None:
    p = DriveParams()
    route = straight_route(5.0)
    pose, d_trans, d_rot = drive(route, np.zeros(3), 0.0, 3000, p, np.random.default_rng(0))
    assert pose.shape == (3001, 3) and d_trans.shape == d_rot.shape == (3000,)
    # 30 s is time enough for 5 m: it stops at the end of the leg, on the line.
    assert np.hypot(pose[-1, 0] - 5.0, pose[-1, 1]) < 0.2
    assert np.abs(pose[:, 1]).max() < 1e-9 and np.all(d_rot == 0.0)
    speed = d_trans / p.dt_s
    assert speed.max() <= p.speed_max_mps + 1e-9 and speed.min() >= 0.0
    assert np.abs(np.diff(speed)).max() <= p.accel_max_mps2 * p.dt_s + 1e-9
    assert speed[-100:].max() == 0.0
    # The increments integrate to the poses (midpoint rule: straight, so exactly the sum).
    assert np.cumsum(d_trans)[-1] == pytest.approx(pose[-1, 0], abs=1e-9)


def test_it_turns_in_place_when_the_route_lies_behind() -> None:
    p = DriveParams()
    route = straight_route(3.0)
    _, d_trans, d_rot = drive(
        route, np.array([0.0, 0.0, np.pi]), 0.0, 200, p, np.random.default_rng(1)
    )
    # Facing away: it turns before it moves, no faster than the turn-rate limit.
    assert np.all(d_trans[:50] == 0.0) and np.abs(d_rot[:50]).sum() > 0.0
    assert np.abs(d_rot).max() <= p.turn_rate_max_rad_s * p.dt_s + 1e-12
