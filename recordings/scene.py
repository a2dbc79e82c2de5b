"""Drawing helpers every recording shares: the map, the world frame, colours, ellipses.

Rerun's 2D view draws +y *down* the screen (image convention); ``log_world_frame`` flips
``world`` so that the map's +y points up and counter-clockwise headings turn counter-clockwise
on screen.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from numpy.typing import NDArray

from mcl.geometry import compose, inverse
from mcl.types import F32, F64, OccupancyGrid

__all__ = [
    "MASS_LOG10_RANGE",
    "covariance_ellipses",
    "dead_reckoning",
    "log_map",
    "log_world_frame",
    "map_image",
    "mass_colors",
    "world_bounds",
]

# Viridis at 9 stops (sRGB); masses are shown on a log scale from 1/100 to 10x uniform.
_VIRIDIS = np.array(
    [
        (68, 1, 84), (71, 44, 122), (59, 81, 139), (44, 113, 142), (33, 144, 141),
        (39, 173, 129), (92, 200, 99), (170, 220, 50), (253, 231, 37),
    ],
    dtype=np.float64,
)  # fmt: skip
MASS_LOG10_RANGE = (-2.0, 1.0)


def _viridis_lut(n: int = 256) -> NDArray[np.uint8]:
    """Return uint8 (n, 3): the viridis stops interpolated to n colours."""
    v = np.linspace(0.0, len(_VIRIDIS) - 1, n)
    k = np.minimum(v.astype(np.int64), len(_VIRIDIS) - 2)
    f = (v - k)[:, None]
    out: NDArray[np.uint8] = np.rint(_VIRIDIS[k] * (1.0 - f) + _VIRIDIS[k + 1] * f).astype(np.uint8)
    return out


_LUT = _viridis_lut()


def mass_colors(mass: F32 | F64) -> NDArray[np.uint8]:
    """Return uint8 (N, 3) viridis colours of relative masses (log scale, 0.01 .. 10)."""
    lo, hi = MASS_LOG10_RANGE
    m = np.asarray(mass, dtype=np.float32)
    with np.errstate(divide="ignore", invalid="ignore"):
        v = (np.log10(np.maximum(m, np.float32(1e-30))) - np.float32(lo)) * np.float32(
            (len(_LUT) - 1) / (hi - lo)
        )
    idx = np.clip(np.nan_to_num(v, nan=0.0), 0, len(_LUT) - 1).astype(np.uint8)
    out: NDArray[np.uint8] = _LUT[idx]
    return out


def log_world_frame(rec: Any, entity: str = "world") -> None:
    """Log a static y-flip on ``entity`` so map +y points up on screen (Rerun 2D is y-down).

    A view shows it when its origin is above ``entity`` (origin "/", contents "/world/**").

    Everything under ``entity`` stays in map coordinates (metres, x along the map file's row
    index, y along its column index, headings counter-clockwise); only the view is flipped,
    so the map reads like the course's figures instead of as a mirror image.
    """
    import rerun as rr

    rec.log(entity, rr.Transform3D(scale=[1.0, -1.0, 1.0]), static=True)


def world_bounds(grid: OccupancyGrid) -> Any:
    """Return the 2D view bounds showing the whole map under ``log_world_frame``'s flip."""
    import rerun.blueprint as rrb

    w, h = grid.size_m
    x0, y0 = grid.origin_x_m, grid.origin_y_m
    return rrb.VisualBounds2D(x_range=[x0, x0 + w], y_range=[-(y0 + h), -y0])


def log_map(rec: Any, entity: str, grid: OccupancyGrid) -> None:
    """Log the map image at ``entity`` (static), scaled and shifted into map coordinates."""
    import rerun as rr

    rec.log(
        entity,
        rr.Transform3D(
            translation=[grid.origin_x_m, grid.origin_y_m, 0.0],
            scale=[grid.resolution_m, grid.resolution_m, 1.0],
        ),
        rr.Image(map_image(grid), color_model="L", draw_order=-20.0),
        static=True,
    )


def map_image(grid: OccupancyGrid) -> NDArray[np.uint8]:
    """Return the map as a uint8 (ny, nx) grey image: row iy, column ix; free white, walls black.

    Unknown cells are mid grey. Pixel (u, v) = cell (ix, iy), so scaling pixels by the
    resolution and shifting by the origin puts the image in map coordinates.
    """
    img = np.rint(255.0 * (1.0 - np.clip(grid.occupancy, 0.0, 1.0))).astype(np.uint8)
    img[grid.unknown] = 150
    return np.ascontiguousarray(img.T)


def covariance_ellipses(pose: F64, cov: F64, n_sigma: float = 2.0, n_points: int = 33) -> F32:
    """Return float32 (S, n_points, 2) closed n-sigma ellipses of the xy covariances (S, 3, 3)."""
    c = np.asarray(cov, dtype=np.float64)[:, :2, :2]
    c = 0.5 * (c + np.swapaxes(c, 1, 2))
    ev, vec = np.linalg.eigh(c)
    axes = vec * (n_sigma * np.sqrt(np.maximum(ev, 0.0)))[:, None, :]  # columns scaled
    t = np.linspace(0.0, 2.0 * math.pi, n_points)
    unit = np.stack([np.cos(t), np.sin(t)])  # (2, n_points)
    pts = np.einsum("sij,jk->ski", axes, unit) + pose[:, None, :2]
    out: F32 = pts.astype(np.float32)
    return out


def dead_reckoning(odom: F64, pose: F64, converged: NDArray[np.bool_]) -> tuple[int, F64]:
    """Return (first converged index or -1, odometry poses (S, 3) moved onto the estimate there).

    The odometry trajectory is rigidly transformed so that its pose at the first converged
    scan equals the estimate at that scan: what is left between the two is what the filter
    corrected.
    """
    idx = np.flatnonzero(converged)
    if idx.size == 0:
        return -1, np.zeros((0, 3))
    c = int(idx[0])
    t = compose(pose[c : c + 1], inverse(odom[c : c + 1]))
    return c, compose(np.repeat(t, odom.shape[0], axis=0), odom)
