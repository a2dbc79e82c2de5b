"""The caster registry: hand-computed ranges on a tiny grid, agreement with exact on Wean."""

from __future__ import annotations

import math

import numpy as np
import pytest

from mcl.raycast.coarse_table import build_coarse_table, coarse_table_nbytes, count_coarse_rows
from mcl.raycast.ray_map import prepare_ray_map
from mcl.raycast.registry import (
    CASTER_NAMES,
    RAY_CASTERS,
    PreparedCaster,
    build_coarse_for_budget,
    coarse_plan,
    make_caster,
)
from mcl.raycast.table import build_range_table
from mcl.types import OccupancyGrid
from tests.mcl.raycast._grids import HAND_CASES, HAND_TOL, MAX_R, hand_grid, random_grid


def test_registry_names_and_tolerances() -> None:
    assert set(RAY_CASTERS) == {
        "exact", "bresenham", "marching", "table", "cddt", "pcddt", "coarse",
    }  # fmt: skip
    assert CASTER_NAMES == ("auto", *RAY_CASTERS)
    assert set(HAND_TOL) == set(CASTER_NAMES)
    for name, caster in RAY_CASTERS.items():
        assert caster.name == name and callable(caster.cast_many)


@pytest.mark.parametrize("name", CASTER_NAMES)
@pytest.mark.parametrize(("x", "y", "angle", "max_r", "expected"), HAND_CASES)
def test_hand_ranges(
    hand_casters: dict[str, PreparedCaster],
    name: str,
    x: float,
    y: float,
    angle: float,
    max_r: float,
    expected: float,
) -> None:
    # Split the world angle into a pose heading and a beam offset, as the sensor does.
    poses = np.array([[x, y, angle - 0.25]])
    got = hand_casters[name].cast_many(poses, np.array([0.25]), max_r)
    assert got.shape == (1, 1) and got.dtype == np.float32
    assert float(got[0, 0]) == pytest.approx(expected, abs=HAND_TOL[name] + 1e-6)


def test_inputs_are_not_mutated() -> None:
    g = hand_grid()
    before = (g.occupancy.copy(), g.unknown.copy())
    poses = np.array([[0.25, 0.35, 0.3]])
    beams = np.array([0.0, 1.0])
    keep = (poses.copy(), beams.copy())
    for name in CASTER_NAMES:
        make_caster(name, g, n_angles=16, table_max_range_m=MAX_R).cast_many(poses, beams, MAX_R)
    np.testing.assert_array_equal(g.occupancy, before[0])
    np.testing.assert_array_equal(g.unknown, before[1])
    np.testing.assert_array_equal(poses, keep[0])
    np.testing.assert_array_equal(beams, keep[1])


WEAN_BOUNDS = {  # name: (min share within 0.1 m, max p99 abs error m)
    "exact": (1.0, 1e-6),
    "marching": (0.95, 0.5),
    "table": (0.82, 3.0),
    "bresenham": (0.78, 3.0),
    "cddt": (0.78, 6.0),
    "pcddt": (0.78, 6.0),
    "coarse": (0.82, 3.0),
    "auto": (0.82, 3.0),
}


def test_casters_agree_with_exact_on_wean(wean: OccupancyGrid) -> None:
    rng = np.random.default_rng(0)
    free = wean.free_mask(0.35)
    fx, fy = np.nonzero(free)
    k = rng.integers(0, fx.size, 600)
    poses = np.stack([(fx[k] + rng.random(k.size)) * 0.1, (fy[k] + rng.random(k.size)) * 0.1,
                      rng.uniform(-math.pi, math.pi, k.size)], 1)  # fmt: skip
    beams = np.deg2rad(np.arange(-90.0, 90.0, 1.0))
    rm = prepare_ray_map(wean)
    # Table only over the sampled cells (exact on the full map, fast to build).
    sub = np.zeros_like(free)
    sub[fx[k], fy[k]] = True
    table = build_range_table(rm, sub, 360, 81.91)
    coarse = build_coarse_table(rm, sub, 360, 81.91, 1, np.uint16)  # 81.91 m / 255 > 0.1 m
    ref = make_caster("exact", ray_map=rm).cast_many(poses, beams, 81.83)
    assert ref.shape == (600, 180) and (ref > 0).all() and (ref <= np.float32(81.83)).all()
    for name in CASTER_NAMES:
        c = make_caster(name, ray_map=rm, range_table=table, coarse_table=coarse)
        got = c.cast_many(poses, beams, 81.83)
        err = np.abs(got.astype(np.float64) - ref)
        share, p99 = float(np.mean(err <= 0.1 + 1e-6)), float(np.quantile(err, 0.99))
        min_share, max_p99 = WEAN_BOUNDS[name]
        assert share >= min_share, (name, share)
        assert p99 <= max_p99, (name, p99)
    # The table at cell centres and bin angles is the exact caster rounded to centimetres.
    centres = np.stack([(fx[k] + 0.5) * 0.1, (fy[k] + 0.5) * 0.1, np.zeros(k.size)], 1)
    bins = np.arange(0, 360, 2) * (2 * math.pi / 360)
    t = make_caster("table", range_table=table).cast_many(centres, bins, 81.83)
    e = make_caster("exact", ray_map=rm).cast_many(centres, bins, 81.83)
    np.testing.assert_allclose(t, e, atol=0.0051)


