"""Where beam end points land relative to the obstacles: distances and near-obstacle masks.

Diagnostics of one pose's scan (scan agreement, recordings): the end point of beam k is the
laser pose moved by the reading along the beam (Thrun, Burgard & Fox 2005, Table 6.3, line 5).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from mcl.geometry import laser_pose
from mcl.types import F64

__all__ = ["end_point_distances", "end_point_near_mask"]


@njit(cache=True)
def end_point_distances(
    pose: F64,
    offset: F64,
    beam_angles_rad: F64,
    ranges_m: F64,
    range_max_m: float,
    dist_m: F64,
    resolution_m: float,
    origin_x_m: float,
    origin_y_m: float,
) -> F64:
    """Return float64 (B,) distance (m) from each beam end point to the nearest obstacle.

    NaN for max-range and invalid (NaN) readings; +inf for end points off the map.
    """
    lx, ly, lt = laser_pose(pose[0], pose[1], pose[2], offset)
    k = beam_angles_rad.shape[0]
    nx = dist_m.shape[0]
    ny = dist_m.shape[1]
    out = np.empty(k)
    for j in range(k):
        z = ranges_m[j]
        if not z < range_max_m:  # max-range, or NaN: invalid
            out[j] = np.nan
            continue
        a = lt + beam_angles_rad[j]
        ix = int(math.floor((lx + z * math.cos(a) - origin_x_m) / resolution_m))
        iy = int(math.floor((ly + z * math.sin(a) - origin_y_m) / resolution_m))
        if 0 <= ix < nx and 0 <= iy < ny:
            out[j] = dist_m[ix, iy]
        else:
            out[j] = np.inf
    return out


@njit(cache=True)
def end_point_near_mask(
    pose: F64,
    offset: F64,
    beam_angles_rad: F64,
    ranges_m: F64,
    range_max_m: float,
    occupied: np.ndarray,
    resolution_m: float,
    origin_x_m: float,
    origin_y_m: float,
    tolerance_m: float,
) -> np.ndarray:
    """Return int8 (B,): 1 where a beam's end point lies within tolerance_m of an occupied cell.

    0 where it does not (or lies off the map), -1 for max-range and invalid (NaN) readings
    (neither has an end point). The distance is
    exact: from the end point to the nearest occupied cell's square of the uint8 (nx, ny)
    grid, searched over the window of cells the tolerance can reach.
    """
    lx, ly, lt = laser_pose(pose[0], pose[1], pose[2], offset)
    nx = occupied.shape[0]
    ny = occupied.shape[1]
    w = int(math.ceil(tolerance_m / resolution_m))
    tol2 = tolerance_m * tolerance_m
    out = np.zeros(beam_angles_rad.shape[0], dtype=np.int8)
    for j in range(beam_angles_rad.shape[0]):
        z = ranges_m[j]
        if not z < range_max_m:  # max-range, or NaN: invalid
            out[j] = -1
            continue
        a = lt + beam_angles_rad[j]
        px = (lx + z * math.cos(a) - origin_x_m) / resolution_m
        py = (ly + z * math.sin(a) - origin_y_m) / resolution_m
        cx = int(math.floor(px))
        cy = int(math.floor(py))
        if not (0 <= cx < nx and 0 <= cy < ny):
            continue
        for ix in range(max(cx - w, 0), min(cx + w + 1, nx)):
            dx = max(ix - px, 0.0, px - (ix + 1)) * resolution_m
            for iy in range(max(cy - w, 0), min(cy + w + 1, ny)):
                if occupied[ix, iy]:
                    dy = max(iy - py, 0.0, py - (iy + 1)) * resolution_m
                    if dx * dx + dy * dy <= tol2:
                        out[j] = 1
                        break
            if out[j] == 1:
                break
    return out
