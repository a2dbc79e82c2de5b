"""Compressed directional distance transform (CDDT) and its pruned form (PCDDT).

After Walsh and Karaman, "CDDT: Fast Approximate 2D Ray Casting for Accelerated
Localization" (ICRA 2018). For each of ``n_angles`` world directions ``d = (cos a, sin a)``
the map is seen along a rotated frame: ``z = p . d`` (along the ray) and ``w = p . n``
(across it, ``n = (-sin a, cos a)``), both in cells. The ``w`` axis is cut into rows one cell
wide; each row keeps the sorted ``z`` at which a ray along ``d`` through the row's centre
line enters each obstacle cell whose projection overlaps the row. A query snaps the ray's
angle to the nearest bin and its ``w`` to the row, then binary-searches the row for the
first entry at or beyond its own ``z``: the range is the difference.

Only obstacle cells with a non-obstacle 4-neighbour (or the map's edge) are stored: a ray
from free space enters an obstacle through such a cell. The pruned form (PCDDT) also drops
every entry that no ray from free space can reach first: the point just before the entry,
on three lines across the row, lies in another obstacle cell. Entries are uint16 quanta of
``1 / z_scale`` cell. Cost follows the map's walls, not its area.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from numba import njit, prange
from numpy.typing import NDArray

from mcl.raycast.prefetch import prefetch
from mcl.raycast.ray_map import KERNEL_FASTMATH as _FM
from mcl.raycast.ray_map import RayMap

__all__ = [
    "Cddt",
    "build_cddt",
    "cast_cddt_many",
    "cddt_args",
    "cddt_nbytes",
    "edge_cells",
    "estimate_cddt_nbytes",
    "z_scale_for",
]

_TWO_PI = 2.0 * math.pi
_MAX_Q = 65_000  # largest z quantum (uint16 with headroom)
_DELTA = 0.01  # cells before an entry probed by the pruning test
_EPS = 1e-9  # cells: overlaps and directions below this are rounding
_MEAN_ROWS_PER_CELL = 2.3  # rows a cell's projection overlaps, on average over angles


@dataclass(frozen=True)
class Cddt:
    """A (P)CDDT: per (angle bin, row) sorted uint16 entry quanta in one CSR array.

    ``offsets`` int32 (n_angles * n_rows + 1,): row ``(a, r)`` is
    ``z_q[offsets[a * n_rows + r] : offsets[a * n_rows + r + 1]]``, entry quanta of
    ``1 / z_scale`` cell from ``z_min[a]``; row ``r`` spans ``w`` in
    ``[w_min[a] + r, w_min[a] + r + 1)`` cells. ``cos_a``, ``sin_a`` (n_angles,) are the bin
    directions; ``occupied`` uint8 (nx, ny) answers starts inside an obstacle (range 0).
    """

    offsets: NDArray[np.int32]
    z_q: NDArray[np.uint16]
    z_min: NDArray[np.float64]
    w_min: NDArray[np.float64]
    cos_a: NDArray[np.float64]
    sin_a: NDArray[np.float64]
    n_rows: int
    z_scale: float
    occupied: NDArray[np.uint8]
    resolution_m: float
    origin_x_m: float
    origin_y_m: float
    pruned: bool

    @property
    def n_angles(self) -> int:
        """Return the number of angle bins over the full turn."""
        return int(self.cos_a.shape[0])

    @property
    def nbytes(self) -> int:
        """Return the bytes held by the structure's arrays (the occupied mask included)."""
        arrays = (self.offsets, self.z_q, self.z_min, self.w_min, self.cos_a, self.sin_a)
        return int(sum(a.nbytes for a in arrays) + self.occupied.nbytes)


def edge_cells(occupied: NDArray[np.uint8]) -> NDArray[np.bool_]:
    """Return bool (nx, ny): obstacle cells with a free 4-neighbour or on the map's edge."""
    occ = occupied != 0
    pad = np.pad(occ, 1, constant_values=False)  # outside the map is free
    inner = pad[:-2, 1:-1] & pad[2:, 1:-1] & pad[1:-1, :-2] & pad[1:-1, 2:]
    out: NDArray[np.bool_] = occ & ~inner
    return out


