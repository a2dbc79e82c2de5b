"""Jumps of a traced path against the odometry: where the prior is cut, where a jump belongs.

Where the traced path jumps (a relocalization in the genealogy, or a kidnapping), the odometry
prior does not tie the two sides, and the jump is first moved to the scan where the end points
switch from the segment before to the segment after, both carried across it by the odometry:
the genealogy relocalizes only when injected particles take over, often seconds after the
robot was carried off.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from mcl.geometry import compose_delta, odometry_delta, wrap_angle
from mcl.offline.energy import map_cost

__all__ = ["move_breaks", "unlink_jumps"]


@njit(cache=True)
def unlink_jumps(path, odom, sig, break_m, break_rad):  # type: ignore[no-untyped-def]
    """Return sig (S, 2) with inf where path (S, 3) jumps against the odometry (no prior)."""
    out = sig.copy()
    for t in range(1, path.shape[0]):
        if _is_break(path, odom, t, break_m, break_rad):
            out[t, 0] = np.inf
            out[t, 1] = np.inf
    return out


@njit(cache=True)
def _undo_delta(pose, prev, cur):  # type: ignore[no-untyped-def]
    """Return the pose (3,) that the noise-free odometry motion prev -> cur takes to ``pose``."""
    rot1, trans, rot2 = odometry_delta(prev, cur)
    heading = pose[2] - rot2
    out = np.empty(3)
    out[0] = pose[0] - trans * math.cos(heading)
    out[1] = pose[1] - trans * math.sin(heading)
    out[2] = wrap_angle(heading - rot1)
    return out


@njit(cache=True)
def _is_break(path, odom, t, break_m, break_rad):  # type: ignore[no-untyped-def]
    """Return whether path (S, 3) jumps against the odometry between scans t - 1 and t."""
    pred = compose_delta(path[t - 1], odom[t - 1], odom[t])
    jump = math.hypot(path[t, 0] - pred[0], path[t, 1] - pred[1])
    return jump > break_m or abs(wrap_angle(path[t, 2] - pred[2])) > break_rad


@njit(cache=True)
def _best_change(out, lo, b, odom, off, bx, by, nb, dist, res, ox, oy, table, dmax):  # type: ignore[no-untyped-def]
    """Return (s, carried-back poses (b - lo, 3)): where in lo < s <= b the jump at b belongs.

    The segment from b is carried back by the noise-free odometry to scan lo; s minimizes the
    end-point energy of the path's own poses before s plus the carried-back poses from s (a
    single change point; ties keep b; the path keeps its pose at lo).
    """
    n = b - lo
    back = np.empty((n, 3))
    nxt = out[b]
    for t in range(b - 1, lo - 1, -1):
        nxt = _undo_delta(nxt, odom[t], odom[t + 1])
        back[t - lo] = nxt
    own = np.empty(n)
    bk = np.empty(n)
    for i in range(n):
        t = lo + i
        own[i] = map_cost(out[t, 0], out[t, 1], out[t, 2], off[t], bx[t], by[t], nb[t], dist,
                           res, ox, oy, table, dmax)  # fmt: skip
        bk[i] = map_cost(back[i, 0], back[i, 1], back[i, 2], off[t], bx[t], by[t], nb[t], dist,
                          res, ox, oy, table, dmax)  # fmt: skip
    energy = 0.0
    for i in range(n):
        energy += bk[i]
    at = np.empty(n + 1)  # at[i]: the energy with the jump at lo + i
    at[0] = energy
    for i in range(n):
        energy += own[i] - bk[i]
        at[i + 1] = energy
    best = n  # keep b unless moving the jump lowers the energy
    for i in range(1, n):
        if at[i] < at[best]:
            best = i
    return lo + best, back


@njit(cache=True)
def move_breaks(  # type: ignore[no-untyped-def]
    path, odom, off, bx, by, nb, dist, res, ox, oy, table, dmax, break_m, break_rad, across
):  # fmt: skip
    """Return a copy of path (S, 3) with each jump moved back to the scan the end points choose.

    Where the path jumps between scans b - 1 and b (a relocalization: the genealogy continues
    from the heaviest earlier cluster until injected particles take over, often seconds after
    the robot was kidnapped), the segment after is carried back by the noise-free odometry,
    and the jump moves to the scan that the end points choose (``_best_change``). A jump only
    moves earlier: the genealogy relocalizes late, never early, and carrying a segment forward
    by dead reckoning would compare it with the raw cluster means of a filter that has just
    converged. The segment is carried back to the previous jump, or with ``across`` over
    earlier jumps to the start of the log, the jumps taken from the last one back: after a
    kidnapping the genealogy often relocalizes in a burst of jumps between short-lived
    clusters of injected particles, and only the last segment is the robot.
    """
    s_n = path.shape[0]
    out = path.copy()
    breaks = [t for t in range(1, s_n) if _is_break(path, odom, t, break_m, break_rad)]
    if across:
        limit = s_n  # jumps at or after limit were overwritten by a carried-back segment
        for k in range(len(breaks) - 1, -1, -1):
            b = breaks[k]
            if b >= limit:
                continue
            s, back = _best_change(out, 0, b, odom, off, bx, by, nb, dist, res, ox, oy, table,
                                   dmax)  # fmt: skip
            out[s:b] = back[s:]
            limit = s
        return out
    lo = 0  # where the segment before begins: the previous jump, as moved
    for b in breaks:
        s, back = _best_change(out, lo, b, odom, off, bx, by, nb, dist, res, ox, oy, table, dmax)
        out[s:b] = back[s - lo :]
        lo = s
    return out
