"""The likelihood-field model (Thrun Table 6.3): zero-noise scoring in the room, validation."""

from __future__ import annotations

import numpy as np
import pytest

from mcl.config import FilterConfig
from mcl.localize import prepare_map
from mcl.raycast.table import RangeTable
from mcl.sensors.likelihood_field import LikelihoodFieldParams, likelihood_field_loglik
from mcl.types import OccupancyGrid, Scan
from tests.mcl.conftest import ROOM_GEOMETRY, ROOM_LASER_OFFSET, ROOM_TRUE_POSE
from tests.mcl.sensors._room import (
    check_invalid_beams_count_as_removed,
    check_off_map_and_in_wall_particles_score_the_floor,
    check_true_pose_scores_best,
    exact_scan,
)


def test_params_validation() -> None:
    with pytest.raises(ValueError):
        LikelihoodFieldParams(z_rand=0.0)


@pytest.mark.parametrize("n_beams_used", [0, 90])
def test_true_pose_scores_best(
    room: OccupancyGrid, room_table: RangeTable, n_beams_used: int
) -> None:
    check_true_pose_scores_best(room, room_table, "likelihood_field", "exact", n_beams_used)


def test_off_map_and_in_wall_particles_score_the_floor(
    room: OccupancyGrid, room_table: RangeTable
) -> None:
    check_off_map_and_in_wall_particles_score_the_floor(
        room, room_table, "likelihood_field", "exact"
    )


def test_kernel_does_not_depend_on_the_thread_count(room: OccupancyGrid) -> None:
    """likelihood_field_loglik: same bytes on 1 thread as on all of them."""
    import numba

    if numba.config.NUMBA_NUM_THREADS < 2:
        pytest.skip("needs 2 Numba threads")
    rng = np.random.default_rng(8)
    n = 1000
    x, y, theta = rng.uniform(0, 6, n), rng.uniform(0, 4, n), rng.uniform(-4, 4, n)
    scan = Scan(exact_scan(room, ROOM_TRUE_POSE, ROOM_GEOMETRY), ROOM_LASER_OFFSET.copy())
    cfg = FilterConfig()
    pm = prepare_map(room, cfg)
    a, lf = pm.agreement, cfg.likelihood_field
    rmax = ROOM_GEOMETRY.range_max_m

    def run() -> np.ndarray:
        out: np.ndarray = likelihood_field_loglik(
            x, y, theta, scan.offset, ROOM_GEOMETRY.beam_angles_rad(), scan.ranges_m, rmax,
            a.dist_m, a.resolution_m, a.origin_x_m, a.origin_y_m, 0.9, 0.1, lf.sigma_hit_m,
            lf.max_distance_m,
        )  # fmt: skip
        return out

    before = numba.get_num_threads()
    try:
        numba.set_num_threads(1)
        one = run()
        numba.set_num_threads(numba.config.NUMBA_NUM_THREADS)
        many = run()
    finally:
        numba.set_num_threads(before)
    assert one.tobytes() == many.tobytes()


def test_invalid_beams_count_as_removed(room: OccupancyGrid, room_table: RangeTable) -> None:
    check_invalid_beams_count_as_removed(room, room_table, "likelihood_field", "exact")


def test_the_kernel_skips_nan_readings(room: OccupancyGrid, room_table: RangeTable) -> None:
    """likelihood_field_loglik: a NaN reading adds nothing (as a max-range one)."""
    cfg = FilterConfig()
    pm = prepare_map(room, cfg, room_table)
    a = pm.agreement
    lf = cfg.likelihood_field
    z = exact_scan(room, ROOM_TRUE_POSE, ROOM_GEOMETRY)
    angles = ROOM_GEOMETRY.beam_angles_rad()
    x, y, t = (np.array([v, v + 0.2]) for v in ROOM_TRUE_POSE)

    def score(r: np.ndarray, k: np.ndarray) -> np.ndarray:
        out: np.ndarray = likelihood_field_loglik(
            x, y, t, ROOM_LASER_OFFSET.copy(), angles[k], r[k], ROOM_GEOMETRY.range_max_m,
            a.dist_m, a.resolution_m, a.origin_x_m, a.origin_y_m, lf.z_hit, lf.z_rand,
            lf.sigma_hit_m, lf.max_distance_m,
        )  # fmt: skip
        return out

    z_nan = z.copy()
    z_nan[5:40] = np.nan
    keep = np.r_[0:5, 40:180]
    np.testing.assert_array_equal(score(z_nan, np.arange(180)), score(z, keep))
