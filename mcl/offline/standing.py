"""The offline path of a robot that stands still before it moves.

Scans taken while the robot stands still all see the same place, and the filter holds its
update until the odometry passes the motion gate (AMCL's update_min_d / update_min_a), so
the genealogy says little about where the robot stood. The offline path knows more: the
pose at which the robot starts to move, traced back from where it localized, or, where the
path still jumps in the first metres of driving, the pose after its last jump. Every earlier
scan takes that pose, carried back by the odometry between them.
"""

from __future__ import annotations

import numpy as np

from mcl.evaluation.agreement import odometry_jumps_m
from mcl.geometry import compose_delta
from mcl.motion.odometry import OdometryMotionParams, moved_enough
from mcl.types import F64

__all__ = ["first_moving_scan", "hold_standing_start"]


def first_moving_scan(odom: F64, params: OdometryMotionParams) -> int:
    """Return the index of the first odometry pose (S, 3) past the motion gate from pose 0.

    ``len(odom)`` when the robot never moves that far; 0 for an empty sequence.
    """
    o = np.asarray(odom, dtype=np.float64)
    for i in range(1, o.shape[0]):  # scans, not particles or beams: stops at the first move
        if moved_enough(o[0], o[i], params):
            return i
    return int(o.shape[0])


def hold_standing_start(
    path: F64, odom: F64, params: OdometryMotionParams, max_carry_m: float = 0.0
) -> F64:
    """Return a copy of ``path`` (S, 3) whose standing start holds the pose where it localizes.

    The anchor is the first moving scan (``first_moving_scan``), or, where the path jumps
    (more than ``max_carry_m`` beyond the odometry, mcl.evaluation.agreement.odometry_jumps_m)
    within the first ``max_carry_m`` (m) of driving after it, the scan after its last such
    jump: the filter localizes only once the robot moves, and so little odometry is more
    certain than the path's poses before it settles. Every scan before the anchor takes its
    pose moved back by the odometry between them (Thrun et al. 2005, Table 5.6, noise-free).
    When the robot never passes the gate, the last pose is carried back the same way.
    """
    out = np.array(path, dtype=np.float64, copy=True)
    o = np.asarray(odom, dtype=np.float64)
    if o.shape != out.shape:
        raise ValueError(f"path {out.shape} and odometry {o.shape} must both be (S, 3)")
    s = out.shape[0]
    if s == 0:
        return out
    m = min(first_moving_scan(o, params), s - 1)
    if max_carry_m > 0:
        driven_m = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(o[m:, :2], axis=0).T))])
        window = m + int(np.searchsorted(driven_m, max_carry_m, side="right"))  # scans m..window-1
        jumps = np.flatnonzero(odometry_jumps_m(out[m:window], o[m:window]) > max_carry_m)
        if jumps.size:
            m += int(jumps[-1])  # where the path settles within that drive
    for i in range(m):  # the standing scans
        out[i] = compose_delta(out[m], o[m], o[i])
    return out
