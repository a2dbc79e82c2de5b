"""The beam model's mixture p(z | z*) as calibration sees it: intrinsics, densities, a sampler.

The model of Probabilistic Robotics (Thrun, Burgard, Fox 2005), Table 6.1, with the intrinsic
parameters Theta of Table 6.2: a hit Gaussian truncated to [0, z_max] and renormalized, an
exponential short component truncated to [0, z*] and renormalized, a point mass at the maximum
range, and a uniform density on [0, z_max). Ranges ``z`` and expected ranges ``z*`` are in
metres. The likelihood is taken with respect to Lebesgue measure on [0, z_max) plus a unit
point mass at z_max, so a reading z >= z_max has the max weight as its probability.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit

from mcl.params import param
from mcl.sensors.beam import BeamModelParams
from mcl.types import F64

__all__ = [
    "INV_SQRT_2PI",
    "MIN_WEIGHT",
    "TAIL_SIGMAS",
    "BeamIntrinsics",
    "beam_component_densities",
    "component_densities",
    "hit_mass",
    "sample_beam_model",
]

_SQRT2 = math.sqrt(2.0)
INV_SQRT_2PI = 1.0 / math.sqrt(2.0 * math.pi)
TAIL_SIGMAS = 8.5  # standard deviations beyond which a Gaussian tail is below float64 precision
MIN_WEIGHT = 1e-6  # floor on mixture weights written to configs (z_rand must be > 0)


@dataclass(frozen=True)
class BeamIntrinsics:
    """The intrinsic parameters Theta of the beam model (Thrun Table 6.2), SI units.

    The four mixture weights sum to 1.
    """

    z_hit: float = param(
        doc="Weight of the hit Gaussian.", unit="probability 0..1", source="z_hit, Thrun Table 6.2"
    )
    z_short: float = param(
        doc="Weight of the short-reading exponential.",
        unit="probability 0..1",
        source="z_short, Thrun Table 6.2",
    )
    z_max: float = param(
        doc="Weight of the max-range point mass.",
        unit="probability 0..1",
        source="z_max, Thrun Table 6.2",
    )
    z_rand: float = param(
        doc="Weight of the uniform random-reading density.",
        unit="probability 0..1",
        source="z_rand, Thrun Table 6.2",
    )
    sigma_hit_m: float = param(
        doc="Std of the hit Gaussian before truncation.",
        unit="m",
        source="sigma_hit, Thrun Table 6.2",
    )
    lambda_short_per_m: float = param(
        doc="Rate of the short-reading exponential.",
        unit="1/m",
        source="lambda_short, Thrun Table 6.2",
    )

    def __post_init__(self) -> None:
        w = self.weights()
        if min(w) < 0 or not math.isclose(sum(w), 1.0, rel_tol=1e-9, abs_tol=1e-9):
            raise ValueError(f"mixture weights must be >= 0 and sum to 1, got {w}")
        if not (self.sigma_hit_m > 0 and self.lambda_short_per_m > 0):
            raise ValueError("sigma_hit_m and lambda_short_per_m must be > 0")

    def weights(self) -> tuple[float, float, float, float]:
        """Return (z_hit, z_short, z_max, z_rand)."""
        return (self.z_hit, self.z_short, self.z_max, self.z_rand)

    @classmethod
    def from_beam_params(cls, params: BeamModelParams) -> BeamIntrinsics:
        """Return the intrinsics of a BeamModelParams (weights normalized, tracking sigma)."""
        zh, zs, zm, zr = params.weights()
        return cls(zh, zs, zm, zr, params.sigma_hit_m, params.lambda_short_per_m)

    def to_beam_params(self, base: BeamModelParams) -> BeamModelParams:
        """Return ``base`` with these intrinsics (weights floored at MIN_WEIGHT, renormalized).

        ``sigma_hit_global_m`` (the broad model used before convergence) is kept unless it is
        narrower than the learned sigma, in which case it becomes the learned sigma.
        """
        w = np.maximum(np.array(self.weights()), MIN_WEIGHT)
        w = w / w.sum()
        return BeamModelParams(
            z_hit=float(w[0]),
            z_short=float(w[1]),
            z_max=float(w[2]),
            z_rand=float(w[3]),
            sigma_hit_m=self.sigma_hit_m,
            sigma_hit_global_m=max(base.sigma_hit_global_m, self.sigma_hit_m),
            lambda_short_per_m=self.lambda_short_per_m,
            n_beams_used=base.n_beams_used,
            tempering=base.tempering,
            table_resolution_m=base.table_resolution_m,
        )


@njit(cache=True)
def hit_mass(zstar: float, sigma: float, z_max: float) -> float:
    """Return the N(z*, sigma^2) probability of [0, z_max] (the truncation constant's inverse).

    Exactly 1.0 in float64 when both ends are more than 8.5 sigma away (the tails are
    below 1e-17), which skips the two erf calls for most readings.
    """
    if zstar > TAIL_SIGMAS * sigma and z_max - zstar > TAIL_SIGMAS * sigma:
        return 1.0
    s2 = sigma * _SQRT2
    return 0.5 * (math.erf((z_max - zstar) / s2) - math.erf(-zstar / s2))


@njit(cache=True)
def component_densities(
    z: float, zs: float, z_max: float, sigma: float, lam: float
) -> tuple[float, float, float]:
    """Return (p_hit, p_short, p_rand) densities (1/m) of a reading z < z_max given z*."""
    d = (z - zs) / sigma
    mass = hit_mass(zs, sigma, z_max)
    p_hit = 0.0
    if mass > 0.0:
        p_hit = math.exp(-0.5 * d * d) * INV_SQRT_2PI / (sigma * mass)
    p_short = 0.0
    if zs > 0.0 and z <= zs:
        p_short = lam * math.exp(-lam * z) / (-math.expm1(-lam * zs))
    return p_hit, p_short, 1.0 / z_max


def sample_beam_model(
    zstar_m: F64, params: BeamIntrinsics, range_max_m: float, rng: np.random.Generator
) -> F64:
    """Return float64 (n,) readings drawn from p(z | z*) for expected ranges z* (n,).

    Draws the component, then: a Gaussian truncated to [0, z_max) (rejection), an exponential
    truncated to [0, z*] (inverse CDF), z_max, or a uniform on [0, z_max). Thrun Table 6.1.
    """
    zs = np.clip(np.asarray(zstar_m, dtype=np.float64).reshape(-1), 0.0, range_max_m)
    n = zs.size
    w = np.array(params.weights())
    comp = np.searchsorted(np.cumsum(w), rng.random(n) * w.sum(), side="right")
    comp = np.minimum(comp, 3)
    out = np.empty(n)
    hit = np.flatnonzero(comp == 0)
    draw = zs[hit] + params.sigma_hit_m * rng.standard_normal(hit.size)
    bad = np.flatnonzero((draw < 0.0) | (draw >= range_max_m))
    while bad.size:
        draw[bad] = zs[hit[bad]] + params.sigma_hit_m * rng.standard_normal(bad.size)
        bad = bad[(draw[bad] < 0.0) | (draw[bad] >= range_max_m)]
    out[hit] = draw
    short = np.flatnonzero(comp == 1)
    lam = params.lambda_short_per_m
    u = rng.random(short.size)
    out[short] = -np.log1p(u * np.expm1(-lam * zs[short])) / lam
    out[comp == 2] = range_max_m
    rand = np.flatnonzero(comp == 3)
    out[rand] = rng.random(rand.size) * range_max_m
    return out


def beam_component_densities(
    z_m: F64, zstar_m: F64, params: BeamIntrinsics, range_max_m: float
) -> F64:
    """Return float64 (3, G): weighted hit, short, rand densities (1/m) on a grid z (G,).

    Averaged over the expected ranges z* (K,) (one value: p(z | z*) itself); readings at or
    beyond range_max have density 0 (the max component is a point mass of weight z_max).
    """
    z = np.asarray(z_m, dtype=np.float64).reshape(1, -1)
    zs = np.clip(np.asarray(zstar_m, dtype=np.float64).reshape(-1, 1), 0.0, range_max_m)
    sig = params.sigma_hit_m
    lam = params.lambda_short_per_m
    inside = (z >= 0.0) & (z < range_max_m)
    s2 = sig * _SQRT2
    mass = np.array(
        [0.5 * (math.erf((range_max_m - v) / s2) - math.erf(-v / s2)) for v in zs[:, 0]]
    ).reshape(-1, 1)
    hit = np.exp(-0.5 * ((z - zs) / sig) ** 2) * INV_SQRT_2PI / (sig * np.maximum(mass, 1e-300))
    denom = -np.expm1(-lam * zs)
    with np.errstate(divide="ignore", invalid="ignore"):
        short = np.where((z <= zs) & (denom > 0), lam * np.exp(-lam * z) / denom, 0.0)
    out = np.stack([
        params.z_hit * np.where(inside, hit, 0.0).mean(axis=0),
        params.z_short * np.where(inside, short, 0.0).mean(axis=0),
        np.where(inside[0], params.z_rand / range_max_m, 0.0),
    ])  # fmt: skip
    return out
