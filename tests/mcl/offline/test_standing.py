"""A standing start: the offline path holds the pose at which the robot starts to move."""

from __future__ import annotations

import numpy as np

from mcl.geometry import compose_delta
from mcl.motion.odometry import OdometryMotionParams
from mcl.offline.standing import first_moving_scan, hold_standing_start

GATE = OdometryMotionParams()  # 0.02 m / 0.03 rad


def odometry(n_standing: int, n_moving: int) -> np.ndarray:
    """Return (S, 3) odometry: a robot that jitters below the gate, then drives along +x."""
    jitter = np.zeros((n_standing, 3))
    jitter[:, 0] = 0.001 * np.arange(n_standing) % 0.005  # < 2 cm, < 0.03 rad
    jitter[:, 2] = 0.002
    drive = np.zeros((n_moving, 3))
    drive[:, 0] = 0.1 * np.arange(1, n_moving + 1)
    drive[:, 2] = 0.002
    return np.concatenate([jitter, drive])


def test_the_first_moving_scan_is_the_first_past_the_motion_gate() -> None:
    assert first_moving_scan(odometry(5, 3), GATE) == 5
    assert first_moving_scan(odometry(1, 3), GATE) == 1
    assert first_moving_scan(odometry(4, 0), GATE) == 4  # never moves
    assert first_moving_scan(np.zeros((0, 3)), GATE) == 0


def test_the_standing_scans_take_the_moving_pose_carried_back() -> None:
    odom = odometry(5, 4)
    path = np.zeros((9, 3))
    path[:5] = [[30.0 + k, -7.0, 2.0] for k in range(5)]  # where the genealogy put them
    path[5:] = [[10.0 + 0.1 * k, 4.0, 0.5] for k in range(4)]
    out = hold_standing_start(path, odom, GATE)
    for i in range(5):
        np.testing.assert_array_equal(out[i], compose_delta(path[5], odom[5], odom[i]))
        assert np.hypot(out[i, 0] - 10.0, out[i, 1] - 4.0) < 0.12  # within the drive's 0.1 m
    np.testing.assert_array_equal(out[5:], path[5:])
    assert path[0, 0] == 30.0  # the input is left alone


def test_a_robot_that_never_moves_keeps_its_last_pose() -> None:
    odom = np.zeros((4, 3))
    path = np.array([[1.0, 2.0, 0.1], [3.0, 4.0, 0.2], [5.0, 6.0, 0.3], [7.0, 8.0, 0.4]])
    out = hold_standing_start(path, odom, GATE)
    np.testing.assert_allclose(out, np.tile(path[-1], (4, 1)))
    assert hold_standing_start(np.zeros((0, 3)), np.zeros((0, 3)), GATE).shape == (0, 3)


def test_the_anchor_is_where_the_path_settles_after_little_driving() -> None:
    odom = odometry(5, 6)  # drives 0.1 m per scan from scan 5
    path = np.zeros((11, 3))
    path[:7] = [[30.0 + k, -7.0, 2.0] for k in range(7)]  # unsettled poses, moving included
    path[7:] = [[10.0 + 0.1 * k, 4.0, 0.002] for k in range(4)]  # continuous with the odometry
    out = hold_standing_start(path, odom, GATE, max_carry_m=0.5)
    for i in range(7):
        np.testing.assert_array_equal(out[i], compose_delta(path[7], odom[7], odom[i]))
    np.testing.assert_array_equal(out[7:], path[7:])
    # the path jumps 0.1 m and 0.2 m after the first moving scan: within 0.05 m, scan 5 anchors
    far = hold_standing_start(path, odom, GATE, max_carry_m=0.05)
    np.testing.assert_array_equal(far, hold_standing_start(path, odom, GATE))
    np.testing.assert_array_equal(far[5:], path[5:])
