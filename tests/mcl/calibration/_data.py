"""A known beam mixture and readings drawn from it, shared by the calibration's tests."""

from __future__ import annotations

import numpy as np

from mcl.calibration.beam_mixture import BeamIntrinsics, sample_beam_model

Z_MAX_M = 8.0
TRUE = BeamIntrinsics(
    z_hit=0.6, z_short=0.15, z_max=0.05, z_rand=0.2, sigma_hit_m=0.15, lambda_short_per_m=0.8
)


def draw(params: BeamIntrinsics, n: int, seed: int, lo: float = 0.3) -> tuple[np.ndarray, ...]:
    rng = np.random.Generator(np.random.PCG64(seed))
    zstar = rng.uniform(lo, Z_MAX_M, n)
    return sample_beam_model(zstar, params, Z_MAX_M, rng), zstar
