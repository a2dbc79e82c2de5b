"""Landmark localization: the likelihood, roughening, the simulated scenario and the filter."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from mcl.filter import Control, Particles
from mcl.landmark_sim import LANDMARK_SITES_M, LandmarkScenarioParams, simulate_landmarks
from mcl.landmarks import (
    LandmarkConfig,
    LandmarkMap,
    LandmarkModel,
    LandmarkScan,
    LandmarkSensorParams,
    RougheningParams,
    make_landmark_filter,
    roughen,
    roughening_sigma,
    run_landmark_filter,
)
from mcl.motion import OdometryMotionParams
from mcl.types import OccupancyGrid

LM_XY = np.array([[1.0, 1.0], [9.0, 1.5], [8.5, 9.0], [1.5, 8.5]])
TRUE_POSE = np.array([4.2, 3.7, 0.6])


def particles_at(poses: np.ndarray) -> Particles:
    p = np.asarray(poses, dtype=np.float64).reshape(-1, 3)
    n = p.shape[0]
    return Particles(
        np.ascontiguousarray(p[:, 0]), np.ascontiguousarray(p[:, 1]),
        np.ascontiguousarray(p[:, 2]), np.full(n, -math.log(n)),
    )  # fmt: skip


def exact_scan(lmap: LandmarkMap, pose: np.ndarray, bearing: bool) -> LandmarkScan:
    dx, dy = lmap.x_m - pose[0], lmap.y_m - pose[1]
    b = np.arctan2(dy, dx) - pose[2]
    b = (b + math.pi) % (2 * math.pi) - math.pi
    n = len(lmap)
    return LandmarkScan.of(np.arange(n), np.hypot(dx, dy), b if bearing else np.full(n, np.nan))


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


def test_roughening_follows_gordon_and_k_zero_is_identity() -> None:
    rng = np.random.default_rng(5)
    n = 8000
    x = rng.uniform(2.0, 3.0, n)
    y = rng.uniform(5.0, 5.5, n)
    t = rng.uniform(3.0, 3.4, n)
    t = (t + math.pi) % (2 * math.pi) - math.pi  # straddles +-pi: the extent is circular
    p = Particles(x, y, t, np.full(n, -math.log(n)))
    params = RougheningParams(enabled=True, k=0.2, max_sigma_m=None, max_sigma_rad=None)
    sigma = roughening_sigma(p, params)
    ext = np.array([np.ptp(x), np.ptp(y), 0.4])
    np.testing.assert_allclose(sigma, 0.2 * ext * n ** (-1 / 3), rtol=2e-3)
    capped = roughening_sigma(p, dataclasses.replace(params, max_sigma_m=1e-3))
    assert capped[0] == capped[1] == 1e-3
    same = roughen(p, dataclasses.replace(params, k=0.0), np.random.default_rng(0))
    np.testing.assert_array_equal(same.x, p.x)
    np.testing.assert_array_equal(same.theta, p.theta)
    # Statistical: the added noise has the computed std (fixed seed, 8000 draws: 3% band).
    moved = roughen(p, params, np.random.default_rng(1))
    dx = moved.x - p.x
    dt = (moved.theta - p.theta + math.pi) % (2 * math.pi) - math.pi
    assert np.std(dx) == pytest.approx(sigma[0], rel=0.03)
    assert np.std(dt) == pytest.approx(sigma[2], rel=0.03)
    np.testing.assert_array_equal(moved.log_w, p.log_w)


def test_zero_noise_scenario_is_exact() -> None:
    still = OdometryMotionParams(0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
    params = LandmarkScenarioParams(
        n_steps=40, motion=still, sigma_range_m=0.0, sigma_bearing_rad=0.0, with_bearing=True
    )
    sc = simulate_landmarks(params, np.random.default_rng(0))
    seq, lmap = sc.sequence, sc.landmarks
    assert seq.truth is not None and len(lmap) == params.n_landmarks
    np.testing.assert_allclose(np.c_[lmap.x_m, lmap.y_m], LANDMARK_SITES_M[: len(lmap)])
    # Without motion noise the truth is the odometry moved onto the start pose.
    step = np.hypot(*np.diff(seq.truth[:, :2], axis=0).T)
    np.testing.assert_allclose(step, params.step_m, atol=1e-12)
    np.testing.assert_allclose(np.hypot(*np.diff(seq.odom[:, :2], axis=0).T), params.step_m)
    np.testing.assert_array_equal(seq.odom[0], [0.0, 0.0, 0.0])
    for i in (0, 17, 39):
        ids, r, b = seq.measurement(i)
        dx, dy = lmap.x_m[ids] - seq.truth[i, 0], lmap.y_m[ids] - seq.truth[i, 1]
        np.testing.assert_allclose(r, np.hypot(dx, dy), atol=1e-12)
        db = (b - np.arctan2(dy, dx) + seq.truth[i, 2] + math.pi) % (2 * math.pi) - math.pi
        np.testing.assert_allclose(db, 0.0, atol=1e-12)
    # The robot stays in free space; the landmark cells are obstacles.
    g = lmap.grid
    assert g is not None
    cells = np.floor(seq.truth[:, :2] / g.resolution_m).astype(int)
    assert np.all(g.occupancy[cells[:, 0], cells[:, 1]] == 0.0)
    lm_cells = np.floor(np.c_[lmap.x_m, lmap.y_m] / g.resolution_m).astype(int)
    assert np.all(g.occupancy[lm_cells[:, 0], lm_cells[:, 1]] == 1.0)


def test_max_range_hides_far_landmarks() -> None:
    params = LandmarkScenarioParams(n_steps=10, max_range_m=5.0)
    sc = simulate_landmarks(params, np.random.default_rng(1))
    seq = sc.sequence
    assert seq.truth is not None
    for i in range(len(seq)):
        ids, _r, _b = seq.measurement(i)
        d = np.hypot(sc.landmarks.x_m - seq.truth[i, 0], sc.landmarks.y_m - seq.truth[i, 1])
        assert sorted(ids.tolist()) == np.flatnonzero(d <= 5.0).tolist()
    part = seq.slice(3, 7)
    assert len(part) == 4 and part.start[0] == 0
    np.testing.assert_array_equal(part.range_m, seq.range_m[seq.start[3] : seq.start[7]])


@pytest.fixture(scope="module")
def scenario() -> object:
    return simulate_landmarks(LandmarkScenarioParams(n_steps=80), np.random.default_rng(11))


def test_landmark_scenario_localizes_from_a_global_start(scenario: object) -> None:
    sc = scenario
    assert hasattr(sc, "sequence")
    cfg = LandmarkConfig(n_particles=1000)  # the defaults: tempering and roughening
    r = run_landmark_filter(sc.sequence, sc.landmarks, cfg, seed=3)  # type: ignore[attr-defined]
    err = r.position_error_m
    herr = r.heading_error_rad
    assert err is not None and herr is not None
    # Range noise 0.1 m, 6 landmarks: a few centimetres once converged.
    assert err[40:].mean() < 0.08 and err[40:].max() < 0.25
    assert herr[40:].mean() < 0.1
    assert r.run.converged[40:].all()
    assert np.nanmedian(r.run.scan_agreement[40:]) > 0.8
    # Same seed, same result, to the bit.
    again = run_landmark_filter(sc.sequence, sc.landmarks, cfg, seed=3)  # type: ignore[attr-defined]
    np.testing.assert_array_equal(again.run.pose, r.run.pose)


def test_plain_filter_tracks_from_a_known_start(scenario: object) -> None:
    sc = scenario
    cfg = LandmarkConfig(n_particles=1000).plain()
    truth0 = sc.sequence.truth[0]  # type: ignore[attr-defined]
    r = run_landmark_filter(
        sc.sequence, sc.landmarks, cfg, seed=4, initial_pose=truth0,  # type: ignore[attr-defined]
        initial_cov=np.diag([0.04, 0.04, 0.01]),
    )  # fmt: skip
    err = r.position_error_m
    assert err is not None and err.mean() < 0.08


def test_tempering_keeps_the_first_update_from_collapsing_the_cloud(scenario: object) -> None:
    sc = scenario
    first = sc.sequence.slice(0, 1)  # type: ignore[attr-defined]
    cfg = LandmarkConfig(n_particles=2000)
    tempered = run_landmark_filter(first, sc.landmarks, cfg, seed=0)  # type: ignore[attr-defined]
    plain = run_landmark_filter(first, sc.landmarks, cfg.plain(), seed=0)  # type: ignore[attr-defined]
    # Six ranges with 0.1 m noise from a uniform start: plain Bayes leaves a handful of
    # particles; tempering keeps hundreds (ratio 0.5, unless its smallest scale, 1e-3, binds
    # as it does here: then it flattens the likelihood as far as it may).
    assert plain.run.ess[0] < 20
    assert tempered.run.ess[0] > 300


def test_filter_is_the_plain_bootstrap_filter_and_roughens_after_resampling() -> None:
    cfg = LandmarkConfig(n_particles=500)
    assert cfg.roughening.enabled and cfg.adaptive_tempering_ess_ratio == 0.5
    assert cfg.plain().adaptive_tempering_ess_ratio is None and not cfg.plain().roughening.enabled
    with pytest.raises(ValueError, match="adaptive_tempering_ess_ratio"):
        LandmarkConfig(adaptive_tempering_ess_ratio=1.5)
    fc = cfg.filter_config()
    assert not fc.kld.enabled and fc.adaptive_tempering_ess_ratio == 0.5
    for f in dataclasses.fields(fc):
        part = getattr(fc, f.name)
        assert getattr(part, "enabled", False) is False, f.name
    lmap = LandmarkMap.from_positions(LM_XY)
    pf = make_landmark_filter(lmap, cfg.plain(), np.random.default_rng(0), initial_pose=TRUE_POSE)
    pf.landmark_config = dataclasses.replace(cfg.plain(), roughening=cfg.roughening)
    scan = exact_scan(lmap, TRUE_POSE, bearing=False)
    pf.update(Control(np.zeros(3), np.zeros(3)), scan)
    assert pf.last_health is not None and not pf.last_health.resampled  # first step: no move
    odom1 = np.array([0.15, 0.0, 0.0])
    pf.update(Control(np.zeros(3), odom1), scan)
    assert pf.last_health is not None and pf.last_health.resampled
    # Resampling leaves copies; roughening separates them all.
    assert np.unique(pf.particles.x).shape[0] == len(pf.particles)
