"""Augmented MCL: inject random particles when the recent fit drops (Thrun Table 8.3).

w_slow and w_fast are short- and long-term averages of the measurement likelihood; while the
fast one falls below the slow one, a share max(0, 1 - w_fast / w_slow) of the resampled
particles is replaced by poses drawn uniformly from free space, so a kidnapped robot (or a
filter that settled in the wrong corridor) can relocalize. The likelihood averaged here is the
geometric mean per measurement (per beam) of the weighted-average likelihood: a product over
90 beams swings by many nats between ordinary scans, a per-beam mean does not.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class AugmentedParams:
    """Random-particle injection settings (Thrun Table 8.3; AMCL recovery_alpha_*).

    - ``enabled``: inject random particles at resampling when w_fast < w_slow. Off by
      default: on the five Wean logs the fit drops as deeply where the map is wrong (people,
      doors) as after a kidnapping, and the random poses then lure the cloud into look-alike
      corridors (robotdata2 localized in 0 of 20 seeds with injection, 20 of 20 without).
      The ``kidnap`` preset (``mcl run --config kidnap``) turns it on.
    - ``alpha_slow``: smoothing rate of the long-term average w_slow (alpha_slow, Table 8.3).
    - ``alpha_fast``: smoothing rate of the short-term average w_fast (alpha_fast >> alpha_slow).
    - ``dead_zone``: no injection while w_fast / w_slow stays above this ratio, so ordinary
      scan-to-scan variation does not scatter particles (1.0: the textbook rule).
    - ``max_share``: the injected share is at most this (per resampling).
    - ``pool_particles``: at share q, about q x max(pool_particles, N) random particles join
      the N resampled ones (count). A cloud shrunk by KLD-sampling to a few thousand would
      otherwise inject too few to find a kidnapped robot in a building-sized map.
    - ``min_share``: the injected share is at least this once the averages have begun (a
      constant trickle of random poses, as in the original MCL of Fox et al. 1999): where the
      wrong place looks like the right one, a kidnapping lowers w_fast too little to pass
      the dead zone, and only poses tried at random find the robot again.
    - ``start_when_converged``: begin both averages at the filter's first converged update
      (bool). Averages begun during global localization remember its poor fit for about
      1 / alpha_slow updates, so w_slow sits below the tracking level and a kidnapping goes
      unnoticed for longer (or, where the wrong place looks alike, for good).
    """

    enabled: bool = False
    alpha_slow: float = 0.001
    alpha_fast: float = 0.03
    dead_zone: float = 0.5
    max_share: float = 0.5
    pool_particles: int = 20_000
    min_share: float = 0.0
    start_when_converged: bool = False

    def __post_init__(self) -> None:
        if not 0 < self.alpha_slow < self.alpha_fast <= 1:
            raise ValueError("need 0 < alpha_slow < alpha_fast <= 1")
        if not 0 < self.dead_zone <= 1 or not 0 <= self.min_share <= self.max_share <= 1:
            raise ValueError("need 0 < dead_zone <= 1 and 0 <= min_share <= max_share <= 1")
        if self.pool_particles < 0:
            raise ValueError("pool_particles must be >= 0")


@dataclass(frozen=True)
class AugmentedState:
    """Log of the averages w_slow and w_fast (nats per measurement); None before the first."""

    log_w_slow: float | None = None
    log_w_fast: float | None = None

    def updated(self, log_w_avg: float, params: AugmentedParams) -> AugmentedState:
        """Return the state after one measurement whose average likelihood is exp(log_w_avg)."""
        if self.log_w_slow is None or self.log_w_fast is None:
            return AugmentedState(log_w_avg, log_w_avg)
        return AugmentedState(
            _ema(self.log_w_slow, log_w_avg, params.alpha_slow),
            _ema(self.log_w_fast, log_w_avg, params.alpha_fast),
        )

    def injection_share(self, params: AugmentedParams) -> float:
        """Return the share of particles to replace by random ones, in [0, max_share]."""
        if not params.enabled or self.log_w_slow is None or self.log_w_fast is None:
            return 0.0
        ratio = math.exp(min(self.log_w_fast - self.log_w_slow, 0.0))
        if ratio >= params.dead_zone:
            return params.min_share
        return max(min(1.0 - ratio, params.max_share), params.min_share)


def _ema(log_avg: float, log_x: float, alpha: float) -> float:
    """Return log((1 - alpha) exp(log_avg) + alpha exp(log_x)) (Table 8.3, lines 9-10)."""
    if alpha >= 1.0:
        return log_x
    return float(np.logaddexp(math.log1p(-alpha) + log_avg, math.log(alpha) + log_x))


__all__ = ["AugmentedParams", "AugmentedState"]
