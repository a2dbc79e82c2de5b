"""The Bresenham (1965) caster: hand values within one cell."""

from __future__ import annotations

from mcl.raycast.bresenham import cast_bresenham
from mcl.raycast.ray_map import prepare_ray_map
from tests.mcl.raycast._grids import HAND_CASES, hand_grid


def test_scalar_kernel_matches_hand_values() -> None:
    rm = prepare_ray_map(hand_grid())
    args = (rm.occupied, rm.resolution_m, rm.origin_x_m, rm.origin_y_m)
    for x, y, angle, max_r, expected in (c.values for c in HAND_CASES):
        assert abs(cast_bresenham(*args, x, y, angle, max_r) - expected) <= 0.1 + 1e-9
