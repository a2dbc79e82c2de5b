"""Path refinement (mcl.offline.refine): zero-noise recovery of a drive through the room, the
prior's breaks at jumps, determinism, and the signed distance it uses
(mcl.raycast.distance)."""

from __future__ import annotations

import math
from typing import Any

import numba
import numpy as np
import pytest

from mcl.geometry import compose_delta, laser_pose
from mcl.offline.refine import path_energy, refine_paths
from mcl.offline.smoothing import RefineParams
from mcl.raycast.distance import signed_distance_m
from mcl.raycast.ray_map import prepare_ray_map
from mcl.raycast.registry import make_caster
from mcl.types import F64
from tests.mcl.conftest import ROOM_GEOMETRY, ROOM_LASER_OFFSET, room_grid

N = 60


def drive() -> F64:
    """Return (N, 3) true poses: 1.2 m along x at 2 cm a scan while turning 30 degrees."""
    t = np.arange(N)
    pose = np.zeros((N, 3))
    pose[:, 0] = 1.5 + 0.02 * t
    pose[:, 1] = 1.2 + 0.3 * np.sin(t / N * math.pi)
    pose[:, 2] = np.radians(10.0 + 30.0 * t / N)
    return pose


def case() -> tuple[F64, dict[str, Any]]:
    """Return (truth (N, 3), refine_paths keyword arguments) with exact scans, exact odometry."""
    grid = room_grid()
    truth = drive()
    caster = make_caster("exact", grid)
    lp = np.array([laser_pose(p[0], p[1], p[2], ROOM_LASER_OFFSET) for p in truth])
    ranges = caster.cast_many(lp, ROOM_GEOMETRY.beam_angles_rad(), ROOM_GEOMETRY.range_max_m)
    rm = prepare_ray_map(grid, 0.35)
    # The odometry frame: the truth moved by a rigid transform (only relative motion counts).
    c, s = math.cos(0.7), math.sin(0.7)
    odom = np.stack([c * truth[:, 0] - s * truth[:, 1] + 3.0, s * truth[:, 0] + c * truth[:, 1]
                     - 1.0, truth[:, 2] + 0.7], axis=1)  # fmt: skip
    kw = dict(
        odom=odom, laser_offset=np.tile(ROOM_LASER_OFFSET, (N, 1)),
        ranges_m=ranges.astype(np.float64), beam_angles_rad=ROOM_GEOMETRY.beam_angles_rad(),
        range_max_m=ROOM_GEOMETRY.range_max_m, occupied=rm.occupied,
        resolution_m=rm.resolution_m, origin_x_m=rm.origin_x_m, origin_y_m=rm.origin_y_m,
    )  # fmt: skip
    return truth, kw


def perturbed(truth: F64, seed: int) -> F64:
    """Return truth with 6 cm / 0.03 rad independent noise per scan."""
    rng = np.random.default_rng(seed)
    out = truth.copy()
    out[:, :2] += 0.06 * rng.standard_normal((N, 2))
    out[:, 2] += 0.03 * rng.standard_normal(N)
    return out


def test_zero_noise_refinement_returns_to_the_true_path() -> None:
    truth, kw = case()
    start = np.stack([perturbed(truth, 0), perturbed(truth, 1)])
    before = start.copy()
    out, energy = refine_paths(start, params=RefineParams(), **kw)
    np.testing.assert_array_equal(start, before)  # inputs untouched
    err0 = np.hypot(*(start[:, :, :2] - truth[:, :2]).transpose(2, 0, 1))
    err = np.hypot(*(out[:, :, :2] - truth[:, :2]).transpose(2, 0, 1))
    assert np.median(err0) > 0.05
    assert np.max(err) < 0.01  # within a fifth of a cell everywhere
    assert np.max(np.abs(out[:, :, 2] - truth[:, 2])) < 0.005
    # Both copies of the one path end alike: they score within a nat, and far below the start.
    e0 = path_energy(start, params=RefineParams(), **kw)
    assert abs(energy[0] - energy[1]) < 1.0
    assert np.all(energy < e0 - 1000.0)
    np.testing.assert_allclose(energy, path_energy(out, params=RefineParams(), **kw))


