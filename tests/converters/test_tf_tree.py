"""Planar poses of quaternions: yaw and the upside-down test, for any quaternion length."""

from __future__ import annotations

import math

import pytest

from converters.tf_tree import is_upside_down, yaw_rad


@pytest.mark.parametrize("scale", [1.0, 2.0, 0.5])
@pytest.mark.parametrize("yaw", [0.0, 1.0, -2.5, math.pi / 2])
def test_yaw_of_scaled_quaternions(scale: float, yaw: float) -> None:
    q = (0.0, 0.0, scale * math.sin(yaw / 2), scale * math.cos(yaw / 2))
    assert yaw_rad(*q) == pytest.approx(yaw, abs=1e-12)
    assert not is_upside_down(*q)


@pytest.mark.parametrize("scale", [1.0, 3.0])
def test_roll_pi_is_upside_down_at_any_length(scale: float) -> None:
    assert is_upside_down(scale * 1.0, 0.0, 0.0, 0.0)
    r = math.radians(80)  # rolled 80 degrees: the z axis still points up
    assert not is_upside_down(scale * math.sin(r / 2), 0.0, 0.0, scale * math.cos(r / 2))
    r = math.radians(100)
    assert is_upside_down(scale * math.sin(r / 2), 0.0, 0.0, scale * math.cos(r / 2))
