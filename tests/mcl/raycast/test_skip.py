"""Chebyshev clearance for empty-space skipping, and the range tables built with it."""

from __future__ import annotations

import math

import numpy as np

from mcl.raycast.coarse_table import build_coarse_table
from mcl.raycast.exact import cast_exact
from mcl.raycast.ray_map import RayMap
from mcl.raycast.skip import (
    CLEARANCE_MAX,
    chebyshev_clearance,
    clearance_both,
    unit_clearance_both,
)
from mcl.raycast.table import build_range_table


def _brute_clearance(occ: np.ndarray) -> np.ndarray:
    """Return the definition: the largest r + 1 with the (2r+1)^2 square free and in the map."""
    nx, ny = occ.shape
    out = np.zeros((nx, ny), dtype=np.int64)
    for i in range(nx):
        for j in range(ny):
            if occ[i, j]:
                continue
            r = 0
            while (
                i - r - 1 >= 0
                and j - r - 1 >= 0
                and i + r + 1 < nx
                and j + r + 1 < ny
                and not occ[i - r - 1 : i + r + 2, j - r - 1 : j + r + 2].any()
            ):
                r += 1
            out[i, j] = min(r + 1, CLEARANCE_MAX)
    return out


def test_clearance_is_the_free_square_radius_plus_one() -> None:
    rng = np.random.default_rng(3)
    shapes: list[tuple[int, ...]] = [(1, 1), (1, 7), (6, 1), (2, 2), (3, 9)]
    shapes += [tuple(int(v) for v in rng.integers(1, 30, 2)) for _ in range(30)]
    for k, shape in enumerate(shapes):
        p = (0.0, 0.01, 0.05, 0.3, 1.0)[k % 5]
        occ = (rng.random(shape) < p).astype(np.uint8)
        got = chebyshev_clearance(occ)
        assert got.dtype == np.uint8 and got.shape == occ.shape
        np.testing.assert_array_equal(got, _brute_clearance(occ))


def test_clearance_is_capped_and_counts_the_border() -> None:
    occ = np.zeros((700, 600), dtype=np.uint8)
    i, j = np.meshgrid(np.arange(700), np.arange(600), indexing="ij")
    to_border = np.minimum(np.minimum(i + 1, 700 - i), np.minimum(j + 1, 600 - j))
    np.testing.assert_array_equal(chebyshev_clearance(occ), np.minimum(to_border, CLEARANCE_MAX))
    assert chebyshev_clearance(occ).max() == CLEARANCE_MAX
    occ[350, 300] = 1
    d = chebyshev_clearance(occ).astype(np.int64)
    cheb = np.maximum(np.abs(i - 350), np.abs(j - 300))
    np.testing.assert_array_equal(d, np.minimum(np.minimum(to_border, cheb), CLEARANCE_MAX))


def test_both_layouts() -> None:
    rng = np.random.default_rng(4)
    occ = (rng.random((13, 21)) < 0.05).astype(np.uint8)
    both = clearance_both(occ)
    d = chebyshev_clearance(occ)
    assert both.shape == (2 * occ.size,) and both.dtype == np.uint8
    np.testing.assert_array_equal(both[: occ.size], d.reshape(-1))
    np.testing.assert_array_equal(both[occ.size :], chebyshev_clearance(occ.T.copy()).reshape(-1))
    np.testing.assert_array_equal(both[occ.size :], d.T.reshape(-1))
    unit = unit_clearance_both(occ)
    np.testing.assert_array_equal(unit, np.minimum(both, 1))


def _sparse_map(rng: np.random.Generator, nx: int, ny: int, res: float) -> RayMap:
    """Return a map with long free runs: a few obstacles, a wall segment, a corridor."""
    occ = (rng.random((nx, ny)) < 0.004).astype(np.uint8)
    occ[nx // 3, ny // 4 : ny // 2] = 1
    occ[nx // 2 :, ny - 6] = 1
    occ[nx // 2 :, ny - 2] = 1
    return RayMap(occ, res, 0.0, 0.0)


def test_range_table_with_skipping_is_the_scalar_caster() -> None:
    """Entries built by the skipping fan equal the scalar (unskipped) traversal's, rounded."""
    rng = np.random.default_rng(5)
    rm = _sparse_map(rng, 70, 48, 0.05)
    fx, fy = np.nonzero(rm.occupied == 0)
    pick = rng.choice(fx.size, 60, replace=False)
    free = np.zeros(rm.occupied.shape, dtype=bool)
    free[fx[pick], fy[pick]] = True
    free[0, 0] = free[69, 47] = free[0, 20] = True  # border cells
    n_angles, max_r = 24, 2.2
    t = build_range_table(rm, free, n_angles, max_r)
    step = 2.0 * math.pi / n_angles
    for ix, iy in zip(*np.nonzero(free), strict=True):
        x, y = (ix + 0.5) * rm.resolution_m, (iy + 0.5) * rm.resolution_m
        want = [
            int(cast_exact(rm.occupied, rm.resolution_m, 0.0, 0.0, x, y, a * step, max_r) * 100.0
                + 0.5)
            for a in range(n_angles)
        ]  # fmt: skip
        assert t.ranges_cm[t.cell_index[ix, iy]].tolist() == want


def test_coarse_table_with_skipping_is_the_scalar_caster() -> None:
    rng = np.random.default_rng(6)
    rm = _sparse_map(rng, 64, 52, 0.04)
    n_angles, max_r = 20, 3.0
    t = build_coarse_table(rm, rm.occupied == 0, n_angles, max_r, 4, np.uint16)
    step = 2.0 * math.pi / n_angles
    inv_q = 1.0 / t.quantum_m
    for row in range(0, t.n_rows, 3):
        x, y = t.sample_xy_m[row]
        for a in range(n_angles):
            r = cast_exact(rm.occupied, rm.resolution_m, 0.0, 0.0, x, y, a * step, max_r)
            q = 65535 if r >= max_r else min(int(r * inv_q + 0.5), 65535)
            assert int(t.ranges_q[row, a]) == q
