"""Empty-space skipping for the exact caster: each cell's Chebyshev clearance, both layouts.

``clearance[ix, iy]`` is the Chebyshev (chessboard) distance in cells from cell (ix, iy) to the
nearest occupied or off-map cell, capped at 255: 0 on occupied cells, 1 on free cells next to
an obstacle or the map's border, and in general every cell within Chebyshev distance
``clearance - 1`` of a free cell is free and inside the map. The exact caster reads it in place
of the occupied mask (0 = occupied) and jumps over that many columns at once, as the proximity
clouds of Cohen & Sheffer (1994, "Proximity clouds: an acceleration technique for 3D grid
traversal", The Visual Computer 11). Computed with the two-pass chamfer of Rosenfeld & Pfaltz
(1966, "Sequential operations in digital picture processing", J. ACM 13), exact for the
chessboard metric with unit weights.
"""

from __future__ import annotations

import numpy as np
from numba import njit

__all__ = ["CLEARANCE_MAX", "chebyshev_clearance", "clearance_both", "unit_clearance_both"]

CLEARANCE_MAX = 255  # uint8 cap of the clearance (cells)


@njit(cache=True)
def chebyshev_clearance(occupied):  # type: ignore[no-untyped-def]
    """Return uint8 (nx, ny) Chebyshev cells to the nearest occupied/off-map cell, capped at 255.

    ``occupied`` uint8 (nx, ny), nonzero where a ray stops. Two-pass 8-neighbour chamfer with
    unit weights (Rosenfeld & Pfaltz 1966); cells off the map count as occupied.
    """
    nx, ny = occupied.shape
    d = np.empty((nx, ny), dtype=np.uint8)
    top = CLEARANCE_MAX
    for i in range(nx):  # forward: neighbours (i-1, j-1..j+1) and (i, j-1)
        for j in range(ny):
            if occupied[i, j] != 0:
                d[i, j] = 0
                continue
            if i == 0 or j == 0 or j == ny - 1:
                d[i, j] = 1
                continue
            m = min(min(d[i - 1, j - 1], d[i - 1, j]), min(d[i - 1, j + 1], d[i, j - 1]))
            d[i, j] = m + 1 if m < top else top
    for i in range(nx - 1, -1, -1):  # backward: neighbours (i+1, j-1..j+1) and (i, j+1)
        for j in range(ny - 1, -1, -1):
            if d[i, j] <= 1:
                continue
            if i == nx - 1:
                d[i, j] = 1
                continue
            m = min(min(d[i + 1, j - 1], d[i + 1, j]), min(d[i + 1, j + 1], d[i, j + 1]))
            if m + 1 < d[i, j]:
                d[i, j] = m + 1
    return d


@njit(cache=True)
def clearance_both(occupied):  # type: ignore[no-untyped-def]
    """Return uint8 (2 nx ny,): the C-order (nx, ny) clearance, then that of the transpose.

    The layout of the exact fan's map (:func:`mcl.raycast.exact._exact_fan`): the second half
    is the clearance of ``occupied.T`` (the metric is symmetric), so that the traversal's minor
    axis is always the contiguous one.
    """
    nx, ny = occupied.shape
    d = chebyshev_clearance(occupied)
    out = np.empty(2 * nx * ny, dtype=np.uint8)
    n = nx * ny
    for i in range(nx):
        for j in range(ny):
            out[i * ny + j] = d[i, j]
    for j in range(ny):
        for i in range(nx):
            out[n + j * nx + i] = d[i, j]
    return out


@njit(cache=True)
def unit_clearance_both(occupied):  # type: ignore[no-untyped-def]
    """Return uint8 (2 nx ny,): 1 on free cells, 0 on occupied ones, laid out as clearance_both.

    A clearance of 1 claims nothing beyond the cell itself: the exact fan steps every column
    on these codes, with the same results, and they cost a copy to prepare (for few rays).
    """
    nx, ny = occupied.shape
    out = np.empty(2 * nx * ny, dtype=np.uint8)
    n = nx * ny
    for i in range(nx):
        for j in range(ny):
            f = 1 if occupied[i, j] == 0 else 0
            out[i * ny + j] = f
            out[n + j * nx + i] = f
    return out
