"""Augmented MCL: inject random particles when the recent fit drops (Thrun Table 8.3).

w_slow and w_fast are short- and long-term averages of the measurement likelihood; while the
fast one falls below the slow one, a share max(0, 1 - w_fast / w_slow) of the resampled
particles is replaced by poses drawn uniformly from free space, so a kidnapped robot (or a
filter that settled in the wrong corridor) can relocalize. The likelihood averaged here is the
geometric mean per measurement (per beam) of the weighted-average likelihood: a product over
90 beams swings by many nats between ordinary scans, a per-beam mean does not.

Two ways to use the random poses (``mode``):

- "mix", the textbook's: they join the tracked cloud and compete with it scan by scan.
- "challenger": they form a second cloud of their own that replaces the tracked one only
  once it explains the scans better (mcl.recovery.challenger).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from mcl.params import param

AUGMENTED_MODES = ("challenger", "mix")


@dataclass(frozen=True)
class AugmentedParams:
    """Random-particle injection settings (Thrun Table 8.3; AMCL recovery_alpha_*)."""

    enabled: bool = param(
        True, "Draw random poses from free space when w_fast falls below w_slow, so that a "
        'kidnapped robot is found again. On by default in "challenger" mode; in "mix" mode '
        "(the textbook's) the fit drops as deeply where the map is wrong (people, doors) as "
        "after a kidnapping, and the random poses can lure the cloud into look-alike "
        "corridors.", unit="bool", source="augmented MCL, Thrun Table 8.3",
    )  # fmt: skip
    alpha_slow: float = param(
        0.001, "Smoothing rate of the long-term average w_slow.", unit="rate 0..1",
        source="alpha_slow, Thrun Table 8.3",
    )  # fmt: skip
    alpha_fast: float = param(
        0.03, "Smoothing rate of the short-term average w_fast (alpha_fast >> alpha_slow).",
        unit="rate 0..1", source="alpha_fast, Thrun Table 8.3",
    )  # fmt: skip
    dead_zone: float = param(
        0.5, "No random poses (no challenger) while w_fast / w_slow stays above this ratio, "
        "so ordinary scan-to-scan variation does not scatter particles (1.0: the textbook "
        "rule).", unit="ratio 0..1",
    )  # fmt: skip
    max_share: float = param(
        0.5, '"mix" mode: the injected share is at most this (per resampling).',
        unit="probability 0..1",
    )  # fmt: skip
    pool_particles: int = param(
        20_000, '"mix" mode: at share q, about q x max(pool_particles, N) random particles '
        "join the N resampled ones (a cloud shrunk by KLD-sampling to a few thousand would "
        'otherwise inject too few to find a kidnapped robot in a building-sized map); '
        '"challenger" mode: the challenger\'s size.', unit="count",
    )  # fmt: skip
    min_share: float = param(
        0.0, '"mix" mode: the injected share is at least this once the averages have begun '
        "(a constant trickle of random poses, as in the original MCL of Fox et al. 1999): "
        "where the wrong place looks like the right one, a kidnapping lowers w_fast too "
        "little to pass the dead zone, and only poses tried at random find the robot again.",
        unit="probability 0..1", source="Fox et al. 1999",
    )  # fmt: skip
    start_when_converged: bool = param(
        True, "Begin both averages at the filter's first converged update. Averages begun "
        "during global localization remember its poor fit for about 1 / alpha_slow updates, "
        "so w_slow sits below the tracking level and a kidnapping goes unnoticed for longer "
        "(or, where the wrong place looks alike, for good).", unit="bool",
    )  # fmt: skip
    mode: str = param(
        "challenger", '"mix" (Table 8.3: the random poses join the tracked cloud) or '
        '"challenger" (they form a second cloud of pool_particles poses that replaces the '
        "tracker only once it explains the scans better; see mcl.recovery.challenger).",
        source="Thrun Table 8.3; Lenser and Veloso 2000",
    )  # fmt: skip
    refresh_share: float = param(
        0.1, "Challenger mode: the share of the challenger's poses drawn afresh from free "
        "space at each of its resamplings, so that it keeps searching.",
        unit="probability 0..1",
    )  # fmt: skip
    confirm_updates: int = param(
        50, "Challenger mode: the updates over which the challenger's score is averaged; it "
        "can neither replace the tracker nor be dropped before this many.", unit="count",
    )  # fmt: skip
    switch_nats: float = param(
        0.5, "Challenger mode: the challenger replaces the tracker when its average "
        "log-likelihood per measurement exceeds the tracker's by more than this, averaged "
        "over the last confirm_updates updates, and both agreement conditions hold over "
        "those updates.", unit="nats per beam",
    )  # fmt: skip
    switch_max_agreement: float = param(
        0.85, "Challenger mode: the tracker's median scan agreement (the share of beams whose "
        "end point lies near a wall, as the run's verdict counts it) is below this. Where "
        "the map is wrong the tracker still fits most beams; after a kidnapping it does not.",
        unit="share 0..1",
    )  # fmt: skip
    switch_agreement_gap: float = param(
        0.1, "Challenger mode: the median scan agreement of the challenger's heaviest cluster "
        "exceeds the tracker's by more than this. Where the map is wrong a look-alike place "
        "can score a higher likelihood than the tracker (the beam model rewards short "
        "readings and misses alike) while fitting fewer beams to walls.", unit="share -1..1",
    )  # fmt: skip
    max_updates: int = param(
        400, "Challenger mode: a challenger that has not replaced the tracker after this many "
        "updates is dropped (and a new one starts if the fit is still low).", unit="count",
    )  # fmt: skip

    def __post_init__(self) -> None:
        if not 0 < self.alpha_slow < self.alpha_fast <= 1:
            raise ValueError("need 0 < alpha_slow < alpha_fast <= 1")
        if not 0 < self.dead_zone <= 1 or not 0 <= self.min_share <= self.max_share <= 1:
            raise ValueError("need 0 < dead_zone <= 1 and 0 <= min_share <= max_share <= 1")
        if self.pool_particles < 0:
            raise ValueError("pool_particles must be >= 0")
        if self.mode not in AUGMENTED_MODES:
            raise ValueError(f"unknown augmented mode {self.mode!r}; use one of {AUGMENTED_MODES}")
        if self.mode == "challenger" and self.enabled and self.pool_particles < 1:
            raise ValueError("challenger mode needs pool_particles >= 1")
        if not 0 <= self.refresh_share < 1:
            raise ValueError("need 0 <= refresh_share < 1")
        if not 1 <= self.confirm_updates <= self.max_updates:
            raise ValueError("need 1 <= confirm_updates <= max_updates")
        if not self.switch_nats >= 0:
            raise ValueError("switch_nats must be >= 0")
        if not 0 < self.switch_max_agreement <= 1:
            raise ValueError("need 0 < switch_max_agreement <= 1")
        if not -1 <= self.switch_agreement_gap < 1:
            raise ValueError("need -1 <= switch_agreement_gap < 1")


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

    def takes(self, params: AugmentedParams, converged: bool) -> bool:
        """Return whether the averages take this update's likelihood (enabled, and begun or
        allowed to begin: ``converged``, or ``start_when_converged`` off)."""
        return params.enabled and (
            converged or not params.start_when_converged or self.log_w_slow is not None
        )

    def fit_ratio(self) -> float:
        """Return w_fast / w_slow capped at 1 (1 before the first measurement)."""
        if self.log_w_slow is None or self.log_w_fast is None:
            return 1.0
        return math.exp(min(self.log_w_fast - self.log_w_slow, 0.0))

    def restarted(self) -> AugmentedState:
        """Return the state with w_fast reset to w_slow (a new tracker, presumed good)."""
        return AugmentedState(self.log_w_slow, self.log_w_slow)

    def injection_share(self, params: AugmentedParams) -> float:
        """Return the share of particles to replace by random ones, in [0, max_share] ("mix"
        mode; 0 in "challenger" mode, whose random poses never join the tracked cloud)."""
        if not params.enabled or params.mode != "mix" or self.log_w_slow is None:
            return 0.0
        ratio = self.fit_ratio()
        if ratio >= params.dead_zone:
            return params.min_share
        return max(min(1.0 - ratio, params.max_share), params.min_share)


def _ema(log_avg: float, log_x: float, alpha: float) -> float:
    """Return log((1 - alpha) exp(log_avg) + alpha exp(log_x)) (Table 8.3, lines 9-10)."""
    if alpha >= 1.0:
        return log_x
    return float(np.logaddexp(math.log1p(-alpha) + log_avg, math.log(alpha) + log_x))


__all__ = ["AUGMENTED_MODES", "AugmentedParams", "AugmentedState"]
