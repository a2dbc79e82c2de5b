"""Plan a route through a map's free space: clearance, A*, line-of-sight shortcuts.

Random waypoints in the map's well-known free space, at least ``clearance_m`` from any cell
that is not free (Euclidean distance transform, Felzenszwalb & Huttenlocher 2012), joined by
A* on the 8-connected grid (Hart, Nilsson, Raphael 1968) whose cost grows near walls, then
shortcut-smoothed by line of sight and resampled every 5 cm. Positions are in the map frame
(the grid's world frame), in metres.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit

from mcl.params import param
from mcl.raycast.distance import distance_transform_m
from mcl.types import B1, F64, I64, OccupancyGrid

__all__ = [
    "Route",
    "RouteParams",
    "astar_cells",
    "drivable_mask",
    "pick_far_cell",
    "plan_route",
    "shortcut_path",
    "wall_distance_m",
]

_PATH_STEP_M = 0.05  # resampling step of the smoothed route polyline


@dataclass(frozen=True)
class RouteParams:
    """Where the robot may drive and how its route is drawn."""

    free_max_occupancy: float = param(
        0.1, "A known cell with P(occupied) below this is free.", unit="probability 0..1"
    )
    clearance_m: float = param(
        0.4,
        "The route keeps at least this distance from every cell that is not free (occupied, "
        "uncertain or unknown); only the largest connected region counts.",
        unit="m",
    )
    comfort_m: float = param(
        1.0,
        "A* pays 1 + wall_cost * (1 - d / comfort_m) per metre where the wall distance d is "
        "below comfort_m, so routes keep to corridor centres.",
        unit="m",
    )
    wall_cost: float = param(
        3.0,
        "A* pays 1 + wall_cost * (1 - d / comfort_m) per metre where the wall distance d is "
        "below comfort_m, so routes keep to corridor centres.",
        unit="cost factor",
    )
    waypoint_min_separation_m: float = param(
        8.0,
        "Consecutive waypoints are at least this far apart (straight line; relaxed if the "
        "region is too small).",
        unit="m",
    )
    kidnap_min_jump_m: float = param(
        10.0, "A kidnapping moves the robot at least this far.", unit="m"
    )

    def __post_init__(self) -> None:
        if not (0.0 < self.free_max_occupancy <= 1.0):
            raise ValueError(f"free_max_occupancy must be in (0, 1], got {self.free_max_occupancy}")
        if self.clearance_m < 0 or self.comfort_m <= 0 or self.wall_cost < 0:
            raise ValueError("clearance_m, wall_cost must be >= 0 and comfort_m > 0")


@dataclass(frozen=True)
class Route:
    """A planned route: a polyline ``xy`` (P, 2) in the map frame (m) every ~5 cm, its arc length
    ``arc_m`` (P,), and ``leg_end`` int64 (L,), the index of each leg's last point."""

    xy: F64
    arc_m: F64
    leg_end: I64

    @property
    def length_m(self) -> float:
        """Return the route's length in metres."""
        return float(self.arc_m[-1]) if self.arc_m.size else 0.0


@njit(cache=True)
def _largest_component(mask):  # type: ignore[no-untyped-def]
    """Return uint8 (nx, ny): the largest 4-connected component of the nonzero cells of mask."""
    nx, ny = mask.shape
    label = np.zeros((nx, ny), dtype=np.int32)
    stack = np.empty(nx * ny, dtype=np.int64)
    best_label = 0
    best_size = 0
    cur = 0
    for sx in range(nx):
        for sy in range(ny):
            if mask[sx, sy] == 0 or label[sx, sy] != 0:
                continue
            cur += 1
            label[sx, sy] = cur
            top = 0
            stack[0] = sx * ny + sy
            top = 1
            size = 0
            while top > 0:
                top -= 1
                c = stack[top]
                cx = c // ny
                cy = c - cx * ny
                size += 1
                for k in range(4):
                    qx = cx + (1 if k == 0 else (-1 if k == 1 else 0))
                    qy = cy + (1 if k == 2 else (-1 if k == 3 else 0))
                    if 0 <= qx < nx and 0 <= qy < ny and mask[qx, qy] != 0:
                        if label[qx, qy] == 0:
                            label[qx, qy] = cur
                            stack[top] = qx * ny + qy
                            top += 1
            if size > best_size:
                best_size = size
                best_label = cur
    out = np.zeros((nx, ny), dtype=np.uint8)
    for ix in range(nx):
        for iy in range(ny):
            if best_label != 0 and label[ix, iy] == best_label:
                out[ix, iy] = 1
    return out


