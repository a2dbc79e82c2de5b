"""The beam model on a map: zero-noise scoring in the room over every registered ray caster.

The "table" caster goes through the fused range-table kernel, the others through
``make_caster``.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from mcl.config import FilterConfig
from mcl.geometry import laser_poses
from mcl.localize import prepare_map
from mcl.raycast.registry import CASTER_NAMES, make_caster
from mcl.raycast.table import RangeTable
from mcl.sensors.beam_model import Admissible, BeamModel
from mcl.types import OccupancyGrid, Scan
from tests.mcl.conftest import ROOM_GEOMETRY, ROOM_LASER_OFFSET, ROOM_TRUE_POSE
from tests.mcl.sensors._room import (
    check_invalid_beams_count_as_removed,
    check_off_map_and_in_wall_particles_score_the_floor,
    check_true_pose_scores_best,
    exact_scan,
    particles_at,
)


def test_the_room_scan_is_sane(room: OccupancyGrid) -> None:
    z = exact_scan(room, ROOM_TRUE_POSE, ROOM_GEOMETRY)
    assert z.shape == (180,) and (z > 0.05).all() and (z < math.hypot(6, 4)).all()


@pytest.mark.parametrize("n_beams_used", [0, 90])
@pytest.mark.parametrize("caster", CASTER_NAMES)
def test_true_pose_scores_best(
    room: OccupancyGrid, room_table: RangeTable, caster: str, n_beams_used: int
) -> None:
    check_true_pose_scores_best(room, room_table, "beam", caster, n_beams_used)


@pytest.mark.parametrize("caster", CASTER_NAMES)
def test_off_map_and_in_wall_particles_score_the_floor(
    room: OccupancyGrid, room_table: RangeTable, caster: str
) -> None:
    check_off_map_and_in_wall_particles_score_the_floor(room, room_table, "beam", caster)


def test_fused_table_kernel_matches_the_table_caster_path(
    room: OccupancyGrid, room_table: RangeTable
) -> None:
    """BeamModel(range_table=...) (fused kernel) ~ BeamModel(caster=table caster) (chunked)."""
    cfg = FilterConfig()
    pm = prepare_map(room, cfg, room_table)
    fused = BeamModel(cfg.beam, ROOM_GEOMETRY, pm.admissible, range_table=room_table)
    chunked = BeamModel(
        cfg.beam, ROOM_GEOMETRY, pm.admissible, caster=make_caster("table", range_table=room_table)
    )
    rng = np.random.default_rng(0)
    k = rng.integers(0, pm.free.ix.shape[0], 3000)
    poses = np.stack(
        [(pm.free.ix[k] + rng.random(k.size)) * room.resolution_m,
         (pm.free.iy[k] + rng.random(k.size)) * room.resolution_m,
         rng.uniform(-math.pi, math.pi, k.size)], axis=1,
    )  # fmt: skip
    lp = laser_poses(poses, ROOM_LASER_OFFSET)
    ix = np.floor(lp[:, 0] / room.resolution_m).astype(int)
    iy = np.floor(lp[:, 1] / room.resolution_m).astype(int)
    nx, ny = room.shape
    inside = (ix >= 0) & (ix < nx) & (iy >= 0) & (iy < ny)
    keep = np.zeros(len(ix), dtype=bool)
    # Laser in a tabled cell (the fused kernel scores the floor otherwise).
    keep[inside] = room_table.cell_index[ix[inside], iy[inside]] >= 0
    p = particles_at(poses[keep])
    scan = Scan(exact_scan(room, ROOM_TRUE_POSE, ROOM_GEOMETRY), ROOM_LASER_OFFSET.copy())
    a = fused.log_likelihood(p, scan)
    b = chunked.log_likelihood(p, scan)
    # Same table, same bins; only z* bin rounding at odd centimetres may differ (float32 m).
    np.testing.assert_allclose(a, b, rtol=0.02, atol=0.5)
    assert float(np.median(np.abs(a - b))) < 0.1


def test_admissible_contains() -> None:
    """A position is admissible where its cell's mask is 1; off the grid it is not."""
    mask = np.array([[1, 0], [0, 1]], dtype=np.uint8)
    adm = Admissible(mask, 0.5, -1.0, 0.0)
    x = np.array([-0.9, -0.9, -0.4, -0.1, -1.1, 0.1])
    y = np.array([0.1, 0.6, 0.6, 0.2, 0.1, 0.1])
    np.testing.assert_array_equal(adm.contains(x, y), [True, False, True, False, False, False])


