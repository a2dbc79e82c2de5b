"""Classify each beam of each scan, drawn from the estimate, by whether the map explains it.

Classes (per beam, from the estimated pose):

- ``max``: a max-range reading (no return), range >= range_max;
- ``hit``: the end point lies within ``agreement_tolerance_m`` of an obstacle (the filter's
  scan agreement is the share of hits among the non-max beams);
- ``short``: the reading is shorter than the ray-cast expected range minus the tolerance (an
  obstacle the map does not have: a person, a door, clutter);
- ``unexplained``: anything else (longer than expected, or off the map);
- ``invalid``: an invalid reading (NaN, mcl.types.ScanSequence): no evidence, counted but
  never drawn.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from mcl.diagnostics.agreement import AgreementMap
from mcl.geometry import laser_poses
from mcl.raycast.registry import make_caster
from mcl.sensors.end_point import end_point_distances, end_point_near_mask
from mcl.types import F32, F64, OccupancyGrid, ScanSequence

HIT, SHORT, MAX, UNEXPLAINED, INVALID = 0, 1, 2, 3, 4
CLASS_NAMES: dict[int, str] = {
    HIT: "hit",
    SHORT: "short",
    MAX: "max",
    UNEXPLAINED: "unexplained",
    INVALID: "invalid",
}


@dataclass(frozen=True)
class BeamClasses:
    """Per-scan beam geometry and classes, S scans by B beams.

    ``laser_pose`` float64 (S, 3); ``end_points`` float32 (S, B, 2) measured end points in the
    map frame (NaN for invalid readings); ``expected_m`` float32 (S, B) ray-cast expected
    ranges; ``expected_points`` float32 (S, B, 2) their end points; ``end_point_distance_m``
    float64 (S, B) (NaN for max and invalid readings); ``classes`` uint8 (S, B).
    """

    laser_pose: F64
    end_points: F32
    expected_m: F32
    expected_points: F32
    end_point_distance_m: F64
    classes: NDArray[np.uint8]

    def counts(self) -> dict[str, int]:
        """Return the number of beams of each class over all scans."""
        c = np.bincount(self.classes.reshape(-1), minlength=len(CLASS_NAMES))
        return {name: int(c[k]) for k, name in CLASS_NAMES.items()}

    def drawn(self) -> NDArray[np.bool_]:
        """Return bool (S, B): the beams a recording draws (all but the invalid readings)."""
        out: NDArray[np.bool_] = self.classes != INVALID
        return out

    def hit_share(self) -> F64:
        """Return float64 (S,) the share of hits among valid non-max beams (NaN without any)."""
        valid = (self.classes != MAX) & (self.classes != INVALID)
        n = valid.sum(axis=1)
        hits = (self.classes == HIT).sum(axis=1)
        with np.errstate(invalid="ignore", divide="ignore"):
            out: F64 = np.where(n > 0, hits / np.maximum(n, 1), np.nan)
        return out


def classify_beams(
    scans: ScanSequence,
    pose: F64,
    grid: OccupancyGrid,
    agreement: AgreementMap,
    tolerance_m: float,
    occupied_threshold: float,
) -> BeamClasses:
    """Return the beams of every scan drawn from ``pose`` (S, 3) and their classes."""
    pose = np.ascontiguousarray(pose, dtype=np.float64)
    s, b = scans.ranges_m.shape
    angles = scans.beam_angles_rad()
    ranges = np.ascontiguousarray(scans.ranges_m, dtype=np.float64)
    lp = laser_poses(pose, scans.laser_offset)
    a = lp[:, 2:3] + angles[None, :]
    cos_a, sin_a = np.cos(a), np.sin(a)
    end = np.empty((s, b, 2), dtype=np.float32)
    end[..., 0] = lp[:, 0:1] + ranges * cos_a
    end[..., 1] = lp[:, 1:2] + ranges * sin_a
    caster = make_caster("exact", grid, occupied_threshold=occupied_threshold)
    expected = (
        caster.cast_many(lp, angles, scans.range_max_m) if s else np.zeros((0, b), np.float32)
    )
    exp_pts = np.empty((s, b, 2), dtype=np.float32)
    exp_pts[..., 0] = lp[:, 0:1] + expected * cos_a
    exp_pts[..., 1] = lp[:, 1:2] + expected * sin_a
    dist = np.empty((s, b))
    near = np.empty((s, b), dtype=np.int8)
    for i in range(s):
        offset = np.ascontiguousarray(scans.laser_offset[i])
        geo = (agreement.resolution_m, agreement.origin_x_m, agreement.origin_y_m)
        dist[i] = end_point_distances(
            pose[i], offset, angles, ranges[i], scans.range_max_m, agreement.dist_m, *geo
        )
        # The filter's scan agreement: exact distance from the end point to an obstacle cell.
        near[i] = end_point_near_mask(
            pose[i], offset, angles, ranges[i], scans.range_max_m, agreement.occupied, *geo,
            tolerance_m,
        )  # fmt: skip
    classes = np.full((s, b), UNEXPLAINED, dtype=np.uint8)
    is_max = np.isnan(dist)
    with np.errstate(invalid="ignore"):
        short = ranges < expected.astype(np.float64) - tolerance_m
        hit = near == 1
    classes[short] = SHORT
    classes[hit] = HIT
    classes[is_max] = MAX
    classes[np.isnan(ranges)] = INVALID
    return BeamClasses(lp, end, expected, exp_pts, dist, classes)
