"""The ray casters by name and the uniform prepared-caster API.

:func:`make_caster` turns a grid into a :class:`PreparedCaster` whose
``cast_many(poses, beam_angles_rad, max_range_m)`` works identically for every name: laser
poses (N, 3) ``x_m, y_m, theta_rad``, beam angles (B,) relative to theta -> float32 (N, B).
Casters (``RAY_CASTERS``): ``"exact"`` (Amanatides & Woo 1987), ``"bresenham"`` (Bresenham
1965), ``"marching"`` (sphere tracing, range_libc RayMarching), ``"table"`` (a
:class:`~mcl.raycast.table.RangeTable` lookup), ``"cddt"`` / ``"pcddt"`` (the compressed
directional distance transform, Walsh & Karaman 2018, and its pruned form), ``"coarse"``
(a :class:`~mcl.raycast.coarse_table.CoarseTable` of exact ranges from one sample per block
of cells, read at the sample nearest each beam's line, corrected along the ray:
:mod:`mcl.raycast.coarse_neighbours`). ``"auto"`` (:func:`choose_caster`) picks the fastest
caster whose map arrays fit a memory budget: the range table, else the coarse table (at
blocks of a given range of sizes), else the PCDDT, else exact traversal. The tables hold rows
only for the cells they are given (those a laser can occupy: ``mcl.localize.laser_cells``).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from mcl.raycast.bresenham import cast_bresenham_many
from mcl.raycast.cddt import (
    Cddt,
    build_cddt,
    cast_cddt_many,
    cddt_args,
    cddt_nbytes,
    estimate_cddt_nbytes,
)
from mcl.raycast.coarse_neighbours import (
    cast_coarse_nbr_many,
    coarse_nbr_args,
    coarse_neighbour_rows,
)
from mcl.raycast.coarse_table import (
    CoarseTable,
    build_coarse_table,
    coarse_table_nbytes,
    count_coarse_rows,
)
from mcl.raycast.exact import cast_exact_prepared_many, exact_map_args
from mcl.raycast.marching import cast_marching_many
from mcl.raycast.ray_map import RayMap, prepare_distance_map, prepare_ray_map
from mcl.raycast.table import RangeTable, build_range_table, cast_table_many
from mcl.types import OccupancyGrid

__all__ = [
    "AUTO",
    "CASTER_NAMES",
    "DEFAULT_MEMORY_BUDGET_MB",
    "RAY_CASTERS",
    "CoarsePlan",
    "PreparedCaster",
    "RayCaster",
    "build_coarse_for_budget",
    "choose_caster",
    "coarse_plan",
    "make_caster",
    "require_coarse_plan",
    "table_nbytes",
]

AUTO = "auto"
DEFAULT_MEMORY_BUDGET_MB = 256.0
MAX_POSE_M = 1.0e7
"""Largest |x| or |y| (m) of a pose the casters trace; beyond it (or not finite): no obstacle."""


@dataclass(frozen=True)
class RayCaster:
    """A registered caster: name and parallel ``(map args..., poses, beams, max_range)`` kernel."""

    name: str
    cast_many: Callable[..., NDArray[np.float32]]
    map_kind: str  # "occupied" (RayMap.occupied), "exact" (exact_map_args), "distance" (metres),
    # "table", "cddt", "coarse"
    description: str


RAY_CASTERS: dict[str, RayCaster] = {
    "exact": RayCaster(
        "exact", cast_exact_prepared_many, "exact",
        "Amanatides & Woo (1987) grid traversal, exact, skipping empty space"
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
    "cddt": RayCaster(
        "cddt", cast_cddt_many, "cddt",
        "compressed directional distance transform (Walsh & Karaman 2018): lookup + search",
    ),
    "pcddt": RayCaster(
        "pcddt", cast_cddt_many, "cddt",
        "CDDT pruned of entries no ray from free space reaches first (Walsh & Karaman 2018)",
    ),
    "coarse": RayCaster(
        "coarse", cast_coarse_nbr_many, "coarse",
        "exact ranges from one sample per block of cells (coarse_block_m, larger where the "
        "memory budget requires), read at the 3 x 3 blocks' sample nearest the beam, "
        "corrected along the ray",
    ),
}  # fmt: skip
CASTER_NAMES: tuple[str, ...] = (AUTO, *RAY_CASTERS)
"""The names a configuration may use: "auto" and every registered caster."""


def table_nbytes(n_free: int, n_angles: int, shape: tuple[int, int]) -> int:
    """Return the bytes of a range table of ``n_free`` rows x ``n_angles`` on an ``shape`` map."""
    return int(n_free) * int(n_angles) * 2 + int(shape[0]) * int(shape[1]) * 4


@dataclass(frozen=True)
class CoarsePlan:
    """The coarse table to build: block side (cells), range type and its bytes (neighbours in)."""

    block_cells: int
    dtype: type[np.unsignedinteger[Any]]
    nbytes: int


def coarse_plan(
    rows: NDArray[np.bool_],
    n_angles: int,
    max_range_m: float,
    resolution_m: float,
    budget_mb: float,
    blocks: tuple[int, int] = (1, 8),
) -> CoarsePlan | None:
    """Return the coarse table of (nx, ny) ``rows`` cells that fits ``budget_mb`` MB, or None.

    The smallest block in ``blocks`` (first, last cells) whose table with its neighbour rows
    fits: with uint8 ranges (steps of ``max_range_m`` / 255) where their rounding, half a
    step, is at most a quarter of the block's side, else with uint16 ranges (steps of
    ``max_range_m`` / 65535). The rounding reaches every beam, while the block's offset is
    corrected along the ray and the neighbour choice keeps what is left across it small.
    """
    budget = float(budget_mb) * 1e6
    step8_m = float(max_range_m) / 255.0
    for k in range(max(1, int(blocks[0])), int(blocks[1]) + 1):
        dtype: type[np.unsignedinteger[Any]] = (
            np.uint8 if step8_m <= 0.5 * k * float(resolution_m) else np.uint16
        )
        nbytes = coarse_table_nbytes(
            count_coarse_rows(rows, k), n_angles, rows.shape, dtype, neighbours=True
        )
        if nbytes <= budget:
            return CoarsePlan(k, dtype, nbytes)
    return None


def require_coarse_plan(
    rows: NDArray[np.bool_],
    n_angles: int,
    max_range_m: float,
    resolution_m: float,
    budget_mb: float,
    blocks: tuple[int, int] = (1, 8),
) -> CoarsePlan:
    """Return :func:`coarse_plan`'s table; ValueError naming the settings when none fits."""
    plan = coarse_plan(rows, n_angles, max_range_m, resolution_m, budget_mb, blocks)
    if plan is None:
        raise ValueError(
            f"no coarse range table of this map at {n_angles} angles and blocks of "
            f"{blocks[0]}-{blocks[1]} cells fits {budget_mb:g} MB: raise the memory budget "
            "(ray_caster_memory_mb) or the block (coarse_block_m)"
        )
    return plan


