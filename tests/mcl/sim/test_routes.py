"""Route planning: A* finds the shortest way round a wall; driven routes keep clearance."""

from __future__ import annotations

import math

import numpy as np
import pytest

from mcl.sim.routes import astar_cells, wall_distance_m
from tests.mcl.sim._data import sim, wean


def test_route_keeps_clearance_realistic_speeds_and_timing() -> None:
    s = sim(4, 60.0, True)
    g = wean()
    dist = wall_distance_m(g, 0.1)
    ix = np.floor(s.truth_pose[:, 0] / g.resolution_m).astype(int)
    iy = np.floor(s.truth_pose[:, 1] / g.resolution_m).astype(int)
    assert dist[ix, iy].min() >= 0.25  # route cells >= 0.4 m; the follower cuts corners a bit
    dt = np.diff(s.scan_t_ns) / 1e9
    speed = np.hypot(*np.diff(s.truth_pose[:, :2], axis=0).T) / dt
    turn = np.abs((np.diff(s.truth_pose[:, 2]) + math.pi) % (2 * math.pi) - math.pi) / dt
    assert speed.max() <= 0.5 + 1e-9 and turn.max() <= 0.8 + 1e-9
    assert np.mean(speed) > 0.2 and np.percentile(speed, 75) >= 0.2
    assert (turn > 0.5).mean() > 0.02  # it turns, sometimes in place
    # Scans at ~6-10 Hz and odometry at ~10-17 Hz, as in the Wean logs; times in whole us.
    assert 0.1 - 1e-9 <= dt.min() and dt.max() <= 0.16 + 1e-9
    odt = np.diff(s.odom_t_ns) / 1e9
    assert 0.06 - 1e-9 <= odt.min() and odt.max() <= 0.1 + 1e-9
    assert np.all(s.scan_t_ns % 1000 == 0) and s.scan_t_ns[-1] <= 60 * 10**9


def test_astar_finds_the_shortest_way_around_a_wall() -> None:
    cost = np.ones((20, 10))
    cost[10, :8] = np.inf  # a wall with a gap at the top (y = 8, 9)
    path = astar_cells(cost, 2, 2, 17, 2)
    assert tuple(path[0]) == (2, 2) and tuple(path[-1]) == (17, 2)
    assert (path[:, 1] >= 8).any()  # through the gap
    steps = np.abs(np.diff(path, axis=0))
    assert steps.max() == 1
    length = np.where(steps.sum(axis=1) == 2, math.sqrt(2), 1.0).sum()
    assert length == pytest.approx(6 * math.sqrt(2) + 3 + 6 * math.sqrt(2) - 0.0, abs=2.0)
    cost[10, :] = np.inf
    assert astar_cells(cost, 2, 2, 17, 2).shape == (0, 2)
