"""Assemble the laser filter for a map and run it over a scan sequence (arrays in, arrays out).

``prepare_map`` derives what every run on one map needs (free space, the obstacle distance
map, the admissible cells), ``make_sensor`` binds the configured sensor model, and
``run_filter`` runs the filter through the shared run loop (mcl.run), then picks the offline
path (mcl.offline.best_path).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, replace

import numpy as np
from numpy.typing import NDArray

from mcl.config import FilterConfig
from mcl.diagnostics.agreement import AgreementMap, ScanAgreement
from mcl.filter import ParticleFilter
from mcl.initialization import FreeSpace, init_gaussian
from mcl.offline.best_path import best_smoothed_path, path_scorer
from mcl.particles import Particles
from mcl.raycast.cddt import Cddt, build_cddt
from mcl.raycast.coarse_table import CoarseTable
from mcl.raycast.distance import distance_transform_m
from mcl.raycast.ray_map import prepare_ray_map
from mcl.raycast.registry import (
    AUTO,
    build_coarse_for_budget,
    choose_caster,
    make_caster,
    table_nbytes,
)
from mcl.raycast.table import RangeTable, build_range_table, table_settings
from mcl.run import RunResult, StepCallback, run_steps
from mcl.sensors.beam_model import Admissible, BeamModel
from mcl.sensors.likelihood_field import LikelihoodFieldModel
from mcl.sensors.protocol import SensorModel
from mcl.sensors.scan_geometry import ScanGeometry
from mcl.types import F64, OccupancyGrid, Scan, ScanSequence

__all__ = [
    "PreparedMap",
    "coarse_blocks",
    "coarse_for_scan",
    "geometry_of",
    "laser_cells",
    "laser_reach_m",
    "make_sensor",
    "prepare_map",
    "resolve_ray_caster",
    "run_filter",
]


@dataclass(frozen=True)
class PreparedMap:
    """Map-derived arrays a filter needs, computed once per map and threshold."""

    grid: OccupancyGrid
    free: FreeSpace
    agreement: AgreementMap
    admissible: Admissible
    range_table: RangeTable | None
    cddt: Cddt | None = None
    ray_caster: str = ""  # the caster "auto" resolved to ("": resolved when the sensor is made)
    coarse: tuple[CoarseTable, NDArray[np.int32]] | None = None  # table, its neighbour rows
    laser_reach_m: float | None = None  # tables hold rows within this of a particle (None: all)


def laser_reach_m(scans: ScanSequence) -> float:
    """Return the largest distance (m) of the laser from the robot's centre over the scans."""
    off = scans.laser_offset
    return float(np.hypot(off[:, 0], off[:, 1]).max()) if len(off) else 0.0


def laser_cells(
    grid: OccupancyGrid, config: FilterConfig, laser_reach_m: float | None
) -> NDArray[np.bool_]:
    """Return bool (nx, ny): the free cells a laser can occupy, the rows of a range table.

    A laser ``laser_reach_m`` from the centre of a particle that lives (in a cell with
    P(occupied) below ``init_max_occupancy``; elsewhere the sensor model scores its floor)
    lies in a free cell whose centre is within ``laser_reach_m`` + 1.5 cells of the centre of
    such a cell (Felzenszwalb & Huttenlocher 2012 distance transform). None: every free cell.
    """
    free = grid.free_mask(config.occupied_threshold)
    if laser_reach_m is None:
        return free
    live = grid.free_mask(min(config.init_max_occupancy, config.occupied_threshold))
    dist = distance_transform_m(np.ascontiguousarray(live, dtype=np.uint8), grid.resolution_m)
    out: NDArray[np.bool_] = free & (dist <= float(laser_reach_m) + 1.5 * grid.resolution_m)
    return out


def coarse_blocks(grid: OccupancyGrid, config: FilterConfig) -> tuple[int, int]:
    """Return the coarse table's (smallest, largest) block side in cells for ``grid``."""
    k = max(1, round(config.coarse_block_m / grid.resolution_m))
    return k, 2 * k