def test_the_true_path_is_a_minimum() -> None:
    truth, kw = case()
    out, energy = refine_paths(truth[None], params=RefineParams(), **kw)
    assert np.max(np.hypot(*(out[0, :, :2] - truth[:, :2]).T)) < 0.01
    shifted = truth.copy()
    shifted[:, 0] += 0.05  # the whole path 5 cm off: every scan's end points miss the walls
    assert path_energy(shifted[None], params=RefineParams(), **kw)[0] > energy[0] + 100.0


def test_end_points_inside_walls_are_not_rewarded() -> None:
    truth, kw = case()
    deeper = truth.copy()
    deeper[:, 0] += 0.05  # 5 cm forward along x: the +x wall's end points sink into the wall
    e_true = path_energy(truth[None], params=RefineParams(), **kw)[0]
    assert path_energy(deeper[None], params=RefineParams(), **kw)[0] > e_true


def test_a_jump_in_the_path_unties_the_prior() -> None:
    truth, kw = case()
    start = truth.copy()
    start[: N // 2, 1] += 1.0  # the first half 1 m off (a relocalization in the genealogy)
    out, _ = refine_paths(start[None], params=RefineParams(), **kw)
    # The correct second half is not dragged towards the wrong first half.
    err = np.hypot(*(out[0, N // 2 :, :2] - truth[N // 2 :, :2]).T)
    assert np.max(err) < 0.01


def test_the_odometry_prior_holds_a_path_without_beams() -> None:
    truth, kw = case()
    kw["ranges_m"] = np.full_like(kw["ranges_m"], kw["range_max_m"])  # every beam max range
    start = truth.copy()
    start[1:] = [compose_delta(truth[0], kw["odom"][0], kw["odom"][i]) for i in range(1, N)]
    out, energy = refine_paths(start[None], params=RefineParams(), **kw)
    np.testing.assert_allclose(out[0], truth, atol=1e-9)
    assert energy[0] == pytest.approx(0.0, abs=1e-9)


def test_invalid_beams_count_as_removed() -> None:
    """NaN readings add nothing to the energy or the steps: as the beams removed, exactly."""
    truth, kw = case()
    start = np.stack([perturbed(truth, 4), perturbed(truth, 5)])
    bad = np.r_[0:6, 31, 90:120]  # the same beams of every scan
    keep = np.setdiff1d(np.arange(ROOM_GEOMETRY.n_beams), bad)
    removed = dict(
        kw, ranges_m=kw["ranges_m"][:, keep], beam_angles_rad=kw["beam_angles_rad"][keep]
    )
    nan = dict(kw, ranges_m=kw["ranges_m"].copy())
    nan["ranges_m"][:, bad] = np.nan
    p = RefineParams(n_beams_used=0)  # every beam
    for signed in (True, False):
        got = path_energy(start, params=p, signed=signed, **nan)
        assert np.isfinite(got).all()
        np.testing.assert_array_equal(got, path_energy(start, params=p, signed=signed, **removed))
    out, energy = refine_paths(start, params=p, **nan)
    want_out, want_energy = refine_paths(start, params=p, **removed)
    np.testing.assert_array_equal(out, want_out)
    np.testing.assert_array_equal(energy, want_energy)
    # NaN in some scans only: those scans score as with fewer beams, no NaN anywhere.
    some = dict(kw, ranges_m=kw["ranges_m"].copy())
    some["ranges_m"][::7, 40:80] = np.nan
    out, energy = refine_paths(start, params=RefineParams(), **some)
    assert np.isfinite(out).all() and np.isfinite(energy).all()


def test_the_default_beam_count_is_every_second_room_beam() -> None:
    truth, kw = case()
    half = dict(kw, ranges_m=kw["ranges_m"][:, ::2], beam_angles_rad=kw["beam_angles_rad"][::2])
    start = perturbed(truth, 6)[None]
    np.testing.assert_array_equal(
        path_energy(start, params=RefineParams(), **kw),
        path_energy(start, params=RefineParams(n_beams_used=0), **half),
    )


def test_refinement_is_bit_identical_with_one_and_two_threads() -> None:
    truth, kw = case()
    start = np.stack([perturbed(truth, 2), perturbed(truth, 3)])
    prev = numba.get_num_threads()
    try:
        numba.set_num_threads(1)
        one = refine_paths(start, params=RefineParams(), **kw)
        numba.set_num_threads(min(2, numba.config.NUMBA_NUM_THREADS))  # type: ignore[attr-defined]
        two = refine_paths(start, params=RefineParams(), **kw)
    finally:
        numba.set_num_threads(prev)
    assert one[0].tobytes() == two[0].tobytes()
    assert one[1].tobytes() == two[1].tobytes()


def test_bad_paths_are_rejected() -> None:
    truth, kw = case()
    with pytest.raises(ValueError, match="scans"):
        refine_paths(truth[None, :-1], params=RefineParams(), **kw)
    bad = truth.copy()
    bad[3, 0] = np.nan
    with pytest.raises(ValueError, match="finite"):
        refine_paths(bad[None], params=RefineParams(), **kw)


@pytest.mark.parametrize(
    "kwargs",
    [{"sigma_hit_m": 0.0}, {"z_rand": 1.0}, {"n_beams_used": -1}, {"odom_sigma_m": 0.0},
     {"odom_sigma_per_turn": -1.0}, {"iterations": -1}, {"break_m": 0.0}],
)  # fmt: skip
def test_invalid_refine_settings_are_rejected(kwargs: dict[str, Any]) -> None:
    with pytest.raises(ValueError):
        RefineParams(**kwargs)


def test_signed_distance_is_zero_on_the_obstacle_surface() -> None:
    occ = np.zeros((7, 5), dtype=np.uint8)
    occ[4:, :] = 1  # a wall from x = 0.4 m (cells 4..6) at 0.1 m cells
    sd = signed_distance_m(occ, 0.1)
    np.testing.assert_allclose(sd[:, 2], [0.35, 0.25, 0.15, 0.05, -0.05, -0.15, -0.25])
    # Halfway between the centres of cells 3 and 4 (their shared edge, x = 0.4 m): 0.
    assert 0.5 * (sd[3, 2] + sd[4, 2]) == pytest.approx(0.0)
    assert np.all(np.isposinf(signed_distance_m(np.zeros((3, 3), np.uint8), 0.1)))


def kidnapped_case() -> tuple[F64, F64, dict[str, Any]]:
    """Return (truth, traced path, kwargs): the robot is carried 1.5 m along +y at scan 30,
    odometry unaware; the traced path follows the old lineage until scan 40, then the new."""
    grid = room_grid()
    drive_ = drive()
    truth = drive_.copy()
    truth[30:, 1] += 1.5  # teleported: the odometry (the drive) does not see it
    caster = make_caster("exact", grid)
    lp = np.array([laser_pose(p[0], p[1], p[2], ROOM_LASER_OFFSET) for p in truth])
    ranges = caster.cast_many(lp, ROOM_GEOMETRY.beam_angles_rad(), ROOM_GEOMETRY.range_max_m)
    _, kw = case()
    kw["odom"] = drive_
    kw["ranges_m"] = ranges.astype(np.float64)
    traced = truth.copy()
    traced[30:40] = drive_[30:40]  # the old lineage, carried on by the odometry
    return truth, traced, kw


def test_a_jump_moves_to_where_the_scans_switch() -> None:
    truth, traced, kw = kidnapped_case()
    out, _ = refine_paths(traced[None], params=RefineParams(), **kw)
    err = np.hypot(*(out[0, :, :2] - truth[:, :2]).T)
    assert np.max(err) < 0.01  # the jump is at scan 30 now, not 40
    kept, _ = refine_paths(traced[None], params=RefineParams(move_breaks=False), **kw)
    err_kept = np.hypot(*(kept[0, :, :2] - truth[:, :2]).T)
    assert np.all(err_kept[30:40] > 1.0) and np.max(err_kept[40:]) < 0.01


def test_a_burst_of_jumps_is_crossed_with_move_across() -> None:
    truth, traced, kw = kidnapped_case()
    traced[36:40, 0] += 2.0  # a short-lived cluster between the old lineage and the new one
    within, _ = refine_paths(traced[None], params=RefineParams(), **kw)
    err = np.hypot(*(within[0, :, :2] - truth[:, :2]).T)
    assert np.max(err[30:36]) > 1.0  # the last segment only reaches back to the burst
    across, _ = refine_paths(traced[None], params=RefineParams(move_across=True), **kw)
    err = np.hypot(*(across[0, :, :2] - truth[:, :2]).T)
    assert np.max(err) < 0.01  # carried back over the burst, to the kidnapping at scan 30
