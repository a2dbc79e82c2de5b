"""The beam layout of a scan."""

from __future__ import annotations

import math

import numpy as np

from mcl.sensors.scan_geometry import ScanGeometry


def test_beam_angles() -> None:
    g = ScanGeometry(-math.pi / 2, math.pi / 180, 180, 81.83)
    a = g.beam_angles_rad()
    assert a.shape == (180,) and a.dtype == np.float64
    assert a[0] == -math.pi / 2 and a[90] == -math.pi / 2 + 90 * (math.pi / 180)
    np.testing.assert_allclose(np.diff(a), math.pi / 180)
