"""Colours, sizes and draw orders every recording shares, chosen so that each layer reads apart.

Scan classes in green / orange / grey / red, the particle cloud on a single-hue blue ramp (light
= light weight, navy = heavy), paths in magenta (reported), teal (online), brown (dead
reckoning), the challenger in gold: no two layers share a hue. Sizes are in UI points (negative
radii in Rerun), so markers keep their size on screen at any zoom.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from mcl.types import F32, F64

__all__ = [
    "CHALLENGER",
    "CLASS_COLORS",
    "CLASS_LABELS",
    "DEAD_RECKONING",
    "DRAW",
    "EARLY_ALPHA",
    "ESTIMATE",
    "HALO",
    "INJECTED",
    "MASS_LOG10_RANGE",
    "MAX_RAY_DRAWN_M",
    "MOMENT_COLORS",
    "ONLINE",
    "REPORTED",
    "weight_colors",
]

Rgb = tuple[int, int, int]

REPORTED: Rgb = (225, 0, 160)  # the reported (by default smoothed) path and estimate
ONLINE: Rgb = (0, 150, 140)  # the filter's own estimate at each scan
DEAD_RECKONING: Rgb = (150, 85, 30)  # odometry alone
CHALLENGER: Rgb = (235, 185, 0)  # augmented MCL's challenger cloud
INJECTED: Rgb = (255, 90, 0)  # random poses injected into the cloud
ESTIMATE: Rgb = REPORTED
HALO: Rgb = (0, 0, 0)
EARLY_ALPHA = 110  # opacity of path stretches before convergence (of 255)

# Beam classes of the beam model (hit, short, max, random), by class id of recordings.beams.
CLASS_COLORS: dict[int, Rgb] = {
    0: (20, 170, 60),
    1: (255, 140, 0),
    2: (150, 150, 150),
    3: (225, 20, 20),
}
CLASS_LABELS: dict[int, str] = {
    0: "hit",
    1: "short",
    2: "max (clipped)",
    3: "random",
}
MAX_RAY_DRAWN_M = 4.0  # max-range readings are drawn this long (they have no end point)

MOMENT_COLORS: dict[str, Rgb] = {
    "converged": (20, 170, 60),
    "jump": (225, 20, 20),
    "take-over": CHALLENGER,
}

# Draw order (higher on top): map, dead reckoning, particles, rays, paths, estimate.
DRAW: dict[str, float] = {
    "map": -20.0,
    "legend": 50.0,
    "dead_reckoning": 12.0,
    "challenger": 18.0,
    "particles": 20.0,
    "rays": 24.0,
    "expected": 25.0,
    "end_points": 26.0,
    "online": 28.0,
    "reported": 30.0,
    "covariance": 32.0,
    "halo": 34.0,
    "estimate": 35.0,
    "heading": 36.0,
}

# Weight ramp: light sky blue (light) to navy (heavy), masses on a log scale 1/100 .. 10x.
_LIGHT = np.array([185.0, 205.0, 240.0])
_HEAVY = np.array([10.0, 30.0, 120.0])
MASS_LOG10_RANGE = (-2.0, 1.0)


def weight_colors(mass: F32 | F64) -> NDArray[np.uint8]:
    """Return uint8 (N, 3) colours of relative masses (N,) on the blue weight ramp (log scale)."""
    lo, hi = MASS_LOG10_RANGE
    m = np.asarray(mass, dtype=np.float64)
    with np.errstate(divide="ignore", invalid="ignore"):
        u = (np.log10(np.maximum(m, 1e-300)) - lo) / (hi - lo)
    u = np.clip(np.nan_to_num(u, nan=0.0), 0.0, 1.0)[:, None]
    out: NDArray[np.uint8] = np.rint(_LIGHT + u * (_HEAVY - _LIGHT)).astype(np.uint8)
    return out
