"""The range table: layout, lookups, validation, and its build against the exact caster."""

from __future__ import annotations

import math

import numpy as np
import pytest

from mcl.raycast.exact import cast_exact, cast_exact_many
from mcl.raycast.ray_map import prepare_ray_map
from mcl.raycast.registry import make_caster
from mcl.raycast.table import (
    TABLE_MAX_RANGE_M,
    RangeTable,
    build_grid_range_table,
    build_range_table,
    cast_table_many,
    range_table_for_scan,
    table_range_m,
    table_settings,
)
from mcl.types import OccupancyGrid
from tests.mcl.raycast._grids import MAX_R, RES, hand_grid, random_grid


def test_table_layout_and_lookup() -> None:
    g = hand_grid()
    rm = prepare_ray_map(g)
    free = g.free_mask(0.35)
    table = build_range_table(rm, free, 8, MAX_R)
    assert isinstance(table, RangeTable)
    assert table.ranges_cm.dtype == np.uint16 and table.cell_index.dtype == np.int32
    assert table.ranges_cm.shape == (int(free.sum()), 8)
    assert (table.cell_index[~free] == -1).all()
    assert sorted(table.cell_index[free].tolist()) == list(range(int(free.sum())))
    row = table.cell_index[2, 3]
    # Bin a is angle a * 45 deg: 0 -> +x wall at 0.45 m, 2 -> +y wall at 0.45 m, 4 -> off map.
    assert table.ranges_cm[row, 0] == 45 and table.ranges_cm[row, 2] == 45
    assert table.ranges_cm[row, 4] == 500
    targs = (table.cell_index, table.ranges_cm, table.n_angles, RES, 0.0, 0.0)
    assert table_range_m(*targs, 0.21, 0.39, 0.1) == pytest.approx(0.45)  # snaps to centre, bin 0
    assert table_range_m(*targs, 0.21, 0.39, 2 * math.pi - 0.1) == pytest.approx(0.45)
    assert table_range_m(*targs, 0.75, 0.35, 0.0) == -1.0  # occupied start: no row
    assert table_range_m(*targs, -1.0, 0.35, 0.0) == -1.0  # outside the map
    # Beams that wrap around 2*pi, far-negative headings, and the no-row pose.
    poses = np.array([[0.25, 0.35, -6 * math.pi], [0.25, 0.35, 7 * math.pi / 4], [0.75, 0.35, 0]])
    beams = np.array([0.0, math.pi / 4, math.pi / 2, -math.pi / 2])
    got = cast_table_many(*targs, poses, beams, MAX_R)
    exact = cast_exact_many(rm.occupied, RES, 0.0, 0.0, poses, beams, MAX_R)
    np.testing.assert_allclose(got[:2], exact[:2], atol=0.0051)
    assert (got[2] == 0.0).all()


def test_build_range_table_validates() -> None:
    rm = prepare_ray_map(hand_grid())
    with pytest.raises(ValueError, match="shape"):
        build_range_table(rm, np.ones((3, 3), dtype=bool), 8, MAX_R)
    with pytest.raises(ValueError, match="uint16"):
        build_range_table(rm, rm.occupied == 0, 8, 700.0)
    with pytest.raises(ValueError, match="unknown ray caster"):
        make_caster("nope", hand_grid())


def test_range_table_build_is_the_exact_caster_in_cm() -> None:
    """Every tabled entry is the scalar exact range from the cell centre, rounded to cm."""
    rng = np.random.default_rng(12)
    for n_angles in (16, 45):
        occ, res = random_grid(rng)
        grid = OccupancyGrid(occ.astype(np.float64), np.zeros(occ.shape, dtype=bool), res)
        rm = prepare_ray_map(grid)
        free = rm.occupied == 0
        table = build_range_table(rm, free, n_angles, 3.0)
        step = 2.0 * math.pi / n_angles
        for ix, iy in zip(*np.nonzero(free), strict=True):
            x, y = (ix + 0.5) * res, (iy + 0.5) * res
            want = [int(cast_exact(rm.occupied, res, 0.0, 0.0, x, y, a * step, 3.0) * 100.0 + 0.5)
                    for a in range(n_angles)]  # fmt: skip
            assert table.ranges_cm[table.cell_index[ix, iy]].tolist() == want


