"""The marching caster (sphere tracing on a distance transform): hand values within a cell."""

from __future__ import annotations

from mcl.raycast.marching import cast_marching
from mcl.raycast.ray_map import prepare_distance_map, prepare_ray_map
from tests.mcl.raycast._grids import HAND_CASES, hand_grid


def test_scalar_kernel_matches_hand_values() -> None:
    rm = prepare_ray_map(hand_grid())
    args = (rm.occupied, rm.resolution_m, rm.origin_x_m, rm.origin_y_m)
    dist = prepare_distance_map(rm)
    for x, y, angle, max_r, expected in (c.values for c in HAND_CASES):
        m = cast_marching(dist, *args[1:], x, y, angle, max_r)
        assert abs(m - expected) <= 0.1 + 1e-9
