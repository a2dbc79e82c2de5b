"""The beam layout of a laser scan (as ROS ``sensor_msgs/LaserScan``)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from mcl.types import F64

__all__ = ["ScanGeometry"]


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
