"""The CDDT and PCDDT: exact along the axes, close to exact elsewhere, pruning, bad input."""

from __future__ import annotations

import math

import numpy as np
import pytest

from mcl.raycast.cddt import (
    build_cddt,
    cast_cddt_many,
    cddt_args,
    cddt_nbytes,
    edge_cells,
    estimate_cddt_nbytes,
    z_scale_for,
)
from mcl.raycast.exact import cast_exact_many
from mcl.raycast.ray_map import RayMap
from mcl.raycast.registry import choose_caster, make_caster
from mcl.types import OccupancyGrid
from tests.mcl.raycast._grids import random_grid


def _ray_map(occ: np.ndarray, res: float) -> RayMap:
    return RayMap(np.ascontiguousarray(occ, dtype=np.uint8), res, -0.2, 0.3)


def _free_starts(rm: RayMap, rng: np.random.Generator, n: int) -> np.ndarray:
    """Return (n, 3) poses uniform in the free cells with uniform headings."""
    fx, fy = np.nonzero(rm.occupied == 0)
    k = rng.integers(0, fx.size, n)
    r = rm.resolution_m
    return np.stack(
        [rm.origin_x_m + (fx[k] + rng.random(n)) * r, rm.origin_y_m + (fy[k] + rng.random(n)) * r,
         rng.uniform(-math.pi, math.pi, n)], 1,
    )  # fmt: skip


def _exact(rm: RayMap, poses: np.ndarray, beams: np.ndarray, max_r: float) -> np.ndarray:
    args = (rm.occupied, rm.resolution_m, rm.origin_x_m, rm.origin_y_m)
    return cast_exact_many(*args, poses, beams, max_r).astype(np.float64)


@pytest.mark.parametrize("pruned", [False, True])
def test_axis_rays_are_exact(pruned: bool) -> None:
    """Along the four axis bins a row is exactly a grid row/column: ranges match exact."""
    rng = np.random.default_rng(1)
    for _ in range(5):
        occ, res = random_grid(rng)
        if (occ == 0).sum() < 2:
            continue
        rm = _ray_map(occ, res)
        t = build_cddt(rm, 8, pruned)
        poses = _free_starts(rm, rng, 200)
        poses[:, 2] = 0.0
        beams = np.array([0.0, 0.5, 1.0, 1.5]) * math.pi
        got = cast_cddt_many(*cddt_args(t), poses, beams, 30.0)
        want = _exact(rm, poses, beams, 30.0)
        quantum = res / t.z_scale
        np.testing.assert_allclose(got, want, atol=quantum + 1e-5)


@pytest.mark.parametrize("pruned", [False, True])
def test_close_to_exact_at_bin_angles(pruned: bool) -> None:
    """At bin angles from random free starts in a walled map most ranges are within a cell."""
    rng = np.random.default_rng(2)
    occ = np.zeros((60, 45), dtype=np.uint8)
    occ[0, :] = occ[-1, :] = occ[:, 0] = occ[:, -1] = 1
    for _ in range(8):  # random blocks (walls, furniture)
        x, y = rng.integers(2, 50), rng.integers(2, 35)
        occ[x : x + rng.integers(1, 10), y : y + rng.integers(1, 10)] = 1
    rm = _ray_map(occ, 0.05)
    t = build_cddt(rm, 90, pruned)
    poses = _free_starts(rm, rng, 300)
    poses[:, 2] = rng.integers(0, 90, 300) * (2 * math.pi / 90)
    beams = np.arange(0, 90, 3) * (2 * math.pi / 90)
    got = cast_cddt_many(*cddt_args(t), poses, beams, 5.0)
    err = np.abs(got - _exact(rm, poses, beams, 5.0))
    assert float(np.mean(err <= 0.05 + 1e-6)) >= 0.85  # rows snap the start to a centre line
    assert float(np.median(err)) <= 0.01


def test_pruning_keeps_the_ranges_and_drops_entries() -> None:
    """A PCDDT answers (almost) every free-space ray as the CDDT does, with fewer entries."""
    rng = np.random.default_rng(3)
    occ = np.zeros((50, 40), dtype=np.uint8)
    occ[10:30, 12:20] = 1  # a thick block: its inner faces are never reached first
    occ[35:37, 5:35] = 1
    rm = _ray_map(occ, 0.1)
    full = build_cddt(rm, 72, False)
    pruned = build_cddt(rm, 72, True)
    assert pruned.z_q.size < full.z_q.size and pruned.nbytes < full.nbytes
    poses = _free_starts(rm, rng, 400)
    beams = np.deg2rad(np.arange(0.0, 360.0, 5.0))
    a = cast_cddt_many(*cddt_args(full), poses, beams, 10.0)
    b = cast_cddt_many(*cddt_args(pruned), poses, beams, 10.0)
    assert float(np.mean(np.abs(a - b) <= 1e-6)) >= 0.99


def test_only_boundary_obstacle_cells_are_stored() -> None:
    occ = np.zeros((7, 6), dtype=np.uint8)
    occ[1:6, 1:5] = 1
    occ[0, 5] = 1  # on the map's edge: its outside neighbour is free
    e = edge_cells(occ)
    assert not e[2:5, 2:4].any()  # interior
    assert e[1, 1:5].all() and e[5, 1:5].all() and e[1:6, 1].all() and e[0, 5]
    assert not e[occ == 0].any()
    solid = np.ones((5, 5), dtype=np.uint8)
    assert edge_cells(solid).sum() == 16  # the border ring