def test_table_many_is_the_lookup_at_the_nearest_bin() -> None:
    """cast_table_many (prefetching, branch-free wraps, modulo for |beam| >= 2 pi) looks up
    exactly the bin of its documented rule, in float32, capped; 0.0 where a pose has no row."""
    rng = np.random.default_rng(13)
    occ, res = random_grid(rng)
    grid = OccupancyGrid(occ.astype(np.float64), np.zeros(occ.shape, dtype=bool), res)
    rm = prepare_ray_map(grid)
    n_angles, max_r = 36, 2.5
    table = build_range_table(rm, rm.occupied == 0, n_angles, 4.0)
    nx, ny = occ.shape
    n = 400
    poses = np.stack([rng.uniform(-0.1, 1.1, n) * nx * res, rng.uniform(-0.1, 1.1, n) * ny * res,
                      rng.uniform(-20, 20, n)], 1)  # fmt: skip
    targs = (table.cell_index, table.ranges_cm, n_angles, res, 0.0, 0.0)
    per_rad = n_angles / (2 * math.pi)
    for beams in (np.deg2rad(np.arange(-90.0, 90.0, 7.0)), np.array([-9.0, 0.1, 7.0, 30.0])):
        got = cast_table_many(*targs, poses, beams, max_r)
        th = poses[:, 2] * per_rad
        th = th - np.floor(th / n_angles) * n_angles
        x = th[:, None] + beams[None, :] * per_rad + 0.5
        a = np.floor(x).astype(np.int64) % n_angles
        ix = np.floor(poses[:, 0] / res).astype(np.int64)
        iy = np.floor(poses[:, 1] / res).astype(np.int64)
        inside = (ix >= 0) & (ix < nx) & (iy >= 0) & (iy < ny)
        row = np.full(n, -1)
        row[inside] = table.cell_index[ix[inside], iy[inside]]
        cm = table.ranges_cm[np.maximum(row, 0)[:, None], a]
        want = np.minimum(cm.astype(np.float32) * np.float32(0.01), np.float32(max_r))
        want[row < 0] = 0.0
        # Away from bin boundaries (where FMA contraction may round the other way).
        clear = np.abs(x - np.round(x)) > 1e-9
        assert clear.mean() > 0.99
        np.testing.assert_array_equal(got[clear], want[clear])


def test_table_settings_follow_the_scan_layout() -> None:
    """One bin per beam spacing over the turn; the range capped to fit uint16 centimetres."""
    assert table_settings(math.pi / 180, 81.83) == (360, 81.83)
    assert table_settings(-math.pi / 180, 700.0) == (360, TABLE_MAX_RANGE_M)
    assert table_settings(math.radians(0.5), 30.0) == (720, 30.0)
    assert table_settings(10.0, 5.0) == (1, 5.0)


def test_range_table_for_scan_is_the_grid_table() -> None:
    """Built in memory from the grid: equal to the table of the free mask on the ray map."""
    g = hand_grid()
    got = range_table_for_scan(g, 2 * math.pi / 16, MAX_R, 0.35)
    want = build_range_table(prepare_ray_map(g, 0.35), g.free_mask(0.35), 16, MAX_R)
    assert got.n_angles == 16 and got.max_range_m == MAX_R
    np.testing.assert_array_equal(got.cell_index, want.cell_index)
    np.testing.assert_array_equal(got.ranges_cm, want.ranges_cm)
    same = build_grid_range_table(g, 16, MAX_R, 0.35)
    np.testing.assert_array_equal(same.ranges_cm, want.ranges_cm)
