"""The simulator: scans match the map at the truth, routes keep clearance, odometry drifts as
specified, the beam noise has the stated mixture, kidnapping fools odometry, seeds repeat."""

from __future__ import annotations

import dataclasses
import functools
import math

import numpy as np
import pytest

from mcl.metrics import scan_agreement_many
from mcl.raycast import cast_bresenham_many, prepare_ray_map
from mcl.simulate import (
    LaserParams,
    ObstacleParams,
    OdometryParams,
    SimulatedLog,
    SimulationParams,
    astar_cells,
    beam_noise,
    compose,
    inverse,
    occlude_with_discs,
    simulate,
    true_ranges_m,
    wall_distance_m,
)
from mcl.types import OccupancyGrid

NOISE_FREE_LASER = LaserParams(sigma_hit_m=0.0, p_short=0.0, p_max=0.0, p_rand=0.0)


@functools.cache
def wean() -> OccupancyGrid:
    from converters.bundled import bundled_map_path
    from converters.maps import read_map

    return read_map(bundled_map_path())


@functools.cache
def sim(seed: int, duration_s: float, noise_free: bool, kidnap_at_s: float | None = None,
        people: bool = False) -> SimulatedLog:  # fmt: skip
    params = SimulationParams(
        duration_s=duration_s,
        kidnap_at_s=kidnap_at_s,
        laser=NOISE_FREE_LASER if noise_free else LaserParams(),
        odometry=OdometryParams().scaled(0.0) if noise_free else OdometryParams(),
        obstacles=ObstacleParams(enabled=people),
    )
    return simulate(wean(), params, np.random.default_rng(seed))


def _laser_poses(s: SimulatedLog) -> np.ndarray:
    return compose(s.truth_pose, np.broadcast_to(s.laser_offset, s.truth_pose.shape))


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
    exact = true_ranges_m(g, _laser_poses(s), NOISE_FREE_LASER)
    np.testing.assert_allclose(ranges, np.round(exact * 100) / 100, atol=1e-6)
    assert np.all(np.abs(ranges - exact) <= 0.005 + 1e-6)
    bres = cast_bresenham_many(
        rm.occupied, rm.resolution_m, rm.origin_x_m, rm.origin_y_m, _laser_poses(s), beams,
        s.range_max_m,
    )  # fmt: skip
    assert np.median(np.abs(bres - ranges)) < 0.1
    # The laser sits 25 cm ahead of the robot centre, like the Wean robot.
    np.testing.assert_array_equal(s.laser_offset, [0.25, 0.0, 0.0])
    assert s.ranges_m.shape == (s.n_scans, 180) and s.range_max_m == 81.91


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


def test_noise_free_odometry_is_a_rigid_transform_of_the_truth() -> None:
    s = sim(5, 30.0, True)
    mapped = compose(np.broadcast_to(s.odom_origin_in_map, s.scan_odom.shape), s.scan_odom)
    np.testing.assert_allclose(mapped[:, :2], s.truth_pose[:, :2], atol=1e-9)
    dth = (mapped[:, 2] - s.truth_pose[:, 2] + math.pi) % (2 * math.pi) - math.pi
    np.testing.assert_allclose(dth, 0.0, atol=1e-9)
    # The odometry frame is not the map frame.
    assert np.hypot(*s.odom_origin_in_map[:2]) > 1.0
    np.testing.assert_allclose(compose(s.odom_origin_in_map, inverse(s.odom_origin_in_map)), 0,
                               atol=1e-12)  # fmt: skip


def test_odometry_drift_follows_the_drawn_scale_error() -> None:
    s = sim(6, 120.0, False)
    # Path lengths from consecutive odometry records vs the truth at the same scans.
    odo = np.hypot(*np.diff(s.scan_odom[:, :2], axis=0).T).sum()
    tru = np.hypot(*np.diff(s.truth_pose[:, :2], axis=0).T).sum()
    assert tru > 30.0
    assert odo / tru == pytest.approx(1.0 + s.scale_error, abs=0.004)
    # Drift: the odometry, mapped with its initial transform, wanders off the truth.
    mapped = compose(np.broadcast_to(s.odom_origin_in_map, s.scan_odom.shape), s.scan_odom)
    err = np.hypot(*(mapped[:, :2] - s.truth_pose[:, :2]).T)
    assert err[0] < 1e-9 and err[-1] > 0.2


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
    bare = true_ranges_m(wean(), _laser_poses(s), NOISE_FREE_LASER)
    r = s.ranges_m.astype(np.float64)
    assert np.all(r <= np.round(bare * 100) / 100 + 1e-4)
    assert (r < bare - 0.05).mean() > 0.005


def test_kidnap_teleports_the_truth_but_not_the_odometry() -> None:
    s = sim(8, 40.0, True, kidnap_at_s=20.0)
    assert s.kidnap_t_ns == 20 * 10**9 and s.kidnap_jump_m >= 10.0
    k = int(np.searchsorted(s.scan_t_ns, s.kidnap_t_ns))
    truth_step = np.hypot(*np.diff(s.truth_pose[:, :2], axis=0).T)
    odom_step = np.hypot(*np.diff(s.scan_odom[:, :2], axis=0).T)
    assert truth_step[k - 1] >= 9.0 and np.delete(truth_step, k - 1).max() < 0.1
    assert odom_step.max() < 0.1
    assert len(s.routes) == 2
    # Before the kidnapping, odometry and truth agree through the initial transform.
    mapped = compose(np.broadcast_to(s.odom_origin_in_map, s.scan_odom.shape), s.scan_odom)
    err = np.hypot(*(mapped[:, :2] - s.truth_pose[:, :2]).T)
    assert err[:k].max() < 1e-9 and err[k:].min() > 5.0


def test_same_seed_same_log() -> None:
    params = SimulationParams(duration_s=15.0, obstacles=ObstacleParams(enabled=True))
    a = simulate(wean(), params, np.random.default_rng(12))
    b = simulate(wean(), params, np.random.default_rng(12))
    c = simulate(wean(), params, np.random.default_rng(13))
    for f in dataclasses.fields(SimulatedLog):
        va, vb = getattr(a, f.name), getattr(b, f.name)
        if isinstance(va, np.ndarray):
            np.testing.assert_array_equal(va, vb)
    assert a.ranges_m.tobytes() == b.ranges_m.tobytes()
    assert not np.array_equal(a.truth_pose[:5], c.truth_pose[:5])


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


def test_bad_parameters_are_rejected() -> None:
    with pytest.raises(ValueError):
        SimulationParams(duration_s=10.0, kidnap_at_s=12.0)
    with pytest.raises(ValueError):
        LaserParams(p_short=0.6, p_max=0.3, p_rand=0.2)
    with pytest.raises(ValueError):
        OdometryParams().scaled(-1.0)