def choose_caster(
    occupied: NDArray[np.uint8],
    rows: NDArray[np.bool_],
    n_angles: int,
    max_range_m: float,
    resolution_m: float,
    budget_mb: float,
    coarse_blocks: tuple[int, int] = (1, 8),
) -> tuple[str, str]:
    """Return (caster name, reason): the fastest caster whose arrays fit ``budget_mb`` MB.

    The range table (one row of ``n_angles`` per ``rows`` cell, (nx, ny) bool) if it fits,
    else the coarse table of ``rows`` at a block in ``coarse_blocks`` (:func:`coarse_plan`),
    else the PCDDT if an unpruned CDDT's estimate fits or, failing that, the PCDDT's counted
    size does, else exact traversal (it needs the occupied mask only; also for maps too large
    for a CDDT).
    """
    budget = float(budget_mb) * 1e6
    table = table_nbytes(int(np.count_nonzero(rows)), n_angles, occupied.shape)
    if table <= budget:
        return "table", f"range table {table / 1e6:.0f} MB fits the {budget_mb:g} MB budget"
    over = f"range table {table / 1e6:.0f} MB > {budget_mb:g} MB budget"
    plan = coarse_plan(rows, n_angles, max_range_m, resolution_m, budget_mb, coarse_blocks)
    if plan is not None:
        return "coarse", (
            f"{over}; coarse table {plan.nbytes / 1e6:.0f} MB (blocks of {plan.block_cells} "
            f"cells, {np.dtype(plan.dtype).name} ranges)"
        )
    over += f" and no coarse table of {coarse_blocks[0]}-{coarse_blocks[1]} cell blocks fits"
    try:
        cddt = estimate_cddt_nbytes(occupied, n_angles)
        pcddt = cddt if cddt <= budget else cddt_nbytes(occupied, n_angles, pruned=True)
    except ValueError as exc:  # a map too large for uint16 CDDT entries
        return "exact", f"{over}; {exc}"
    if cddt <= budget:
        return "pcddt", f"{over}; CDDT at most {cddt / 1e6:.0f} MB"
    if pcddt <= budget:  # counted, not estimated
        return "pcddt", f"{over}; PCDDT {pcddt / 1e6:.0f} MB"
    return "exact", f"{over}; PCDDT {pcddt / 1e6:.0f} MB > {budget_mb:g} MB budget"


