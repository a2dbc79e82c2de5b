"""Ray marching (sphere tracing) on a Euclidean distance transform, as range_libc's RayMarching.

Each step advances by the distance to the nearest occupied cell centre (less a margin) and
stops inside an occupied cell (Hart 1996, "Sphere tracing"; Walsh & Karaman 2018, range_libc).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

from mcl.raycast.ray_map import KERNEL_FASTMATH as _FM

__all__ = ["cast_marching", "cast_marching_many"]

# Step = distance - _MARCH_MARGIN cells (at least _MARCH_MIN_STEP cells): the distance is from
# the cell centre, so stepping it in full can overshoot the wall by up to a cell.
_MARCH_MARGIN = 0.5
_MARCH_MIN_STEP = 0.5


@njit(cache=True, fastmath=_FM, inline="always")
def _marching_dir(flat, nx, ny, inv_res, res, ox, oy, x_m, y_m, dx, dy, max_range_m):  # type: ignore[no-untyped-def]
    """Return metres to the first occupied cell by sphere tracing on a distance field in metres."""
    fx = (x_m - ox) * inv_res
    fy = (y_m - oy) * inv_res
    max_t = max_range_m * inv_res
    t = 0.0
    while t < max_t:
        px = fx + t * dx
        py = fy + t * dy
        ix = math.floor(px)
        iy = math.floor(py)
        if 0 <= ix < nx and 0 <= iy < ny:
            d = flat[ix * ny + iy] * inv_res  # cells
            if d < 0.5:
                return t * res
            step = d - _MARCH_MARGIN
            t += step if step > _MARCH_MIN_STEP else _MARCH_MIN_STEP
        else:
            # Outside the map (free): gone for good if moving away, else jump towards the box.
            if (px < 0.0 and dx <= 0.0) or (px >= nx and dx >= 0.0):
                return max_range_m
            if (py < 0.0 and dy <= 0.0) or (py >= ny and dy >= 0.0):
                return max_range_m
            gx = -px if px < 0.0 else (px - nx if px >= nx else 0.0)
            gy = -py if py < 0.0 else (py - ny if py >= ny else 0.0)
            g = math.sqrt(gx * gx + gy * gy)
            t += g if g > _MARCH_MIN_STEP else _MARCH_MIN_STEP
    return max_range_m


@njit(cache=True, fastmath=_FM)
def cast_marching(  # type: ignore[no-untyped-def]
    distance_m, resolution_m, origin_x_m, origin_y_m, x_m, y_m, angle_rad, max_range_m
):
    """Return the range (m) by sphere tracing on a (nx, ny) distance field in metres."""
    nx, ny = distance_m.shape
    flat = distance_m.reshape(nx * ny)
    return _marching_dir(
        flat, nx, ny, 1.0 / resolution_m, resolution_m, origin_x_m, origin_y_m,
        x_m, y_m, math.cos(angle_rad), math.sin(angle_rad), max_range_m,
    )  # fmt: skip


@njit(cache=True, fastmath=_FM, parallel=True)
def cast_marching_many(  # type: ignore[no-untyped-def]
    distance_m, resolution_m, origin_x_m, origin_y_m, poses, beam_angles_rad, max_range_m
):
    """Return float32 (N, B) sphere-traced ranges on a (nx, ny) distance field for (N, 3) poses."""
    nx, ny = distance_m.shape
    flat = distance_m.reshape(nx * ny)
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
            out[i, b] = _marching_dir(
                flat, nx, ny, inv_res, resolution_m, origin_x_m, origin_y_m,
                x, y, dx, dy, max_range_m,
            )  # fmt: skip
    return out
