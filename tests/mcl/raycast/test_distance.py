"""Euclidean distance transform (Felzenszwalb & Huttenlocher 2012) against brute force."""

from __future__ import annotations

import numpy as np
import pytest

from mcl.raycast.distance import distance_transform_m, squared_distance_transform_cells


def brute_force_m(occupied: np.ndarray, res: float) -> np.ndarray:
    """Return metres from each cell centre to the nearest occupied centre by exhaustive search."""
    ox, oy = np.nonzero(occupied)
    if ox.size == 0:
        return np.full(occupied.shape, np.inf)
    ix, iy = np.indices(occupied.shape)
    d2 = (ix[..., None] - ox) ** 2 + (iy[..., None] - oy) ** 2
    return np.sqrt(d2.min(axis=-1)) * res


@pytest.mark.parametrize("shape", [(1, 1), (1, 7), (9, 1), (5, 5), (17, 31), (40, 23)])
@pytest.mark.parametrize("density", [0.01, 0.1, 0.5])
def test_matches_brute_force(shape: tuple[int, int], density: float) -> None:
    rng = np.random.default_rng(hash((shape, density)) % 2**32)
    occ = (rng.random(shape) < density).astype(np.uint8)
    occ.flat[rng.integers(occ.size)] = 1  # at least one site
    got = distance_transform_m(occ, 0.1)
    assert got.shape == shape and got.dtype == np.float64
    np.testing.assert_allclose(got, brute_force_m(occ, 0.1), rtol=1e-12, atol=1e-12)
    assert (got[occ == 1] == 0.0).all()


def test_single_site_and_empty_map() -> None:
    occ = np.zeros((6, 4), dtype=np.uint8)
    assert np.isinf(distance_transform_m(occ, 0.5)).all()
    occ[5, 0] = 1
    got = distance_transform_m(occ, 0.5)
    assert got[0, 3] == pytest.approx(0.5 * np.hypot(5, 3))
    sq = squared_distance_transform_cells(occ)
    assert sq[0, 3] == 34.0


def test_bool_input_and_no_mutation() -> None:
    occ = np.zeros((8, 8), dtype=bool)
    occ[2, 3] = True
    keep = occ.copy()
    got = distance_transform_m(occ, 1.0)
    np.testing.assert_array_equal(occ, keep)
    np.testing.assert_allclose(got, brute_force_m(occ, 1.0))
    # Fortran-ordered input gives the same answer.
    np.testing.assert_allclose(distance_transform_m(np.asfortranarray(occ), 1.0), got)


def test_rejects_non_2d() -> None:
    with pytest.raises(ValueError, match="2D"):
        distance_transform_m(np.zeros(5, dtype=np.uint8), 0.1)
