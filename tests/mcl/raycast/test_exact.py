"""The exact caster (Amanatides & Woo 1987): hand values, starts off the map, fan == scalar,
and the empty-space skipping fan == the scalar traversal bit for bit."""

from __future__ import annotations

import math

import numpy as np
import pytest

from mcl.raycast.exact import cast_exact, cast_exact_many, cast_exact_prepared_many, exact_map_args
from mcl.raycast.ray_map import prepare_ray_map
from mcl.raycast.registry import make_caster
from mcl.raycast.skip import unit_clearance_both
from tests.mcl.raycast._grids import HAND_CASES, MAX_R, hand_grid, random_grid


def test_scalar_kernel_matches_hand_values() -> None:
    rm = prepare_ray_map(hand_grid())
    args = (rm.occupied, rm.resolution_m, rm.origin_x_m, rm.origin_y_m)
    for x, y, angle, max_r, expected in (c.values for c in HAND_CASES):
        assert cast_exact(*args, x, y, angle, max_r) == pytest.approx(expected, abs=1e-9)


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


def test_exact_many_is_bit_identical_to_the_scalar_traversal() -> None:
    """The fan kernel (setup pass, then traversals) returns the scalar A&W's float32 exactly.

    Directions include the axes and diagonals (|dx| == |dy| ties), starts include cell corners
    and edges and points off the map; the max range is short and long.
    """
    rng = np.random.default_rng(11)
    special = np.arange(8) * (math.pi / 4)  # axes and diagonals
    for _ in range(25):
        occ, res = random_grid(rng)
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


def test_start_just_below_a_cell_edge_along_an_axis() -> None:
    """The fixed-point v rounds 32 - 4e-16 up to 32: cell B of the next column is read, and
    its crossing (a division by dv = 0) is beyond any range: no hit, in every kernel."""
    occ = np.zeros((4, 40), dtype=np.uint8)
    occ[1, 32] = 1
    y = 31.999999999999996
    assert math.floor(y) == 31 and round(y * 2.0**40) == 32 * 2**40
    assert cast_exact(occ, 1.0, 0.0, 0.0, 0.5, y, 0.0, 10.0) == 10.0
    pose = np.array([[0.5, y, 0.0]])
    assert cast_exact_many(occ, 1.0, 0.0, 0.0, pose, np.zeros(1), 10.0)[0, 0] == 10.0
    args = exact_map_args(occ, 1.0, 0.0, 0.0)
    assert cast_exact_prepared_many(*args, pose, np.zeros(1), 10.0)[0, 0] == 10.0  # type: ignore[call-arg]


def _skip_maps(rng: np.random.Generator) -> list[tuple[str, np.ndarray]]:
    """Return named uint8 occupied masks where skipping takes long and short jumps."""
    maps = [("empty", np.zeros((40, 27), dtype=np.uint8)), ("one cell", np.zeros((1, 1), np.uint8))]
    maps.append(("thin", np.zeros((3, 50), dtype=np.uint8)))
    corridor = np.zeros((60, 45), dtype=np.uint8)
    corridor[:, 10] = 1  # walls along x: rays along them, and grazing them
    corridor[:, 20] = 1
    corridor[30, :] = 1  # a wall across
    corridor[30, 14:17] = 0  # with a door
    maps.append(("corridor", corridor))
    framed = np.ones((33, 41), dtype=np.uint8)
    framed[1:-1, 1:-1] = 0
    maps.append(("framed", framed))
    diag = np.zeros((50, 50), dtype=np.uint8)
    diag[np.arange(50), np.arange(50)] = 1  # a diagonal wall: the |dx| == |dy| ties
    diag[np.arange(49), np.arange(1, 50)] = 1
    maps.append(("diagonal", diag))
    for p in (0.002, 0.01, 0.05, 0.2):
        nx, ny = (int(v) for v in rng.integers(5, 70, 2))
        maps.append((f"random {p}", (rng.random((nx, ny)) < p).astype(np.uint8)))
    big = (rng.random((300, 280)) < 0.0002).astype(np.uint8)  # clearance beyond the cap
    big[150:, 140] = 1
    maps.append(("large sparse", big))
    return maps


