"""Roughening (Gordon, Salmond, Smith 1993): the jitter's std and the identity at k = 0."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from mcl.particles import Particles
from mcl.resampling.roughening import RougheningParams, roughen, roughening_sigma


def test_roughening_follows_gordon_and_k_zero_is_identity() -> None:
    rng = np.random.default_rng(5)
    n = 8000
    x = rng.uniform(2.0, 3.0, n)
    y = rng.uniform(5.0, 5.5, n)
    t = rng.uniform(3.0, 3.4, n)
    t = (t + math.pi) % (2 * math.pi) - math.pi  # straddles +-pi: the extent is circular
    p = Particles(x, y, t, np.full(n, -math.log(n)))
    params = RougheningParams(enabled=True, k=0.2, max_sigma_m=None, max_sigma_rad=None)
    sigma = roughening_sigma(p, params)
    ext = np.array([np.ptp(x), np.ptp(y), 0.4])
    np.testing.assert_allclose(sigma, 0.2 * ext * n ** (-1 / 3), rtol=2e-3)
    capped = roughening_sigma(p, dataclasses.replace(params, max_sigma_m=1e-3))
    assert capped[0] == capped[1] == 1e-3
    same = roughen(p, dataclasses.replace(params, k=0.0), np.random.default_rng(0))
    np.testing.assert_array_equal(same.x, p.x)
    np.testing.assert_array_equal(same.theta, p.theta)
    # Statistical: the added noise has the computed std (fixed seed, 8000 draws: 3% band).
    moved = roughen(p, params, np.random.default_rng(1))
    dx = moved.x - p.x
    dt = (moved.theta - p.theta + math.pi) % (2 * math.pi) - math.pi
    assert np.std(dx) == pytest.approx(sigma[0], rel=0.03)
    assert np.std(dt) == pytest.approx(sigma[2], rel=0.03)
    np.testing.assert_array_equal(moved.log_w, p.log_w)
