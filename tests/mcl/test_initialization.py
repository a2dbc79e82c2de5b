"""Initial particle sets: a Gaussian around a pose, uniform over the free cells."""

from __future__ import annotations

import math

import numpy as np
import pytest

from mcl.config import FilterConfig
from mcl.initialization import FreeSpace, init_gaussian, init_uniform_free
from mcl.types import OccupancyGrid


def test_init_gaussian_mean_and_cov() -> None:
    rng = np.random.default_rng(0)
    pose = np.array([10.0, -2.0, 3.0])  # heading near the seam: samples wrap
    cov = np.array([[0.25, 0.05, 0.0], [0.05, 0.16, 0.01], [0.0, 0.01, 0.04]])
    n = 100_000
    p = init_gaussian(pose, cov, n, rng)
    assert len(p) == n and all(a.flags.c_contiguous for a in (p.x, p.y, p.theta, p.log_w))
    assert p.theta.min() >= -math.pi and p.theta.max() < math.pi
    assert (p.theta < 0).any()  # wrapped across +-pi
    np.testing.assert_allclose(p.log_w, -math.log(n))
    dth = (p.theta - pose[2] + math.pi) % (2 * math.pi) - math.pi
    d = np.stack([p.x - pose[0], p.y - pose[1], dth], axis=1)
    np.testing.assert_allclose(d.mean(axis=0), 0.0, atol=5 * math.sqrt(0.25 / n))
    np.testing.assert_allclose(np.cov(d.T), cov, atol=0.01)


def test_init_uniform_free_samples_only_free_cells(room: OccupancyGrid) -> None:
    cfg = FilterConfig()
    free = FreeSpace.from_grid(room, cfg.init_max_occupancy)
    n = 200_000
    p = init_uniform_free(free, n, np.random.default_rng(3))
    ix = np.floor((p.x - room.origin_x_m) / room.resolution_m).astype(int)
    iy = np.floor((p.y - room.origin_y_m) / room.resolution_m).astype(int)
    mask = room.free_mask(cfg.init_max_occupancy)
    assert mask[ix, iy].all()
    assert p.theta.min() >= -math.pi and p.theta.max() < math.pi
    assert abs(np.cos(p.theta).mean()) < 0.01 and abs(np.sin(p.theta).mean()) < 0.01
    # Uniform over free cells: per-cell counts ~ Poisson(n / F); none empty at ~23 per cell.
    counts = np.bincount(ix * room.shape[1] + iy, minlength=mask.size).reshape(room.shape)
    lam = n / mask.sum()
    assert (counts[mask] > 0).all() and (counts[~mask] == 0).all()
    assert counts[mask].var() == pytest.approx(lam, rel=0.1)
    np.testing.assert_allclose(p.log_w, -math.log(n))


def test_free_space_needs_free_cells() -> None:
    g = OccupancyGrid(np.ones((4, 4)), np.zeros((4, 4), dtype=bool), 0.1)
    with pytest.raises(ValueError):
        FreeSpace.from_grid(g, 0.1)
