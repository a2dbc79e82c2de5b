"""Ray casting along Bresenham (1965) integer lines (the seed project's method).

The line runs from the start cell to the cell at ``start + max_range * dir``; the range is the
distance from the start point to the centre of the first occupied cell on the line.
Bresenham, "Algorithm for computer control of a digital plotter", IBM Systems Journal 1965.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

from mcl.raycast.ray_map import KERNEL_FASTMATH as _FM

__all__ = ["cast_bresenham", "cast_bresenham_many"]


@njit(cache=True, fastmath=_FM, inline="always")
def _bresenham_dir(flat, nx, ny, inv_res, res, ox, oy, x_m, y_m, dx, dy, max_range_m):  # type: ignore[no-untyped-def]
    """Return metres to the first occupied cell centre on the integer line (Bresenham 1965)."""
    fx = (x_m - ox) * inv_res
    fy = (y_m - oy) * inv_res
    x0 = math.floor(fx)
    y0 = math.floor(fy)
    max_t = max_range_m * inv_res
    x1 = math.floor(fx + max_t * dx)
    y1 = math.floor(fy + max_t * dy)
    if 0 <= x0 < nx and 0 <= y0 < ny and flat[x0 * ny + y0] != 0:
        return 0.0
    ddx = abs(x1 - x0)
    ddy = -abs(y1 - y0)
    sx = 1 if x1 > x0 else (-1 if x1 < x0 else 0)
    sy = 1 if y1 > y0 else (-1 if y1 < y0 else 0)
    err = ddx + ddy
    x = x0
    y = y0
    while x != x1 or y != y1:
        e2 = 2 * err
        if e2 >= ddy:
            err += ddy
            x += sx
        if e2 <= ddx:
            err += ddx
            y += sy
        if 0 <= x < nx and 0 <= y < ny:
            if flat[x * ny + y] != 0:
                cx = x + 0.5 - fx
                cy = y + 0.5 - fy
                r = math.sqrt(cx * cx + cy * cy) * res
                return r if r < max_range_m else max_range_m
        elif ((x < 0 and sx <= 0) or (x >= nx and sx >= 0)
              or (y < 0 and sy <= 0) or (y >= ny and sy >= 0)):  # fmt: skip
            return max_range_m
    return max_range_m


@njit(cache=True, fastmath=_FM)
def cast_bresenham(  # type: ignore[no-untyped-def]
    occupied, resolution_m, origin_x_m, origin_y_m, x_m, y_m, angle_rad, max_range_m
):
    """Return the range (m) to the first occupied cell centre on the line (Bresenham 1965)."""
    nx, ny = occupied.shape
    flat = occupied.reshape(nx * ny)
    return _bresenham_dir(
        flat, nx, ny, 1.0 / resolution_m, resolution_m, origin_x_m, origin_y_m,
        x_m, y_m, math.cos(angle_rad), math.sin(angle_rad), max_range_m,
    )  # fmt: skip


@njit(cache=True, fastmath=_FM, parallel=True)
def cast_bresenham_many(  # type: ignore[no-untyped-def]
    occupied, resolution_m, origin_x_m, origin_y_m, poses, beam_angles_rad, max_range_m
):
    """Return float32 (N, B) Bresenham (1965) ranges for (N, 3) poses and (B,) beams."""
    nx, ny = occupied.shape
    flat = occupied.reshape(nx * ny)
    n = poses.shape[0]
    nb = beam_angles_rad.shape[0]
    out = np.empty((n, nb), dtype=np.float32)
    cb = np.cos(beam_angles_rad)
    sb = np.sin(beam_angles_rad)
    inv_res = 1.0 / resolution_m
    for i in prange(n):
        x = poses[i, 0]
        y = poses[i, 1]
        ct = math.cos(poses[i, 2])
        st = math.sin(poses[i, 2])
        for b in range(nb):
            dx = ct * cb[b] - st * sb[b]
            dy = st * cb[b] + ct * sb[b]
            out[i, b] = _bresenham_dir(
                flat, nx, ny, inv_res, resolution_m, origin_x_m, origin_y_m,
                x, y, dx, dy, max_range_m,
            )  # fmt: skip
    return out
