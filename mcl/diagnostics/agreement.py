"""Scan agreement: the share of a scan's beams whose end point lies near an obstacle.

A truth-free check of a pose against the map (the health signal of every step, and the
challenger's switching gate, mcl.recovery.challenger): beams ending within a tolerance of an
occupied cell count as explained; max-range and invalid (NaN) readings do not count.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

import numpy as np

from mcl.sensors.end_point import end_point_near_mask
from mcl.types import F64, Scan

__all__ = ["Agreement", "AgreementMap", "ScanAgreement", "scan_agreement"]


class Agreement(Protocol):
    """A pose's agreement with one measurement, in [0, 1] (NaN when nothing can be checked)."""

    def __call__(self, pose: F64, scan: Scan) -> float:
        """Return the agreement of pose (3,) x_m, y_m, theta_rad with ``scan``."""
        ...


@dataclass(frozen=True)
class AgreementMap:
    """Obstacles for the scan agreement: distance (m) from each cell to the nearest obstacle,
    float64 (nx, ny), the uint8 (nx, ny) obstacle grid itself, and the geometry."""

    dist_m: F64
    occupied: np.ndarray
    resolution_m: float
    origin_x_m: float
    origin_y_m: float


def scan_agreement(
    amap: AgreementMap, pose: F64, scan: Scan, beam_angles_rad: F64, range_max_m: float,
    tolerance_m: float,
) -> float:  # fmt: skip
    """Return the share of valid non-max beams whose end point is within ``tolerance_m`` of an
    obstacle of ``amap`` for robot pose (3,); beams at ``beam_angles_rad`` (B,). NaN: none."""
    near = end_point_near_mask(
        np.asarray(pose, dtype=np.float64), scan.offset, beam_angles_rad, scan.ranges_m,
        range_max_m, amap.occupied, amap.resolution_m, amap.origin_x_m, amap.origin_y_m,
        tolerance_m,
    )  # fmt: skip
    valid = int((near >= 0).sum())
    if valid == 0:
        return float("nan")
    return float((near == 1).sum() / valid)


@dataclass(frozen=True)
class ScanAgreement:
    """The scan agreement of laser scans (B beams at ``beam_angles_rad``) on a map."""

    amap: AgreementMap
    beam_angles_rad: F64
    range_max_m: float
    tolerance_m: float

    def __call__(self, pose: F64, scan: Scan) -> float:
        """Return the share of valid non-max beams of ``scan`` ending near an obstacle from pose
        (3,)."""
        return scan_agreement(
            self.amap, pose, scan, self.beam_angles_rad, self.range_max_m, self.tolerance_m
        )
