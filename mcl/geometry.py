"""Planar geometry shared by every part: angle wrapping, SE(2) algebra, laser poses.

Poses are (x_m, y_m, theta_rad). The scalar helpers are Numba kernels usable from other
kernels; the array helpers are NumPy and take poses as (..., 3) arrays. Every angle is wrapped
as ``(a + pi) % (2 pi) - pi``, to [-pi, pi).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from mcl.types import F64

__all__ = [
    "compose",
    "compose_delta",
    "inverse",
    "laser_pose",
    "laser_poses",
    "odometry_delta",
    "wrap_angle",
    "wrap_angles",
]


@njit(cache=True)
def wrap_angle(a: float) -> float:
    """Return the angle ``a`` (rad) wrapped to [-pi, pi)."""
    return (a + math.pi) % (2.0 * math.pi) - math.pi


def wrap_angles(a: F64) -> F64:
    """Return float64 angles (...) wrapped to [-pi, pi) (a new array)."""
    out: F64 = (np.asarray(a, dtype=np.float64) + math.pi) % (2.0 * math.pi) - math.pi
    return out


def compose(a: F64, b: F64) -> F64:
    """Return the SE(2) composition a (+) b of poses (..., 3): b expressed in a's frame."""
    a = np.asarray(a, dtype=np.float64)
    b = np.asarray(b, dtype=np.float64)
    c, s = np.cos(a[..., 2]), np.sin(a[..., 2])
    x = a[..., 0] + c * b[..., 0] - s * b[..., 1]
    y = a[..., 1] + s * b[..., 0] + c * b[..., 1]
    out: F64 = np.stack([x, y, wrap_angles(a[..., 2] + b[..., 2])], axis=-1)
    return out


def inverse(a: F64) -> F64:
    """Return the SE(2) inverse of poses (..., 3)."""
    a = np.asarray(a, dtype=np.float64)
    c, s = np.cos(a[..., 2]), np.sin(a[..., 2])
    x = -(c * a[..., 0] + s * a[..., 1])
    y = s * a[..., 0] - c * a[..., 1]
    out: F64 = np.stack([x, y, wrap_angles(-a[..., 2])], axis=-1)
    return out


@njit(cache=True)
def odometry_delta(prev: F64, cur: F64) -> tuple[float, float, float]:
    """Return (rot1_rad, trans_m, rot2_rad) between two odometry poses (3,), Thrun Table 5.6."""
    dx = cur[0] - prev[0]
    dy = cur[1] - prev[1]
    trans = math.sqrt(dx * dx + dy * dy)
    # Below a millimetre the bearing of the motion is noise: treat it as pure rotation.
    rot1 = wrap_angle(math.atan2(dy, dx) - prev[2]) if trans > 1e-3 else 0.0
    rot2 = wrap_angle(cur[2] - prev[2] - rot1)
    return rot1, trans, rot2


@njit(cache=True)
def compose_delta(pose: F64, prev: F64, cur: F64) -> F64:
    """Return ``pose`` (3,) moved by the noise-free odometry motion prev -> cur (3,)."""
    rot1, trans, rot2 = odometry_delta(prev, cur)
    out = np.empty(3)
    heading = pose[2] + rot1
    out[0] = pose[0] + trans * math.cos(heading)
    out[1] = pose[1] + trans * math.sin(heading)
    out[2] = wrap_angle(heading + rot2)
    return out


@njit(cache=True)
def laser_pose(x: float, y: float, theta: float, offset: F64) -> tuple[float, float, float]:
    """Return the laser pose (x_m, y_m, theta_rad) of a robot pose with laser ``offset`` (3,).

    The heading is not wrapped (beam angles are added to it before use).
    """
    c = math.cos(theta)
    s = math.sin(theta)
    return (x + c * offset[0] - s * offset[1], y + s * offset[0] + c * offset[1], theta + offset[2])


def laser_poses(pose: F64, offset: F64) -> F64:
    """Return float64 (N, 3) laser poses of robot poses (N, 3) with offsets (3,) or (N, 3).

    The heading is not wrapped, as in ``laser_pose``.
    """
    p = np.asarray(pose, dtype=np.float64)
    o = np.broadcast_to(np.asarray(offset, dtype=np.float64), p.shape)
    c = np.cos(p[:, 2])
    s = np.sin(p[:, 2])
    out = np.empty(p.shape, dtype=np.float64)
    out[:, 0] = p[:, 0] + c * o[:, 0] - s * o[:, 1]
    out[:, 1] = p[:, 1] + s * o[:, 0] + c * o[:, 1]
    out[:, 2] = p[:, 2] + o[:, 2]
    return out