def _skip_poses(rng: np.random.Generator, occ: np.ndarray, res: float, n: int) -> np.ndarray:
    """Return (n, 3) poses: in and around the map, on cell edges and corners, in border cells."""
    nx, ny = occ.shape
    px = rng.uniform(-0.1, 1.1, n) * nx * res
    py = rng.uniform(-0.1, 1.1, n) * ny * res
    q = n // 4
    px[:q] = rng.integers(0, nx + 1, q) * res  # on u- and v-edges, and corners
    py[: q // 2] = rng.integers(0, ny + 1, q // 2) * res
    px[q : 2 * q] = (rng.choice([0, nx - 1], q) + rng.random(q)) * res  # border cells
    py[q : 2 * q : 2] = (rng.choice([0, ny - 1], len(range(q, 2 * q, 2))) + 0.5) * res
    th = rng.uniform(-4, 4, n)
    th[: n // 2] = rng.integers(-8, 8, n // 2) * (math.pi / 4)  # axes and diagonals exactly
    return np.stack([px, py, th], 1)


_SKIP_BEAMS = np.concatenate(
    [np.arange(8) * (math.pi / 4), [1e-13, -1e-13, math.pi / 4 + 1e-13, math.pi / 2 - 1e-14],
     np.deg2rad([1.0, 30.0, 89.0, 100.0, 179.0, 226.0, 271.0, 359.0])]
)  # fmt: skip


def test_skipping_fan_is_the_scalar_traversal_bit_for_bit() -> None:
    """The prepared (skipping) kernel and cast_exact_many return the scalar A&W's float32."""
    rng = np.random.default_rng(17)
    for name, occ in _skip_maps(rng):
        res = float(rng.uniform(0.03, 0.3))
        poses = _skip_poses(rng, occ, res, 16)
        for max_r in (0.35 * res, 7.3 * res, 1000.0 * res):
            args = exact_map_args(occ, res, 0.0, 0.0)
            got = cast_exact_prepared_many(*args, poses, _SKIP_BEAMS, max_r)  # type: ignore[call-arg]
            np.testing.assert_array_equal(
                got, cast_exact_many(occ, res, 0.0, 0.0, poses, _SKIP_BEAMS, max_r), err_msg=name
            )
            one = np.array([[cast_exact(occ, res, 0.0, 0.0, p[0], p[1], p[2] + b, max_r)
                             for b in _SKIP_BEAMS] for p in poses], dtype=np.float32)  # fmt: skip
            np.testing.assert_array_equal(got, one, err_msg=name)


def test_skipping_equals_single_steps_on_many_rays() -> None:
    """Skipping on the clearance codes == the same kernel on codes that never skip."""
    rng = np.random.default_rng(19)
    for name, occ in _skip_maps(rng):
        res = float(rng.uniform(0.03, 0.3))
        args = exact_map_args(occ, res, 0.0, 0.0)
        assert args[0] is occ  # prepared without a copy
        free = (occ == 0).astype(np.uint8)  # clearance 1 everywhere: single steps only
        no_skip = np.concatenate([free.reshape(-1), np.ascontiguousarray(free.T).reshape(-1)])
        np.testing.assert_array_equal(unit_clearance_both(occ), no_skip)
        poses = _skip_poses(rng, occ, res, 200)
        beams = np.concatenate([_SKIP_BEAMS, rng.uniform(-math.pi, math.pi, 40)])
        for max_r in (3.0 * res, 500.0 * res):
            got = cast_exact_prepared_many(*args, poses, beams, max_r)  # type: ignore[call-arg]
            plain = cast_exact_prepared_many(occ, no_skip, *args[2:], poses, beams, max_r)  # type: ignore[call-arg]
            np.testing.assert_array_equal(got, plain, err_msg=name)
