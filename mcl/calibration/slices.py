"""The beam model next to the data: p(z | z*) and the readings for a window of expected ranges.

For plots of a calibration (Thrun, Burgard, Fox 2005, Fig. 6.3 style): the model's weighted
component densities for expected ranges near one z*, beside the measured ranges whose
expected range lies in that window.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from mcl.calibration.beam_mixture import BeamIntrinsics, beam_component_densities
from mcl.types import F64

__all__ = ["ModelSlice", "model_slice"]


@dataclass(frozen=True)
class ModelSlice:
    """The beam model next to the data for expected ranges near one z*.

    - ``z_star_m``, ``half_width_m``: the window [z* - w, z* + w] of expected ranges (m).
    - ``z_m``: float64 (G,) grid over [0, range_max_m) where the densities are evaluated.
    - ``hit``, ``short``, ``rand``: float64 (G,) weighted component densities (1/m),
      averaged over the expected ranges of the window's readings (at z* itself when there are
      none); ``max_mass``: the max-range point mass (probability, weight z_max).
    - ``readings_m``: float64 (n,) measured ranges whose expected range is in the window.
    - ``range_max_m``: z_max (m); ``params``: the model drawn.
    """

    z_star_m: float
    half_width_m: float
    z_m: F64
    hit: F64
    short: F64
    rand: F64
    max_mass: float
    readings_m: F64
    range_max_m: float
    params: BeamIntrinsics

    @property
    def total(self) -> F64:
        """Return float64 (G,) the model density below range_max (1/m)."""
        out: F64 = self.hit + self.short + self.rand
        return out

    @property
    def n_readings(self) -> int:
        """Return the number of readings in the window."""
        return int(self.readings_m.shape[0])

    @property
    def max_fraction(self) -> float:
        """Return the share of the window's readings at max range (nan without readings)."""
        if self.n_readings == 0:
            return float("nan")
        return float(np.mean(self.readings_m >= self.range_max_m))

    def histogram(self, edges_m: F64) -> F64:
        """Return float64 (H,) density (1/m) of the readings below range_max in bins (H + 1,).

        Normalized by all readings of the window (max readings included), so that it sums
        with the max fraction to one, as the model's densities do with its point mass.
        """
        e = np.asarray(edges_m, dtype=np.float64)
        r = self.readings_m[self.readings_m < self.range_max_m]
        counts, _ = np.histogram(r, bins=e)
        n = max(self.n_readings, 1)
        out: F64 = counts / (n * np.diff(e))
        return out


def model_slice(
    params: BeamIntrinsics,
    range_max_m: float,
    z_star_m: float,
    z_m: F64,
    readings_z_m: F64 | None = None,
    readings_zstar_m: F64 | None = None,
    half_width_m: float | None = None,
    max_average: int = 400,
) -> ModelSlice:
    """Return the model for z* and the readings z (n,) whose expected ranges (n,) are near it.

    Invalid (NaN) readings are skipped. The window half-width defaults to max(0.15 m, 2.5% of
    z*). The model is averaged over at most ``max_average`` of the window's expected ranges
    (evenly spaced in sorted order).
    """
    w = half_width_m if half_width_m is not None else max(0.15, 0.025 * z_star_m)
    readings = np.zeros(0)
    zs_avg = np.array([z_star_m], dtype=np.float64)
    if readings_z_m is not None and readings_zstar_m is not None:
        zr = np.asarray(readings_z_m, dtype=np.float64).reshape(-1)
        zsr = np.asarray(readings_zstar_m, dtype=np.float64).reshape(-1)
        sel = (np.abs(zsr - z_star_m) <= w) & ~np.isnan(zr)  # invalid readings: skipped
        readings = zr[sel]
        if readings.size:
            srt = np.sort(zsr[sel])
            pick = np.linspace(0, srt.size - 1, min(max_average, srt.size)).round()
            zs_avg = srt[pick.astype(np.int64)]
    dens = beam_component_densities(z_m, zs_avg, params, range_max_m)
    return ModelSlice(
        z_star_m=float(z_star_m), half_width_m=float(w),
        z_m=np.asarray(z_m, dtype=np.float64), hit=dens[0], short=dens[1], rand=dens[2],
        max_mass=params.z_max, readings_m=readings, range_max_m=float(range_max_m),
        params=params,
    )  # fmt: skip