def test_a_beam_model_needs_a_caster_or_a_table() -> None:
    adm = Admissible(np.ones((2, 2), dtype=np.uint8), 0.5, 0.0, 0.0)
    with pytest.raises(ValueError, match="caster or a range table"):
        BeamModel(FilterConfig().beam, ROOM_GEOMETRY, adm)


def test_auto_picks_the_table_the_coarse_table_or_the_pcddt_by_budget(room: OccupancyGrid) -> None:
    """ "auto": the range table when it fits the budget, else the coarse table, else the PCDDT."""
    from dataclasses import replace

    from mcl.localize import coarse_blocks, laser_cells, make_sensor, resolve_ray_caster
    from mcl.raycast.cddt import cddt_nbytes
    from mcl.raycast.registry import coarse_plan, table_nbytes
    from mcl.raycast.table import table_settings

    cfg = FilterConfig()
    inc, range_max = ROOM_GEOMETRY.angle_increment_rad, ROOM_GEOMETRY.range_max_m
    assert cfg.ray_caster == "auto"
    assert resolve_ray_caster(room, cfg, inc, range_max)[0] == "table"
    n_angles, max_range_m = table_settings(inc, range_max)
    occ = room.occupied_mask(cfg.occupied_threshold).astype(np.uint8)
    free = room.free_mask(cfg.occupied_threshold)
    table_b = table_nbytes(int(free.sum()), n_angles, room.shape)
    blocks = coarse_blocks(room, cfg)
    plan = coarse_plan(free, n_angles, max_range_m, room.resolution_m, table_b / 1e6, blocks)
    assert plan is not None and plan.nbytes < table_b
    mid = replace(cfg, ray_caster_memory_mb=(plan.nbytes + table_b) / 2e6)
    name, reason = resolve_ray_caster(room, mid, inc, range_max)
    assert name == "coarse" and "coarse table" in reason
    sensor = make_sensor(prepare_map(room, mid), mid, ROOM_GEOMETRY)
    assert isinstance(sensor, BeamModel) and sensor.caster is not None
    assert sensor.caster.name == "coarse"
    # Blocks no larger than one cell: the coarse table is the range table's size, in uint8.
    one = replace(cfg, coarse_block_m=room.resolution_m / 2)
    assert coarse_blocks(room, one) == (1, 2)
    cddt_b = cddt_nbytes(occ, n_angles, pruned=True)
    biggest = coarse_plan(free, n_angles, max_range_m, room.resolution_m, 1e9, (2, 2))
    assert biggest is not None and cddt_b < biggest.nbytes
    small = replace(one, ray_caster_memory_mb=(cddt_b + biggest.nbytes * 0.98) / 2e6)
    name, reason = resolve_ray_caster(room, small, inc, range_max)
    assert name == "pcddt" and "budget" in reason
    sensor = make_sensor(prepare_map(room, small), small, ROOM_GEOMETRY)
    assert isinstance(sensor, BeamModel) and sensor.range_table is None
    assert sensor.caster is not None and sensor.caster.name == "pcddt"
    # With the laser at the centre, only the cells a particle can be in (and 1.5 cells round
    # them) get rows: fewer than the ray map's free cells where some are unknown-free.
    rows = laser_cells(room, cfg, 0.0)
    assert rows.sum() <= free.sum() and not (rows & ~free).any()
    with pytest.raises(ValueError, match="ray_caster_memory_mb"):
        replace(cfg, ray_caster_memory_mb=0.0)
    with pytest.raises(ValueError, match="coarse_block_m"):
        replace(cfg, coarse_block_m=0.0)
    # A configured "table" over the budget is refused, never built.
    table_small = replace(small, ray_caster="table")
    with pytest.raises(ValueError, match="range table of this map would take"):
        resolve_ray_caster(room, table_small, inc, range_max)
    assert resolve_ray_caster(room, replace(cfg, ray_caster="table"), inc, range_max)[0] == "table"


@pytest.mark.parametrize("caster", ["table", "exact"])
def test_invalid_beams_count_as_removed(
    room: OccupancyGrid, room_table: RangeTable, caster: str
) -> None:
    check_invalid_beams_count_as_removed(room, room_table, "beam", caster)
