"""The coarse range table: blocks and samples, quantized exact rows, the along-ray correction."""

from __future__ import annotations

import math

import numba
import numpy as np
import pytest

from mcl.raycast.coarse_table import (
    CoarseTable,
    build_coarse_table,
    cast_coarse,
    cast_coarse_many,
    coarse_table_args,
    coarse_table_nbytes,
    count_coarse_rows,
)
from mcl.raycast.exact import cast_exact, cast_exact_many
from mcl.raycast.ray_map import RayMap, prepare_ray_map
from mcl.raycast.registry import PreparedCaster, RayCaster
from mcl.types import OccupancyGrid
from tests.mcl.raycast._grids import MAX_R, RES, hand_grid, random_grid

_MAX_THREADS: int = numba.config.NUMBA_NUM_THREADS  # type: ignore[attr-defined]


def _random_map(rng: np.random.Generator) -> RayMap:
    occ, res = random_grid(rng)
    grid = OccupancyGrid(occ.astype(np.float64), np.zeros(occ.shape, dtype=bool), res)
    return prepare_ray_map(grid)


def test_blocks_components_and_samples() -> None:
    """Each free cell has the row of its block's 4-connected component; each sample is that
    component's cell nearest the block centre; obstacle cells have no row."""
    g = hand_grid()
    rm = prepare_ray_map(g)
    free = g.free_mask(0.35)
    t = build_coarse_table(rm, free, 8, MAX_R, block_cells=3)
    assert isinstance(t, CoarseTable)
    assert t.ranges_q.dtype == np.uint8 and t.cell_index.dtype == np.int32
    assert (t.cell_index[~free] == -1).all() and (t.cell_index[free] >= 0).all()
    assert t.n_rows == count_coarse_rows(free, 3) == len(np.unique(t.cell_index[free]))
    # Block (6..8, 6..8): the column wall ix=7 and the row wall iy=8 leave cells (6, 6..7) and
    # (8, 6..7): two components, so two rows.
    assert t.cell_index[6, 6] == t.cell_index[6, 7] != t.cell_index[8, 6] == t.cell_index[8, 7]
    # Block (0..2, 0..2) without the unknown cell (0, 0): the sample is its centre cell (1, 1).
    row = t.cell_index[1, 1]
    np.testing.assert_allclose(t.sample_xy_m[row], [0.15, 0.15])
    for r in range(t.n_rows):
        sx, sy = np.floor(t.sample_xy_m[r] / RES).astype(int)
        assert t.cell_index[sx, sy] == r
    one = build_coarse_table(rm, free, 8, MAX_R, block_cells=1)
    assert one.n_rows == int(free.sum())
    assert t.nbytes == coarse_table_nbytes(t.n_rows, 8, free.shape)


def test_rows_are_the_exact_ranges_from_the_samples_quantized() -> None:
    """Every entry is the exact range from its sample at the bin angle, within half a quantum;
    a zero-offset query at a sample along a bin returns it."""
    rng = np.random.default_rng(21)
    for dtype in (np.uint8, np.uint16):
        for k in (1, 2, 3):
            rm = _random_map(rng)
            free = rm.occupied == 0
            n_angles, max_r = 24, 3.0
            t = build_coarse_table(rm, free, n_angles, max_r, block_cells=k, dtype=dtype)
            assert t.ranges_q.dtype == dtype
            step = 2.0 * math.pi / n_angles
            res = rm.resolution_m
            want = np.array(
                [
                    [
                        cast_exact(rm.occupied, res, 0.0, 0.0, x, y, a * step, max_r)
                        for a in range(n_angles)
                    ]
                    for x, y in t.sample_xy_m
                ]
            ).reshape(t.n_rows, n_angles)
            got = t.ranges_q.astype(np.float64) * t.quantum_m
            np.testing.assert_allclose(got, want, atol=0.5 * t.quantum_m + 1e-9)
            poses = np.column_stack([t.sample_xy_m, np.zeros(t.n_rows)])
            beams = np.arange(n_angles) * step
            cast = cast_coarse(t, poses, beams, max_r)
            np.testing.assert_allclose(cast, want, atol=0.5 * t.quantum_m + 1e-5)


