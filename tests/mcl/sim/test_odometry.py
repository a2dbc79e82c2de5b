"""Simulated odometry: a rigid transform of the truth without noise, drifting as drawn with it."""

from __future__ import annotations

import math

import numpy as np
import pytest

from mcl.geometry import compose, inverse
from tests.mcl.sim._data import sim


def test_noise_free_odometry_is_a_rigid_transform_of_the_truth() -> None:
    s = sim(5, 30.0, True)
    mapped = compose(np.broadcast_to(s.odom_origin_in_map, s.scan_odom.shape), s.scan_odom)
    np.testing.assert_allclose(mapped[:, :2], s.truth_pose[:, :2], atol=1e-9)
    dth = (mapped[:, 2] - s.truth_pose[:, 2] + math.pi) % (2 * math.pi) - math.pi
    np.testing.assert_allclose(dth, 0.0, atol=1e-9)
    # The odometry frame is not the map frame.
    assert np.hypot(*s.odom_origin_in_map[:2]) > 1.0
    np.testing.assert_allclose(compose(s.odom_origin_in_map, inverse(s.odom_origin_in_map)), 0,
                               atol=1e-12)  # fmt: skip


def test_odometry_drift_follows_the_drawn_scale_error() -> None:
    s = sim(6, 120.0, False)
    # Path lengths from consecutive odometry records vs the truth at the same scans.
    odo = np.hypot(*np.diff(s.scan_odom[:, :2], axis=0).T).sum()
    tru = np.hypot(*np.diff(s.truth_pose[:, :2], axis=0).T).sum()
    assert tru > 30.0
    assert odo / tru == pytest.approx(1.0 + s.scale_error, abs=0.004)
    # Drift: the odometry, mapped with its initial transform, wanders off the truth.
    mapped = compose(np.broadcast_to(s.odom_origin_in_map, s.scan_odom.shape), s.scan_odom)
    err = np.hypot(*(mapped[:, :2] - s.truth_pose[:, :2]).T)
    assert err[0] < 1e-9 and err[-1] > 0.2
