"""Range table: exact ranges from every free cell's centre at ``n_angles`` discrete angles.

A lookup caster: the position is snapped to the cell centre and the angle to the nearest bin,
as in range_libc's lookup table (Walsh & Karaman 2018); the tabled values are exact
(Amanatides & Woo 1987). Nothing here reads files; the disk cache lives in ``pipeline.cache``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit, prange
from numpy.typing import NDArray

from mcl.raycast.exact import _FAN_CHUNK, _FAN_INTS, _exact_dir, _exact_fan
from mcl.raycast.prefetch import prefetch_bins
from mcl.raycast.ray_map import KERNEL_FASTMATH as _FM
from mcl.raycast.ray_map import RayMap, prepare_ray_map
from mcl.raycast.skip import clearance_both
from mcl.types import MAX_RANGE_M, OccupancyGrid

__all__ = [
    "TABLE_MAX_RANGE_M",
    "RangeTable",
    "build_grid_range_table",
    "build_range_table",
    "cast_table_many",
    "range_table_for_scan",
    "table_range_m",
    "table_settings",
]

_TWO_PI = 2.0 * math.pi
TABLE_MAX_RANGE_M = MAX_RANGE_M  # uint16 centimetres


@dataclass(frozen=True)
class RangeTable:
    """Exact ranges from free cell centres: uint16 cm (n_free, n_angles), rows via int32 (nx, ny).

    ``cell_index[ix, iy]`` is the row of cell (ix, iy) in ``ranges_cm`` (-1 for cells without a
    row); ``ranges_cm[row, a]`` is the exact range in centimetres (rounded) from the cell centre
    at world angle ``a * 2 * pi / n_angles``, capped at ``max_range_m``. Rows are [cell, angle]
    so a scan's consecutive beams of one pose are one contiguous run (wrapping at n_angles).
    """

    cell_index: NDArray[np.int32]
    ranges_cm: NDArray[np.uint16]
    n_angles: int
    resolution_m: float
    origin_x_m: float
    origin_y_m: float
    max_range_m: float

    @property
    def nbytes(self) -> int:
        """Return the bytes held by the table's arrays."""
        return int(self.cell_index.nbytes + self.ranges_cm.nbytes)


