"""Ray casters: hand-computed ranges on a tiny grid, and agreement with the exact caster on Wean."""

from __future__ import annotations

import gzip
import math
from pathlib import Path

import numpy as np
import pytest

from mcl.raycast import (
    CASTER_NAMES,
    RAY_CASTERS,
    PreparedCaster,
    RangeTable,
    build_range_table,
    cast_bresenham,
    cast_exact,
    cast_exact_many,
    cast_marching,
    cast_table_many,
    make_caster,
    prepare_distance_map,
    prepare_ray_map,
    table_range_m,
)
from mcl.types import OccupancyGrid

REPO = Path(__file__).resolve().parents[2]
WEAN_PATHS = (
    REPO / "converters" / "data" / "wean" / "wean.dat.gz",
    Path("/work/shared/data/wean/wean.dat"),
)

RES = 0.1
MAX_R = 5.0
# Absolute tolerance (m) against the hand-computed exact range, per caster. Starts are cell
# centres and angles are table bins, so the table is exact up to its centimetre rounding.
HAND_TOL = {"exact": 1e-9, "table": 0.005 + 1e-6, "bresenham": 0.1, "marching": 0.1}


def hand_grid() -> OccupancyGrid:
    """Return a 10x10 grid at 0.1 m: a wall along column ix=7 and one along row iy=8."""
    occ = np.zeros((10, 10))
    occ[7, :] = 1.0
    occ[:, 8] = 0.9
    unknown = np.zeros((10, 10), dtype=bool)
    occ[0, 0] = 1.0  # an unknown cell holds 1.0 and stops rays too
    unknown[0, 0] = True
    return OccupancyGrid(occ, unknown, RES)


# (x_m, y_m, world angle_rad, max_range_m, exact range): start at cell (2, 3)'s centre.
S60 = math.sin(math.radians(60.0))
HAND_CASES = [
    pytest.param(0.25, 0.35, 0.0, MAX_R, 0.45, id="+x to the column wall"),
    pytest.param(0.25, 0.35, math.pi / 2, MAX_R, 0.45, id="+y to the row wall"),
    pytest.param(0.25, 0.35, math.pi, MAX_R, MAX_R, id="-x leaves the map"),
    pytest.param(0.25, 0.35, -math.pi / 2, MAX_R, MAX_R, id="-y leaves the map"),
    pytest.param(0.25, 0.35, math.radians(30), MAX_R, 0.45 / S60, id="30 deg to the column wall"),
    pytest.param(0.25, 0.35, math.radians(60), MAX_R, 0.45 / S60, id="60 deg to the row wall"),
    pytest.param(0.25, 0.35, math.radians(120), MAX_R, MAX_R, id="120 deg leaves via x=0"),
    pytest.param(0.25, 0.35, 0.0, 0.3, 0.3, id="max-range cap"),
    pytest.param(0.75, 0.35, 1.0, MAX_R, 0.0, id="start in an occupied cell"),
    pytest.param(0.45, 0.15, math.radians(-135), MAX_R, MAX_R, id="-135 deg leaves via y=0"),
    pytest.param(0.35, 0.05, math.pi, MAX_R, 0.25, id="-x to the unknown cell"),
]  # fmt: skip


@pytest.fixture(scope="module")
def hand_casters() -> dict[str, PreparedCaster]:
    """Return every registered caster prepared on the hand grid (table: 360 bins, 5 m)."""
    g = hand_grid()
    return {n: make_caster(n, g, n_angles=360, table_max_range_m=MAX_R) for n in CASTER_NAMES}


def test_registry_names_and_tolerances() -> None:
    assert set(RAY_CASTERS) == {"exact", "bresenham", "marching", "table"}
    assert set(HAND_TOL) == set(RAY_CASTERS)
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


def test_scalar_kernels_match_hand_values() -> None:
    rm = prepare_ray_map(hand_grid())
    args = (rm.occupied, rm.resolution_m, rm.origin_x_m, rm.origin_y_m)
    dist = prepare_distance_map(rm)
    for x, y, angle, max_r, expected in (c.values for c in HAND_CASES):
        assert cast_exact(*args, x, y, angle, max_r) == pytest.approx(expected, abs=1e-9)
        assert abs(cast_bresenham(*args, x, y, angle, max_r) - expected) <= 0.1 + 1e-9
        m = cast_marching(dist, *args[1:], x, y, angle, max_r)
        assert abs(m - expected) <= 0.1 + 1e-9


def test_start_outside_the_map() -> None:
    rm = prepare_ray_map(hand_grid())
    args = (rm.occupied, rm.resolution_m, rm.origin_x_m, rm.origin_y_m)
    # From x = -0.25 along +x: enters the map, free until the column wall at x = 0.7.
    assert cast_exact(*args, -0.25, 0.35, 0.0, MAX_R) == pytest.approx(0.95, abs=1e-9)
    # Along +x from beside the map, never entering it.
    assert cast_exact(*args, -0.25, -0.5, 0.0, MAX_R) == MAX_R
    for name in ("exact", "bresenham", "marching"):
        c = make_caster(name, hand_grid())
        got = c.cast_many(np.array([[-0.25, 0.35, 0.0], [1.5, 0.35, 0.0]]), np.zeros(1), MAX_R)
        assert got[0, 0] == pytest.approx(0.95, abs=0.1 + 1e-6)
        assert got[1, 0] == MAX_R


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