def resolve_ray_caster(
    grid: OccupancyGrid,
    config: FilterConfig,
    angle_increment_rad: float,
    range_max_m: float,
    rows: NDArray[np.bool_] | None = None,
) -> tuple[str, str]:
    """Return (caster name, reason): ``config.ray_caster``, or what "auto" picks for the map.

    "auto" (mcl.raycast.registry.choose_caster): the range table of the scan layout if it
    fits ``config.ray_caster_memory_mb``, else the coarse table (``coarse_blocks``), else the
    PCDDT, else exact traversal; tables over the (nx, ny) ``rows`` cells (``laser_cells``;
    None: every free cell). A configured "table" that does not fit the budget raises
    ValueError (it is never built).
    """
    n_angles, max_range_m = table_settings(angle_increment_rad, range_max_m)
    if rows is None:
        rows = laser_cells(grid, config, None)
    if config.ray_caster == "table":
        nbytes = table_nbytes(int(np.count_nonzero(rows)), n_angles, grid.occupancy.shape)
        if nbytes > config.ray_caster_memory_mb * 1e6:
            raise ValueError(
                f"the range table of this map would take {nbytes / 1e6:.0f} MB, more than "
                f"ray_caster_memory_mb = {config.ray_caster_memory_mb:g}: raise that budget, or "
                'set ray_caster = "auto" (or "pcddt")'
            )
    if config.ray_caster != AUTO:
        return config.ray_caster, "configured"
    occupied = np.ascontiguousarray(grid.occupied_mask(config.occupied_threshold), np.uint8)
    return choose_caster(
        occupied, rows, n_angles, max_range_m, grid.resolution_m, config.ray_caster_memory_mb,
        coarse_blocks(grid, config),
    )  # fmt: skip


def coarse_for_scan(
    grid: OccupancyGrid,
    config: FilterConfig,
    angle_increment_rad: float,
    range_max_m: float,
    laser_reach_m: float | None = None,
) -> tuple[CoarseTable, NDArray[np.int32]]:
    """Return the "coarse" caster's table and int32 (n_rows, 8) neighbour rows for a scan layout.

    Built in memory at the scan layout's angle bins and range (``table_settings``) over
    ``laser_cells(grid, config, laser_reach_m)``, at the smallest block of
    ``coarse_blocks`` that fits ``config.ray_caster_memory_mb``; ValueError if none does.
    """
    n_angles, max_range_m = table_settings(angle_increment_rad, range_max_m)
    ray_map = prepare_ray_map(grid, config.occupied_threshold)
    return build_coarse_for_budget(
        ray_map, n_angles, max_range_m, config.ray_caster_memory_mb,
        laser_cells(grid, config, laser_reach_m), coarse_blocks(grid, config),
    )  # fmt: skip


def prepare_map(
    grid: OccupancyGrid,
    config: FilterConfig,
    range_table: RangeTable | None = None,
    cddt: Cddt | None = None,
    ray_caster: str = "",
    coarse: tuple[CoarseTable, NDArray[np.int32]] | None = None,
    laser_reach_m: float | None = None,
) -> PreparedMap:
    """Return the free space, obstacle distance map and (given) range table for ``grid``.

    Without ``range_table`` (or ``cddt``) the "table" ("cddt", "pcddt") ray caster builds it
    in memory when the sensor is made (the pipeline passes one from its disk cache).
    ``ray_caster``: the caster "auto" resolved to, when the caller resolved it ("" or
    "auto": ``make_sensor`` resolves it with the config's budget). ``coarse``: the "coarse"
    caster's table and neighbour rows (``coarse_for_scan``; else built with the sensor).
    ``laser_reach_m``: tables built with the sensor hold rows for ``laser_cells`` only (None:
    every free cell).
    """
    ray_map = prepare_ray_map(grid, config.occupied_threshold)
    dist = distance_transform_m(ray_map.occupied, grid.resolution_m)
    agreement = AgreementMap(
        np.ascontiguousarray(dist, dtype=np.float64), ray_map.occupied, grid.resolution_m,
        grid.origin_x_m, grid.origin_y_m,
    )  # fmt: skip
    max_occ = min(config.init_max_occupancy, config.occupied_threshold)
    free = FreeSpace.from_grid(grid, max_occ)
    admissible = Admissible(
        np.ascontiguousarray(grid.free_mask(max_occ), dtype=np.uint8), grid.resolution_m,
        grid.origin_x_m, grid.origin_y_m,
    )  # fmt: skip
    return PreparedMap(
        grid, free, agreement, admissible, range_table, cddt, ray_caster, coarse, laser_reach_m
    )


