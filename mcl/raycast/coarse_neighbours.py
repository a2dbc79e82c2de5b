"""Coarse range table queries that pick, per beam, the sample nearest the beam's line.

A :class:`~mcl.raycast.coarse_table.CoarseTable` answers from the sample of the pose's own
block, with the along-ray offset corrected; what is left is the offset across the ray. Here
each row also lists the samples of the 8 neighbouring blocks (the rows of the cells one block
away from its sample in x, y and diagonally) that its sample sees along a free straight
segment (Amanatides & Woo 1987 traversal of the occupied mask; :func:`coarse_neighbour_rows`,
built once per table), and each beam reads the candidate (own sample or a listed neighbour)
whose distance across the beam's line is smallest, corrected along the ray as in
:func:`mcl.raycast.coarse_table.cast_coarse_many`. Lookup after Walsh and Karaman (ICRA 2018).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, prange
from numpy.typing import ArrayLike, NDArray

from mcl.raycast.coarse_table import CoarseTable
from mcl.raycast.prefetch import prefetch_bins
from mcl.raycast.ray_map import KERNEL_FASTMATH as _FM

__all__ = [
    "cast_coarse_nbr",
    "cast_coarse_nbr_many",
    "coarse_nbr_args",
    "coarse_neighbour_rows",
]

_TWO_PI = 2.0 * math.pi
_N_NBR = 8  # neighbouring blocks
_N_CAND = 9  # the own block and its 8 neighbours
_CHUNK = 16  # poses per task of the lookup pass: scratch per task
_PREFETCH_AHEAD = 2  # poses: fetch a later pose's candidate rows while reading this one's


@njit(cache=True, inline="always")
def _visible(occupied, ix, iy, ex, ey):  # type: ignore[no-untyped-def]
    """Return True if the segment between the centres of cells (ix, iy) and (ex, ey) touches no
    occupied cell, the start cell excepted (both cells in the map).

    Amanatides & Woo (1987) traversal in exact integer arithmetic (centre to centre: the
    next x edge is crossed at t = (2 kx + 1) / (2 dx), the next y edge at (2 ky + 1) / (2 dy));
    where the segment passes through a cell corner, both cells beside the corner count.
    """
    dx = abs(ex - ix)
    dy = abs(ey - iy)
    sx = 1 if ex > ix else -1
    sy = 1 if ey > iy else -1
    x = ix
    y = iy
    kx = 0
    ky = 0
    while kx < dx or ky < dy:
        lhs = (2 * kx + 1) * dy  # compares the x edge's t with the y edge's
        rhs = (2 * ky + 1) * dx
        if ky >= dy or (kx < dx and lhs < rhs):
            x += sx
            kx += 1
        elif kx >= dx or lhs > rhs:
            y += sy
            ky += 1
        else:  # through a corner
            if occupied[x + sx, y] != 0 or occupied[x, y + sy] != 0:
                return False
            x += sx
            y += sy
            kx += 1
            ky += 1
        if occupied[x, y] != 0:
            return False
    return True


@njit(cache=True, parallel=True)
def _neighbour_rows_kernel(occupied, cell_index, sample_xy_m, k, res, ox, oy):  # type: ignore[no-untyped-def]
    """Return int32 (n_rows, 8): per row the distinct visible neighbour rows, then -1."""
    nx, ny = cell_index.shape
    n = sample_xy_m.shape[0]
    out = np.full((n, _N_NBR), -1, dtype=np.int32)
    for r in prange(n):
        fx = (sample_xy_m[r, 0] - ox) / res
        fy = (sample_xy_m[r, 1] - oy) / res
        ix = int(math.floor(fx))
        iy = int(math.floor(fy))
        m = 0
        for j in range(9):
            cx = ix + ((j // 3) - 1) * k
            cy = iy + ((j % 3) - 1) * k
            if j == 4 or not (0 <= cx < nx and 0 <= cy < ny):
                continue
            row = cell_index[cx, cy]
            if row < 0 or row == r:
                continue
            seen = False
            for q in range(m):
                seen = seen or out[r, q] == row
            if seen:
                continue
            ex = int(math.floor((sample_xy_m[row, 0] - ox) / res))
            ey = int(math.floor((sample_xy_m[row, 1] - oy) / res))
            if _visible(occupied, ix, iy, ex, ey):
                out[r, m] = row
                m += 1
    return out


def coarse_neighbour_rows(t: CoarseTable, occupied: NDArray[np.uint8]) -> NDArray[np.int32]:
    """Return int32 (n_rows, 8): each row's visible neighbour-block rows (then -1) on ``occupied``.

    ``occupied`` uint8 (nx, ny) is the ray map the table was built on.
    """
    if occupied.shape != t.cell_index.shape:
        raise ValueError(f"occupied shape {occupied.shape} != table shape {t.cell_index.shape}")
    out: NDArray[np.int32] = _neighbour_rows_kernel(
        np.ascontiguousarray(occupied, dtype=np.uint8), t.cell_index, t.sample_xy_m,
        t.block_cells, t.resolution_m, t.origin_x_m, t.origin_y_m,
    )  # fmt: skip
    return out


@njit(cache=True, fastmath=_FM, parallel=True)
def cast_coarse_nbr_many(  # type: ignore[no-untyped-def]
    nbr_rows, cell_index, ranges_q, sample_xy_m, n_angles, quantum_m, table_max_range_m,
    resolution_m, origin_x_m, origin_y_m, poses, beam_angles_rad, max_range_m,
):  # fmt: skip
    """Return float32 (N, B) ranges for (N, 3) poses, B beams rel. theta, from a coarse table.

    Candidates of a pose: its own row's sample and the samples of that row's ``nbr_rows``
    (int32 (n_rows, 8), -1 padded: :func:`coarse_neighbour_rows`); per beam the candidate with
    the smallest distance across the beam's line (the first on ties, own first), its range
    at the nearest bin minus the along-ray offset, in [0, max_range_m]; a saturated entry
    stays the table's range. 0.0 for in-map poses whose cell has no row (an obstacle),
    ``max_range_m`` off the map or not finite.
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
    beam_bins = np.empty(nb)
    for b in range(nb):  # relative bins reduced to [0, n_angles): one wrap down at most
        rb = beam_angles_rad[b] * per_rad
        beam_bins[b] = rb - math.floor(rb / n_angles) * n_angles
    cb = np.cos(beam_angles_rad).astype(np.float32)
    sb = np.sin(beam_angles_rad).astype(np.float32)
    small = True  # relative bins for the prefetch span (the lookups reduce them below)
    lo = 0.0
    hi = 0.0
    for b in range(nb):
        rb = beam_angles_rad[b] * per_rad
        small = small and -n_angles < rb < n_angles
        lo = min(lo, rb) if b > 0 else rb
        hi = max(hi, rb) if b > 0 else rb
    span = min(int(hi - lo) + 2, n_angles - 1) if small else n_angles - 1
    first_off = int(math.floor(lo)) if small else 0
    # Pass 1: per pose its candidates (own row first): offsets p - s in the pose's frame
    # (A along theta, B across) and rows; n_cand -1 off the map (or not finite), 0 in an
    # obstacle.
    cand_a = np.empty((n, _N_CAND), dtype=np.float32)
    cand_b = np.empty((n, _N_CAND), dtype=np.float32)
    cand_row = np.empty((n, _N_CAND), dtype=np.int64)
    n_cand = np.empty(n, dtype=np.int64)
    pose_bin = np.empty(n)
    for i in prange(n):
        fx = (poses[i, 0] - origin_x_m) * inv_res
        fy = (poses[i, 1] - origin_y_m) * inv_res
        th = poses[i, 2] * per_rad
        pose_bin[i] = 0.0
        n_cand[i] = -1
        if not (0.0 <= fx < nx and 0.0 <= fy < ny and math.isfinite(th)):
            continue
        pose_bin[i] = th - math.floor(th / n_angles) * n_angles
        own = cell_index[int(fx), int(fy)]
        n_cand[i] = 0
        if own < 0:
            continue
        ct = math.cos(poses[i, 2])
        st = math.sin(poses[i, 2])
        m = 0
        for j in range(-1, _N_NBR):
            row = own if j < 0 else nbr_rows[own, j]
            if row < 0:
                break
            dx = poses[i, 0] - sample_xy_m[row, 0]
            dy = poses[i, 1] - sample_xy_m[row, 1]
            cand_a[i, m] = np.float32(dx * ct + dy * st)
            cand_b[i, m] = np.float32(dy * ct - dx * st)
            cand_row[i, m] = row
            m += 1
        n_cand[i] = m
    # Pass 2: per beam the candidate nearest its line, then the lookups; a later pose's
    # candidate rows are prefetched (random rows of a large table otherwise stall on memory).
    for c in prange((n + _CHUNK - 1) // _CHUNK):
        best = np.empty(nb, dtype=np.float32)
        along = np.empty(nb, dtype=np.float32)
        base = np.empty(nb, dtype=np.int64)
        abin = np.empty(nb, dtype=np.int64)
        for i in range(c * _CHUNK, min(n, (c + 1) * _CHUNK)):
            ahead = i + _PREFETCH_AHEAD
            if ahead < n and n_cand[ahead] > 0:
                f = int(pose_bin[ahead]) + first_off
                f = f + n_angles if f < 0 else f
                f = f - n_angles if f >= n_angles else f
                for j in range(n_cand[ahead]):
                    prefetch_bins(flat, cand_row[ahead, j] * n_angles, f, span, n_angles)
            m = n_cand[i]
            if m <= 0:
                v = cap if m < 0 else np.float32(0.0)
                for b in range(nb):
                    out[i, b] = v
                continue
            pb = pose_bin[i]
            a0 = cand_a[i, 0]
            b0 = cand_b[i, 0]
            base0 = cand_row[i, 0] * n_angles
            for b in range(nb):
                a = math.floor(pb + beam_bins[b] + 0.5)  # in [0, 2 n_angles]
                a = a - n_angles if a >= n_angles else a
                a = a - n_angles if a >= n_angles else a
                abin[b] = a
                base[b] = base0
                best[b] = abs(a0 * sb[b] - b0 * cb[b])
                along[b] = a0 * cb[b] + b0 * sb[b]
            for j in range(1, m):
                ca = cand_a[i, j]
                cs = cand_b[i, j]
                cbase = cand_row[i, j] * n_angles
                for b in range(nb):  # branch-free selects: the loop vectorizes
                    perp = abs(ca * sb[b] - cs * cb[b])
                    take = perp < best[b]
                    best[b] = perp if take else best[b]
                    along[b] = (ca * cb[b] + cs * sb[b]) if take else along[b]
                    base[b] = cbase if take else base[b]
            for b in range(nb):
                q = flat[base[b] + abin[b]]
                r = np.float32(q) * quantum - along[b]
                r = top if q >= q_top else r
                r = r if r > 0.0 else np.float32(0.0)
                out[i, b] = r if r < cap else cap
    return out


def coarse_nbr_args(t: CoarseTable, nbr_rows: NDArray[np.int32]) -> tuple[object, ...]:
    """Return the map arguments of :func:`cast_coarse_nbr_many` for ``t`` and its neighbours."""
    if nbr_rows.shape != (t.n_rows, _N_NBR) or nbr_rows.dtype != np.int32:
        raise ValueError(f"nbr_rows must be int32 ({t.n_rows}, {_N_NBR}), got {nbr_rows.shape}")
    return (
        nbr_rows, t.cell_index, t.ranges_q, t.sample_xy_m, t.n_angles, t.quantum_m,
        t.max_range_m, t.resolution_m, t.origin_x_m, t.origin_y_m,
    )  # fmt: skip


def cast_coarse_nbr(
    t: CoarseTable,
    nbr_rows: NDArray[np.int32],
    poses: ArrayLike,
    beam_angles_rad: ArrayLike,
    max_range_m: float,
) -> NDArray[np.float32]:
    """Return float32 (N, B) neighbour-choice ranges of ``t`` for (N, 3) poses, (B,) beams."""
    p = np.ascontiguousarray(poses, dtype=np.float64)
    if p.ndim != 2 or p.shape[1] != 3:
        raise ValueError(f"poses must have shape (N, 3), got {p.shape}")
    b = np.ascontiguousarray(beam_angles_rad, dtype=np.float64).reshape(-1)
    args = coarse_nbr_args(t, nbr_rows)
    out: NDArray[np.float32] = cast_coarse_nbr_many(*args, p, b, float(max_range_m))  # type: ignore[call-arg]
    return out