def wall_distance_m(grid: OccupancyGrid, free_max_occupancy: float) -> F64:
    """Return float64 (nx, ny): metres from each cell centre to the nearest non-free cell."""
    not_free = ~grid.free_mask(free_max_occupancy)
    out: F64 = distance_transform_m(not_free.astype(np.uint8), grid.resolution_m)
    return out


def drivable_mask(grid: OccupancyGrid, params: RouteParams) -> B1:
    """Return bool (nx, ny): cells at least ``clearance_m`` from non-free cells, largest region."""
    dist = wall_distance_m(grid, params.free_max_occupancy)
    ok = (dist >= max(params.clearance_m, 0.5 * grid.resolution_m)).astype(np.uint8)
    out: B1 = _largest_component(ok).astype(bool)
    return out


@njit(cache=True)
def _heap_push(hf, hn, size, f, node):  # type: ignore[no-untyped-def]
    """Push (f, node) on the binary min-heap held in hf / hn; return the new size."""
    i = size
    hf[i] = f
    hn[i] = node
    while i > 0:
        p = (i - 1) // 2
        if hf[p] <= hf[i]:
            break
        hf[p], hf[i] = hf[i], hf[p]
        hn[p], hn[i] = hn[i], hn[p]
        i = p
    return size + 1


@njit(cache=True)
def _heap_pop(hf, hn, size):  # type: ignore[no-untyped-def]
    """Pop the smallest entry of the heap; return (f, node, new size)."""
    f = hf[0]
    node = hn[0]
    size -= 1
    hf[0] = hf[size]
    hn[0] = hn[size]
    i = 0
    while True:
        lft = 2 * i + 1
        rgt = lft + 1
        m = i
        if lft < size and hf[lft] < hf[m]:
            m = lft
        if rgt < size and hf[rgt] < hf[m]:
            m = rgt
        if m == i:
            break
        hf[m], hf[i] = hf[i], hf[m]
        hn[m], hn[i] = hn[i], hn[m]
        i = m
    return f, node, size


