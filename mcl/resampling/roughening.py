"""Roughening: Gaussian jitter after resampling against particle impoverishment.

After Gordon, Salmond and Smith (1993, sec. 4.1): sigma_d = K * E_d * N^(-1/d) per state
component d, with E_d the extent of the particle cloud in that component and d = 3.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit, prange

from mcl.geometry import wrap_angle, wrap_angles
from mcl.params import param
from mcl.particles import Particles
from mcl.types import F64

__all__ = ["RougheningParams", "jitter_poses", "roughen", "roughening_sigma"]


@dataclass(frozen=True)
class RougheningParams:
    """Roughening after resampling (Gordon, Salmond, Smith 1993, sec. 4.1).

    Each resampled particle gets N(0, sigma_d^2) added to x, y and theta, with
    sigma_d = ``k`` * E_d * N^(-1/3), E_d the extent (max - min) of the resampled cloud in that
    component (heading: of its deviations from the circular mean), N the particle count.
    """

    enabled: bool = param(
        False, "Apply roughening after each resampling (off: the plain bootstrap filter).",
        unit="bool",
    )  # fmt: skip
    k: float = param(
        0.2, "Tuning constant of the jitter (the paper uses 0.2).", unit="dimensionless",
        source="K, Gordon et al. 1993",
    )  # fmt: skip
    max_sigma_m: float | None = param(
        0.5, "Cap on the position jitter, so a cloud still spread over the map is not blown "
        "further apart; None: no cap.", unit="m",
    )  # fmt: skip
    max_sigma_rad: float | None = param(0.5, "Cap on the heading jitter; None: no cap.", unit="rad")

    def __post_init__(self) -> None:
        if not (math.isfinite(self.k) and self.k >= 0):
            raise ValueError(f"k must be finite and >= 0, got {self.k}")
        for name in ("max_sigma_m", "max_sigma_rad"):
            v = getattr(self, name)
            if v is not None and not v >= 0:
                raise ValueError(f"{name} must be >= 0 or None, got {v}")


@njit(cache=True, parallel=True)
def jitter_poses(x: F64, y: F64, theta: F64, noise: F64, sigma: F64) -> tuple[F64, F64, F64]:
    """Return new (x, y, theta) (N,) = old + sigma (3,) * noise (N, 3), heading wrapped."""
    n = x.shape[0]
    nx = np.empty(n)
    ny = np.empty(n)
    nt = np.empty(n)
    for i in prange(n):
        nx[i] = x[i] + sigma[0] * noise[i, 0]
        ny[i] = y[i] + sigma[1] * noise[i, 1]
        nt[i] = wrap_angle(theta[i] + sigma[2] * noise[i, 2])
    return nx, ny, nt


def roughening_sigma(p: Particles, params: RougheningParams) -> F64:
    """Return float64 (3,) the roughening std (m, m, rad) of particle set ``p`` (Gordon 1993)."""
    n = len(p)
    mean_t = math.atan2(float(np.sin(p.theta).mean()), float(np.cos(p.theta).mean()))
    dt = wrap_angles(p.theta - mean_t)
    extent = np.array([np.ptp(p.x), np.ptp(p.y), np.ptp(dt)], dtype=np.float64)
    sigma: F64 = params.k * extent * n ** (-1.0 / 3.0)
    if params.max_sigma_m is not None:
        sigma[:2] = np.minimum(sigma[:2], params.max_sigma_m)
    if params.max_sigma_rad is not None:
        sigma[2] = min(float(sigma[2]), params.max_sigma_rad)
    return sigma


def roughen(p: Particles, params: RougheningParams, rng: np.random.Generator) -> Particles:
    """Return a roughened copy of ``p`` (weights kept); noise drawn from ``rng``."""
    sigma = roughening_sigma(p, params)
    noise = rng.standard_normal((len(p), 3))
    x, y, t = jitter_poses(p.x, p.y, p.theta, noise, sigma)
    return Particles(x, y, t, p.log_w.copy())
