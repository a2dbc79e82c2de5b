"""Odometry motion model (Thrun, Burgard, Fox: Probabilistic Robotics, Table 5.6)."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit, prange

from mcl.types import F64


@dataclass(frozen=True)
class OdometryMotionParams:
    """Noise of the rot1-trans-rot2 odometry model, in SI units (variances, Thrun Table 5.6).

    - ``alpha1``: rotation noise from rotation, rad^2 per rad^2 ("alpha1, Thrun 5.4").
    - ``alpha2``: rotation noise from translation, rad^2 per m^2 ("alpha2").
    - ``alpha3``: translation noise from translation, m^2 per m^2 ("alpha3").
    - ``alpha4``: translation noise from rotation, m^2 per rad^2 ("alpha4").

    The seed project's values (1e-4, 1e-4, 1e-2, 1e-2) were tuned in centimetres; in SI they
    are (1e-4, 1.0, 1e-2, 1e-6). ``update_min_d_m`` / ``update_min_a_rad`` are AMCL's gates:
    the filter skips an update until the robot has translated or rotated at least this much.
    """

    alpha1: float = 0.05
    alpha2: float = 0.5
    alpha3: float = 0.05
    alpha4: float = 0.005
    update_min_d_m: float = 0.02
    update_min_a_rad: float = 0.03

    def __post_init__(self) -> None:
        for name in ("alpha1", "alpha2", "alpha3", "alpha4", "update_min_d_m", "update_min_a_rad"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v >= 0.0):
                raise ValueError(f"{name} must be finite and >= 0, got {v}")

    def as_array(self) -> F64:
        """Return float64 (4,) [alpha1, alpha2, alpha3, alpha4] for the kernels."""
        return np.array([self.alpha1, self.alpha2, self.alpha3, self.alpha4], dtype=np.float64)


@njit(cache=True)
def wrap_angle(a: float) -> float:
    """Return ``a`` wrapped to [-pi, pi)."""
    return (a + math.pi) % (2.0 * math.pi) - math.pi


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
def _min_turn(a: float) -> float:
    """Return the rotation's size modulo driving backwards (AMCL's fix for reversing robots)."""
    a = abs(wrap_angle(a))
    return min(a, math.pi - a)


@njit(cache=True, parallel=True)
def sample_odometry_motion(
    x: F64, y: F64, theta: F64, prev: F64, cur: F64, alphas: F64, noise: F64
) -> tuple[F64, F64, F64]:
    """Return new (x, y, theta) arrays (N,) after the odometry motion prev -> cur (3,).

    ``noise`` is float64 (N, 3) of standard normal draws made by the caller's Generator, so the
    result does not depend on the thread count. Variances follow Thrun Table 5.6; the rotation
    noise uses the smaller of rot and pi - rot so that reversing is not a half turn (AMCL).
    """
    rot1, trans, rot2 = odometry_delta(prev, cur)
    r1 = _min_turn(rot1)
    r2 = _min_turn(rot2)
    a1, a2, a3, a4 = alphas[0], alphas[1], alphas[2], alphas[3]
    sd_rot1 = math.sqrt(a1 * r1 * r1 + a2 * trans * trans)
    sd_trans = math.sqrt(a3 * trans * trans + a4 * (r1 * r1 + r2 * r2))
    sd_rot2 = math.sqrt(a1 * r2 * r2 + a2 * trans * trans)
    n = x.shape[0]
    nx = np.empty(n)
    ny = np.empty(n)
    nt = np.empty(n)
    for i in prange(n):
        h_rot1 = rot1 - sd_rot1 * noise[i, 0]
        h_trans = trans - sd_trans * noise[i, 1]
        h_rot2 = rot2 - sd_rot2 * noise[i, 2]
        heading = theta[i] + h_rot1
        nx[i] = x[i] + h_trans * math.cos(heading)
        ny[i] = y[i] + h_trans * math.sin(heading)
        nt[i] = wrap_angle(heading + h_rot2)
    return nx, ny, nt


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