def test_parallel_casters_do_not_depend_on_the_thread_count() -> None:
    """Every parallel caster gives the same bytes with 1 thread as with all of them."""
    import numba

    if numba.config.NUMBA_NUM_THREADS < 2:
        pytest.skip("needs 2 Numba threads")
    rng = np.random.default_rng(14)
    occ, res = random_grid(rng)
    grid = OccupancyGrid(occ.astype(np.float64), np.zeros(occ.shape, dtype=bool), res)
    nx, ny = occ.shape
    poses = np.stack([rng.uniform(0, nx * res, 500), rng.uniform(0, ny * res, 500),
                      rng.uniform(-4, 4, 500)], 1)  # fmt: skip
    beams = np.deg2rad(np.arange(-90.0, 90.0, 3.0))
    casters = [make_caster(n, grid, n_angles=60, table_max_range_m=3.0) for n in CASTER_NAMES]
    before = numba.get_num_threads()
    try:
        numba.set_num_threads(1)
        one = [c.cast_many(poses, beams, 3.0) for c in casters]
        numba.set_num_threads(numba.config.NUMBA_NUM_THREADS)
        many = [c.cast_many(poses, beams, 3.0) for c in casters]
    finally:
        numba.set_num_threads(before)
    for c, a, b in zip(casters, one, many, strict=True):
        assert a.tobytes() == b.tobytes(), c.name


def test_table_caster_without_a_table_builds_the_same_one() -> None:
    """make_caster("table") from a grid alone gives the ranges of a prebuilt table's caster."""
    rng = np.random.default_rng(15)
    occ, res = random_grid(rng)
    grid = OccupancyGrid(occ.astype(np.float64), np.zeros(occ.shape, dtype=bool), res)
    nx, ny = occ.shape
    poses = np.stack(
        [rng.uniform(-0.1, 1.1, 400) * nx * res, rng.uniform(-0.1, 1.1, 400) * ny * res,
         rng.uniform(-4, 4, 400)], 1,
    )  # fmt: skip
    beams = np.deg2rad(np.arange(-90.0, 90.0, 3.0))
    for g in (grid, hand_grid()):
        built = make_caster("table", g, n_angles=72, table_max_range_m=3.0)
        table = build_range_table(prepare_ray_map(g, 0.35), g.free_mask(0.35), 72, 3.0)
        given = make_caster("table", range_table=table)
        a = built.cast_many(poses, beams, 3.0)
        b = given.cast_many(poses, beams, 3.0)
        assert a.tobytes() == b.tobytes()
        for x, y in zip(built.map_args, given.map_args, strict=True):
            np.testing.assert_array_equal(x, y)
    with pytest.raises(ValueError, match="needs a grid"):
        make_caster("table")


@pytest.mark.parametrize("name", [n for n in CASTER_NAMES if n != "auto"])
def test_poses_far_off_or_not_finite_see_no_obstacle(name: str) -> None:
    """Every caster answers such poses with the maximum range, at once (no traversal)."""
    occ = np.zeros((50, 40))
    occ[0, :] = occ[-1, :] = occ[:, 0] = occ[:, -1] = 1.0
    grid = OccupancyGrid(occ, np.zeros(occ.shape, dtype=bool), 0.1)
    poses = np.array([[2.0, 2.0, 0.3], [1e300, 2.0, 0.0], [np.nan, 1.0, 1.0], [2.0, 2.0, np.inf]])
    caster = make_caster(name, grid)
    out = caster.cast_many(poses, np.array([0.0, 1.0]), 5.0)
    assert out.shape == (4, 2) and np.all(out[1:] == 5.0)
    np.testing.assert_array_equal(out[0], caster.cast_many(poses[:1], np.array([0.0, 1.0]), 5.0)[0])


