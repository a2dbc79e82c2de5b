"""The exact caster (Amanatides & Woo 1987): hand values, starts off the map, fan == scalar."""

from __future__ import annotations

import math

import numpy as np
import pytest

from mcl.raycast.exact import cast_exact, cast_exact_many
from mcl.raycast.ray_map import prepare_ray_map
from mcl.raycast.registry import make_caster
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
