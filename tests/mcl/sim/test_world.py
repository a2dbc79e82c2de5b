"""The simulated world: a map resampled by nearest cell, cropped to its known cells, binarized."""

from __future__ import annotations

import numpy as np
import pytest

from mcl.sim.world import binarized, resampled_world
from mcl.types import OccupancyGrid


def grid() -> OccupancyGrid:
    occ = np.array([[1.0, 1.0, 1.0, 1.0], [1.0, 0.0, 0.4, 1.0], [1.0, 0.2, 0.9, 1.0],
                    [1.0, 1.0, 1.0, 1.0]])  # fmt: skip
    unknown = np.zeros_like(occ, dtype=bool)
    unknown[0, :] = True  # the first column of x is unknown: cropped away
    return OccupancyGrid(np.where(unknown, 1.0, occ), unknown, 0.1, 10.0, 20.0)


def test_binarized_keeps_the_cells_that_stop_rays() -> None:
    b = binarized(grid(), 0.35)
    np.testing.assert_array_equal(b.occupancy[1], [1.0, 0.0, 1.0, 1.0])
    np.testing.assert_array_equal(b.occupancy[2], [1.0, 0.0, 1.0, 1.0])
    np.testing.assert_array_equal(b.unknown, grid().unknown)


def test_resampled_to_half_the_cell_size() -> None:
    g = grid()
    w = resampled_world(g, 0.05, 0.35)
    assert w.shape == (6, 8) and w.resolution_m == 0.05
    assert (w.origin_x_m, w.origin_y_m) == pytest.approx((10.1, 20.0))
    assert not w.unknown.any()
    # Each source cell becomes a 2 x 2 block, at the same world coordinates.
    src = binarized(g, 0.35).occupancy[1:]
    np.testing.assert_array_equal(w.occupancy, np.repeat(np.repeat(src, 2, 0), 2, 1))


def test_resampled_to_a_coarser_non_integer_factor() -> None:
    w = resampled_world(grid(), 0.3, 0.35)
    # 3 x 4 known cells of 0.1 m: one 0.3 m cell along x (centre 0.15 -> source 1), one along y.
    assert w.shape == (1, 1)
    with pytest.raises(ValueError):
        resampled_world(grid(), 0.0, 0.35)
