"""Coarse range table: exact ranges tabled at one sample point per block of k x k cells.

A lookup caster for maps whose full range table (:mod:`mcl.raycast.table`) does not fit. The
map is cut into blocks of ``block_cells`` x ``block_cells`` cells; each 4-connected component
of a block's free cells gets one row, cast from its sample point (the centre of the
component's cell nearest the block's centre) at ``n_angles`` bins over the full turn with the
exact caster (Amanatides & Woo 1987), quantized to ``max_range_m / q_max`` (uint8 or uint16).
A query from ``p`` along the unit direction ``u`` reads the row ``s`` of ``p``'s cell at the
nearest bin and returns ``r(s) - (p - s) . u``: the start moved along the ray is exact, the
remaining error is the offset across the ray times the tangent of the incidence (and the
changes of the first obstacle hit across the ray), as in the lookup table of Walsh and
Karaman (ICRA 2018) with the position snapped to a coarser grid. Nothing here reads files.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit, prange
from numpy.typing import ArrayLike, NDArray

from mcl.raycast.exact import _FAN_CHUNK, _FAN_INTS, _exact_dir, _exact_fan
from mcl.raycast.prefetch import prefetch_bins
from mcl.raycast.ray_map import KERNEL_FASTMATH as _FM
from mcl.raycast.ray_map import RayMap
from mcl.raycast.skip import clearance_both

__all__ = [
    "CoarseTable",
    "build_coarse_table",
    "cast_coarse",
    "cast_coarse_many",
    "coarse_table_args",
    "coarse_table_nbytes",
    "count_coarse_rows",
]

_TWO_PI = 2.0 * math.pi
_BUILD_CHUNK_ROWS = 4096  # rows per build call of a uint8 table (built in uint16)
_Q_MAX = {np.dtype(np.uint8): 255, np.dtype(np.uint16): 65535}


@dataclass(frozen=True)
class CoarseTable:
    """Quantized exact ranges from block sample points, rows via int32 ``cell_index`` (nx, ny).

    ``cell_index[ix, iy]`` is the row of the block component holding cell (ix, iy) (-1 for
    cells without one); ``ranges_q[row, a]`` (n_rows, n_angles) uint8 or uint16 is the exact
    range from ``sample_xy_m[row]`` (n_rows, 2) at world angle ``a * 2 pi / n_angles`` in
    quanta of ``quantum_m`` (``q_max * quantum_m == max_range_m``; ``q_max``: nothing within
    ``max_range_m``).
    """

    cell_index: NDArray[np.int32]
    ranges_q: NDArray[np.unsignedinteger]
    sample_xy_m: NDArray[np.float64]
    n_angles: int
    block_cells: int
    quantum_m: float
    resolution_m: float
    origin_x_m: float
    origin_y_m: float
    max_range_m: float

    @property
    def n_rows(self) -> int:
        """Return the number of tabled sample points."""
        return int(self.ranges_q.shape[0])

    @property
    def nbytes(self) -> int:
        """Return the bytes held by the table's arrays."""
        return int(self.cell_index.nbytes + self.ranges_q.nbytes + self.sample_xy_m.nbytes)