@njit(cache=True, fastmath=_FM, parallel=True)
def _build_table_kernel(occupied, resolution_m, ox, oy, cells_x, cells_y, n_angles, max_range_m):  # type: ignore[no-untyped-def]
    """Return uint16 (n_free, n_angles) exact cm from cell centres (Amanatides & Woo 1987).

    The listed cells must be free cells of the map (build_range_table passes such cells).
    """
    nx, ny = occupied.shape
    codes = clearance_both(occupied)
    flat = occupied.reshape(nx * ny)
    flat_t = np.ascontiguousarray(occupied.T).reshape(nx * ny)  # the scalar caster's
    n = cells_x.shape[0]
    out = np.empty((n, n_angles), dtype=np.uint16)
    step = 2.0 * math.pi / n_angles
    ca = np.empty(n_angles)
    sa = np.empty(n_angles)
    for a in range(n_angles):
        ca[a] = math.cos(a * step)
        sa[a] = math.sin(a * step)
    inv_res = 1.0 / resolution_m
    max_t = max_range_m * inv_res
    for c in prange((n + _FAN_CHUNK - 1) // _FAN_CHUNK):
        ints = np.empty((_FAN_INTS, n_angles), dtype=np.int64)
        flts = np.empty((4, n_angles))
        ts = np.empty(n_angles)
        for i in range(c * _FAN_CHUNK, min(n, (c + 1) * _FAN_CHUNK)):
            ix = cells_x[i]
            iy = cells_y[i]
            x = ox + (ix + 0.5) * resolution_m
            y = oy + (iy + 0.5) * resolution_m
            fx = (x - ox) * inv_res
            fy = (y - oy) * inv_res
            if math.floor(fx) != ix or math.floor(fy) != iy or flat[ix * ny + iy] != 0:
                for a in range(n_angles):  # not a free cell centre: the scalar path
                    r = _exact_dir(
                        flat, flat_t, nx, ny, inv_res, resolution_m, ox, oy, x, y,
                        ca[a], sa[a], max_range_m,
                    )  # fmt: skip
                    out[i, a] = np.uint16(int(r * 100.0 + 0.5))
                continue
            _exact_fan(codes, nx, ny, fx, fy, ix, iy, ca, sa, max_t, ints, flts, ts)
            for a in range(n_angles):
                r = ts[a] * resolution_m if ts[a] >= 0.0 else max_range_m
                out[i, a] = np.uint16(int(r * 100.0 + 0.5))
    return out


def build_range_table(
    ray_map: RayMap, free: NDArray[np.bool_], n_angles: int, max_range_m: float
) -> RangeTable:
    """Return a RangeTable of exact ranges from each ``free`` (nx, ny) cell centre per angle bin."""
    if free.shape != ray_map.occupied.shape:
        raise ValueError(f"free mask shape {free.shape} != map shape {ray_map.occupied.shape}")
    if n_angles < 1:
        raise ValueError(f"n_angles must be >= 1, got {n_angles}")
    if not 0.0 < max_range_m <= 655.35:
        raise ValueError(f"max_range_m must be in (0, 655.35] to fit uint16 cm, got {max_range_m}")
    cells_x, cells_y = np.nonzero(free)  # row-major order: row k is the k-th free cell in C order
    cell_index = np.full(free.shape, -1, dtype=np.int32)
    cell_index[cells_x, cells_y] = np.arange(cells_x.shape[0], dtype=np.int32)
    ranges_cm = _build_table_kernel(
        np.ascontiguousarray(ray_map.occupied, dtype=np.uint8),
        float(ray_map.resolution_m), float(ray_map.origin_x_m), float(ray_map.origin_y_m),
        cells_x.astype(np.int64), cells_y.astype(np.int64), int(n_angles), float(max_range_m),
    )  # fmt: skip
    return RangeTable(
        cell_index=cell_index,
        ranges_cm=ranges_cm,
        n_angles=int(n_angles),
        resolution_m=float(ray_map.resolution_m),
        origin_x_m=float(ray_map.origin_x_m),
        origin_y_m=float(ray_map.origin_y_m),
        max_range_m=float(max_range_m),
    )


@njit(cache=True, fastmath=_FM)
def table_range_m(  # type: ignore[no-untyped-def]
    cell_index, ranges_cm, n_angles, resolution_m, origin_x_m, origin_y_m, x_m, y_m, angle_rad
):
    """Return the tabled range (m) at the start cell and nearest angle bin; -1.0 if no row."""
    nx, ny = cell_index.shape
    ix = math.floor((x_m - origin_x_m) / resolution_m)
    iy = math.floor((y_m - origin_y_m) / resolution_m)
    if ix < 0 or ix >= nx or iy < 0 or iy >= ny:
        return -1.0
    row = cell_index[ix, iy]
    if row < 0:
        return -1.0
    a = math.floor(angle_rad * (n_angles / _TWO_PI) + 0.5) % n_angles
    return ranges_cm[row, a] * 0.01


_PREFETCH_AHEAD = 2  # poses: fetch a later pose's table row while reading this one's


@njit(cache=True, fastmath=_FM, parallel=True)
def cast_table_many(  # type: ignore[no-untyped-def]
    cell_index, ranges_cm, n_angles, resolution_m, origin_x_m, origin_y_m,
    poses, beam_angles_rad, max_range_m,
):  # fmt: skip
    """Return float32 (N, B) tabled ranges for (N, 3) poses; 0.0 for poses whose cell has no row.

    Two passes: each pose's row first, then the lookups, prefetching a later pose's bins
    (random rows of a large table otherwise stall on memory). With every |beam| < 2 pi the
    bin wraps are branch-free selects (the loop vectorizes); else a modulo per beam.
    """
    nx, ny = cell_index.shape
    n = poses.shape[0]
    nb = beam_angles_rad.shape[0]
    out = np.empty((n, nb), dtype=np.float32)
    per_rad = n_angles / _TWO_PI
    beam_bins = beam_angles_rad * per_rad  # fractional bins relative to the pose
    inv_res = 1.0 / resolution_m
    cap = np.float32(max_range_m)
    flat = ranges_cm.reshape(ranges_cm.size)
    small = True  # every beam within one turn: bins need at most one wrap down, two up
    lo = 0.0
    hi = 0.0
    for b in range(nb):
        small = small and -n_angles < beam_bins[b] < n_angles
        lo = min(lo, beam_bins[b]) if b > 0 else beam_bins[b]
        hi = max(hi, beam_bins[b]) if b > 0 else beam_bins[b]
    span = min(int(hi - lo) + 2, n_angles - 1) if small else n_angles - 1
    first_off = int(math.floor(lo)) if small else 0
    rows = np.empty(n, dtype=np.int64)
    pose_bin = np.empty(n)
    for i in prange(n):
        ix = math.floor((poses[i, 0] - origin_x_m) * inv_res)
        iy = math.floor((poses[i, 1] - origin_y_m) * inv_res)
        row = -1
        if 0 <= ix < nx and 0 <= iy < ny:
            row = cell_index[ix, iy]
        rows[i] = row
        # Pose angle in bins, reduced to [0, n_angles) (up to rounding at the ends).
        th = poses[i, 2] * per_rad
        pose_bin[i] = th - math.floor(th / n_angles) * n_angles
    for i in prange(n):
        ahead = i + _PREFETCH_AHEAD
        if ahead < n and rows[ahead] >= 0:
            f = int(pose_bin[ahead]) + first_off
            f = f + n_angles if f < 0 else f
            prefetch_bins(flat, rows[ahead] * n_angles, f % n_angles, span, n_angles)
        row = rows[i]
        if row < 0:
            for b in range(nb):
                out[i, b] = 0.0
            continue
        base = row * n_angles
        th = pose_bin[i]
        if small:
            for b in range(nb):
                a = math.floor(th + beam_bins[b] + 0.5)  # in [-n_angles, 2 n_angles]
                a = a + n_angles if a < 0 else a
                a = a - n_angles if a >= n_angles else a
                a = a - n_angles if a >= n_angles else a
                r = np.float32(flat[base + a]) * np.float32(0.01)
                out[i, b] = r if r < cap else cap
        else:
            for b in range(nb):
                a = math.floor(th + beam_bins[b] + 0.5) % n_angles
                r = np.float32(flat[base + a]) * np.float32(0.01)
                out[i, b] = r if r < cap else cap
    return out


def table_settings(angle_increment_rad: float, range_max_m: float) -> tuple[int, float]:
    """Return (n_angles, max_range_m) of the range table for a scan layout.

    One angle bin per beam spacing over the full turn; the range is capped at
    ``TABLE_MAX_RANGE_M`` (uint16 centimetres).
    """
    n_angles = max(1, round(2.0 * math.pi / abs(angle_increment_rad)))
    return n_angles, min(float(range_max_m), TABLE_MAX_RANGE_M)


def build_grid_range_table(
    grid: OccupancyGrid, n_angles: int, max_range_m: float, occupied_threshold: float = 0.35
) -> RangeTable:
    """Return the range table of ``grid``'s free cells on its ray map at ``occupied_threshold``."""
    ray_map = prepare_ray_map(grid, occupied_threshold)
    return build_range_table(ray_map, grid.free_mask(occupied_threshold), n_angles, max_range_m)


def range_table_for_scan(
    grid: OccupancyGrid,
    angle_increment_rad: float,
    range_max_m: float,
    occupied_threshold: float = 0.35,
) -> RangeTable:
    """Return the range table a scan layout needs, built in memory (:func:`table_settings`)."""
    n_angles, max_range_m = table_settings(angle_increment_rad, range_max_m)
    return build_grid_range_table(grid, n_angles, max_range_m, occupied_threshold)