def _frame(nx: int, ny: int, n_angles: int) -> tuple[NDArray[np.float64], ...]:
    """Return cos, sin, z_min, w_min (n_angles,) and [n_rows] of the rotated frames."""
    a = np.arange(n_angles) * (_TWO_PI / n_angles)
    c, s = np.cos(a), np.sin(a)
    c[np.abs(c) < _EPS] = 0.0  # axis directions exactly
    s[np.abs(s) < _EPS] = 0.0
    cx = np.array([0.0, nx, 0.0, nx])
    cy = np.array([0.0, 0.0, ny, ny])
    z = cx[None, :] * c[:, None] + cy[None, :] * s[:, None]
    w = -cx[None, :] * s[:, None] + cy[None, :] * c[:, None]
    z_min = np.floor(z.min(axis=1)) - 1.0
    w_min = np.floor(w.min(axis=1)) - 1.0
    n_rows = int(np.max(np.ceil(w.max(axis=1) - w_min))) + 2
    return c, s, z_min, w_min, np.array([n_rows], dtype=np.float64)


def z_scale_for(nx: int, ny: int) -> float:
    """Return the z quanta per cell that keep every entry of an (nx, ny) map in uint16."""
    span = math.hypot(nx, ny) + 4.0
    scale = min(64.0, math.floor(_MAX_Q / span))
    if scale < 1.0:
        raise ValueError(f"map of {nx} x {ny} cells is too large for uint16 CDDT entries")
    return float(scale)


@njit(cache=True, fastmath=_FM, inline="always")
def _entry_t(ix, iy, c, s, ic, is_, w):  # type: ignore[no-untyped-def]
    """Return z (cells) where the line {z d + w n} enters square [ix, ix+1] x [iy, iy+1].

    ``ic``, ``is_``: 1 / cos and 1 / sin of the direction (0.0 where that component is 0).
    """
    lo_x = -1e300
    lo_y = -1e300
    if ic != 0.0:
        t1 = (ix + w * s) * ic
        lo_x = min(t1, t1 + ic)
    if is_ != 0.0:
        t1 = (iy - w * c) * is_
        lo_y = min(t1, t1 + is_)
    return max(lo_x, lo_y)


@njit(cache=True, fastmath=_FM, inline="always")
def _reached(free_nb, ix, iy, c, s, ic, is_, w):  # type: ignore[no-untyped-def]
    """Return whether the point just before the entry into (ix, iy) on line w is not occupied.

    ``free_nb``: the cell's 3 x 3 neighbourhood, bit (dx + 1) * 3 + (dy + 1) set where free.
    """
    t = _entry_t(ix, iy, c, s, ic, is_, w) - _DELTA
    dx = int(math.floor(t * c - w * s)) - ix
    dy = int(math.floor(t * s + w * c)) - iy
    dx = min(max(dx, -1), 1)
    dy = min(max(dy, -1), 1)
    return (free_nb >> ((dx + 1) * 3 + (dy + 1))) & 1 != 0


@njit(cache=True, fastmath=_FM)
def _free_neighbours(occupied, ex, ey):  # type: ignore[no-untyped-def]
    """Return int64 (n,) 3 x 3 free-neighbour bit masks of cells (ex, ey) (off the map: free)."""
    nx, ny = occupied.shape
    out = np.zeros(ex.shape[0], dtype=np.int64)
    for k in range(ex.shape[0]):
        m = 0
        for dx in range(-1, 2):
            for dy in range(-1, 2):
                px = ex[k] + dx
                py = ey[k] + dy
                inside = 0 <= px < nx and 0 <= py < ny
                if not inside or occupied[px, py] == 0:
                    m |= 1 << ((dx + 1) * 3 + (dy + 1))
        out[k] = m
    return out


