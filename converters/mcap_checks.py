"""Consistency checks of decoded ROS messages: LaserScan geometry and planar poses.

A LaserScan's ``ranges`` must match its angles (``angle_max = angle_min + (n - 1) *
angle_increment``, to half a beam), its increment be finite and non-zero, and its
``range_max`` finite, positive and at most ``MAX_RANGE_M`` (readings beyond it are max
readings; the declared maximum sizes the beam model's table). Poses must be finite and within
``MAX_ABS_POSITION_M``.
"""

from __future__ import annotations

import math
from typing import Protocol

import numpy as np

from converters.errors import InputError
from converters.limits import MAX_ABS_POSITION_M, MAX_RANGE_M, check_finite_in
from mcl.types import F64

__all__ = ["ScanFields", "check_poses", "check_scan_geometry"]


class ScanFields(Protocol):
    """The LaserScan fields the checks read."""

    @property
    def angle_min_rad(self) -> float: ...
    @property
    def angle_max_rad(self) -> float: ...
    @property
    def angle_increment_rad(self) -> float: ...
    @property
    def range_min_m(self) -> float: ...
    @property
    def range_max_m(self) -> float: ...
    @property
    def ranges_m(self) -> np.ndarray: ...


def check_scan_geometry(name: str, scan: ScanFields) -> None:
    """Raise InputError unless a LaserScan's angles, limits and beam count are consistent."""
    n = len(scan.ranges_m)
    amin, amax, inc = scan.angle_min_rad, scan.angle_max_rad, scan.angle_increment_rad
    if n == 0:
        raise InputError(name, "LaserScan has no ranges")
    if not all(math.isfinite(v) for v in (amin, amax, inc)) or not 0 < abs(inc) <= math.tau:
        raise InputError(
            name, f"LaserScan angles are not usable: angle_min {amin:g}, angle_max {amax:g}, "
            f"angle_increment {inc:g} rad (need finite, 0 < |increment| <= 2 pi)",
        )  # fmt: skip
    if abs(n - 1) * abs(inc) > math.tau + abs(inc):
        raise InputError(name, f"LaserScan spans more than a turn ({n} beams of {inc:g} rad)")
    if n > 1 and abs((amax - amin) / inc - (n - 1)) > 0.5:
        raise InputError(
            name, f"LaserScan has {n} ranges but its angles give "
            f"{round((amax - amin) / inc) + 1} (angle_min {amin:g}, angle_max {amax:g}, "
            f"angle_increment {inc:g} rad)",
        )  # fmt: skip
    rmin, rmax = scan.range_min_m, scan.range_max_m
    if not (check_finite_in(rmax, 0.0, MAX_RANGE_M) and rmax > 0):
        raise InputError(name, f"LaserScan range_max {rmax:g} m is outside (0, {MAX_RANGE_M:g}] m")
    if not (math.isfinite(rmin) and 0.0 <= rmin < rmax):
        raise InputError(name, f"LaserScan range_min {rmin:g} m is outside [0, range_max)")


def check_poses(name: str, what: str, poses: F64) -> None:
    """Raise InputError unless every (x, y, theta) row is finite and within the limits."""
    p = np.asarray(poses, dtype=np.float64).reshape(-1, 3)
    ok = np.isfinite(p).all(axis=1) & (np.abs(p[:, :2]) <= MAX_ABS_POSITION_M).all(axis=1)
    if not ok.all():
        bad = p[int(np.argmin(ok))]
        raise InputError(
            name, f"{what}: pose ({bad[0]:g}, {bad[1]:g}, {bad[2]:g}) is not finite or beyond "
            f"{MAX_ABS_POSITION_M:g} m",
        )  # fmt: skip