def build_coarse_for_budget(
    ray_map: RayMap,
    n_angles: int,
    max_range_m: float,
    budget_mb: float,
    rows: NDArray[np.bool_] | None = None,
    blocks: tuple[int, int] = (1, 8),
) -> tuple[CoarseTable, NDArray[np.int32]]:
    """Return (CoarseTable, int32 (n_rows, 8) neighbour rows) of :func:`coarse_plan`'s choice.

    ``rows``: the (nx, ny) cells to table, free on ``ray_map`` (default: every free cell).
    ValueError when no block size in ``blocks`` fits ``budget_mb``.
    """
    free = ray_map.occupied == 0 if rows is None else np.asarray(rows, dtype=bool)
    plan = require_coarse_plan(free, n_angles, max_range_m, ray_map.resolution_m, budget_mb, blocks)
    t = build_coarse_table(ray_map, free, n_angles, max_range_m, plan.block_cells, plan.dtype)
    return t, coarse_neighbour_rows(t, ray_map.occupied)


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
        """Return float32 (N, B) ranges for (N, 3) laser poses and (B,) beam angles (rel. theta).

        A pose that is not finite, or farther than ``MAX_POSE_M`` from the origin, sees no
        obstacle (``max_range_m``): the kernels are never given it.
        """
        p = np.ascontiguousarray(poses, dtype=np.float64)
        if p.ndim != 2 or p.shape[1] != 3:
            raise ValueError(f"poses must have shape (N, 3), got {p.shape}")
        b = np.ascontiguousarray(beam_angles_rad, dtype=np.float64).reshape(-1)
        cap = float(max_range_m)
        sane = np.isfinite(p).all(axis=1) & (np.abs(p[:, :2]) <= MAX_POSE_M).all(axis=1)
        if sane.all():
            out: NDArray[np.float32] = self.caster.cast_many(*self.map_args, p, b, cap)
            return out
        out = np.full((p.shape[0], b.shape[0]), cap, dtype=np.float32)
        if sane.any():
            good = np.ascontiguousarray(p[sane])
            out[sane] = self.caster.cast_many(*self.map_args, good, b, cap)
        return out