def test_correction_is_exact_along_the_ray_in_a_corridor() -> None:
    """From a start moved along the ray from the sample, the range is the exact one (the
    sample's entry minus the move) up to quantization: without the correction it is not."""
    nx, ny = 60, 12
    occ = np.zeros((nx, ny))
    occ[:, 0] = occ[:, -1] = 1.0  # corridor along x, walls at iy = 0 and 11
    occ[-1, :] = 1.0  # end wall
    rm = prepare_ray_map(OccupancyGrid(occ, np.zeros((nx, ny), dtype=bool), RES))
    n_angles, max_r = 72, 8.0
    t = build_coarse_table(rm, rm.occupied == 0, n_angles, max_r, block_cells=4, dtype=np.uint16)
    rng = np.random.default_rng(5)
    step = 2.0 * math.pi / n_angles
    rows = rng.integers(0, t.n_rows, 500)
    bins = rng.integers(0, n_angles, 500)
    move = rng.uniform(-0.2, 0.2, 500)
    a = bins * step
    poses = np.column_stack(
        [t.sample_xy_m[rows, 0] + move * np.cos(a), t.sample_xy_m[rows, 1] + move * np.sin(a), a]
    )
    ix = np.floor(poses[:, 0] / RES).astype(int)
    iy = np.floor(poses[:, 1] / RES).astype(int)
    keep = t.cell_index[ix, iy] == rows  # still in the sample's block component
    assert keep.mean() > 0.3
    poses = poses[keep]
    got = cast_coarse(t, poses, np.zeros(1), max_r)[:, 0]
    exact = cast_exact_many(rm.occupied, RES, 0.0, 0.0, poses, np.zeros(1), max_r)[:, 0]
    hit = t.ranges_q[rows[keep], bins[keep]] < 65535  # a wall within the table's range
    np.testing.assert_allclose(got[hit], exact[hit], atol=0.5 * t.quantum_m + 1e-5)
    uncorrected = t.ranges_q[rows[keep], bins[keep]] * t.quantum_m
    assert np.abs(uncorrected - exact)[hit].max() > 0.1


def test_off_map_non_finite_and_obstacle_starts() -> None:
    """Off the map or not finite: max range (kernel and prepared caster); in an obstacle: 0."""
    g = hand_grid()
    rm = prepare_ray_map(g)
    t = build_coarse_table(rm, g.free_mask(0.35), 36, MAX_R, block_cells=2)
    poses = np.array(
        [
            [-1.0, 0.35, 0.0],
            [0.25, 5.0, 1.0],
            [math.nan, 0.3, 0.0],
            [0.25, 0.35, math.inf],
            [1e300, 0.2, 0.0],
            [0.75, 0.35, 0.0],
            [0.25, 0.35, 0.0],
        ]
    )
    beams = np.deg2rad(np.arange(-90.0, 90.0, 30.0))
    got = cast_coarse(t, poses, beams, 3.0)
    assert (got[:5] == np.float32(3.0)).all()
    assert (got[5] == 0.0).all()
    assert ((got[6] > 0.0) & (got[6] <= 3.0)).all()
    caster = PreparedCaster(RayCaster("coarse", cast_coarse_many, "coarse", ""),
                            coarse_table_args(t))  # fmt: skip
    via = caster.cast_many(poses, beams, 3.0)
    np.testing.assert_array_equal(via, got)