@njit(cache=True, fastmath=_FM, inline="always")
def _sort_small(z_q, lo, hi):  # type: ignore[no-untyped-def]
    """Sort ``z_q[lo:hi]`` in place: insertion sort for short rows, else np.sort."""
    if hi - lo > 48:
        z_q[lo:hi] = np.sort(z_q[lo:hi])
        return
    for i in range(lo + 1, hi):
        v = z_q[i]
        j = i - 1
        while j >= lo and z_q[j] > v:
            z_q[j + 1] = z_q[j]
            j -= 1
        z_q[j + 1] = v


@njit(cache=True, fastmath=_FM, parallel=True)
def _build_kernel(  # type: ignore[no-untyped-def]
    free_nb, ex, ey, cos_a, sin_a, z_min, w_min, n_rows, z_scale, pruned, counts, offsets, z_q,
    fill,
):  # fmt: skip
    """Count (``fill`` False: into ``counts`` (n_angles, n_rows)) or write and sort the entries.

    With ``fill`` the entries go to ``z_q`` at ``offsets`` (CSR over (angle, row)) and each
    row is sorted. Parallel over angle bins (each bin's rows are its own).
    """
    n_angles = cos_a.shape[0]
    n_cells = ex.shape[0]
    for a in prange(n_angles):
        c = cos_a[a]
        s = sin_a[a]
        ic = 1.0 / c if c != 0.0 else 0.0
        is_ = 1.0 / s if s != 0.0 else 0.0
        w_lo0 = min(0.0, -s) + min(0.0, c)
        w_hi0 = max(0.0, -s) + max(0.0, c)
        cursor = np.zeros(n_rows, dtype=np.int64)
        base = a * n_rows
        # A ray along d enters a cell from its neighbours at (sx, 0), (0, sy), (sx, sy): if all
        # of them are free every entry is reached, if none is, none is.
        sx = -1 if c > 0.0 else (1 if c < 0.0 else 0)
        sy = -1 if s > 0.0 else (1 if s < 0.0 else 0)
        behind = (1 << ((sx + 1) * 3 + 1)) | (1 << (4 + sy)) | (1 << ((sx + 1) * 3 + sy + 1))
        behind &= ~(1 << 4)  # the cell itself, when sx or sy is 0
        for k in range(n_cells):
            ix = ex[k]
            iy = ey[k]
            nb = free_nb[k]
            seen = nb & behind
            if pruned and seen == 0:
                continue
            test = pruned and seen != behind
            w0 = -ix * s + iy * c
            sq_lo = w0 + w_lo0
            sq_hi = w0 + w_hi0
            # Rows the projection overlaps by more than rounding (no zero-width touches).
            r_lo = int(math.floor(sq_lo - w_min[a] + _EPS))
            r_hi = int(math.ceil(sq_hi - w_min[a] - _EPS)) - 1
            for r in range(r_lo, r_hi + 1):
                b_lo = max(w_min[a] + r, sq_lo)
                b_hi = min(w_min[a] + r + 1.0, sq_hi)
                if test:
                    span = b_hi - b_lo
                    keep = (
                        _reached(nb, ix, iy, c, s, ic, is_, b_lo + 0.05 * span)
                        or _reached(nb, ix, iy, c, s, ic, is_, b_lo + 0.5 * span)
                        or _reached(nb, ix, iy, c, s, ic, is_, b_lo + 0.95 * span)
                    )
                    if not keep:
                        continue
                if not fill:
                    counts[a, r] += 1
                    continue
                wc = min(max(w_min[a] + r + 0.5, b_lo), b_hi)
                q = (_entry_t(ix, iy, c, s, ic, is_, wc) - z_min[a]) * z_scale
                z_q[offsets[base + r] + cursor[r]] = np.uint16(int(q + 0.5))
                cursor[r] += 1
        if fill:
            for r in range(n_rows):
                _sort_small(z_q, offsets[base + r], offsets[base + r + 1])


