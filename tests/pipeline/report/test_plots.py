"""The report's trajectory plot helpers: paths broken at jumps, the view zoomed to them."""

from __future__ import annotations

import numpy as np

from mcl.types import OccupancyGrid
from pipeline.report import plots


def test_paths_break_at_jumps_and_single_poses_are_dropped() -> None:
    xy = np.array([[0.0, 0.0], [0.1, 0.0], [5.0, 5.0], [9.0, 9.0], [9.1, 9.0], [9.2, 9.0]])
    pieces = plots._pieces(xy)
    assert [p.shape[0] for p in pieces] == [2, 3]  # (5, 5) alone between two jumps: not drawn
    np.testing.assert_array_equal(pieces[1][0], [9.0, 9.0])


def test_view_is_the_converged_paths_extent_not_the_map() -> None:
    grid = OccupancyGrid(np.zeros((800, 800)), np.zeros((800, 800), dtype=bool), 0.1)
    (x0, x1), (y0, y1) = plots._extent([np.array([[30.0, 40.0], [45.0, 41.0]])], grid)
    assert x0 < 30.0 and x1 > 45.0 and y0 < 40.0 and y1 > 41.0
    assert x1 - x0 < 25.0 and y1 - y0 >= 8.0  # zoomed; a thin path still gets 8 m
    assert plots._extent([], grid) == ((0.0, 80.0), (0.0, 80.0))  # no converged path: the map
