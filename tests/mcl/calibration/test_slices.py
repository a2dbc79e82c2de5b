"""The model next to the data: a slice's densities and histogram integrate to one."""

from __future__ import annotations

import numpy as np
import pytest

from mcl.calibration.slices import model_slice
from tests.mcl.calibration._data import TRUE, Z_MAX_M, draw


def test_model_slice_integrates_to_one() -> None:
    grid = np.arange(0.0, Z_MAX_M, 0.001) + 0.0005
    sl = model_slice(TRUE, Z_MAX_M, 4.0, grid)
    assert sl.total.sum() * 0.001 + sl.max_mass == pytest.approx(1.0, abs=1e-4)
    z, zs = draw(TRUE, 20_000, seed=9)
    sl = model_slice(TRUE, Z_MAX_M, 4.0, grid, z, zs)
    assert sl.n_readings == int(np.sum(np.abs(zs - 4.0) <= sl.half_width_m))
    edges = np.linspace(0.0, Z_MAX_M, 81)
    assert sl.histogram(edges).sum() * 0.1 + sl.max_fraction == pytest.approx(1.0)


def test_invalid_readings_are_not_in_a_slice() -> None:
    grid = np.arange(0.0, Z_MAX_M, 0.01) + 0.005
    z, zs = draw(TRUE, 5000, seed=3)
    z_nan = z.copy()
    z_nan[::4] = np.nan
    keep = ~np.isnan(z_nan)
    got = model_slice(TRUE, Z_MAX_M, 4.0, grid, z_nan, zs)
    want = model_slice(TRUE, Z_MAX_M, 4.0, grid, z[keep], zs[keep])
    assert got.n_readings == want.n_readings > 0 and np.isfinite(got.readings_m).all()
    np.testing.assert_array_equal(got.readings_m, want.readings_m)
    np.testing.assert_array_equal(got.total, want.total)
    assert got.max_fraction == want.max_fraction
    edges = np.linspace(0.0, Z_MAX_M, 81)
    np.testing.assert_array_equal(got.histogram(edges), want.histogram(edges))
