"""The world a simulated robot drives in: a map resampled to another resolution, and binarized.

A robot profile's map has its own cell size: the source map is resampled by nearest cell
(each new cell takes the value of the source cell under its centre) over the bounding box of
the source's known cells, so that a fine map does not pay for an unknown outside. Cells that
stop a ray (P(occupied) at or above the threshold, or unknown) become occupied (1.0), the other
known cells free (0.0): the laser and the map written for the filter then agree on every cell
whatever thresholds the map file uses. Unknown cells that touch a free cell become walls, as
a mapper's map closes its free space with the walls its laser saw: the unknown outside stays
beyond them, where no beam reaches.
"""

from __future__ import annotations

import numpy as np

from mcl.types import OccupancyGrid

__all__ = ["binarized", "resampled_world"]


def binarized(grid: OccupancyGrid, occupied_threshold: float) -> OccupancyGrid:
    """Return ``grid`` with ray-stopping cells at 1.0 and the other known cells at 0.0."""
    occupied = grid.occupied_mask(occupied_threshold)
    return OccupancyGrid(
        occupancy=np.where(occupied, 1.0, 0.0), unknown=grid.unknown.copy(),
        resolution_m=grid.resolution_m, origin_x_m=grid.origin_x_m, origin_y_m=grid.origin_y_m,
    )  # fmt: skip


def resampled_world(
    grid: OccupancyGrid, resolution_m: float, occupied_threshold: float
) -> OccupancyGrid:
    """Return ``grid`` resampled to ``resolution_m`` (nearest cell), cropped and binarized.

    The crop is the bounding box of the known cells (the whole grid if none is known); the
    result's origin keeps the world frame of ``grid`` (a point has the same coordinates in both).
    """
    if not resolution_m > 0:
        raise ValueError(f"resolution_m must be > 0, got {resolution_m}")
    known = ~grid.unknown
    if known.any():
        xs, ys = np.flatnonzero(known.any(1)), np.flatnonzero(known.any(0))
        x0, x1, y0, y1 = int(xs[0]), int(xs[-1]) + 1, int(ys[0]), int(ys[-1]) + 1
    else:
        x0, x1, y0, y1 = 0, grid.shape[0], 0, grid.shape[1]
    f = grid.resolution_m / resolution_m
    nx, ny = max(int((x1 - x0) * f), 1), max(int((y1 - y0) * f), 1)
    ix = np.minimum(x0 + np.floor((np.arange(nx) + 0.5) / f).astype(np.int64), x1 - 1)
    iy = np.minimum(y0 + np.floor((np.arange(ny) + 0.5) / f).astype(np.int64), y1 - 1)
    src = binarized(grid, occupied_threshold)
    occupancy = src.occupancy[np.ix_(ix, iy)]
    unknown = src.unknown[np.ix_(ix, iy)]
    wall = unknown & _touches(~unknown & (occupancy < 0.5))
    return OccupancyGrid(
        occupancy=np.ascontiguousarray(np.where(wall, 1.0, occupancy)),
        unknown=np.ascontiguousarray(unknown & ~wall),
        resolution_m=float(resolution_m),
        origin_x_m=grid.origin_x_m + x0 * grid.resolution_m,
        origin_y_m=grid.origin_y_m + y0 * grid.resolution_m,
    )


def _touches(mask: np.ndarray) -> np.ndarray:
    """Return a bool (nx, ny) mask of the cells with one of their 8 neighbours in ``mask``."""
    out = np.zeros_like(mask)
    nx, ny = mask.shape
    for dx in (-1, 0, 1):
        for dy in (-1, 0, 1):
            if dx or dy:
                src = mask[max(-dx, 0) : nx - max(dx, 0), max(-dy, 0) : ny - max(dy, 0)]
                out[max(dx, 0) : nx - max(-dx, 0), max(dy, 0) : ny - max(-dy, 0)] |= src
    return out
