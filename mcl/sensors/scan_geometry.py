"""The beam layout of a laser scan (as ROS ``sensor_msgs/LaserScan``) and which beams are used."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from mcl.types import F64, I64

__all__ = ["ScanGeometry", "beam_selection", "valid_beams"]


@dataclass(frozen=True)
class ScanGeometry:
    """Beam layout of a scan: beam k at angle_min_rad + k * angle_increment_rad, n_beams beams."""

    angle_min_rad: float
    angle_increment_rad: float
    n_beams: int
    range_max_m: float

    def beam_angles_rad(self) -> F64:
        """Return float64 (n_beams,) beam angles in the laser frame."""
        out = np.asarray(
            self.angle_min_rad + self.angle_increment_rad * np.arange(self.n_beams), np.float64
        )
        return out


def beam_selection(n_beams: int, n_beams_used: int) -> I64:
    """Return int64 (K,) the beams a model uses: every (n_beams // n_beams_used)-th from beam 0.

    Spread evenly over the field of view, at least ``n_beams_used`` of them (all when
    ``n_beams_used`` is 0 or not below ``n_beams``): 180 beams at 90 are every 2nd, 1081 at
    90 every 12th (91 beams).
    """
    if n_beams < 0 or n_beams_used < 0:
        raise ValueError(f"n_beams and n_beams_used must be >= 0, got {n_beams}, {n_beams_used}")
    step = max(1, n_beams // n_beams_used) if n_beams_used > 0 else 1
    out: I64 = np.arange(0, n_beams, step, dtype=np.int64)
    return out


def valid_beams(ranges_m: np.ndarray, beam_idx: I64) -> I64:
    """Return the beams of ``beam_idx`` (K,) whose reading in ``ranges_m`` (B,) is not NaN.

    NaN marks an invalid reading (mcl.types.ScanSequence); it carries no evidence and is
    skipped. ``beam_idx`` itself is returned when no used beam is invalid.
    """
    bad = np.isnan(ranges_m[beam_idx])
    if not bad.any():
        return beam_idx
    out: I64 = beam_idx[~bad]
    return out