def test_exact_many_equals_scalar_on_random_grids() -> None:
    rng = np.random.default_rng(7)
    for _ in range(20):
        nx, ny = (int(v) for v in rng.integers(2, 30, 2))
        occ = (rng.random((nx, ny)) < 0.15).astype(np.uint8)
        res = float(rng.uniform(0.05, 0.5))
        n = 30
        px = rng.uniform(-0.2, 1.2, n) * nx * res
        py = rng.uniform(-0.2, 1.2, n) * ny * res
        poses = np.stack([px, py, rng.uniform(-4, 4, n)], 1)
        beams = rng.uniform(-math.pi, math.pi, 7)
        many = cast_exact_many(occ, res, 0.0, 0.0, poses, beams, 3.0)
        for i in range(n):
            for b in range(beams.size):
                one = cast_exact(occ, res, 0.0, 0.0, poses[i, 0], poses[i, 1],
                                 poses[i, 2] + beams[b], 3.0)  # fmt: skip
                assert abs(one - many[i, b]) < 1e-5


# --------------------------------------------------------------------------------------------
# Wean Hall: every caster against the exact one
# --------------------------------------------------------------------------------------------


def _read_wean() -> OccupancyGrid:
    """Return the Wean map: file values are P(free), -1 unknown, file row index = x."""
    path = next((p for p in WEAN_PATHS if p.exists()), None)
    if path is None:
        pytest.skip("Wean map not available")
    opener = gzip.open if path.suffix == ".gz" else open
    with opener(path, "rt") as f:
        text = f.read()
    _, _, body = text.partition("global_map[0]:")
    first, _, rest = body.partition("\n")
    nx, ny = (int(v) for v in first.split())
    v = np.array(rest.split(), dtype=np.float64)[: nx * ny].reshape(nx, ny)
    unknown = v < 0
    return OccupancyGrid(np.where(unknown, 1.0, 1.0 - v), unknown, 0.1)


@pytest.fixture(scope="module")
def wean() -> OccupancyGrid:
    return _read_wean()


# Measured on 600 random free poses x 180 beams (see benchmarks/bench_raycast.py for 10k):
# share within one cell of exact and p99 |error|; bounds leave a margin for sampling noise.
WEAN_BOUNDS = {  # name: (min share within 0.1 m, max p99 abs error m)
    "exact": (1.0, 1e-6),
    "marching": (0.95, 0.5),
    "table": (0.82, 3.0),
    "bresenham": (0.78, 3.0),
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
    ref = make_caster("exact", ray_map=rm).cast_many(poses, beams, 81.83)
    assert ref.shape == (600, 180) and (ref > 0).all() and (ref <= np.float32(81.83)).all()
    for name in CASTER_NAMES:
        c = make_caster(name, ray_map=rm, range_table=table)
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


# --------------------------------------------------------------------------------------------
# The fast kernels equal their references bit for bit
# --------------------------------------------------------------------------------------------


def _random_grid(rng: np.random.Generator) -> tuple[np.ndarray, float]:
    nx, ny = (int(v) for v in rng.integers(2, 40, 2))
    return (rng.random((nx, ny)) < rng.uniform(0.02, 0.3)).astype(np.uint8), float(
        rng.uniform(0.05, 0.5)
    )


def test_exact_many_is_bit_identical_to_the_scalar_traversal() -> None:
    """The fan kernel (setup pass, then traversals) returns the scalar A&W's float32 exactly.

    Directions include the axes and diagonals (|dx| == |dy| ties), starts include cell corners
    and edges and points off the map; the max range is short and long.
    """
    rng = np.random.default_rng(11)
    special = np.arange(8) * (math.pi / 4)  # axes and diagonals
    for _ in range(25):
        occ, res = _random_grid(rng)
        nx, ny = occ.shape
        n = 24
        px = rng.uniform(-0.2, 1.2, n) * nx * res
        py = rng.uniform(-0.2, 1.2, n) * ny * res
        px[:6] = rng.integers(0, nx, 6) * res  # on cell edges / corners
        py[:3] = rng.integers(0, ny, 3) * res
        poses = np.stack([px, py, rng.uniform(-4, 4, n)], 1)
        poses[:4, 2] = 0.0
        beams = np.concatenate([rng.uniform(-math.pi, math.pi, 9), special])
        for max_r in (0.3, 4.0):
            many = cast_exact_many(occ, res, 0.0, 0.0, poses, beams, max_r)
            one = np.array([[cast_exact(occ, res, 0.0, 0.0, p[0], p[1], p[2] + b, max_r)
                             for b in beams] for p in poses], dtype=np.float32)  # fmt: skip
            np.testing.assert_array_equal(many, one)


def test_range_table_build_is_the_exact_caster_in_cm() -> None:
    """Every tabled entry is the scalar exact range from the cell centre, rounded to cm."""
    rng = np.random.default_rng(12)
    for n_angles in (16, 45):
        occ, res = _random_grid(rng)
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
    occ, res = _random_grid(rng)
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


def test_parallel_casters_do_not_depend_on_the_thread_count() -> None:
    """Every parallel caster gives the same bytes with 1 thread as with all of them."""
    import numba

    if numba.config.NUMBA_NUM_THREADS < 2:
        pytest.skip("needs 2 Numba threads")
    rng = np.random.default_rng(14)
    occ, res = _random_grid(rng)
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
