"""Pose interpolation: exact at stamps, linear between them, the shorter arc in heading."""

from __future__ import annotations

import math

import numpy as np

from mcl.evaluation.interpolate import interpolate_poses

S = 1_000_000_000  # ns per second


def test_heading_is_interpolated_along_the_shorter_arc() -> None:
    # Halfway between headings that wrap: the shorter arc, not through 0.
    p, _ = interpolate_poses(
        np.array([0, 2 * S]), np.array([[0, 0, math.pi - 0.1], [0, 0, -math.pi + 0.1]]),
        np.array([S]),
    )  # fmt: skip
    assert abs(abs(p[0, 2]) - math.pi) < 1e-9


def test_poses_are_exact_at_stamps_linear_between_and_nan_outside() -> None:
    t = np.array([0, 2 * S, 4 * S], dtype=np.int64)
    pose = np.array([[0.0, 0.0, 0.0], [2.0, 4.0, 0.2], [2.0, 4.0, 0.2]])
    p, inside = interpolate_poses(t, pose, np.array([-S, 0, S, 2 * S, 5 * S]))
    np.testing.assert_array_equal(inside, [False, True, True, True, False])
    np.testing.assert_allclose(p[1:4], [[0.0, 0.0, 0.0], [1.0, 2.0, 0.1], [2.0, 4.0, 0.2]])
    assert np.isnan(p[[0, 4]]).all()
    empty, none = interpolate_poses(np.zeros(0, np.int64), np.zeros((0, 3)), np.array([0]))
    assert np.isnan(empty).all() and not none.any()
