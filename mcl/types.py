"""Plain array containers shared by converters, the filter and the recordings (no I/O here)."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

F64 = NDArray[np.float64]
F32 = NDArray[np.float32]
I64 = NDArray[np.int64]
B1 = NDArray[np.bool_]

MAX_RANGE_M = 655.0
"""Longest range (m) any structure stores: ranges are kept as uint16 centimetres."""


@dataclass(frozen=True)
class OccupancyGrid:
    """A 2D occupancy map indexed ``[ix, iy]``: axis 0 runs along world x, axis 1 along world y.

    ``occupancy`` holds P(occupied) in [0, 1] (float64, shape (nx, ny)); cells whose value is
    unknown are flagged in ``unknown`` and hold 1.0 in ``occupancy`` (treated as occupied by
    the ray casters). Cell (ix, iy) covers world x in
    [origin_x_m + ix * resolution_m, origin_x_m + (ix + 1) * resolution_m), likewise for y.
    """

    occupancy: F64
    unknown: B1
    resolution_m: float
    origin_x_m: float = 0.0
    origin_y_m: float = 0.0

    def __post_init__(self) -> None:
        if self.occupancy.ndim != 2:
            raise ValueError(f"occupancy must be 2D, got shape {self.occupancy.shape}")
        if self.unknown.shape != self.occupancy.shape:
            raise ValueError("unknown mask and occupancy must have the same shape")
        if not self.resolution_m > 0:
            raise ValueError(f"resolution_m must be positive, got {self.resolution_m}")

    @property
    def shape(self) -> tuple[int, int]:
        """Return (nx, ny), the number of cells along x and y."""
        return (int(self.occupancy.shape[0]), int(self.occupancy.shape[1]))

    @property
    def size_m(self) -> tuple[float, float]:
        """Return the map's extent (width along x, height along y) in metres."""
        nx, ny = self.shape
        return (nx * self.resolution_m, ny * self.resolution_m)

    def free_mask(self, max_occupancy: float = 0.35) -> B1:
        """Return a bool (nx, ny) mask of known cells with P(occupied) below ``max_occupancy``."""
        return (~self.unknown) & (self.occupancy < max_occupancy)

    def occupied_mask(self, min_occupancy: float = 0.35) -> B1:
        """Return a bool (nx, ny) mask of cells that stop a ray: P(occ) >= threshold or unknown."""
        return self.unknown | (self.occupancy >= min_occupancy)

    def content_hash(self) -> str:
        """Return a sha256 hex digest of the grid's values and geometry (keys on-disk caches)."""
        import hashlib

        h = hashlib.sha256()
        h.update(np.ascontiguousarray(self.occupancy, dtype=np.float64).tobytes())
        h.update(np.ascontiguousarray(self.unknown, dtype=np.bool_).tobytes())
        h.update(np.array([self.resolution_m, self.origin_x_m, self.origin_y_m]).tobytes())
        h.update(np.array(self.occupancy.shape, dtype=np.int64).tobytes())
        return h.hexdigest()


@dataclass(frozen=True)
class ScanSequence:
    """The filter's input stream: one entry per laser scan, in SI units, struct of arrays.

    - ``t_ns``: int64 (S,), scan time in nanoseconds from the log's clock.
    - ``odom``: float64 (S, 3), robot (base_link) pose in the odometry frame at the scan time:
      x_m, y_m, theta_rad.
    - ``laser_offset``: float64 (S, 3), laser pose in the base_link frame (x_m, y_m, theta_rad),
      per scan (the course log states it on every L line).
    - ``ranges_m``: float32 (S, B), measured ranges in metres, beam k at angle
      ``angle_min_rad + k * angle_increment_rad`` in the laser frame (counter-clockwise:
      ``angle_increment_rad > 0``). Readings follow REP 117: a no-return (+inf, or at or
      beyond the scan's range_max) is stored as ``range_max_m``; an invalid reading (NaN,
      -inf, 0, or below range_min) is stored as NaN. Every consumer (sensor models, scan
      agreement, the offline energies, calibration, recordings) skips NaN beams: they carry
      no evidence, and per-measurement normalizations count only the valid beams.
    - ``range_max_m`` / ``range_min_m``: the sensor's limits; a reading >= range_max_m is a
      max-range (no return) reading.
    """

    t_ns: I64
    odom: F64
    laser_offset: F64
    ranges_m: F32
    angle_min_rad: float
    angle_increment_rad: float
    range_max_m: float
    range_min_m: float = 0.0

    def __post_init__(self) -> None:
        s = self.t_ns.shape[0]
        if self.odom.shape != (s, 3) or self.laser_offset.shape != (s, 3):
            raise ValueError("odom and laser_offset must have shape (S, 3)")
        if self.ranges_m.ndim != 2 or self.ranges_m.shape[0] != s:
            raise ValueError("ranges_m must have shape (S, B)")

    def __len__(self) -> int:
        return int(self.t_ns.shape[0])

    @property
    def n_beams(self) -> int:
        """Return B, the number of beams per scan."""
        return int(self.ranges_m.shape[1])

    def beam_angles_rad(self) -> F64:
        """Return float64 (B,) beam angles in the laser frame, radians."""
        out = np.asarray(
            self.angle_min_rad + self.angle_increment_rad * np.arange(self.n_beams), np.float64
        )
        return out

    def slice(self, start: int, stop: int) -> ScanSequence:
        """Return the scans [start, stop) as a new sequence (copies)."""
        return ScanSequence(
            t_ns=self.t_ns[start:stop].copy(),
            odom=self.odom[start:stop].copy(),
            laser_offset=self.laser_offset[start:stop].copy(),
            ranges_m=self.ranges_m[start:stop].copy(),
            angle_min_rad=self.angle_min_rad,
            angle_increment_rad=self.angle_increment_rad,
            range_max_m=self.range_max_m,
            range_min_m=self.range_min_m,
        )


@dataclass(frozen=True)
class OdometrySequence:
    """All odometry readings of a log: ``t_ns`` int64 (M,), ``pose`` (M, 3) x_m, y_m, theta."""

    t_ns: I64
    pose: F64 = field(repr=False)


@dataclass(frozen=True)
class Control:
    """Odometry control: odometry poses (3,) x_m, y_m, theta_rad at the previous and this scan."""

    odom_prev: F64
    odom_cur: F64


@dataclass(frozen=True)
class Scan:
    """One laser scan: ``ranges_m`` float64 (B,) (NaN: an invalid reading), laser ``offset``
    (3,) in base_link."""

    ranges_m: F64
    offset: F64
