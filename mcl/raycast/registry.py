"""The ray casters by name and the uniform prepared-caster API.

:func:`make_caster` turns a grid into a :class:`PreparedCaster` whose
``cast_many(poses, beam_angles_rad, max_range_m)`` works identically for every name: laser
poses (N, 3) ``x_m, y_m, theta_rad``, beam angles (B,) relative to theta -> float32 (N, B).
Casters (``RAY_CASTERS``): ``"exact"`` (Amanatides & Woo 1987), ``"bresenham"`` (Bresenham
1965), ``"marching"`` (sphere tracing, range_libc RayMarching), ``"table"`` (a
:class:`~mcl.raycast.table.RangeTable` lookup).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from mcl.raycast.bresenham import cast_bresenham_many
from mcl.raycast.exact import cast_exact_many
from mcl.raycast.marching import cast_marching_many
from mcl.raycast.ray_map import RayMap, prepare_distance_map, prepare_ray_map
from mcl.raycast.table import RangeTable, build_range_table, cast_table_many
from mcl.types import OccupancyGrid

__all__ = ["CASTER_NAMES", "RAY_CASTERS", "PreparedCaster", "RayCaster", "make_caster"]


@dataclass(frozen=True)
class RayCaster:
    """A registered caster: name and parallel ``(map args..., poses, beams, max_range)`` kernel."""

    name: str
    cast_many: Callable[..., NDArray[np.float32]]
    map_kind: str  # "occupied" (RayMap.occupied), "distance" (metres field), "table" (RangeTable)
    description: str


RAY_CASTERS: dict[str, RayCaster] = {
    "exact": RayCaster(
        "exact", cast_exact_many, "occupied", "Amanatides & Woo (1987) grid traversal, exact"
    ),
    "bresenham": RayCaster(
        "bresenham", cast_bresenham_many, "occupied",
        "Bresenham (1965) line, range to the first occupied cell's centre",
    ),
    "marching": RayCaster(
        "marching", cast_marching_many, "distance",
        "sphere tracing on a Euclidean distance transform (range_libc RayMarching)",
    ),
    "table": RayCaster(
        "table", cast_table_many, "table",
        "lookup of exact ranges from free cell centres at n_angles angle bins",
    ),
}  # fmt: skip
CASTER_NAMES: tuple[str, ...] = tuple(RAY_CASTERS)


@dataclass(frozen=True)
class PreparedCaster:
    """Caster bound to its map arrays; ``cast_many(poses, beams, max_range)`` -> float32 (N, B)."""

    caster: RayCaster
    map_args: tuple[Any, ...]

    @property
    def name(self) -> str:
        """Return the registered caster name."""
        return self.caster.name

    def cast_many(
        self, poses: NDArray[np.float64], beam_angles_rad: NDArray[np.float64], max_range_m: float
    ) -> NDArray[np.float32]:
        """Return float32 (N, B) ranges for (N, 3) laser poses and (B,) beam angles (rel. theta)."""
        p = np.ascontiguousarray(poses, dtype=np.float64)
        if p.ndim != 2 or p.shape[1] != 3:
            raise ValueError(f"poses must have shape (N, 3), got {p.shape}")
        b = np.ascontiguousarray(beam_angles_rad, dtype=np.float64).reshape(-1)
        out: NDArray[np.float32] = self.caster.cast_many(*self.map_args, p, b, float(max_range_m))
        return out


def make_caster(
    name: str,
    grid: OccupancyGrid | None = None,
    *,
    occupied_threshold: float = 0.35,
    ray_map: RayMap | None = None,
    distance_m: NDArray[np.floating] | None = None,
    range_table: RangeTable | None = None,
    n_angles: int = 360,
    table_max_range_m: float = 81.91,
) -> PreparedCaster:
    """Return the named caster bound to its prepared map, building what is missing from ``grid``.

    ``"exact"`` / ``"bresenham"`` need a RayMap (from ``ray_map`` or ``grid``); ``"marching"``
    needs a distance field (``distance_m`` or computed from the RayMap); ``"table"`` uses
    ``range_table`` when given (e.g. from ``pipeline.cache.load_or_build_range_table``), else
    builds one from ``grid`` with ``n_angles`` and ``table_max_range_m``.
    """
    if name not in RAY_CASTERS:
        raise ValueError(f"unknown ray caster {name!r}; choose one of {', '.join(CASTER_NAMES)}")
    caster = RAY_CASTERS[name]
    if caster.map_kind == "table" and range_table is not None:
        t = range_table
        return PreparedCaster(
            caster,
            (t.cell_index, t.ranges_cm, t.n_angles, t.resolution_m, t.origin_x_m, t.origin_y_m),
        )
    if ray_map is None:
        if grid is None:
            raise ValueError(f"caster {name!r} needs a grid or prepared map arrays")
        ray_map = prepare_ray_map(grid, occupied_threshold)
    geometry = (ray_map.resolution_m, ray_map.origin_x_m, ray_map.origin_y_m)
    if caster.map_kind == "occupied":
        return PreparedCaster(caster, (ray_map.occupied, *geometry))
    if caster.map_kind == "distance":
        dist = (
            prepare_distance_map(ray_map)
            if distance_m is None
            else np.ascontiguousarray(distance_m, dtype=np.float32)
        )
        return PreparedCaster(caster, (dist, *geometry))
    free = ray_map.occupied == 0
    t = build_range_table(ray_map, free, n_angles, table_max_range_m)
    return PreparedCaster(
        caster, (t.cell_index, t.ranges_cm, t.n_angles, t.resolution_m, t.origin_x_m, t.origin_y_m)
    )