def _count(
    occ: NDArray[np.uint8], n_angles: int, pruned: bool
) -> tuple[tuple[Any, ...], NDArray[np.int64]]:
    """Return the build's kernel arguments and its row offsets int64 (n_angles * n_rows + 1,)."""
    if n_angles < 1:
        raise ValueError(f"n_angles must be >= 1, got {n_angles}")
    nx, ny = occ.shape
    z_scale = z_scale_for(nx, ny)
    c, s, z_min, w_min, rows = _frame(nx, ny, int(n_angles))
    n_rows = int(rows[0])
    ex, ey = np.nonzero(edge_cells(occ))
    ex = ex.astype(np.int64)
    ey = ey.astype(np.int64)
    counts = np.zeros((int(n_angles), n_rows), dtype=np.int64)
    offsets = np.zeros(int(n_angles) * n_rows + 1, dtype=np.int64)
    free_nb = _free_neighbours(occ, ex, ey)
    args = (free_nb, ex, ey, c, s, z_min, w_min, n_rows, z_scale, bool(pruned), counts)
    _build_kernel(*args, offsets, np.zeros(0, dtype=np.uint16), False)
    np.cumsum(counts.reshape(-1), out=offsets[1:])
    return args, offsets


def cddt_nbytes(occupied: NDArray[np.uint8], n_angles: int, pruned: bool) -> int:
    """Return the exact bytes of a (P)CDDT (its counting pass only: about half a build)."""
    occ = np.ascontiguousarray(occupied, dtype=np.uint8)
    _, offsets = _count(occ, n_angles, pruned)
    return int(offsets[-1]) * 2 + int(offsets.size) * 4 + 4 * 8 * int(n_angles) + int(occ.nbytes)


def build_cddt(ray_map: RayMap, n_angles: int, pruned: bool = False) -> Cddt:
    """Return the (P)CDDT of ``ray_map``, ``n_angles`` bins over the turn (Walsh & Karaman 2018).

    Two parallel passes over the angle bins: count each row's entries, then write and sort.
    """
    occ = np.ascontiguousarray(ray_map.occupied, dtype=np.uint8)
    args, offsets = _count(occ, n_angles, pruned)
    if offsets[-1] >= 2**31:
        raise ValueError(f"CDDT of {int(offsets[-1])} entries exceeds int32 row offsets")
    z_q = np.empty(int(offsets[-1]), dtype=np.uint16)
    _build_kernel(*args, offsets, z_q, True)  # type: ignore[call-arg]
    c, s, z_min, w_min, n_rows, z_scale = args[3], args[4], args[5], args[6], args[7], args[8]
    return Cddt(
        offsets=offsets.astype(np.int32),  # half the cache footprint of the row lookups
        z_q=z_q, z_min=z_min, w_min=w_min, cos_a=c, sin_a=s, n_rows=int(n_rows),
        z_scale=float(z_scale), occupied=occ, resolution_m=float(ray_map.resolution_m),
        origin_x_m=float(ray_map.origin_x_m), origin_y_m=float(ray_map.origin_y_m),
        pruned=bool(pruned),
    )  # fmt: skip


def estimate_cddt_nbytes(occupied: NDArray[np.uint8], n_angles: int) -> int:
    """Return an upper estimate of an unpruned CDDT's bytes for a map, without building it."""
    nx, ny = occupied.shape
    n_edge = int(np.count_nonzero(edge_cells(occupied)))
    n_rows = int(math.hypot(nx, ny)) + 4
    entries = n_edge * n_angles * _MEAN_ROWS_PER_CELL
    return int(entries * 2 + n_angles * n_rows * 4 + nx * ny)


def cddt_args(t: Cddt) -> tuple[object, ...]:
    """Return the map arguments of :func:`cast_cddt_many` for ``t``."""
    return (
        t.offsets, t.z_q, t.z_min, t.w_min, t.cos_a, t.sin_a, t.n_rows, t.z_scale, t.occupied,
        t.resolution_m, t.origin_x_m, t.origin_y_m,
    )  # fmt: skip


