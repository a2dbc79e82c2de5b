"""Dynamic obstacles: discs occlude the beams that meet them first and only shorten readings."""

from __future__ import annotations

import math

import numpy as np

from mcl.sim.laser import true_ranges_m
from mcl.sim.obstacles import occlude_with_discs
from tests.mcl.sim._data import NOISE_FREE_LASER, laser_poses_of, sim, wean


def test_occlusion_by_discs() -> None:
    ranges = np.full((1, 3), 10.0)
    pose = np.array([[0.0, 0.0, 0.0]])
    beams = np.array([0.0, math.pi / 2, math.pi])
    centres = np.array([[[2.0, 0.0], [0.0, 0.1], [-20.0, 0.0]]])  # ahead, around, behind (far)
    radii = np.array([0.5, 0.3, 0.4])
    out = occlude_with_discs(ranges, pose, beams, centres, radii)
    # Ahead: hits at 1.5 m. Left: the disc around the laser is ignored. Behind: beyond 10 m.
    np.testing.assert_allclose(out, [[1.5, 10.0, 10.0]], atol=1e-12)


def test_people_only_shorten_readings() -> None:
    s = sim(7, 40.0, True, people=True)
    assert s.n_people > 0
    bare = true_ranges_m(wean(), laser_poses_of(s), NOISE_FREE_LASER)
    r = s.ranges_m.astype(np.float64)
    assert np.all(r <= np.round(bare * 100) / 100 + 1e-4)
    assert (r < bare - 0.05).mean() > 0.005
