"""Simulated laser: noise-free scans match the map at the truth; the beam noise's mixture."""

from __future__ import annotations

import math

import numpy as np
import pytest

from mcl.evaluation.agreement import scan_agreement_many
from mcl.raycast.bresenham import cast_bresenham_many
from mcl.raycast.ray_map import prepare_ray_map
from mcl.sim.laser import LaserParams, beam_noise, true_ranges_m
from tests.mcl.sim._data import NOISE_FREE_LASER, laser_poses_of, sim, wean


def test_noise_free_scans_match_the_map_at_the_truth() -> None:
    s = sim(3, 30.0, True)
    g = wean()
    rm = prepare_ray_map(g, 0.35)
    beams = s.angle_min_rad + s.angle_increment_rad * np.arange(s.ranges_m.shape[1])
    offsets = np.ascontiguousarray(np.broadcast_to(s.laser_offset, s.truth_pose.shape))
    ranges = s.ranges_m.astype(np.float64)

    def agreement(poses: np.ndarray, tol_m: float) -> np.ndarray:
        out: np.ndarray = scan_agreement_many(
            np.ascontiguousarray(poses), offsets, beams, ranges, s.range_max_m, rm.occupied,
            rm.resolution_m, rm.origin_x_m, rm.origin_y_m, tol_m,
        )  # fmt: skip
        return out

    # Every beam ends on an obstacle (within the 5 mm rounding to whole centimetres).
    at_truth = agreement(s.truth_pose, 0.006)
    assert np.nanmin(at_truth) == 1.0
    # ... which a pose 20 cm and 2 degrees off does not explain.
    off = s.truth_pose + np.array([0.2, 0.2, 0.035])
    assert np.nanmean(agreement(off, 0.006)) < 0.5
    # The readings are the exact casts, in whole cm; Bresenham agrees to within a cell or two.
    exact = true_ranges_m(g, laser_poses_of(s), NOISE_FREE_LASER)
    np.testing.assert_allclose(ranges, np.round(exact * 100) / 100, atol=1e-6)
    assert np.all(np.abs(ranges - exact) <= 0.005 + 1e-6)
    bres = cast_bresenham_many(
        rm.occupied, rm.resolution_m, rm.origin_x_m, rm.origin_y_m, laser_poses_of(s), beams,
        s.range_max_m,
    )  # fmt: skip
    assert np.median(np.abs(bres - ranges)) < 0.1
    # The laser sits 25 cm ahead of the robot centre, like the Wean robot.
    np.testing.assert_array_equal(s.laser_offset, [0.25, 0.0, 0.0])
    assert s.ranges_m.shape == (s.n_scans, 180) and s.range_max_m == 81.91


def test_beam_noise_mixture_statistics() -> None:
    p = LaserParams(sigma_hit_m=0.12, p_short=0.1, p_max=0.05, p_rand=0.08)
    true = np.full((400, 500), 6.0)
    true[:, -50:] = p.range_max_m  # these beams see nothing
    z = beam_noise(true, p, np.random.default_rng(0)).astype(np.float64)
    seen = z[:, :-50]
    at_max = np.abs(z - p.range_max_m) < 1e-4
    assert at_max[:, :-50].mean() == pytest.approx(0.05, abs=0.003)
    hits = seen[np.abs(seen - 6.0) < 0.6]
    assert hits.std() == pytest.approx(0.12, rel=0.05)
    assert np.median(hits) == pytest.approx(6.0, abs=0.01)
    short = (seen < 5.4).mean()  # shorts (all <= 6 m) and randoms below 5.4 m
    expect = 0.1 * (1 - math.exp(-0.5 * 5.4)) / (1 - math.exp(-0.5 * 6.0)) + 0.08 * 5.4 / 81.91
    assert short == pytest.approx(expect, abs=0.005)
    assert (seen > 7.0).mean() == pytest.approx(0.05 + 0.08 * (81.91 - 7.0) / 81.91, abs=0.005)
    # Whole centimetres in [0, range_max]; a beam that sees nothing stays at max on a hit.
    assert np.allclose(z * 100, np.round(z * 100), atol=1e-4) and z.min() >= 0
    assert at_max[:, -50:].mean() > 0.8