@njit(cache=True, fastmath=_FM, inline="always")
def _search(z_q, lo, end, key, quantum_m, cap):  # type: ignore[no-untyped-def]
    """Return the range (m, capped) to the first entry >= ``key`` - 1/2 in ``z_q[lo:end]``.

    ``quantum_m``: metres per entry quantum (resolution / z_scale). An entry rounded to
    within half a quantum of the start still counts. Branch-free binary search: conditional
    moves keep many beams' loads in flight at once.
    """
    probe = math.ceil(key - 0.5)
    pk = int(probe) if probe > 0.0 else 0
    n = end - lo
    if n <= 0:
        return cap
    while n > 1:
        half = n >> 1
        lo = lo + half if z_q[lo + half - 1] < pk else lo
        n -= half
    if z_q[lo] < pk:
        return cap
    d = (z_q[lo] - key) * quantum_m
    d = d if d > 0.0 else 0.0
    return d if d < cap else cap


_POSE_CHUNK = 16  # poses per parallel task


@njit(cache=True, fastmath=_FM, parallel=True)
def cast_cddt_many(  # type: ignore[no-untyped-def]
    offsets, z_q, z_min, w_min, cos_a, sin_a, n_rows, z_scale, occupied, resolution_m,
    origin_x_m, origin_y_m, poses, beam_angles_rad, max_range_m,
):  # fmt: skip
    """Return float32 (N, B) (P)CDDT ranges for (N, 3) poses and (B,) beams (Walsh 2018).

    0.0 for starts inside an obstacle cell; ``max_range_m`` where no entry lies ahead. Per
    pose three passes over its beams (row index, row bounds, search), each prefetching what
    the next pass reads, so the random rows of a large structure load in parallel.
    """
    nx, ny = occupied.shape
    n = poses.shape[0]
    nb = beam_angles_rad.shape[0]
    n_angles = cos_a.shape[0]
    out = np.empty((n, nb), dtype=np.float32)
    per_rad = n_angles / _TWO_PI
    inv_res = 1.0 / resolution_m
    cap = float(max_range_m)
    quantum_m = resolution_m / z_scale
    beam_bins = np.empty(nb)
    for b in range(nb):  # beams beyond one turn either way wrap into it first
        v = beam_angles_rad[b] * per_rad
        beam_bins[b] = v - math.floor(v / n_angles) * n_angles
    for ch in prange((n + _POSE_CHUNK - 1) // _POSE_CHUNK):
        rows = np.empty(nb, dtype=np.int64)
        keys = np.empty(nb)
        los = np.empty(nb, dtype=np.int64)
        ends = np.empty(nb, dtype=np.int64)
        for i in range(ch * _POSE_CHUNK, min(n, (ch + 1) * _POSE_CHUNK)):
            fx = (poses[i, 0] - origin_x_m) * inv_res
            fy = (poses[i, 1] - origin_y_m) * inv_res
            ix = int(math.floor(fx))
            iy = int(math.floor(fy))
            if 0 <= ix < nx and 0 <= iy < ny and occupied[ix, iy] != 0:
                for b in range(nb):
                    out[i, b] = 0.0
                continue
            th = poses[i, 2] * per_rad
            th = th - math.floor(th / n_angles) * n_angles
            for b in range(nb):
                a = int(math.floor(th + beam_bins[b] + 0.5))  # in [0, 2 n_angles] (rounding)
                a = a - n_angles if a >= n_angles else a
                a = a - n_angles if a >= n_angles else a
                c = cos_a[a]
                s = sin_a[a]
                r = int(math.floor(-fx * s + fy * c - w_min[a]))
                keys[b] = (fx * c + fy * s - z_min[a]) * z_scale
                row = a * n_rows + r if 0 <= r < n_rows else -1
                rows[b] = row
                if row >= 0:
                    prefetch(offsets, row)  # type: ignore[call-arg]
            for b in range(nb):
                row = rows[b]
                if row < 0:
                    los[b] = 0
                    ends[b] = 0
                    continue
                lo = offsets[row]
                end = offsets[row + 1]
                los[b] = lo
                ends[b] = end
                if end > lo:
                    prefetch(z_q, (lo + end) >> 1)  # type: ignore[call-arg]
            for b in range(nb):
                out[i, b] = _search(z_q, los[b], ends[b], keys[b], quantum_m, cap)
    return out
