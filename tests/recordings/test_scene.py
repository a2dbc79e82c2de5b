"""The drawing helpers shared by every recording."""

from __future__ import annotations

import math

import numpy as np
import pytest

from mcl.geometry import compose
from recordings import scene


def test_map_image_puts_cell_ix_iy_at_column_ix_row_iy() -> None:
    from mcl.types import OccupancyGrid

    occ = np.zeros((4, 3))
    occ[3, 1] = 1.0
    unknown = np.zeros((4, 3), dtype=bool)
    unknown[0, 2] = True
    img = scene.map_image(OccupancyGrid(occ, unknown, 0.1, 0.0, 0.0))
    assert img.shape == (3, 4) and img.dtype == np.uint8
    assert img[1, 3] == 0 and img[0, 0] == 255 and img[2, 0] == 150


def test_dead_reckoning_is_aligned_at_the_first_converged_pose() -> None:
    rng = np.random.default_rng(0)
    odom = np.cumsum(rng.normal(size=(20, 3)) * 0.1, axis=0)
    pose = compose(np.tile([[5.0, -2.0, 1.0]], (20, 1)), odom)
    converged = np.arange(20) >= 4
    first, dr = scene.dead_reckoning(odom, pose, converged)
    assert first == 4
    np.testing.assert_allclose(dr, pose, atol=1e-12)  # the same rigid offset throughout
    assert scene.dead_reckoning(odom, pose, np.zeros(20, dtype=bool))[0] == -1


def test_covariance_ellipse_is_two_sigma() -> None:
    pose = np.array([[1.0, 2.0, 0.0]])
    cov = np.diag([0.25, 0.04, 0.1])[None]
    pts = scene.covariance_ellipses(pose, cov)[0]
    assert pts[:, 0].max() - 1.0 == pytest.approx(1.0, abs=1e-3)
    assert pts[:, 1].max() - 2.0 == pytest.approx(0.4, abs=1e-3)
    assert np.allclose(pts[0], pts[-1], atol=1e-6)


def test_mass_colors_span_the_map() -> None:
    c = scene.mass_colors(np.array([0.0, 1e-3, 1.0, 10.0, 1e6, math.nan]))
    assert c.dtype == np.uint8 and c.shape == (6, 3)
    assert c[0].tolist() == c[1].tolist() == c[5].tolist()
    assert c[3].tolist() == c[4].tolist()
    assert c[0].tolist() != c[2].tolist() != c[3].tolist()