@njit(cache=True)
def _label_blocks(free, k):  # type: ignore[no-untyped-def]
    """Return (int32 (nx, ny) row per free cell or -1, int64 (n_rows, 2) sample cells).

    Rows in block order (blocks row-major, components in scan order within a block); each
    component's sample is its cell whose centre is nearest the block's centre (first in scan
    order on ties). 4-connectivity inside the block only.
    """
    nx, ny = free.shape
    cell_index = np.full((nx, ny), -1, dtype=np.int32)
    samples = np.empty((nx * ny // (k * k) + (nx + ny) // k + 2, 2), dtype=np.int64)
    stack = np.empty((k * k, 2), dtype=np.int64)
    n_rows = 0
    half = 0.5 * k
    for bx in range(0, nx, k):
        for by in range(0, ny, k):
            cx = bx + half
            cy = by + half
            for x0 in range(bx, min(bx + k, nx)):
                for y0 in range(by, min(by + k, ny)):
                    if not free[x0, y0] or cell_index[x0, y0] >= 0:
                        continue
                    if n_rows == samples.shape[0]:
                        grown = np.empty((2 * n_rows, 2), dtype=np.int64)
                        grown[:n_rows] = samples
                        samples = grown
                    row = n_rows
                    n_rows += 1
                    cell_index[x0, y0] = row
                    stack[0, 0] = x0
                    stack[0, 1] = y0
                    top = 1
                    best = 1.0e30
                    while top > 0:
                        top -= 1
                        x = stack[top, 0]
                        y = stack[top, 1]
                        d = (x + 0.5 - cx) ** 2 + (y + 0.5 - cy) ** 2
                        sx = samples[row, 0]
                        if d < best or (
                            d == best and (x < sx or (x == sx and y < samples[row, 1]))
                        ):
                            best = d
                            samples[row, 0] = x
                            samples[row, 1] = y
                        for m in range(4):
                            px = x + (1 if m == 0 else (-1 if m == 1 else 0))
                            py = y + (1 if m == 2 else (-1 if m == 3 else 0))
                            if (
                                bx <= px < min(bx + k, nx)
                                and by <= py < min(by + k, ny)
                                and free[px, py]
                                and cell_index[px, py] < 0
                            ):
                                cell_index[px, py] = row
                                stack[top, 0] = px
                                stack[top, 1] = py
                                top += 1
    return cell_index, samples[:n_rows].copy()


@njit(cache=True, fastmath=_FM, parallel=True)
def _build_kernel(occupied, codes, res, ox, oy, xy_m, n_angles, max_range_m, quantum_m, q_top, out):  # type: ignore[no-untyped-def]
    """Fill uint16 ``out`` (n, n_angles) with quantized exact ranges from (n, 2) ``xy_m``.

    The casts of :func:`mcl.raycast.exact._exact_fan` on ``codes`` (``clearance_both`` of
    ``occupied``; the scalar exact caster where a point does not map to a free cell), after
    Amanatides & Woo (1987): a range is ``round(r / quantum_m)``, ``q_top`` where nothing is
    within ``max_range_m``.
    """
    nx, ny = occupied.shape
    flat = occupied.reshape(nx * ny)
    flat_t = np.ascontiguousarray(occupied.T).reshape(nx * ny)  # the scalar caster's
    n = xy_m.shape[0]
    step = _TWO_PI / n_angles
    ca = np.empty(n_angles)
    sa = np.empty(n_angles)
    for a in range(n_angles):
        ca[a] = math.cos(a * step)
        sa[a] = math.sin(a * step)
    inv_res = 1.0 / res
    max_t = max_range_m * inv_res
    inv_q = 1.0 / quantum_m
    for c in prange((n + _FAN_CHUNK - 1) // _FAN_CHUNK):
        ints = np.empty((_FAN_INTS, n_angles), dtype=np.int64)
        flts = np.empty((4, n_angles))
        ts = np.empty(n_angles)
        for i in range(c * _FAN_CHUNK, min(n, (c + 1) * _FAN_CHUNK)):
            x = xy_m[i, 0]
            y = xy_m[i, 1]
            fx = (x - ox) * inv_res
            fy = (y - oy) * inv_res
            ix = math.floor(fx)
            iy = math.floor(fy)
            if not (0 <= ix < nx and 0 <= iy < ny) or flat[ix * ny + iy] != 0:
                for a in range(n_angles):
                    r = _exact_dir(
                        flat, flat_t, nx, ny, inv_res, res, ox, oy, x, y, ca[a], sa[a],
                        max_range_m,
                    )  # fmt: skip
                    ts[a] = r * inv_res if r < max_range_m else -1.0
            else:
                _exact_fan(codes, nx, ny, fx, fy, ix, iy, ca, sa, max_t, ints, flts, ts)
            for a in range(n_angles):
                q = int(ts[a] * res * inv_q + 0.5) if ts[a] >= 0.0 else q_top
                out[i, a] = q if q < q_top else q_top


def build_coarse_table(
    ray_map: RayMap,
    free: NDArray[np.bool_],
    n_angles: int,
    max_range_m: float,
    block_cells: int = 4,
    dtype: type[np.unsignedinteger] = np.uint8,
) -> CoarseTable:
    """Return a CoarseTable of ``free`` (nx, ny) cells' blocks of ``block_cells`` squared cells.

    ``free`` cells must be free on ``ray_map`` (the ray map of the same grid's free mask).
    """
    if free.shape != ray_map.occupied.shape:
        raise ValueError(f"free mask shape {free.shape} != map shape {ray_map.occupied.shape}")
    if n_angles < 1:
        raise ValueError(f"n_angles must be >= 1, got {n_angles}")
    if not (math.isfinite(max_range_m) and max_range_m > 0.0):
        raise ValueError(f"max_range_m must be finite and > 0, got {max_range_m}")
    if block_cells < 1:
        raise ValueError(f"block_cells must be >= 1, got {block_cells}")
    if np.dtype(dtype) not in _Q_MAX:
        raise ValueError(f"dtype must be uint8 or uint16, got {np.dtype(dtype)}")
    occupied = np.ascontiguousarray(ray_map.occupied, dtype=np.uint8)
    if (occupied[free] != 0).any():
        raise ValueError("free mask marks cells that are occupied on the ray map")
    cell_index, cells = _label_blocks(np.ascontiguousarray(free), int(block_cells))
    res = float(ray_map.resolution_m)
    q_max = _Q_MAX[np.dtype(dtype)]
    quantum_m = float(max_range_m) / q_max
    ox, oy = float(ray_map.origin_x_m), float(ray_map.origin_y_m)
    sample_xy_m = np.ascontiguousarray(
        np.stack([ox + (cells[:, 0] + 0.5) * res, oy + (cells[:, 1] + 0.5) * res], 1)
    )
    out = np.empty((cells.shape[0], int(n_angles)), dtype=dtype)
    codes = clearance_both(occupied)
    # One compiled kernel for both types: a uint8 table is built in uint16 chunks.
    wide = out.dtype == np.uint16
    n = out.shape[0]
    chunk = max(1, n if wide else _BUILD_CHUNK_ROWS)
    for r0 in range(0, n, chunk):
        r1 = min(n, r0 + chunk)
        part = out[r0:r1] if wide else np.empty((r1 - r0, int(n_angles)), np.uint16)
        _build_kernel(
            occupied, codes, res, ox, oy, sample_xy_m[r0:r1], int(n_angles), float(max_range_m),
            quantum_m, q_max, part,
        )  # fmt: skip
        if not wide:
            out[r0:r1] = part
    return CoarseTable(
        cell_index=cell_index,
        ranges_q=out,
        sample_xy_m=sample_xy_m,
        n_angles=int(n_angles),
        block_cells=int(block_cells),
        quantum_m=quantum_m,
        resolution_m=res,
        origin_x_m=ox,
        origin_y_m=oy,
        max_range_m=float(max_range_m),
    )


def count_coarse_rows(free: NDArray[np.bool_], block_cells: int) -> int:
    """Return the rows a coarse table of (nx, ny) ``free`` with ``block_cells`` blocks holds."""
    _, cells = _label_blocks(np.ascontiguousarray(free), int(block_cells))
    return int(cells.shape[0])


def coarse_table_nbytes(
    n_rows: int,
    n_angles: int,
    shape: tuple[int, int],
    dtype: type[np.unsignedinteger] = np.uint8,
    neighbours: bool = False,
) -> int:
    """Return the bytes of a coarse table of ``n_rows`` x ``n_angles`` on an ``shape`` map.

    ``neighbours``: with the int32 (n_rows, 8) neighbour rows of
    :func:`mcl.raycast.coarse_neighbours.coarse_neighbour_rows`.
    """
    item = np.dtype(dtype).itemsize
    per_row = int(n_angles) * item + 16 + (32 if neighbours else 0)
    return int(n_rows) * per_row + int(shape[0]) * int(shape[1]) * 4


def coarse_table_args(t: CoarseTable) -> tuple[object, ...]:
    """Return the map arguments of :func:`cast_coarse_many` for ``t``."""
    return (
        t.cell_index, t.ranges_q, t.sample_xy_m, t.n_angles, t.quantum_m, t.max_range_m,
        t.resolution_m, t.origin_x_m, t.origin_y_m,
    )  # fmt: skip


_PREFETCH_AHEAD = 2  # poses: fetch a later pose's table row while reading this one's


@njit(cache=True, fastmath=_FM, parallel=True)
def cast_coarse_many(  # type: ignore[no-untyped-def]
    cell_index, ranges_q, sample_xy_m, n_angles, quantum_m, table_max_range_m,
    resolution_m, origin_x_m, origin_y_m, poses, beam_angles_rad, max_range_m,
):  # fmt: skip
    """Return float32 (N, B) ranges for (N, 3) poses from a coarse table, B beams rel. theta.

    Per beam: the sample's range at the nearest bin minus the pose's offset from the sample
    along the beam's direction, in [0, max_range_m]; a saturated entry (nothing within the
    table's range) stays the table's range. 0.0 for in-map poses whose cell has no row (an
    obstacle), ``max_range_m`` for poses off the map. Rows are found first, then read with a
    later pose's row prefetched (as :func:`mcl.raycast.table.cast_table_many`).
    """
    nx, ny = cell_index.shape
    n = poses.shape[0]
    nb = beam_angles_rad.shape[0]
    out = np.empty((n, nb), dtype=np.float32)
    per_rad = n_angles / _TWO_PI
    inv_res = 1.0 / resolution_m
    cap = np.float32(max_range_m)
    top = np.float32(min(table_max_range_m, max_range_m))
    q_top = round(table_max_range_m / quantum_m)
    quantum = np.float32(quantum_m)
    flat = ranges_q.reshape(ranges_q.size)
    beam_bins = beam_angles_rad * per_rad  # fractional bins relative to the pose
    cb = np.cos(beam_angles_rad).astype(np.float32)
    sb = np.sin(beam_angles_rad).astype(np.float32)
    small = True  # every beam within one turn: bins need at most one wrap down, two up
    lo = 0.0
    hi = 0.0
    for b in range(nb):
        small = small and -n_angles < beam_bins[b] < n_angles
        lo = min(lo, beam_bins[b]) if b > 0 else beam_bins[b]
        hi = max(hi, beam_bins[b]) if b > 0 else beam_bins[b]
    if not small:  # reduce to [0, n_angles): then one wrap down at most
        for b in range(nb):
            beam_bins[b] = beam_bins[b] - math.floor(beam_bins[b] / n_angles) * n_angles
        lo = 0.0
        hi = n_angles - 1.0
    span = min(int(hi - lo) + 2, n_angles - 1)
    first_off = int(math.floor(lo))
    rows = np.empty(n, dtype=np.int64)
    pose_bin = np.empty(n)
    for i in prange(n):
        fx = (poses[i, 0] - origin_x_m) * inv_res
        fy = (poses[i, 1] - origin_y_m) * inv_res
        th = poses[i, 2] * per_rad
        row = -2  # off the map, or not finite
        if 0.0 <= fx < nx and 0.0 <= fy < ny and math.isfinite(th):
            row = cell_index[int(fx), int(fy)]
        rows[i] = row
        pose_bin[i] = th - math.floor(th / n_angles) * n_angles if row != -2 else 0.0
    for i in prange(n):
        ahead = i + _PREFETCH_AHEAD
        if ahead < n and rows[ahead] >= 0:
            f = int(pose_bin[ahead]) + first_off
            f = f + n_angles if f < 0 else f
            f = f - n_angles if f >= n_angles else f
            prefetch_bins(flat, rows[ahead] * n_angles, f, span, n_angles)
        row = rows[i]
        if row < 0:
            v = cap if row == -2 else np.float32(0.0)
            for b in range(nb):
                out[i, b] = v
            continue
        # Offset p - s dotted with the beam's world direction u = R(theta) (cb, sb):
        # (p - s) . u = ca * cb + cs * sb.
        dx = poses[i, 0] - sample_xy_m[row, 0]
        dy = poses[i, 1] - sample_xy_m[row, 1]
        ct = math.cos(poses[i, 2])
        st = math.sin(poses[i, 2])
        ca = np.float32(dx * ct + dy * st)
        cs = np.float32(dy * ct - dx * st)
        base = row * n_angles
        th = pose_bin[i]
        for b in range(nb):
            a = math.floor(th + beam_bins[b] + 0.5)  # in [-n_angles, 2 n_angles]
            a = a + n_angles if a < 0 else a
            a = a - n_angles if a >= n_angles else a
            a = a - n_angles if a >= n_angles else a
            q = flat[base + a]
            r = np.float32(q) * quantum - (ca * cb[b] + cs * sb[b])
            r = top if q >= q_top else r
            r = r if r > 0.0 else np.float32(0.0)
            out[i, b] = r if r < cap else cap
    return out


def cast_coarse(
    t: CoarseTable,
    poses: ArrayLike,
    beam_angles_rad: ArrayLike,
    max_range_m: float,
) -> NDArray[np.float32]:
    """Return float32 (N, B) ranges of ``t`` for (N, 3) poses and (B,) beams (rel. theta)."""
    p = np.ascontiguousarray(poses, dtype=np.float64)
    if p.ndim != 2 or p.shape[1] != 3:
        raise ValueError(f"poses must have shape (N, 3), got {p.shape}")
    b = np.ascontiguousarray(beam_angles_rad, dtype=np.float64).reshape(-1)
    out: NDArray[np.float32] = cast_coarse_many(*coarse_table_args(t), p, b, float(max_range_m))  # type: ignore[call-arg]
    return out
