"""Bound a run's memory up front: estimate it from the settings and the input, before allocating.

The estimate adds the process's fixed share, the particle arrays (per particle, measured:
about 120 bytes at the peak of a run; ``docs/benchmarks.md``), the beam model's tables
(n_bins^2 float32, n_bins = range_max / table_resolution, one or two tables), the range table
(uint16 per free cell and angle, twice while it is built) and the per-cell map arrays. A run
whose estimate exceeds the limit stops with one line naming the setting to change. The limit
is ``MCL_MEMORY_LIMIT_GB`` if set, else the machine's physical memory.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass

import numpy as np

from converters.errors import InputError
from mcl.config import FilterConfig
from mcl.raycast.table import table_settings
from mcl.types import MAX_RANGE_M, OccupancyGrid, ScanSequence

__all__ = [
    "LIMIT_ENV",
    "MemoryEstimate",
    "ResourceError",
    "check_memory",
    "check_particle_memory",
    "estimate_memory",
    "memory_limit_bytes",
]

LIMIT_ENV = "MCL_MEMORY_LIMIT_GB"
_GB = 1024**3
_BASE_BYTES = 400 * 1024**2  # interpreter, Numba, mcap, numpy and the input (measured ~0.3 GiB)
_BYTES_PER_PARTICLE = 160  # measured ~120 at the peak of a 2 M-particle run, plus a margin
_BYTES_PER_CELL = 48  # occupancy, unknown, free and distance arrays, cell index


class ResourceError(InputError):
    """A run would need more memory than the limit; the message names the setting to change."""


def memory_limit_bytes() -> int:
    """Return the memory limit: ``MCL_MEMORY_LIMIT_GB`` (GiB) if set, else physical memory."""
    text = os.environ.get(LIMIT_ENV, "").strip()
    if text:
        try:
            gb = float(text)
        except ValueError:
            raise InputError(LIMIT_ENV, f"not a number: {text[:30]!r}") from None
        if not (math.isfinite(gb) and gb > 0):
            raise InputError(LIMIT_ENV, f"must be a positive number of GiB, got {text[:30]!r}")
        return int(gb * _GB)
    try:
        return int(os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES"))
    except (ValueError, OSError, AttributeError):  # pragma: no cover - not POSIX
        return 16 * _GB


@dataclass(frozen=True)
class MemoryEstimate:
    """Bytes a run is expected to need, by part."""

    particles: int
    beam_tables: int
    range_table: int
    map_arrays: int
    base: int = _BASE_BYTES

    @property
    def total(self) -> int:
        """Return the sum of the parts, in bytes."""
        return self.base + self.particles + self.beam_tables + self.range_table + self.map_arrays


def _peak_particles(cfg: FilterConfig) -> int:
    """Return the most particles the filter holds at once (KLD adapts up to its maximum)."""
    n = cfg.n_particles
    if cfg.kld.enabled:
        n = max(n, cfg.kld.max_particles)
    return int(n)


def estimate_memory(
    cfg: FilterConfig, grid: OccupancyGrid | None = None, scans: ScanSequence | None = None
) -> MemoryEstimate:
    """Return the memory a run of ``cfg`` on ``grid`` and ``scans`` needs (parts unknown: 0)."""
    particles = _peak_particles(cfg) * _BYTES_PER_PARTICLE
    beam_tables = range_table = map_arrays = 0
    if grid is not None:
        map_arrays = int(grid.occupancy.size) * _BYTES_PER_CELL
    if scans is not None and cfg.sensor_model == "beam":
        b = cfg.beam
        n_bins = int(min(float(scans.range_max_m), MAX_RANGE_M) / b.table_resolution_m) + 2
        n_tables = 1 if b.sigma_hit_global_m == b.sigma_hit_m else 2
        beam_tables = n_tables * n_bins * n_bins * 4
        n_angles, _ = table_settings(scans.angle_increment_rad, scans.range_max_m)
        if grid is not None and cfg.ray_caster in ("table", "auto"):
            n_free = int(grid.free_mask(cfg.occupied_threshold).sum())
            range_table = 2 * n_free * n_angles * 2
            if cfg.ray_caster == "auto":  # never a structure over the ray-casting budget
                range_table = min(range_table, 2 * int(cfg.ray_caster_memory_mb * 1e6))
        elif grid is not None and cfg.ray_caster in ("cddt", "pcddt"):
            from mcl.raycast.cddt import estimate_cddt_nbytes

            occupied = grid.occupied_mask(cfg.occupied_threshold).astype(np.uint8)
            range_table = 2 * estimate_cddt_nbytes(occupied, n_angles)  # built, then stored
        elif grid is not None and cfg.ray_caster == "coarse":
            from mcl.raycast.coarse_table import coarse_table_nbytes

            n_free = int(grid.free_mask(cfg.occupied_threshold).sum())
            shape = grid.occupancy.shape
            one_cell = coarse_table_nbytes(n_free, n_angles, shape, np.uint16, neighbours=True)
            range_table = min(one_cell, int(cfg.ray_caster_memory_mb * 1e6))  # the budget caps it
    return MemoryEstimate(particles, beam_tables, range_table, map_arrays)


def check_memory(
    cfg: FilterConfig, grid: OccupancyGrid | None = None, scans: ScanSequence | None = None
) -> MemoryEstimate:
    """Raise ResourceError if the run's estimated memory exceeds the limit; return the estimate."""
    est = estimate_memory(cfg, grid, scans)
    limit = memory_limit_bytes()
    if est.total <= limit:
        return est
    parts = {
        f"{_peak_particles(cfg)} particles (--particles, n_particles, [kld] max_particles)": (
            est.particles
        ),
        "the beam model's tables (the scans' range_max, [beam] table_resolution_m)": (
            est.beam_tables
        ),
        "the range table (the map's free cells x angles)": est.range_table,
        "the map's cells": est.map_arrays,
    }
    name, _ = max(parts.items(), key=lambda kv: kv[1])
    raise ResourceError(
        "memory",
        f"the run needs about {est.total / _GB:.1f} GiB, over the limit of {limit / _GB:.1f} "
        f"GiB; most of it for {name}: lower that, or raise {LIMIT_ENV}",
    )


def check_particle_memory(n_particles: int) -> None:
    """Raise ResourceError if ``n_particles`` particle arrays alone exceed the memory limit."""
    need = _BASE_BYTES + int(n_particles) * _BYTES_PER_PARTICLE
    limit = memory_limit_bytes()
    if need > limit:
        raise ResourceError(
            "memory",
            f"{n_particles} particles (--particles, n_particles) need about {need / _GB:.1f} "
            f"GiB, over the limit of {limit / _GB:.1f} GiB; lower that, or raise {LIMIT_ENV}",
        )