def test_build_and_cast_are_deterministic_and_thread_independent() -> None:
    rng = np.random.default_rng(8)
    rm = _random_map(rng)
    free = rm.occupied == 0
    nx, ny = rm.occupied.shape
    res = rm.resolution_m
    poses = np.stack([rng.uniform(0, nx * res, 300), rng.uniform(0, ny * res, 300),
                      rng.uniform(-9, 9, 300)], 1)  # fmt: skip
    beams = np.deg2rad(np.arange(-90.0, 90.0, 5.0))
    before = numba.get_num_threads()
    out = []
    try:
        for threads in (1, _MAX_THREADS):
            numba.set_num_threads(threads)
            t = build_coarse_table(rm, free, 40, 4.0, block_cells=3)
            out.append((t, cast_coarse(t, poses, beams, 4.0)))
    finally:
        numba.set_num_threads(before)
    (a, ra), (b, rb) = out
    np.testing.assert_array_equal(a.ranges_q, b.ranges_q)
    np.testing.assert_array_equal(a.cell_index, b.cell_index)
    np.testing.assert_array_equal(a.sample_xy_m, b.sample_xy_m)
    np.testing.assert_array_equal(ra, rb)


def test_close_to_exact_and_better_than_no_correction_on_a_random_map() -> None:
    """Fixed seed, bin angles: within 0.1 m of exact at 1- and 2-cell blocks for most rays,
    and the along-ray correction beats the plain nearest-sample lookup."""
    rng = np.random.default_rng(3)
    nx, ny = 80, 60
    occ = np.zeros((nx, ny), dtype=np.uint8)
    occ[[0, -1], :] = 1
    occ[:, [0, -1]] = 1
    for _ in range(12):  # rectangular obstacles
        x0, y0 = rng.integers(2, 70), rng.integers(2, 50)
        occ[x0 : x0 + rng.integers(2, 10), y0 : y0 + rng.integers(2, 10)] = 1
    rm = RayMap(occ, RES, 0.0, 0.0)
    free = occ == 0
    fx, fy = np.nonzero(free)
    rng = np.random.default_rng(4)
    k = rng.integers(0, fx.size, 400)
    step = 2 * math.pi / 90
    poses = np.stack([(fx[k] + rng.random(400)) * RES, (fy[k] + rng.random(400)) * RES,
                      rng.integers(0, 90, 400) * step], 1)  # fmt: skip
    beams = np.arange(0, 90, 3) * step
    exact = cast_exact_many(occ, RES, 0.0, 0.0, poses, beams, 8.0)
    bins = np.round(poses[:, 2:3] / step + np.arange(0, 90, 3)).astype(int) % 90
    for block, want in ((1, 0.92), (2, 0.78)):
        t = build_coarse_table(rm, free, 90, 8.0, block_cells=block, dtype=np.uint16)
        got = cast_coarse(t, poses, beams, 8.0)
        row = t.cell_index[fx[k], fy[k]]
        plain = np.minimum(t.ranges_q[row[:, None], bins] * t.quantum_m, 8.0)
        share = np.mean(np.abs(got - exact) <= 0.1)
        assert share > want
        assert share > np.mean(np.abs(plain - exact) <= 0.1) + (0.0 if block == 1 else 0.1)


def test_validation() -> None:
    g = hand_grid()
    rm = prepare_ray_map(g)
    free = g.free_mask(0.35)
    with pytest.raises(ValueError, match="shape"):
        build_coarse_table(rm, np.ones((3, 3), dtype=bool), 8, MAX_R)
    with pytest.raises(ValueError, match="occupied"):
        build_coarse_table(rm, np.ones(free.shape, dtype=bool), 8, MAX_R)
    with pytest.raises(ValueError, match="n_angles"):
        build_coarse_table(rm, free, 0, MAX_R)
    with pytest.raises(ValueError, match="max_range_m"):
        build_coarse_table(rm, free, 8, math.inf)
    with pytest.raises(ValueError, match="block_cells"):
        build_coarse_table(rm, free, 8, MAX_R, block_cells=0)
    with pytest.raises(ValueError, match="dtype"):
        build_coarse_table(rm, free, 8, MAX_R, dtype=np.uint32)  # type: ignore[arg-type]