def make_caster(
    name: str,
    grid: OccupancyGrid | None = None,
    *,
    occupied_threshold: float = 0.35,
    ray_map: RayMap | None = None,
    distance_m: NDArray[np.floating] | None = None,
    range_table: RangeTable | None = None,
    cddt: Cddt | None = None,
    coarse_table: CoarseTable | None = None,
    coarse_nbr_rows: NDArray[np.int32] | None = None,
    n_angles: int = 360,
    table_max_range_m: float = 81.91,
    memory_budget_mb: float = DEFAULT_MEMORY_BUDGET_MB,
) -> PreparedCaster:
    """Return the named caster bound to its prepared map, building what is missing from ``grid``.

    ``"exact"`` / ``"bresenham"`` need a RayMap (from ``ray_map`` or ``grid``); ``"marching"``
    needs a distance field (``distance_m`` or computed from the RayMap); ``"table"`` uses
    ``range_table`` when given (e.g. from ``pipeline.cache.load_or_build_range_table``), else
    builds one from ``grid`` with ``n_angles`` and ``table_max_range_m``; ``"cddt"`` /
    ``"pcddt"`` use ``cddt`` when given, else build one with ``n_angles``; ``"coarse"`` uses
    ``coarse_table`` (and its ``coarse_nbr_rows``, else computed on the RayMap) when given,
    else builds one with ``n_angles`` and ``table_max_range_m`` at the smallest block that fits
    ``memory_budget_mb`` (:func:`build_coarse_for_budget`). ``"auto"`` resolves by
    :func:`choose_caster` on the ray map's free cells within ``memory_budget_mb``.
    """
    if name not in CASTER_NAMES:
        raise ValueError(f"unknown ray caster {name!r}; choose one of {', '.join(CASTER_NAMES)}")
    if name == AUTO:
        if ray_map is None:
            if grid is None:
                raise ValueError('caster "auto" needs a grid')
            ray_map = prepare_ray_map(grid, occupied_threshold)
        name, _ = choose_caster(
            ray_map.occupied, ray_map.occupied == 0, n_angles, table_max_range_m,
            ray_map.resolution_m, memory_budget_mb,
        )  # fmt: skip
    caster = RAY_CASTERS[name]
    if caster.map_kind == "cddt" and cddt is not None:
        if cddt.pruned != (name == "pcddt"):
            raise ValueError(f"caster {name!r} given a CDDT with pruned={cddt.pruned}")
        return PreparedCaster(caster, cddt_args(cddt))
    if caster.map_kind == "table" and range_table is not None:
        t = range_table
        return PreparedCaster(
            caster,
            (t.cell_index, t.ranges_cm, t.n_angles, t.resolution_m, t.origin_x_m, t.origin_y_m),
        )
    if caster.map_kind == "coarse" and coarse_table is not None and coarse_nbr_rows is not None:
        return PreparedCaster(caster, coarse_nbr_args(coarse_table, coarse_nbr_rows))
    if ray_map is None:
        if grid is None:
            raise ValueError(f"caster {name!r} needs a grid or prepared map arrays")
        ray_map = prepare_ray_map(grid, occupied_threshold)
    if caster.map_kind == "coarse":
        if coarse_table is None:
            coarse_table, coarse_nbr_rows = build_coarse_for_budget(
                ray_map, n_angles, table_max_range_m, memory_budget_mb
            )
        elif coarse_nbr_rows is None:
            coarse_nbr_rows = coarse_neighbour_rows(coarse_table, ray_map.occupied)
        return PreparedCaster(caster, coarse_nbr_args(coarse_table, coarse_nbr_rows))
    geometry = (ray_map.resolution_m, ray_map.origin_x_m, ray_map.origin_y_m)
    if caster.map_kind == "exact":
        return PreparedCaster(caster, exact_map_args(ray_map.occupied, *geometry))
    if caster.map_kind == "occupied":
        return PreparedCaster(caster, (ray_map.occupied, *geometry))
    if caster.map_kind == "distance":
        dist = (
            prepare_distance_map(ray_map)
            if distance_m is None
            else np.ascontiguousarray(distance_m, dtype=np.float32)
        )
        return PreparedCaster(caster, (dist, *geometry))
    if caster.map_kind == "cddt":
        return PreparedCaster(caster, cddt_args(build_cddt(ray_map, n_angles, name == "pcddt")))
    free = ray_map.occupied == 0
    t = build_range_table(ray_map, free, n_angles, table_max_range_m)
    return PreparedCaster(
        caster, (t.cell_index, t.ranges_cm, t.n_angles, t.resolution_m, t.origin_x_m, t.origin_y_m)
    )
