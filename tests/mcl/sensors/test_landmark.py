"""The landmark likelihood: a sum of Gaussian logs, the free-space penalty, unknown ids."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from mcl.landmarks.map import LandmarkMap
from mcl.sensors.landmark import LandmarkModel, LandmarkScan, LandmarkSensorParams
from mcl.types import OccupancyGrid
from tests.mcl.landmarks._data import LM_XY, TRUE_POSE, exact_scan, particles_at


def test_log_likelihood_is_the_sum_of_gaussian_logs() -> None:
    lmap = LandmarkMap.from_positions(LM_XY)
    params = LandmarkSensorParams(sigma_range_m=0.2, sigma_bearing_rad=0.1)
    model = LandmarkModel(params, lmap)
    poses = np.array([[4.0, 3.0, 0.1], [6.0, 6.5, -2.0], [2.0, 7.0, 3.0]])
    ranges = np.array([3.1, 5.0, 6.2, 4.4])
    bearings = np.array([0.3, np.nan, -1.0, 2.5])  # one without a bearing
    scan = LandmarkScan.of(np.arange(4), ranges, bearings)
    got = model.log_likelihood(particles_at(poses), scan)
    want = []
    for x, y, th in poses:
        dx, dy = LM_XY[:, 0] - x, LM_XY[:, 1] - y
        r_hat = np.hypot(dx, dy)
        s = np.sum(-0.5 * ((ranges - r_hat) / 0.2) ** 2 - math.log(0.2 * math.sqrt(2 * math.pi)))
        db = (bearings - (np.arctan2(dy, dx) - th) + math.pi) % (2 * math.pi) - math.pi
        ok = np.isfinite(bearings)
        s += np.sum(-0.5 * (db[ok] / 0.1) ** 2 - math.log(0.1 * math.sqrt(2 * math.pi)))
        want.append(s)
    np.testing.assert_allclose(got, want, rtol=1e-12)
    # Ranges only: the bearing terms drop out.
    ranges_only = LandmarkModel(dataclasses.replace(params, use_bearing=False), lmap)
    no_b = ranges_only.log_likelihood(particles_at(poses), scan)
    with_b = LandmarkModel(params, lmap).log_likelihood(
        particles_at(poses), LandmarkScan.of(np.arange(4), ranges, np.full(4, np.nan))
    )
    np.testing.assert_array_equal(no_b, with_b)


@pytest.mark.parametrize("bearing", [False, True])
def test_truth_scores_higher_than_displaced_particles(bearing: bool) -> None:
    lmap = LandmarkMap.from_positions(LM_XY)
    model = LandmarkModel(LandmarkSensorParams(), lmap)
    scan = exact_scan(lmap, TRUE_POSE, bearing)
    displaced = [TRUE_POSE + d for d in ([0.2, 0, 0], [0, -0.15, 0], [0.1, 0.1, 0])]
    if bearing:  # bearings also see heading errors
        displaced.append(TRUE_POSE + np.array([0.0, 0.0, 0.2]))
    ll = model.log_likelihood(particles_at(np.array([TRUE_POSE, *displaced])), scan)
    assert np.all(ll[0] > ll[1:])
    # At the truth every residual is zero: the log-likelihood is the normalizers only.
    sr, sb = model.params.sigma_range_m, model.params.sigma_bearing_rad
    norm = -4 * math.log(sr * math.sqrt(2 * math.pi))
    if bearing:
        norm -= 4 * math.log(sb * math.sqrt(2 * math.pi))
    assert ll[0] == pytest.approx(norm, abs=1e-9)


def test_outside_free_cells_pays_the_penalty_and_unknown_ids_count_nothing() -> None:
    occ = np.zeros((100, 100))
    occ[40:50, 30:40] = 1.0  # an obstacle block: x in [4.0, 5.0), y in [3.0, 4.0)
    grid = OccupancyGrid(occ, np.zeros_like(occ, dtype=bool), 0.1)
    lmap = LandmarkMap.from_positions(LM_XY, ids=np.array([10, 11, 12, 13]), grid=grid)
    params = LandmarkSensorParams(outside_free_penalty_nats=7.5)
    model = LandmarkModel(params, lmap)
    inside, free, off_map = [4.5, 3.5, 0.0], [2.5, 2.5, 0.0], [-1.0, 2.0, 0.0]
    p = particles_at(np.array([inside, free, off_map]))
    scan = exact_scan(lmap, np.array(free), bearing=False)
    bare = LandmarkModel(dataclasses.replace(params, outside_free_penalty_nats=0.0), lmap)
    diff = bare.log_likelihood(p, scan) - model.log_likelihood(p, scan)
    np.testing.assert_allclose(diff, [7.5, 0.0, 7.5], atol=1e-12)
    # The same measurements under ids the map does not know are ignored.
    assert lmap.index_of(np.array([12, 99, 10])).tolist() == [2, -1, 0]
    unknown = LandmarkScan.of(np.full(4, -1), scan.range_m, scan.bearing_rad)
    np.testing.assert_allclose(bare.log_likelihood(p, unknown), 0.0)


def test_nats_per_measurement_counts_known_landmarks() -> None:
    lmap = LandmarkMap.from_positions(LM_XY)
    model = LandmarkModel(LandmarkSensorParams(tempering=0.5), lmap)
    scan = LandmarkScan.of(np.array([0, 1, -1]), np.ones(3), np.full(3, np.nan))
    assert model.nats_per_measurement(scan) == pytest.approx(1.0 / (0.5 * 2))
    none = LandmarkScan.of(np.zeros(0, dtype=np.int64), np.zeros(0), np.zeros(0))
    assert model.nats_per_measurement(none) == pytest.approx(2.0)
