"""Initial particle sets: uniform over free space (global localization) or Gaussian (tracking).

Global localization draws poses uniformly over the map's free cells and headings (Thrun,
Burgard, Fox 2005, sec. 8.3.2); tracking draws them from a Gaussian around a known pose.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from mcl.geometry import wrap_angles
from mcl.particles import Particles
from mcl.types import B1, F64, OccupancyGrid

__all__ = ["FreeSpace", "init_gaussian", "init_uniform_free"]


@dataclass(frozen=True)
class FreeSpace:
    """Cells to sample global initializations from: int64 (F,) ix and iy, plus the grid geometry."""

    ix: np.ndarray
    iy: np.ndarray
    resolution_m: float
    origin_x_m: float
    origin_y_m: float

    @staticmethod
    def from_grid(grid: OccupancyGrid, max_occupancy: float) -> FreeSpace:
        """Return the known cells of ``grid`` with P(occupied) < max_occupancy."""
        mask: B1 = grid.free_mask(max_occupancy)
        ix, iy = np.nonzero(mask)
        if ix.size == 0:
            raise ValueError("the map has no free cells to initialize particles in")
        return FreeSpace(
            ix.astype(np.int64), iy.astype(np.int64), grid.resolution_m, grid.origin_x_m,
            grid.origin_y_m,
        )  # fmt: skip


def init_uniform_free(free: FreeSpace, n: int, rng: np.random.Generator) -> Particles:
    """Return n particles uniform over free cells, uniform heading (the seed's freespace init)."""
    k = rng.integers(0, free.ix.shape[0], size=n)
    u = rng.random((n, 3))
    x = free.origin_x_m + (free.ix[k] + u[:, 0]) * free.resolution_m
    y = free.origin_y_m + (free.iy[k] + u[:, 1]) * free.resolution_m
    theta = -math.pi + 2.0 * math.pi * u[:, 2]
    return Particles(x, y, theta, np.full(n, -math.log(n)))


def init_gaussian(pose: F64, cov: F64, n: int, rng: np.random.Generator) -> Particles:
    """Return n particles drawn from N(pose (3,), cov (3, 3)) (tracking mode)."""
    d = rng.multivariate_normal(np.zeros(3), np.asarray(cov, dtype=np.float64), size=n)
    theta = wrap_angles(pose[2] + d[:, 2])
    return Particles(
        np.ascontiguousarray(pose[0] + d[:, 0]),
        np.ascontiguousarray(pose[1] + d[:, 1]),
        np.ascontiguousarray(theta),
        np.full(n, -math.log(n)),
    )
