"""Prepared maps: the occupied mask stops rays at unknown and likely-occupied cells."""

from __future__ import annotations

import numpy as np

from mcl.raycast.distance import distance_transform_m
from mcl.raycast.ray_map import prepare_distance_map, prepare_ray_map
from tests.mcl.raycast._grids import RES, hand_grid


def test_ray_map_marks_occupied_and_unknown_cells() -> None:
    g = hand_grid()
    rm = prepare_ray_map(g)
    assert rm.occupied.dtype == np.uint8 and rm.occupied.flags.c_contiguous
    assert rm.shape == (10, 10) and rm.resolution_m == RES
    np.testing.assert_array_equal(rm.occupied, g.occupied_mask(0.35).astype(np.uint8))
    assert rm.occupied[0, 0] == 1 and rm.occupied[7, 3] == 1 and rm.occupied[2, 8] == 1
    assert prepare_ray_map(g, 0.95).occupied[2, 8] == 0  # P(occ) 0.9 below the threshold


def test_distance_map_is_the_float32_transform() -> None:
    rm = prepare_ray_map(hand_grid())
    d = prepare_distance_map(rm)
    assert d.dtype == np.float32 and d.flags.c_contiguous
    want = distance_transform_m(rm.occupied, rm.resolution_m).astype(np.float32)
    np.testing.assert_array_equal(d, want)
