"""Robot profiles: beam geometry, the mount (offset, yaw, upside down), the stationary start."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from mcl.geometry import compose
from mcl.sim.laser import LaserParams, beam_noise, true_ranges_m
from mcl.sim.profiles import PROFILES, RobotProfile, profile_names, simulation_params
from mcl.sim.simulate import simulate
from mcl.types import OccupancyGrid


def room(res: float = 0.05) -> OccupancyGrid:
    """Return a room free for |x| < 2 m, |y| < 3 m, walled by occupied cells (origin centred)."""
    nx, ny = int(round(5.0 / res)), int(round(7.0 / res))
    x = -2.5 + (np.arange(nx) + 0.5) * res
    y = -3.5 + (np.arange(ny) + 0.5) * res
    free = (np.abs(x)[:, None] < 2.0) & (np.abs(y)[None, :] < 3.0)
    occ = np.where(free, 0.0, 1.0)
    return OccupancyGrid(occ, np.zeros_like(free), res, -2.5, -3.5)


def test_named_profiles_and_their_beam_angles() -> None:
    assert profile_names() == ("turtlebot4", "lidar270", "flipped180")
    tb = PROFILES["turtlebot4"].laser
    a = tb.beam_angles_rad()
    # 360 degrees over [-pi, pi): 720 distinct directions, the last not doubling the first.
    assert a.shape == (720,) and a[0] == -math.pi
    assert a[-1] + tb.angle_increment_rad == pytest.approx(math.pi, abs=1e-12)
    assert tb.offset_yaw_rad == pytest.approx(math.pi / 2) and not tb.upside_down
    assert (tb.range_min_m, tb.range_max_m) == (0.15, 12.0)
    assert 1 / (0.5 * (tb.period_min_s + tb.period_max_s)) == pytest.approx(7.8, abs=0.1)
    p = PROFILES["turtlebot4"]
    assert (p.map_resolution_m, p.free_thresh, p.duration_s, p.odom_topic) == (
        0.03,
        0.25,
        46.0,
        "/odom",
    )
    assert p.drive.start_pause_min_s == p.drive.start_pause_max_s == 10.0
    w = PROFILES["lidar270"]
    b = w.laser.beam_angles_rad()
    assert b.shape == (1081,) and w.odom_topic is None and w.map_resolution_m == 0.05
    assert b[0] == pytest.approx(-0.75 * math.pi) and b[-1] == pytest.approx(0.75 * math.pi)
    assert (w.laser.range_min_m, w.laser.range_max_m) == (0.05, 30.0)
    f = PROFILES["flipped180"].laser
    assert f.upside_down
    np.testing.assert_array_equal(f.mount_beam_angles_rad(), -f.beam_angles_rad())


def test_mount_offset_yaw_and_upside_down_in_a_room() -> None:
    g = room()
    robot = np.array([[0.0, 0.0, 0.0]])
    beams = dict(n_beams=3, angle_min_rad=-math.pi / 2, angle_increment_rad=math.pi / 2)
    # Laser 0.5 m ahead, yawed +90 degrees: its beam 0 (laser -90 deg) looks along the robot's
    # +x, beam 1 along +y, beam 2 along -x.
    lp = LaserParams(offset_x_m=0.5, offset_yaw_rad=math.pi / 2, **beams)  # type: ignore[arg-type]
    r = true_ranges_m(g, compose(robot, lp.mount_offset), lp)
    np.testing.assert_allclose(r[0], [1.5, 3.0, 2.5], atol=1e-9)
    # Upside down the sweep turns clockwise: beam 0 now looks along -x, beam 2 along +x.
    up = dataclasses.replace(lp, upside_down=True)
    r_up = true_ranges_m(g, compose(robot, up.mount_offset), up)
    np.testing.assert_allclose(r_up[0], [2.5, 3.0, 1.5], atol=1e-9)
    # A side offset shortens the beam towards that side.
    side = dataclasses.replace(lp, offset_x_m=0.0, offset_y_m=1.0)
    np.testing.assert_allclose(
        true_ranges_m(g, compose(robot, side.mount_offset), side)[0], [2.0, 2.0, 2.0], atol=1e-9
    )


def test_upside_down_reverses_a_symmetric_scan() -> None:
    g = room()
    rng = np.random.default_rng(4)
    poses = np.stack([rng.uniform(-1.5, 1.5, 20), rng.uniform(-2.5, 2.5, 20),
                      rng.uniform(-math.pi, math.pi, 20)], axis=1)  # fmt: skip
    lp = PROFILES["flipped180"].laser
    normal = dataclasses.replace(lp, upside_down=False)
    up = true_ranges_m(g, compose(poses, lp.mount_offset), lp)
    down = true_ranges_m(g, compose(poses, normal.mount_offset), normal)
    np.testing.assert_array_equal(up, down[:, ::-1])


def test_invalid_share_and_no_extra_draws_without_it() -> None:
    true = np.full((200, 300), 4.0)
    lp = LaserParams()
    a, b = np.random.default_rng(1), np.random.default_rng(1)
    z0 = beam_noise(true, lp, a)
    z1 = beam_noise(true, dataclasses.replace(lp, p_invalid=0.0), b)
    np.testing.assert_array_equal(z0, z1)
    assert a.random() == b.random()  # p_invalid = 0 draws nothing more
    z = beam_noise(true, dataclasses.replace(lp, p_invalid=0.2), np.random.default_rng(2))
    assert np.isnan(z).mean() == pytest.approx(0.2, abs=0.01)


def test_profile_fields_are_checked() -> None:
    with pytest.raises(ValueError, match="free_thresh"):
        RobotProfile(name="x", description="x", free_thresh=0.7)
    with pytest.raises(ValueError, match="distinct"):
        RobotProfile(name="x", description="x", mount_frame="laser")
    with pytest.raises(ValueError, match="range_min"):
        LaserParams(range_min_m=100.0)
    with pytest.raises(ValueError, match="360"):
        LaserParams(n_beams=400, angle_increment_rad=math.pi / 180)


def test_stationary_start_holds_truth_and_odometry() -> None:
    prof = PROFILES["flipped180"]
    drive = dataclasses.replace(prof.drive, start_pause_min_s=3.0, start_pause_max_s=3.0)
    params = dataclasses.replace(simulation_params(prof, 8.0), drive=drive)
    s = simulate(
        room(),
        dataclasses.replace(
            params,
            route=dataclasses.replace(params.route, clearance_m=0.3, waypoint_min_separation_m=1.0),
        ),
        np.random.default_rng(0),
    )
    still = s.scan_t_ns < 3.0e9
    moving = s.scan_t_ns > 4.0e9
    assert still.sum() > 10 and moving.sum() > 10
    np.testing.assert_array_equal(
        s.truth_pose[still], np.broadcast_to(s.truth_pose[0], (still.sum(), 3))
    )
    np.testing.assert_array_equal(
        s.scan_odom[still], np.broadcast_to(s.scan_odom[0], (still.sum(), 3))
    )
    assert np.hypot(*(s.truth_pose[-1, :2] - s.truth_pose[0, :2])) > 0.3
    assert s.upside_down and s.range_min_m == 0.05 and s.ranges_m.shape[1] == 361
