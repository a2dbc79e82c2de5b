"""Coarse table queries from the sample nearest each beam's line among the 3 x 3 blocks."""

from __future__ import annotations

import math

import numba
import numpy as np
import pytest

from mcl.raycast.coarse_neighbours import (
    _visible,
    cast_coarse_nbr,
    coarse_nbr_args,
    coarse_neighbour_rows,
)
from mcl.raycast.coarse_table import build_coarse_table, cast_coarse, coarse_table_nbytes
from mcl.raycast.exact import cast_exact, cast_exact_many
from mcl.raycast.ray_map import RayMap, prepare_ray_map
from mcl.types import OccupancyGrid
from tests.mcl.raycast._grids import MAX_R, RES, hand_grid, random_grid

_MAX_THREADS: int = numba.config.NUMBA_NUM_THREADS  # type: ignore[attr-defined]


def _rooms(seed: int) -> RayMap:
    """Return an 80 x 60 map at RES: border walls and 12 random rectangular obstacles."""
    rng = np.random.default_rng(seed)
    occ = np.zeros((80, 60), dtype=np.uint8)
    occ[[0, -1], :] = 1
    occ[:, [0, -1]] = 1
    for _ in range(12):
        x0, y0 = rng.integers(2, 70), rng.integers(2, 50)
        occ[x0 : x0 + rng.integers(2, 10), y0 : y0 + rng.integers(2, 10)] = 1
    return RayMap(occ, RES, 0.0, 0.0)


def _through_corner(dx: int, dy: int) -> bool:
    """Return True if the centre-to-centre segment over (dx, dy) cells meets a cell corner."""
    return any((2 * i + 1) * dy == (2 * j + 1) * dx for i in range(dx) for j in range(dy))


def test_visible_is_a_free_segment_between_cell_centres() -> None:
    """Visible: the exact ray between the centres reaches the end; not visible: it is blocked,
    or the segment passes through a corner beside an occupied cell."""
    rng = np.random.default_rng(31)
    checked = 0
    for _ in range(20):
        occ, _res = random_grid(rng)
        nx, ny = occ.shape
        fx, fy = np.nonzero(occ == 0)
        if fx.size == 0:
            continue
        for _ in range(30):
            i = rng.integers(0, fx.size)
            p = (int(fx[i]), int(fy[i]))
            q = (int(rng.integers(0, nx)), int(rng.integers(0, ny)))
            if p == q:
                continue
            d = math.hypot(q[0] - p[0], q[1] - p[1])
            a = math.atan2(q[1] - p[1], q[0] - p[0])
            ray = cast_exact(occ, 1.0, 0.0, 0.0, p[0] + 0.5, p[1] + 0.5, a, d)
            vis = _visible(occ, p[0], p[1], q[0], q[1])
            corner = _through_corner(abs(q[0] - p[0]), abs(q[1] - p[1]))
            if vis:
                assert ray >= d - 1e-9
            elif not corner:
                assert ray < d - 1e-9
            checked += 1
    assert checked > 300
    assert _visible(np.zeros((3, 3), np.uint8), 0, 0, 2, 2)
    blocked = np.zeros((3, 3), np.uint8)
    blocked[1, 0] = 1  # beside the corner (1, 1)-(2, 1) the diagonal passes through
    assert not _visible(blocked, 0, 0, 2, 2)


def test_neighbour_rows_are_visible_samples_of_adjacent_blocks() -> None:
    """Each listed row is another row of a block adjacent to the row's own (8-neighbourhood),
    listed once, whose sample the row's sample sees (the exact ray reaches it)."""
    rm = _rooms(11)
    k = 3
    t = build_coarse_table(rm, rm.occupied == 0, 8, 5.0, block_cells=k)
    nbr = coarse_neighbour_rows(t, rm.occupied)
    assert nbr.shape == (t.n_rows, 8) and nbr.dtype == np.int32
    assert coarse_table_nbytes(t.n_rows, 8, rm.occupied.shape, neighbours=True) == (
        t.nbytes + nbr.nbytes
    )
    cells = np.floor(t.sample_xy_m / RES).astype(int)
    blocks = cells // k
    listed = 0
    for r in range(t.n_rows):
        got = nbr[r][nbr[r] >= 0]
        assert (nbr[r][got.size :] == -1).all() and len(set(got.tolist())) == got.size
        for q in got:
            assert q != r and np.abs(blocks[q] - blocks[r]).max() == 1
            (sx, sy), (tx, ty) = t.sample_xy_m[r], t.sample_xy_m[q]
            d = math.hypot(tx - sx, ty - sy)
            ray = cast_exact(rm.occupied, RES, 0.0, 0.0, sx, sy, math.atan2(ty - sy, tx - sx), d)
            assert ray >= d - 1e-9
            listed += 1
    assert listed > 4 * t.n_rows


