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
    check_off_map_and_in_wall_particles_score_the_floor,
    check_true_pose_scores_best,
    exact_scan,
)


def test_params_validation() -> None:
    with pytest.raises(ValueError):
        LikelihoodFieldParams(z_rand=0.0)


@pytest.mark.parametrize("beam_step", [1, 2])
def test_true_pose_scores_best(room: OccupancyGrid, room_table: RangeTable, beam_step: int) -> None:
    check_true_pose_scores_best(room, room_table, "likelihood_field", "exact", beam_step)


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
