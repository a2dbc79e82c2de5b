"""Known landmarks and the landmark filter's input stream (ranges and bearings per step)."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from mcl.initialization import FreeSpace
from mcl.types import F64, I64, OccupancyGrid

__all__ = ["LandmarkMap", "LandmarkSequence"]


@dataclass(frozen=True)
class LandmarkMap:
    """Known landmarks in the map frame: ``x_m``, ``y_m`` float64 (L,), unique ``ids`` int64 (L,).

    ``grid`` (optional) is the map's free/obstacle cells (P(occupied), as the laser maps): global
    initialization samples its free cells, and particles outside them can be penalized.
    """

    x_m: F64
    y_m: F64
    ids: I64
    grid: OccupancyGrid | None = None

    def __post_init__(self) -> None:
        n = self.x_m.shape[0]
        if self.x_m.ndim != 1 or self.y_m.shape != (n,) or self.ids.shape != (n,):
            raise ValueError("x_m, y_m and ids must be 1D arrays of the same length")
        if not (np.all(np.isfinite(self.x_m)) and np.all(np.isfinite(self.y_m))):
            raise ValueError("landmark positions must be finite")
        if np.unique(self.ids).shape[0] != n:
            raise ValueError("landmark ids must be unique")
        if n and int(self.ids.min()) < 0:
            raise ValueError("landmark ids must be >= 0")

    @staticmethod
    def from_positions(
        xy: F64, ids: I64 | None = None, grid: OccupancyGrid | None = None
    ) -> LandmarkMap:
        """Return a map of landmarks at ``xy`` (L, 2) metres; ids default to 0 .. L - 1."""
        a = np.asarray(xy, dtype=np.float64).reshape(-1, 2)
        i = np.arange(a.shape[0], dtype=np.int64) if ids is None else np.asarray(ids, np.int64)
        return LandmarkMap(np.ascontiguousarray(a[:, 0]), np.ascontiguousarray(a[:, 1]), i, grid)

    def __len__(self) -> int:
        return int(self.x_m.shape[0])

    def index_of(self, ids: np.ndarray) -> I64:
        """Return int64 (K,) positions of landmark ``ids`` (K,) in this map, -1 where unknown."""
        order = np.argsort(self.ids, kind="stable")
        sorted_ids = self.ids[order]
        q = np.asarray(ids, dtype=np.int64)
        pos = np.clip(np.searchsorted(sorted_ids, q), 0, max(len(self) - 1, 0))
        if len(self) == 0:
            return np.full(q.shape[0], -1, dtype=np.int64)
        found = sorted_ids[pos] == q
        out: I64 = np.where(found, order[pos], -1).astype(np.int64)
        return out

    def bounds_m(self, margin_m: float = 1.0) -> tuple[float, float, float, float]:
        """Return (x_min, y_min, x_max, y_max): the grid's extent, else the landmarks' + margin."""
        g = self.grid
        if g is not None:
            w, h = g.size_m
            return (g.origin_x_m, g.origin_y_m, g.origin_x_m + w, g.origin_y_m + h)
        if len(self) == 0:
            raise ValueError("a landmark map without landmarks or grid has no extent")
        return (
            float(self.x_m.min()) - margin_m, float(self.y_m.min()) - margin_m,
            float(self.x_m.max()) + margin_m, float(self.y_m.max()) + margin_m,
        )  # fmt: skip

    def free_space(self, max_occupancy: float, resolution_m: float = 0.1) -> FreeSpace:
        """Return the cells to initialize particles in: the grid's free cells, else the bounds."""
        if self.grid is not None:
            return FreeSpace.from_grid(self.grid, max_occupancy)
        x0, y0, x1, y1 = self.bounds_m()
        nx = max(1, math.ceil((x1 - x0) / resolution_m))
        ny = max(1, math.ceil((y1 - y0) / resolution_m))
        ix, iy = np.meshgrid(np.arange(nx), np.arange(ny), indexing="ij")
        return FreeSpace(
            ix.ravel().astype(np.int64), iy.ravel().astype(np.int64), resolution_m, x0, y0
        )


@dataclass(frozen=True)
class LandmarkSequence:
    """The landmark filter's input: S steps, each with an odometry pose and measurements.

    - ``t_ns``: int64 (S,) step times; ``odom``: float64 (S, 3) robot pose in the odometry
      frame at each step (x_m, y_m, theta_rad).
    - Measurements are ragged: step i owns entries ``start[i]:start[i + 1]`` (``start`` int64
      (S + 1,)) of ``ids`` int64 (M,) landmark ids, ``range_m`` float64 (M,) measured ranges
      and ``bearing_rad`` float64 (M,) bearings in the robot frame (counter-clockwise from the
      heading), NaN where the sensor gives none.
    - ``truth``: float64 (S, 3) true poses in the map frame (simulations), else None.
    """

    t_ns: I64
    odom: F64
    start: I64
    ids: I64
    range_m: F64
    bearing_rad: F64
    truth: F64 | None = None

    def __post_init__(self) -> None:
        s = self.t_ns.shape[0]
        if self.odom.shape != (s, 3):
            raise ValueError("odom must have shape (S, 3)")
        if self.start.shape != (s + 1,) or int(self.start[0]) != 0:
            raise ValueError("start must have shape (S + 1,) and start at 0")
        if np.any(np.diff(self.start) < 0):
            raise ValueError("start must be non-decreasing")
        m = int(self.start[-1])
        if self.ids.shape != (m,) or self.range_m.shape != (m,) or self.bearing_rad.shape != (m,):
            raise ValueError("ids, range_m and bearing_rad must have shape (start[-1],)")
        if self.truth is not None and self.truth.shape != (s, 3):
            raise ValueError("truth must have shape (S, 3)")

    def __len__(self) -> int:
        return int(self.t_ns.shape[0])

    @property
    def counts(self) -> I64:
        """Return int64 (S,): the number of measurements per step."""
        out: I64 = np.diff(self.start)
        return out

    @property
    def has_bearing(self) -> bool:
        """Return whether any measurement carries a bearing."""
        return bool(np.any(np.isfinite(self.bearing_rad)))

    def measurement(self, i: int) -> tuple[I64, F64, F64]:
        """Return (ids (K,), range_m (K,), bearing_rad (K,)) of step i (views)."""
        a, b = int(self.start[i]), int(self.start[i + 1])
        return self.ids[a:b], self.range_m[a:b], self.bearing_rad[a:b]

    def slice(self, begin: int, stop: int) -> LandmarkSequence:
        """Return the steps [begin, stop) as a new sequence (copies)."""
        begin, stop = max(begin, 0), min(stop, len(self))
        stop = max(stop, begin)
        a, b = int(self.start[begin]), int(self.start[stop])
        return LandmarkSequence(
            t_ns=self.t_ns[begin:stop].copy(),
            odom=self.odom[begin:stop].copy(),
            start=self.start[begin : stop + 1] - a,
            ids=self.ids[a:b].copy(),
            range_m=self.range_m[a:b].copy(),
            bearing_rad=self.bearing_rad[a:b].copy(),
            truth=None if self.truth is None else self.truth[begin:stop].copy(),
        )
