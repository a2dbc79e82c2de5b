"""The beam mixture's sampler draws the model's distribution."""

from __future__ import annotations

import numpy as np
import pytest

from mcl.calibration.beam_mixture import sample_beam_model
from mcl.calibration.slices import model_slice
from tests.mcl.calibration._data import TRUE, Z_MAX_M


def test_sampler_draws_the_mixture() -> None:
    """Readings drawn at z* = 4 m follow the model's CDF (Kolmogorov-Smirnov distance)."""
    rng = np.random.Generator(np.random.PCG64(8))
    z = np.sort(sample_beam_model(np.full(40_000, 4.0), TRUE, Z_MAX_M, rng))
    assert np.all((z >= 0) & (z <= Z_MAX_M))
    assert np.mean(z >= Z_MAX_M) == pytest.approx(TRUE.z_max, abs=0.005)
    step = 0.001
    grid = np.arange(0.0, Z_MAX_M, step) + step / 2
    sl = model_slice(TRUE, Z_MAX_M, 4.0, grid)
    cdf_model = np.cumsum(sl.total) * step  # at the grid cells' upper edges
    cdf_data = np.searchsorted(z, grid + step / 2, side="left") / z.size  # z < edge
    assert np.abs(cdf_model - cdf_data).max() < 0.01