def make_sensor(pm: PreparedMap, config: FilterConfig, geometry: ScanGeometry) -> SensorModel:
    """Return the configured sensor model bound to the map.

    The "table" ray caster uses the prepared range table, or builds one in memory for the
    scan layout over ``laser_cells`` (``table_settings``) when the map has none; likewise
    "cddt" / "pcddt" with the prepared CDDT, "coarse" with the prepared coarse table
    (``coarse_for_scan``). "auto" resolves as ``resolve_ray_caster``.
    """
    if config.sensor_model == "beam":
        name = pm.ray_caster
        if name in ("", AUTO):
            given_table = config.ray_caster == "table" and pm.range_table is not None
            name = (
                "table"
                if given_table  # a table in hand is used, whatever it would cost to build
                else resolve_ray_caster(
                    pm.grid,
                    config,
                    geometry.angle_increment_rad,
                    geometry.range_max_m,
                    laser_cells(pm.grid, config, pm.laser_reach_m),
                )[0]
            )
        if name == "table":
            table = pm.range_table
            if table is None:
                n_angles, max_range_m = table_settings(
                    geometry.angle_increment_rad, geometry.range_max_m
                )
                table = build_range_table(
                    prepare_ray_map(pm.grid, config.occupied_threshold),
                    laser_cells(pm.grid, config, pm.laser_reach_m), n_angles, max_range_m,
                )  # fmt: skip
            return BeamModel(config.beam, geometry, pm.admissible, range_table=table)
        if name in ("cddt", "pcddt"):
            cddt = pm.cddt
            if cddt is None or cddt.pruned != (name == "pcddt"):
                n_angles, _ = table_settings(geometry.angle_increment_rad, geometry.range_max_m)
                ray_map = prepare_ray_map(pm.grid, config.occupied_threshold)
                cddt = build_cddt(ray_map, n_angles, pruned=name == "pcddt")
            caster = make_caster(name, cddt=cddt)
            return BeamModel(config.beam, geometry, pm.admissible, caster=caster)
        if name == "coarse":
            coarse = pm.coarse or coarse_for_scan(
                pm.grid,
                config,
                geometry.angle_increment_rad,
                geometry.range_max_m,
                pm.laser_reach_m,
            )
            caster = make_caster(name, coarse_table=coarse[0], coarse_nbr_rows=coarse[1])
            return BeamModel(config.beam, geometry, pm.admissible, caster=caster)
        caster = make_caster(name, pm.grid, occupied_threshold=config.occupied_threshold)
        return BeamModel(config.beam, geometry, pm.admissible, caster=caster)
    if config.sensor_model == "likelihood_field":
        a = pm.agreement
        return LikelihoodFieldModel(
            config.likelihood_field, geometry, pm.admissible, a.dist_m, a.resolution_m,
            a.origin_x_m, a.origin_y_m,
        )  # fmt: skip
    raise ValueError(
        f"unknown sensor model {config.sensor_model!r}; use 'beam' or 'likelihood_field'"
    )


def geometry_of(scans: ScanSequence) -> ScanGeometry:
    """Return the beam layout of a scan sequence."""
    return ScanGeometry(
        scans.angle_min_rad, scans.angle_increment_rad, scans.n_beams, scans.range_max_m
    )


def run_filter(
    scans: ScanSequence,
    pm: PreparedMap,
    config: FilterConfig,
    seed: int,
    *,
    initial_pose: F64 | None = None,
    initial_cov: F64 | None = None,
    on_step: StepCallback | None = None,
    smooth: bool = True,
) -> RunResult:
    """Run MCL over every scan; global initialization unless ``initial_pose`` (3,) is given.

    ``on_step(i, filter, estimate)`` is called after each scan (for recordings and progress).
    ``smooth``: also compute the smoothed path (``smoothed_pose``; None without).
    The seed fully determines the result, whatever the Numba thread count.
    """
    rng = np.random.Generator(np.random.PCG64(seed))
    geometry = geometry_of(scans)
    sensor = make_sensor(pm, config, geometry)
    particles: Particles | None = None
    if initial_pose is not None:
        cov = initial_cov if initial_cov is not None else np.diag([0.25, 0.25, 0.07])
        particles = init_gaussian(np.asarray(initial_pose, float), cov, config.n_particles, rng)
    agreement = ScanAgreement(
        pm.agreement, np.ascontiguousarray(geometry.beam_angles_rad(), dtype=np.float64),
        float(scans.range_max_m), config.agreement_tolerance_m,
    )  # fmt: skip
    pf = ParticleFilter(config, sensor, pm.free, rng, particles, agreement=agreement)
    ranges = scans.ranges_m.astype(np.float64)
    result = run_steps(
        pf, scans.t_ns, scans.odom, lambda i: Scan(ranges[i], scans.laser_offset[i]), seed,
        on_step,
    )  # fmt: skip
    if not smooth:
        return result
    t_start = time.perf_counter()
    scorer = path_scorer(pm, config, sensor, geometry)
    smoothed = best_smoothed_path(pf, scans, ranges, scorer, pm.agreement)
    seconds = result.filter_seconds + time.perf_counter() - t_start  # updates and smoothing
    return replace(result, smoothed_pose=smoothed, filter_seconds=seconds)
