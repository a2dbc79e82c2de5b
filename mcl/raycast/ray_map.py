"""Prepared maps the ray-casting kernels read: the occupied mask and its distance field.

Every caster answers the same question: from a start point ``(x_m, y_m)`` along the world angle
``angle_rad``, how far is it to where the ray *enters* the first occupied cell (``occupied == 1``)?

Common semantics (all casters, up to each method's approximation):

- World -> cell: ``ix = floor((x - origin_x) / res)``, ``iy = floor((y - origin_y) / res)``;
  arrays are indexed ``[ix, iy]`` (axis 0 along world x), as :class:`mcl.types.OccupancyGrid`.
- The world outside the map is free: a ray that leaves the map keeps going (and never hits).
- The result is capped at ``max_range_m``; a start inside an occupied cell gives 0.0.

Map arrays must be C-contiguous (the ``prepare_*`` helpers guarantee it).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from mcl.raycast.distance import distance_transform_m
from mcl.types import OccupancyGrid

__all__ = ["KERNEL_FASTMATH", "RayMap", "prepare_distance_map", "prepare_ray_map"]

# fastmath without nnan/ninf/reassoc: the kernels rely on IEEE comparisons and exact sums.
KERNEL_FASTMATH = {"nsz", "arcp", "contract"}


@dataclass(frozen=True)
class RayMap:
    """Arrays for the kernels: ``occupied`` uint8 (nx, ny), 1 where a ray stops, plus geometry."""

    occupied: NDArray[np.uint8]
    resolution_m: float
    origin_x_m: float
    origin_y_m: float

    @property
    def shape(self) -> tuple[int, int]:
        """Return (nx, ny)."""
        return (int(self.occupied.shape[0]), int(self.occupied.shape[1]))


def prepare_ray_map(grid: OccupancyGrid, occupied_threshold: float = 0.35) -> RayMap:
    """Return a RayMap: uint8 (nx, ny) 1 where P(occ) >= ``occupied_threshold`` or unknown."""
    occ = np.ascontiguousarray(grid.occupied_mask(occupied_threshold), dtype=np.uint8)
    return RayMap(
        occupied=occ,
        resolution_m=float(grid.resolution_m),
        origin_x_m=float(grid.origin_x_m),
        origin_y_m=float(grid.origin_y_m),
    )


def prepare_distance_map(ray_map: RayMap) -> NDArray[np.float32]:
    """Return float32 (nx, ny) metres to the nearest occupied cell centre (F&H 2012 EDT)."""
    return np.ascontiguousarray(
        distance_transform_m(ray_map.occupied, ray_map.resolution_m), dtype=np.float32
    )