def test_starts_in_obstacles_off_the_map_and_open_space() -> None:
    occ = np.zeros((10, 10), dtype=np.uint8)
    occ[7, :] = 1
    rm = RayMap(occ, 0.1, 0.0, 0.0)
    c = make_caster("cddt", ray_map=rm, n_angles=360)
    poses = np.array([[0.75, 0.35, 0.0], [0.25, 0.35, math.pi], [-0.35, 0.45, 0.0],
                      [0.25, 5.0, 0.0], [0.25, 0.35, 0.0]])  # fmt: skip
    got = c.cast_many(poses, np.array([0.0]), 5.0)[:, 0]
    # In the wall; -x leaves the map; from off the map to the wall; a row past the map's
    # projection (never hits); the plain case.
    np.testing.assert_allclose(got, [0.0, 5.0, 1.05, 5.0, 0.45], atol=0.01)
    assert got.dtype == np.float32


def test_build_is_deterministic_and_thread_independent() -> None:
    import numba

    rng = np.random.default_rng(4)
    occ, res = random_grid(rng)
    rm = _ray_map(occ, res)
    before = numba.get_num_threads()
    try:
        numba.set_num_threads(1)
        one = build_cddt(rm, 36, True)
        numba.set_num_threads(numba.config.NUMBA_NUM_THREADS)
        many = build_cddt(rm, 36, True)
    finally:
        numba.set_num_threads(before)
    assert one.offsets.tobytes() == many.offsets.tobytes()
    assert one.z_q.tobytes() == many.z_q.tobytes()
    for r in range(one.offsets.size - 1):  # rows are sorted
        row = one.z_q[one.offsets[r] : one.offsets[r + 1]]
        assert (np.diff(row.astype(np.int64)) >= 0).all()


def test_estimate_bounds_the_unpruned_size() -> None:
    rng = np.random.default_rng(5)
    for _ in range(4):
        occ, res = random_grid(rng)
        t = build_cddt(_ray_map(occ, res), 48, False)
        assert estimate_cddt_nbytes(occ, 48) >= t.nbytes * 0.8


def test_auto_picks_by_memory_budget() -> None:
    """The range table if it fits, else the coarse table, else the PCDDT, else exact."""
    occ = np.zeros((100, 80), dtype=np.uint8)
    occ[50, :] = 1
    free = occ == 0

    def choose(budget_mb: float, blocks: tuple[int, int] = (1, 8)) -> str:
        return choose_caster(occ, free, 360, 5.0, 0.1, budget_mb, blocks)[0]

    assert choose(256.0) == "table"
    assert choose(1.0) == "coarse"
    assert choose(1.0, (1, 1)) == "pcddt"  # one-cell blocks: the table's rows, in uint8
    assert choose(0.001) == "exact"
    # Fewer rows (the cells a laser can be in) make the table fit a smaller budget.
    few = np.zeros_like(free)
    few[10:20, 10:20] = True
    assert choose_caster(occ, few, 360, 5.0, 0.1, 1.0)[0] == "table"
    grid = OccupancyGrid(occ.astype(np.float64), np.zeros(occ.shape, dtype=bool), 0.1)
    assert make_caster("auto", grid, n_angles=36, memory_budget_mb=256.0).name == "table"
    assert make_caster("auto", grid, n_angles=36, memory_budget_mb=0.2).name == "coarse"
    assert make_caster("auto", grid, n_angles=36, memory_budget_mb=0.04).name == "pcddt"


def test_auto_counts_the_pcddt_when_the_estimate_is_over_budget() -> None:
    occ = np.zeros((120, 90), dtype=np.uint8)
    occ[20:100, 30:60] = 1  # a thick block: most of its boundary entries are pruned
    est = estimate_cddt_nbytes(occ, 360)
    counted = cddt_nbytes(occ, 360, pruned=True)
    t = build_cddt(_ray_map(occ, 0.1), 360, True)
    assert counted == t.nbytes and counted < est
    free = occ == 0
    no_coarse = (1, 1)  # one-cell blocks hold more than either CDDT here
    assert choose_caster(occ, free, 360, 5.0, 0.1, (counted + est) / 2e6, no_coarse)[0] == "pcddt"
    assert choose_caster(occ, free, 360, 5.0, 0.1, counted * 0.99 / 1e6, no_coarse)[0] == "exact"


def test_bad_input() -> None:
    rm = _ray_map(np.zeros((4, 4), dtype=np.uint8), 0.1)
    with pytest.raises(ValueError, match="n_angles"):
        build_cddt(rm, 0)
    with pytest.raises(ValueError, match="too large"):
        z_scale_for(70_000, 10)
    c = make_caster("pcddt", ray_map=rm, n_angles=8)
    with pytest.raises(ValueError, match="poses"):
        c.cast_many(np.zeros((3, 2)), np.zeros(1), 1.0)
    with pytest.raises(ValueError, match="pruned"):
        make_caster("pcddt", cddt=build_cddt(rm, 8, False))
