"""The landmark filter: the simulated scenario, global and tracking starts, tempering and
roughening on the shared filter."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from mcl.landmarks.filter import LandmarkConfig, make_landmark_filter, run_landmark_filter
from mcl.landmarks.map import LandmarkMap
from mcl.motion.odometry import OdometryMotionParams
from mcl.sim.landmarks import LANDMARK_SITES_M, LandmarkScenarioParams, simulate_landmarks
from mcl.types import Control
from tests.mcl.landmarks._data import LM_XY, TRUE_POSE, exact_scan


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
