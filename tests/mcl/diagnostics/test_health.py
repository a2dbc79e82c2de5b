"""Health helpers: the odometry jump of an estimate and the spread of a covariance."""

from __future__ import annotations

import math

import numpy as np
import pytest

from mcl.diagnostics.health import odometry_jump_m, spread_m


def test_an_estimate_moved_by_the_odometry_has_no_jump() -> None:
    last, o0, o1 = np.array([1.0, 2.0, 0.5]), np.zeros(3), np.array([0.3, 0.0, 0.1])
    moved = np.array([1.0 + 0.3 * math.cos(0.5), 2.0 + 0.3 * math.sin(0.5), 0.6])
    assert odometry_jump_m(last, o0, o1, moved) == pytest.approx(0.0, abs=1e-12)
    assert odometry_jump_m(last, o0, o1, moved + np.array([0.3, 0.4, 0.0])) == pytest.approx(0.5)


def test_spread_is_the_root_of_the_xy_trace() -> None:
    assert spread_m(np.diag([0.09, 0.16, 1.0])) == pytest.approx(0.5)
    assert spread_m(np.zeros((3, 3))) == 0.0