@njit(cache=True)
def astar_cells(cost, sx, sy, gx, gy):  # type: ignore[no-untyped-def]
    """Return int64 (K, 2) cells of the cheapest 8-connected path from (sx, sy) to (gx, gy).

    ``cost`` float64 (nx, ny) is the cost per cell step length (>= 1 where passable, inf where
    not); a move costs its length (1 or sqrt 2) times the mean cost of its two cells. A* with
    the (admissible) Euclidean heuristic (Hart, Nilsson, Raphael 1968). Empty if unreachable.
    """
    nx, ny = cost.shape
    n = nx * ny
    g = np.full(n, np.inf)
    parent = np.full(n, -1, dtype=np.int64)
    closed = np.zeros(n, dtype=np.uint8)
    cap = 16
    for ix in range(nx):
        for iy in range(ny):
            if cost[ix, iy] < np.inf:
                cap += 8
    hf = np.empty(cap)
    hn = np.empty(cap, dtype=np.int64)
    start = sx * ny + sy
    goal = gx * ny + gy
    g[start] = 0.0
    size = _heap_push(hf, hn, 0, math.hypot(gx - sx, gy - sy), start)
    found = False
    while size > 0:
        _, c, size = _heap_pop(hf, hn, size)
        if closed[c]:
            continue
        closed[c] = 1
        if c == goal:
            found = True
            break
        cx = c // ny
        cy = c - cx * ny
        for dx in range(-1, 2):
            for dy in range(-1, 2):
                if dx == 0 and dy == 0:
                    continue
                qx = cx + dx
                qy = cy + dy
                if qx < 0 or qx >= nx or qy < 0 or qy >= ny:
                    continue
                if cost[qx, qy] == np.inf:
                    continue
                # No corner cutting: a diagonal move needs both side cells passable.
                if (
                    dx != 0
                    and dy != 0
                    and (cost[cx + dx, cy] == np.inf or cost[cx, cy + dy] == np.inf)
                ):
                    continue
                q = qx * ny + qy
                if closed[q]:
                    continue
                step = 1.4142135623730951 if (dx != 0 and dy != 0) else 1.0
                ng = g[c] + step * 0.5 * (cost[cx, cy] + cost[qx, qy])
                if ng < g[q]:
                    g[q] = ng
                    parent[q] = c
                    if size < cap:
                        size = _heap_push(hf, hn, size, ng + math.hypot(gx - qx, gy - qy), q)
    if not found:
        return np.zeros((0, 2), dtype=np.int64)
    k = 0
    c = goal
    while c != -1:
        k += 1
        c = parent[c]
    out = np.empty((k, 2), dtype=np.int64)
    c = goal
    for i in range(k - 1, -1, -1):
        out[i, 0] = c // ny
        out[i, 1] = c - (c // ny) * ny
        c = parent[c]
    return out


@njit(cache=True)
def _line_of_sight(mask, x0, y0, x1, y1, step):  # type: ignore[no-untyped-def]
    """Return whether every sample (every ``step`` cells) of the segment lies on mask cells."""
    nx, ny = mask.shape
    length = math.hypot(x1 - x0, y1 - y0)
    n = int(math.ceil(length / step)) + 1
    for k in range(n + 1):
        t = k / n
        ix = int(math.floor(x0 + t * (x1 - x0)))
        iy = int(math.floor(y0 + t * (y1 - y0)))
        if ix < 0 or ix >= nx or iy < 0 or iy >= ny or mask[ix, iy] == 0:
            return False
    return True


@njit(cache=True)
def shortcut_path(mask, cells, max_segment_cells):  # type: ignore[no-untyped-def]
    """Return float64 (K, 2) corner points (cell units, cell centres) of a path shortened by line
    of sight on the uint8 mask: from each corner, jump to the farthest visible path cell."""
    n = cells.shape[0]
    out = np.empty((n, 2))
    out[0, 0] = cells[0, 0] + 0.5
    out[0, 1] = cells[0, 1] + 0.5
    k = 1
    i = 0
    while i < n - 1:
        j = i + 1
        while j + 1 < n:
            x0 = cells[i, 0] + 0.5
            y0 = cells[i, 1] + 0.5
            x1 = cells[j + 1, 0] + 0.5
            y1 = cells[j + 1, 1] + 0.5
            if math.hypot(x1 - x0, y1 - y0) > max_segment_cells:
                break
            if not _line_of_sight(mask, x0, y0, x1, y1, 0.25):
                break
            j += 1
        out[k, 0] = cells[j, 0] + 0.5
        out[k, 1] = cells[j, 1] + 0.5
        k += 1
        i = j
    return out[:k].copy()


def _resample_polyline(points: F64, step_m: float) -> tuple[F64, F64]:
    """Return (xy (P, 2), arc (P,)): the polyline (K, 2) resampled every ~``step_m`` metres."""
    seg = np.hypot(*np.diff(points, axis=0).T)
    arc = np.concatenate([[0.0], np.cumsum(seg)])
    total = float(arc[-1])
    n = max(2, int(math.ceil(total / step_m)) + 1)
    s = np.linspace(0.0, total, n)
    xy = np.stack([np.interp(s, arc, points[:, 0]), np.interp(s, arc, points[:, 1])], axis=1)
    return xy, s


def _cost_map(grid: OccupancyGrid, drivable: B1, params: RouteParams) -> F64:
    """Return the A* cost per step: 1 + wall_cost * (1 - d / comfort_m)+ on drivable cells."""
    dist = wall_distance_m(grid, params.free_max_occupancy)
    near = np.clip(1.0 - dist / params.comfort_m, 0.0, 1.0)
    cost: F64 = np.where(drivable, 1.0 + params.wall_cost * near, np.inf)
    return np.ascontiguousarray(cost)


def pick_far_cell(
    cells: I64, from_xy: F64, min_dist_m: float, grid: OccupancyGrid, rng: np.random.Generator
) -> int:
    """Return the index of a random cell (K, 2) at least ``min_dist_m`` from ``from_xy`` (map
    frame), or the farthest of 64 candidates if none is that far."""
    cand = rng.integers(0, cells.shape[0], size=64)
    res = grid.resolution_m
    dx = grid.origin_x_m + (cells[cand, 0] + 0.5) * res - from_xy[0]
    dy = grid.origin_y_m + (cells[cand, 1] + 0.5) * res - from_xy[1]
    d = np.hypot(dx, dy)
    far = np.flatnonzero(d >= min_dist_m)
    return int(cand[far[0]]) if far.size else int(cand[int(np.argmax(d))])


def plan_route(
    grid: OccupancyGrid,
    start_xy: F64,
    min_length_m: float,
    params: RouteParams,
    rng: np.random.Generator,
    *,
    drivable: B1 | None = None,
) -> Route:
    """Return a route from ``start_xy`` (2,) (map frame, on a drivable cell) through random
    waypoints until it is at least ``min_length_m`` long."""
    if drivable is None:
        drivable = drivable_mask(grid, params)
    cost = _cost_map(grid, drivable, params)
    # Shortcuts need more room than the route's cells, so that they do not hug corners.
    roomy = wall_distance_m(grid, params.free_max_occupancy) >= min(
        params.comfort_m, params.clearance_m + 0.3
    )
    mask = np.ascontiguousarray(drivable & roomy, dtype=np.uint8)
    cells = np.argwhere(drivable).astype(np.int64)
    res = grid.resolution_m
    ox, oy = grid.origin_x_m, grid.origin_y_m
    cur = np.array(
        [int(math.floor((start_xy[0] - ox) / res)), int(math.floor((start_xy[1] - oy) / res))]
    )
    if not drivable[cur[0], cur[1]]:
        raise ValueError(f"route start {start_xy} is not on a drivable cell")
    pieces: list[F64] = [np.asarray(start_xy, dtype=np.float64).reshape(1, 2)]
    leg_lengths: list[int] = []
    total = 0.0
    max_seg = 15.0 / res
    for _ in range(1000):
        if total >= min_length_m:
            break
        here = np.array([ox, oy]) + (cur + 0.5) * res
        k = pick_far_cell(cells, here, params.waypoint_min_separation_m, grid, rng)
        goal = cells[k]
        path = astar_cells(cost, int(cur[0]), int(cur[1]), int(goal[0]), int(goal[1]))
        if path.shape[0] < 2:
            continue
        corners = shortcut_path(mask, path, max_seg)
        corners_m = np.stack([ox + corners[:, 0] * res, oy + corners[:, 1] * res], axis=1)
        corners_m[0] = pieces[-1][-1]
        xy, arc = _resample_polyline(corners_m, _PATH_STEP_M)
        pieces.append(xy[1:])
        leg_lengths.append(xy.shape[0] - 1)
        total += float(arc[-1])
        cur = goal
    xy = np.concatenate(pieces, axis=0)
    seg = np.hypot(*np.diff(xy, axis=0).T)
    arc = np.concatenate([[0.0], np.cumsum(seg)])
    leg_end = np.cumsum(np.asarray(leg_lengths, dtype=np.int64))
    return Route(np.ascontiguousarray(xy), arc, leg_end.astype(np.int64))
