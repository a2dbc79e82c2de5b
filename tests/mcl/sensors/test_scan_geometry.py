"""The beam layout of a scan and the beams a model uses (a count over the field of view)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from mcl.sensors.scan_geometry import ScanGeometry, beam_selection, valid_beams


def test_beam_angles() -> None:
    g = ScanGeometry(-math.pi / 2, math.pi / 180, 180, 81.83)
    a = g.beam_angles_rad()
    assert a.shape == (180,) and a.dtype == np.float64
    assert a[0] == -math.pi / 2 and a[90] == -math.pi / 2 + 90 * (math.pi / 180)
    np.testing.assert_allclose(np.diff(a), math.pi / 180)


@pytest.mark.parametrize(
    ("n_beams", "step", "n_used"),
    [(180, 2, 90), (360, 4, 90), (720, 8, 90), (1081, 12, 91), (1440, 16, 90)],
)
def test_beam_selection_spreads_the_count_over_the_field_of_view(
    n_beams: int, step: int, n_used: int
) -> None:
    k = beam_selection(n_beams, 90)
    assert k.dtype == np.int64 and k.shape == (n_used,)
    np.testing.assert_array_equal(k, np.arange(0, n_beams, step))
    assert k[0] == 0 and k[-1] >= n_beams - step  # from the first beam to the last stretch


def test_beam_selection_of_180_beams_at_90_is_every_second_beam() -> None:
    np.testing.assert_array_equal(beam_selection(180, 90), np.arange(180)[::2])


@pytest.mark.parametrize("count", [0, 180, 1000])
def test_beam_selection_zero_or_a_large_count_uses_every_beam(count: int) -> None:
    np.testing.assert_array_equal(beam_selection(180, count), np.arange(180))


def test_beam_selection_refuses_negative_counts() -> None:
    with pytest.raises(ValueError, match="n_beams_used"):
        beam_selection(180, -1)


def test_valid_beams_skips_nan_readings() -> None:
    r = np.arange(10.0)
    k = np.array([0, 2, 4, 6, 8], dtype=np.int64)
    assert valid_beams(r, k) is k  # nothing invalid: the selection itself
    r[[2, 3, 8]] = np.nan
    np.testing.assert_array_equal(valid_beams(r, k), [0, 4, 6])
    r[:] = np.nan
    assert valid_beams(r, k).shape == (0,)