def test_the_coarse_caster_takes_the_smallest_block_that_fits_the_budget() -> None:
    """The coarse table's block grows as the budget shrinks; its ranges stay within cells."""
    occ = np.zeros((60, 50))
    occ[0, :] = occ[-1, :] = occ[:, 0] = occ[:, -1] = 1.0
    occ[20:24, 10:40] = occ[35:50, 30:33] = 1.0
    grid = OccupancyGrid(occ, np.zeros(occ.shape, dtype=bool), 0.1)
    rm = prepare_ray_map(grid)
    free = rm.occupied == 0
    rng = np.random.default_rng(16)
    fx, fy = np.nonzero(free)
    k = rng.integers(0, fx.size, 300)
    poses = np.stack([(fx[k] + rng.random(k.size)) * 0.1, (fy[k] + rng.random(k.size)) * 0.1,
                      rng.uniform(-math.pi, math.pi, k.size)], 1)  # fmt: skip
    beams = np.deg2rad(np.arange(-90.0, 90.0, 2.0))
    ref = make_caster("exact", ray_map=rm).cast_many(poses, beams, 5.0).astype(np.float64)
    full = build_coarse_for_budget(rm, 180, 5.0, 256.0)[0]
    assert full.block_cells == 1
    for block in (2, 3):
        budget_mb = (full.nbytes + 32 * full.n_rows) / 1e6 / block**2 * 1.5
        t, nbr = build_coarse_for_budget(rm, 180, 5.0, budget_mb)
        assert 1 < t.block_cells <= block + 1 and t.nbytes + nbr.nbytes <= budget_mb * 1e6
        smaller = count_coarse_rows(free, t.block_cells - 1)  # the next smaller block: over
        assert coarse_table_nbytes(smaller, 180, free.shape, t.ranges_q.dtype.type,
                                   neighbours=True) > budget_mb * 1e6  # fmt: skip
        built = make_caster("coarse", grid, n_angles=180, table_max_range_m=5.0,
                            memory_budget_mb=budget_mb)  # fmt: skip
        given = make_caster("coarse", coarse_table=t, coarse_nbr_rows=nbr)
        got = built.cast_many(poses, beams, 5.0)
        assert got.tobytes() == given.cast_many(poses, beams, 5.0).tobytes()
        err = np.abs(got - ref)
        assert np.mean(err <= 0.1 + 1e-6) >= 0.85, t.block_cells
        assert np.median(err) <= 0.05 and np.quantile(err, 0.95) <= t.block_cells * 0.1
    with pytest.raises(ValueError, match="no coarse range table"):
        make_caster("coarse", grid, n_angles=180, table_max_range_m=5.0, memory_budget_mb=0.01)


def test_the_coarse_plan_takes_the_smallest_block_that_fits() -> None:
    """Unlimited: one-cell blocks; a third of that: larger blocks within it; nothing: None."""
    occ = np.zeros((60, 50))
    occ[0, :] = occ[-1, :] = occ[:, 0] = occ[:, -1] = 1.0
    occ[20:24, 10:40] = 1.0
    free = occ == 0
    one = coarse_plan(free, 360, 5.0, 0.1, 1e9)
    assert one is not None and one.block_cells == 1 and one.dtype is np.uint8
    assert one.nbytes == coarse_table_nbytes(int(free.sum()), 360, free.shape, neighbours=True)
    plan = coarse_plan(free, 360, 5.0, 0.1, one.nbytes / 3e6)
    assert plan is not None and plan.block_cells > 1 and plan.nbytes <= one.nbytes / 3
    assert coarse_plan(free, 360, 5.0, 0.1, 1e-6) is None
    # uint8 steps of 30 m / 255 = 11.8 cm round by more than a quarter of a 0.1 m cell: uint16.
    wide = coarse_plan(free, 360, 30.0, 0.1, 1e9, (1, 2))
    assert wide is not None and wide.dtype is np.uint16