def test_zero_offset_and_along_ray_starts_are_exact() -> None:
    """At a sample along a bin the own sample is taken (the table's entry); moved along the
    ray in a corridor, the range is exact up to quantization."""
    nx, ny = 60, 12
    occ = np.zeros((nx, ny))
    occ[:, 0] = occ[:, -1] = 1.0
    occ[-1, :] = 1.0
    rm = prepare_ray_map(OccupancyGrid(occ, np.zeros((nx, ny), dtype=bool), RES))
    n_angles, max_r = 72, 8.0
    t = build_coarse_table(rm, rm.occupied == 0, n_angles, max_r, block_cells=4, dtype=np.uint16)
    nbr = coarse_neighbour_rows(t, rm.occupied)
    step = 2.0 * math.pi / n_angles
    at = np.column_stack([t.sample_xy_m, np.zeros(t.n_rows)])
    beams = np.arange(n_angles) * step
    got = cast_coarse_nbr(t, nbr, at, beams, max_r)
    want = np.minimum(t.ranges_q * t.quantum_m, max_r)
    np.testing.assert_allclose(got, want, atol=1e-5)
    rng = np.random.default_rng(5)
    rows = rng.integers(0, t.n_rows, 500)
    bins = rng.integers(0, n_angles, 500)
    move = rng.uniform(-0.2, 0.2, 500)
    a = bins * step
    poses = np.column_stack(
        [t.sample_xy_m[rows, 0] + move * np.cos(a), t.sample_xy_m[rows, 1] + move * np.sin(a), a]
    )
    ix = np.floor(poses[:, 0] / RES).astype(int)
    iy = np.floor(poses[:, 1] / RES).astype(int)
    keep = (t.cell_index[ix, iy] == rows) & (t.ranges_q[rows, bins] < 65535)
    assert keep.mean() > 0.3
    got1 = cast_coarse_nbr(t, nbr, poses[keep], np.zeros(1), max_r)[:, 0]
    exact = cast_exact_many(rm.occupied, RES, 0.0, 0.0, poses[keep], np.zeros(1), max_r)[:, 0]
    np.testing.assert_allclose(got1, exact, atol=0.5 * t.quantum_m + 1e-5)


def test_off_map_non_finite_obstacle_starts_and_shape_check() -> None:
    g = hand_grid()
    rm = prepare_ray_map(g)
    t = build_coarse_table(rm, g.free_mask(0.35), 36, MAX_R, block_cells=2)
    nbr = coarse_neighbour_rows(t, rm.occupied)
    poses = np.array(
        [[-1.0, 0.35, 0.0], [0.25, 5.0, 1.0], [math.nan, 0.3, 0.0], [0.25, 0.35, math.inf],
         [1e300, 0.2, 0.0], [0.75, 0.35, 0.0], [0.25, 0.35, 0.0]]
    )  # fmt: skip
    beams = np.deg2rad(np.arange(-90.0, 90.0, 30.0))
    got = cast_coarse_nbr(t, nbr, poses, beams, 3.0)
    assert (got[:5] == np.float32(3.0)).all()
    assert (got[5] == 0.0).all()
    assert ((got[6] > 0.0) & (got[6] <= 3.0)).all()
    with pytest.raises(ValueError, match="shape"):
        coarse_neighbour_rows(t, np.zeros((3, 3), dtype=np.uint8))
    with pytest.raises(ValueError, match="nbr_rows"):
        coarse_nbr_args(t, nbr[:-1])


def test_deterministic_and_thread_independent() -> None:
    rm = _rooms(8)
    t = build_coarse_table(rm, rm.occupied == 0, 40, 4.0, block_cells=3)
    nbr = coarse_neighbour_rows(t, rm.occupied)
    rng = np.random.default_rng(9)
    poses = np.stack([rng.uniform(0, 8, 500), rng.uniform(0, 6, 500), rng.uniform(-9, 9, 500)], 1)
    beams = np.deg2rad(np.arange(-90.0, 90.0, 5.0))
    before = numba.get_num_threads()
    out = []
    try:
        for threads in (1, _MAX_THREADS):
            numba.set_num_threads(threads)
            out.append(cast_coarse_nbr(t, nbr, poses, beams, 4.0))
    finally:
        numba.set_num_threads(before)
    np.testing.assert_array_equal(out[0], out[1])
    np.testing.assert_array_equal(out[0], cast_coarse_nbr(t, nbr, poses, beams, 4.0))


def test_closer_to_exact_than_the_own_sample() -> None:
    """Fixed seed, bin angles: at 2- and 3-cell blocks the neighbour choice puts clearly more
    rays within 0.1 m of exact than the own block's sample."""
    rm = _rooms(3)
    free = rm.occupied == 0
    fx, fy = np.nonzero(free)
    rng = np.random.default_rng(4)
    k = rng.integers(0, fx.size, 400)
    step = 2 * math.pi / 90
    poses = np.stack([(fx[k] + rng.random(400)) * RES, (fy[k] + rng.random(400)) * RES,
                      rng.integers(0, 90, 400) * step], 1)  # fmt: skip
    beams = np.arange(0, 90, 3) * step
    exact = cast_exact_many(rm.occupied, RES, 0.0, 0.0, poses, beams, 8.0)
    for block in (2, 3):
        t = build_coarse_table(rm, free, 90, 8.0, block_cells=block, dtype=np.uint16)
        nbr = coarse_neighbour_rows(t, rm.occupied)
        own = np.mean(np.abs(cast_coarse(t, poses, beams, 8.0) - exact) <= 0.1)
        nbr = np.mean(np.abs(cast_coarse_nbr(t, nbr, poses, beams, 8.0) - exact) <= 0.1)
        assert nbr > own + 0.05
