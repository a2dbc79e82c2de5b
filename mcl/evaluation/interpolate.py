"""Poses of a trajectory at other stamps: linear in position, along the shorter arc in heading.

Times are int64 nanoseconds, poses (N, 3) x_m, y_m, theta_rad.
"""

from __future__ import annotations

import numpy as np

from mcl.geometry import wrap_angles
from mcl.types import B1, F64, I64

__all__ = ["interpolate_poses"]


def interpolate_poses(t_ns: I64, pose: F64, query_ns: I64) -> tuple[F64, B1]:
    """Return (poses (Q, 3) at ``query_ns`` (Q,), bool (Q,) inside the stamps' span).

    Linear in x and y, along the shorter arc in theta; exact at matching stamps. Poses outside
    [t_ns[0], t_ns[-1]] are NaN. ``t_ns`` (N,) must be non-decreasing.
    """
    t = np.asarray(t_ns, dtype=np.int64)
    q = np.asarray(query_ns, dtype=np.int64)
    p = np.asarray(pose, dtype=np.float64).reshape(-1, 3)
    out = np.full((q.shape[0], 3), np.nan)
    if t.shape[0] == 0:
        return out, np.zeros(q.shape[0], dtype=bool)
    inside = (q >= t[0]) & (q <= t[-1])
    qi = q[inside]
    hi = np.clip(np.searchsorted(t, qi, side="left"), 0, t.shape[0] - 1)
    exact = t[hi] == qi
    lo = np.clip(hi - 1, 0, t.shape[0] - 1)
    span = (t[hi] - t[lo]).astype(np.float64)
    frac = np.where(
        exact | (span <= 0), 1.0, (qi - t[lo]).astype(np.float64) / np.maximum(span, 1.0)
    )
    a, b = p[lo], p[hi]
    res = np.empty((qi.shape[0], 3))
    res[:, 0] = a[:, 0] + frac * (b[:, 0] - a[:, 0])
    res[:, 1] = a[:, 1] + frac * (b[:, 1] - a[:, 1])
    res[:, 2] = wrap_angles(a[:, 2] + frac * wrap_angles(b[:, 2] - a[:, 2]))
    out[inside] = res
    return out, inside
