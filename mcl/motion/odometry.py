"""Odometry motion model (Thrun, Burgard, Fox: Probabilistic Robotics, Table 5.6)."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit, prange

from mcl.geometry import odometry_delta, wrap_angle
from mcl.params import param
from mcl.particles import Particles
from mcl.types import F64

__all__ = ["OdometryMotionParams", "moved_enough", "sample_motion", "sample_odometry_motion"]


@dataclass(frozen=True)
class OdometryMotionParams:
    """Noise of the rot1-trans-rot2 odometry model, in SI units (variances, Thrun Table 5.6).

    The seed project's values (1e-4, 1e-4, 1e-2, 1e-2) were tuned in centimetres; in SI they
    are (1e-4, 1.0, 1e-2, 1e-6).
    """

    alpha1: float = param(
        0.05, "Rotation noise from rotation, odometry motion model.",
        unit="rad^2 per rad^2", source="alpha1, Thrun Table 5.6",
    )  # fmt: skip
    alpha2: float = param(
        0.5, "Rotation noise from translation.", unit="rad^2 per m^2",
        source="alpha2, Thrun Table 5.6",
    )  # fmt: skip
    alpha3: float = param(
        0.05, "Translation noise from translation.", unit="m^2 per m^2",
        source="alpha3, Thrun Table 5.6",
    )  # fmt: skip
    alpha4: float = param(
        0.005, "Translation noise from rotation.", unit="m^2 per rad^2",
        source="alpha4, Thrun Table 5.6",
    )  # fmt: skip
    update_min_d_m: float = param(
        0.02, "Motion gate: skip the filter update until the robot has translated this far.",
        unit="m", source="AMCL update_min_d",
    )  # fmt: skip
    update_min_a_rad: float = param(
        0.03, "Motion gate: ...or rotated this much.", unit="rad", source="AMCL update_min_a"
    )

    def __post_init__(self) -> None:
        for name in ("alpha1", "alpha2", "alpha3", "alpha4", "update_min_d_m", "update_min_a_rad"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v >= 0.0):
                raise ValueError(f"{name} must be finite and >= 0, got {v}")

    def as_array(self) -> F64:
        """Return float64 (4,) [alpha1, alpha2, alpha3, alpha4] for the kernels."""
        return np.array([self.alpha1, self.alpha2, self.alpha3, self.alpha4], dtype=np.float64)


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


def sample_motion(
    p: Particles, prev: F64, cur: F64, alphas: F64, rng: np.random.Generator
) -> Particles:
    """Return particles (N,) moved by the odometry motion prev -> cur (3,), weights kept.

    Draws float64 (N, 3) standard normals from ``rng`` (Thrun Table 5.6, sample_motion_model).
    """
    noise = rng.standard_normal((len(p), 3))
    x, y, theta = sample_odometry_motion(p.x, p.y, p.theta, prev, cur, alphas, noise)
    return Particles(x, y, theta, p.log_w)


def moved_enough(ref: F64, odom: F64, params: OdometryMotionParams) -> bool:
    """Return whether odometry pose ``odom`` (3,) passed the motion gate since ``ref`` (3,)."""
    _, trans, _ = odometry_delta(ref, odom)
    dtheta = abs(wrap_angle(odom[2] - ref[2]))
    return trans >= params.update_min_d_m or dtheta >= params.update_min_a_rad
