"""The shared palette: the weight ramp and the scan class colours."""

from __future__ import annotations

import math

import numpy as np

from recordings import style


def test_weight_ramp_darkens_with_mass_and_saturates() -> None:
    c = style.weight_colors(np.array([0.0, 1e-3, 0.1, 1.0, 10.0, 1e6, math.nan]))
    assert c.dtype == np.uint8 and c.shape == (7, 3)
    brightness = c.astype(int).sum(axis=1)
    assert brightness[0] == brightness[1] == brightness[6]  # below the scale, NaN: lightest
    assert brightness[4] == brightness[5]  # above the scale: darkest
    assert brightness[1] > brightness[2] > brightness[3] > brightness[4]


def test_scan_classes_do_not_share_the_particles_hue() -> None:
    ramp = style.weight_colors(np.array([0.01, 1.0, 10.0])).astype(int)
    for color in style.CLASS_COLORS.values():
        for p in ramp:
            assert np.abs(np.array(color) - p).sum() > 80
    assert set(style.CLASS_LABELS.values()) == {"hit", "short", "max (clipped)", "random"}
