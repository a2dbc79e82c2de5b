"""The simulated landmark scenario: seeds repeat, the draws' order, measurements as specified."""

from __future__ import annotations

import dataclasses

import numpy as np

from mcl.sim.landmarks import LANDMARK_SITES_M, LandmarkScenarioParams, simulate_landmarks


def run(params: LandmarkScenarioParams, seed: int) -> tuple[np.ndarray, ...]:
    sc = simulate_landmarks(params, np.random.Generator(np.random.PCG64(seed)))
    s = sc.sequence
    return s.truth, s.odom, s.start, s.ids, s.range_m, s.bearing_rad


def test_same_seed_same_scenario_and_ranges_do_not_depend_on_bearings() -> None:
    p = LandmarkScenarioParams(n_steps=60)
    a = run(p, 4)
    for x, y in zip(a, run(p, 4), strict=True):
        assert x.tobytes() == y.tobytes()
    assert not np.array_equal(a[0], run(p, 5)[0])
    # Bearing noise is drawn either way, so recording bearings changes no other array.
    b = run(dataclasses.replace(p, with_bearing=True), 4)
    for x, y in zip(a[:5], b[:5], strict=True):
        assert x.tobytes() == y.tobytes()
    assert np.all(np.isnan(a[5])) and np.all(np.abs(b[5]) <= np.pi)


def test_measurements_follow_the_truth_and_the_range_limit() -> None:
    p = LandmarkScenarioParams(n_steps=40, sigma_range_m=0.0, max_range_m=5.0)
    truth, odom, start, ids, range_m, _ = run(p, 2)
    assert truth.shape == odom.shape == (40, 3) and start.shape == (41,)
    np.testing.assert_array_equal(truth[0], p.start_pose)
    np.testing.assert_array_equal(odom[0], 0.0)
    sites = np.array(LANDMARK_SITES_M[: p.n_landmarks])
    for k in range(40):
        sel = slice(start[k], start[k + 1])
        d = np.hypot(*(sites[ids[sel]] - truth[k, :2]).T)
        np.testing.assert_allclose(range_m[sel], d, atol=1e-12)
        assert np.all(d <= 5.0)
        all_d = np.hypot(*(sites - truth[k, :2]).T)
        assert start[k + 1] - start[k] == int(np.sum(all_d <= 5.0))
