"""Corrupt the true motion into odometry: per-log drift, per-step noise, an offset frame.

The true per-step increments (translation, rotation) are corrupted by a systematic drift drawn
once per log (translation scale error, rotation scale error, heading bias per metre driven)
plus per-step Gaussian noise whose variance grows linearly with the motion (a random walk, so
it does not depend on the integration step), and integrated in an odometry frame whose origin
is an unknown rigid transform away from the map frame.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit

from mcl.geometry import wrap_angle
from mcl.params import param

__all__ = ["OdometryParams", "integrate_odometry"]


@dataclass(frozen=True)
class OdometryParams:
    """Odometry: record timing, per-step noise and systematic drift."""

    period_min_s: float = param(
        0.06,
        "Shortest gap between odometry records; the gap is uniform in [period_min, period_max] "
        "(the Wean logs: ~0.07-0.08 s, 11-13 Hz).",
        unit="s",
    )
    period_max_s: float = param(
        0.10,
        "Longest gap between odometry records; the gap is uniform in [period_min, period_max].",
        unit="s",
    )
    sigma_trans_m_per_sqrt_m: float = param(
        0.01, "Translation noise std per sqrt(metre driven).", unit="m per sqrt(m)"
    )
    sigma_rot_rad_per_sqrt_rad: float = param(
        0.01, "Rotation noise std per sqrt(radian turned).", unit="rad per sqrt(rad)"
    )
    sigma_rot_rad_per_sqrt_m: float = param(
        0.005, "Rotation noise std per sqrt(metre driven).", unit="rad per sqrt(m)"
    )
    scale_error_sd: float = param(
        0.02,
        "Std of the per-log translation scale error e (measured = true * (1 + e)).",
        unit="fraction",
    )
    rot_scale_error_sd: float = param(
        0.02, "Std of the per-log rotation scale error.", unit="fraction"
    )
    heading_bias_sd_rad_per_m: float = param(
        0.005, "Std of the per-log heading drift per metre driven.", unit="rad per m"
    )
    frame_offset_max_m: float = param(
        50.0,
        "The odometry frame's origin is placed uniformly within this distance (per axis) of "
        "the map's, at a uniform random rotation.",
        unit="m",
    )

    def __post_init__(self) -> None:
        if not (0.0 < self.period_min_s <= self.period_max_s):
            raise ValueError("need 0 < period_min_s <= period_max_s")
        noise = (
            self.sigma_trans_m_per_sqrt_m, self.sigma_rot_rad_per_sqrt_rad,
            self.sigma_rot_rad_per_sqrt_m, self.scale_error_sd, self.rot_scale_error_sd,
            self.heading_bias_sd_rad_per_m, self.frame_offset_max_m,
        )  # fmt: skip
        if min(noise) < 0:
            raise ValueError("odometry noise and drift parameters must be >= 0")

    def scaled(self, factor: float) -> OdometryParams:
        """Return these parameters with every noise and drift std multiplied by ``factor``."""
        if factor < 0:
            raise ValueError(f"odometry noise factor must be >= 0, got {factor}")
        return OdometryParams(
            self.period_min_s, self.period_max_s, self.sigma_trans_m_per_sqrt_m * factor,
            self.sigma_rot_rad_per_sqrt_rad * factor, self.sigma_rot_rad_per_sqrt_m * factor,
            self.scale_error_sd * factor, self.rot_scale_error_sd * factor,
            self.heading_bias_sd_rad_per_m * factor, self.frame_offset_max_m,
        )  # fmt: skip


@njit(cache=True)
def integrate_odometry(  # type: ignore[no-untyped-def]
    start, d_trans, d_rot, noise, scale, rot_scale, bias_per_m, s_trans, s_rot_rot, s_rot_trans
):  # fmt: skip
    """Return float64 (n+1, 3) odometry poses: the increments (n,) with drift and noise (n, 2).

    Measured translation ``d (1 + scale) + s_trans sqrt|d| n0``; rotation
    ``r (1 + rot_scale) + bias_per_m |d| + sqrt(s_rot_rot^2 |r| + s_rot_trans^2 |d|) n1``;
    ``noise`` holds standard normal draws; midpoint integration as the truth.
    """
    n = d_trans.shape[0]
    out = np.empty((n + 1, 3))
    x, y, th = start[0], start[1], start[2]
    out[0, 0], out[0, 1], out[0, 2] = x, y, th
    for k in range(n):
        d = d_trans[k]
        r = d_rot[k]
        ad = abs(d)
        md = d * (1.0 + scale) + s_trans * math.sqrt(ad) * noise[k, 0]
        sd_r = math.sqrt(s_rot_rot * s_rot_rot * abs(r) + s_rot_trans * s_rot_trans * ad)
        mr = r * (1.0 + rot_scale) + bias_per_m * ad + sd_r * noise[k, 1]
        mid = th + 0.5 * mr
        x += md * math.cos(mid)
        y += md * math.sin(mid)
        th = wrap_angle(th + mr)
        out[k + 1, 0], out[k + 1, 1], out[k + 1, 2] = x, y, th
    return out
