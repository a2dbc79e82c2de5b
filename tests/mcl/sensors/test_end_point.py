"""Beam end points against the obstacles: distances and the near-obstacle mask in the room."""

from __future__ import annotations

import numpy as np

from mcl.config import FilterConfig
from mcl.localize import prepare_map
from mcl.sensors.end_point import end_point_distances, end_point_near_mask
from mcl.types import OccupancyGrid
from tests.mcl.conftest import ROOM_GEOMETRY, ROOM_LASER_OFFSET, ROOM_TRUE_POSE
from tests.mcl.sensors._room import exact_scan


def test_end_points_of_the_true_scan_lie_on_the_walls(room: OccupancyGrid) -> None:
    a = prepare_map(room, FilterConfig()).agreement
    z = exact_scan(room, ROOM_TRUE_POSE, ROOM_GEOMETRY)
    beams = ROOM_GEOMETRY.beam_angles_rad()
    rmax = ROOM_GEOMETRY.range_max_m
    z[::30] = rmax  # max-range readings
    geo = (a.resolution_m, a.origin_x_m, a.origin_y_m)
    d = end_point_distances(ROOM_TRUE_POSE, ROOM_LASER_OFFSET, beams, z, rmax, a.dist_m, *geo)
    assert np.isnan(d[::30]).all()
    hit = ~np.isnan(d)
    # An exact range ends on the edge of the first occupied cell: in it or in its neighbour.
    assert (d[hit] <= a.resolution_m + 1e-9).all() and (d[hit] == 0.0).any()
    near = end_point_near_mask(
        ROOM_TRUE_POSE, ROOM_LASER_OFFSET, beams, z, rmax, a.occupied, *geo, 0.01
    )
    assert near.dtype == np.int8
    assert (near[::30] == -1).all() and (near[hit] == 1).all()
    # Shortened by half a metre, no end point is within 1 cm of an obstacle.
    short = np.where(z < rmax, z - 0.5, z)
    far = end_point_near_mask(
        ROOM_TRUE_POSE, ROOM_LASER_OFFSET, beams, short, rmax, a.occupied, *geo, 0.01
    )
    assert (far[hit] == 0).all()
    # Off the map: +inf distance, not near.
    off = np.array([-5.0, 1.0, 0.0])
    d_off = end_point_distances(off, ROOM_LASER_OFFSET, beams, z, rmax, a.dist_m, *geo)
    assert np.isinf(d_off[hit]).any()


def test_invalid_readings_have_no_end_point(room: OccupancyGrid) -> None:
    """A NaN reading: NaN distance and -1 in the mask (as a max-range one), others unchanged."""
    a = prepare_map(room, FilterConfig()).agreement
    z = exact_scan(room, ROOM_TRUE_POSE, ROOM_GEOMETRY)
    beams = ROOM_GEOMETRY.beam_angles_rad()
    rmax = ROOM_GEOMETRY.range_max_m
    geo = (a.resolution_m, a.origin_x_m, a.origin_y_m)
    z_nan = z.copy()
    z_nan[3:9] = np.nan
    d = end_point_distances(ROOM_TRUE_POSE, ROOM_LASER_OFFSET, beams, z_nan, rmax, a.dist_m, *geo)
    d0 = end_point_distances(ROOM_TRUE_POSE, ROOM_LASER_OFFSET, beams, z, rmax, a.dist_m, *geo)
    assert np.isnan(d[3:9]).all()
    np.testing.assert_array_equal(np.delete(d, np.s_[3:9]), np.delete(d0, np.s_[3:9]))
    near = end_point_near_mask(
        ROOM_TRUE_POSE, ROOM_LASER_OFFSET, beams, z_nan, rmax, a.occupied, *geo, 0.01
    )
    assert (near[3:9] == -1).all() and (np.delete(near, np.s_[3:9]) == 1).all()
