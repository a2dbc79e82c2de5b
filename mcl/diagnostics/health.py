"""Per-step health signals of the filter (truth-free)."""

from __future__ import annotations

import math
from dataclasses import dataclass

from mcl.geometry import compose_delta
from mcl.types import F64

__all__ = ["StepHealth", "odometry_jump_m", "spread_m"]


@dataclass(frozen=True)
class StepHealth:
    """Health signals of one step (truth-free).

    - ``updated``: the filter ran motion + sensor update (False when the motion gate held it).
    - ``resampled``, ``zero_likelihood``: events of this step.
    - ``ess``: effective sample size after weighting; ``n_particles``.
    - ``spread_m``: position spread of the whole cloud (sqrt of the trace of its xy covariance).
    - ``scan_agreement``: share of the estimate's beam end points within tolerance of an obstacle.
    - ``odometry_jump_m``: distance between this estimate and the previous one moved by odometry.
    - ``tempering_scale``: factor in (0, 1] the adaptive tempering applied to the sensor
      model's tempered log-likelihood on this step (1 when it did not bind).
    - ``n_injected``: random particles injected at this step's resampling (augmented MCL).
    - ``log_w_slow``, ``log_w_fast``: log of augmented MCL's long- and short-term average
      likelihood per measurement (nats; NaN before the first update).
    - ``n_kept``: clusters topped up to keep their hypothesis alive at this resampling.
    - ``n_challenger``: poses in augmented MCL's challenger cloud after this step (0: none).
    - ``challenger_score``: the challenger's average log-likelihood per measurement less the
      tracker's on this step (nats per beam; NaN without a challenger).
    - ``switched``: the challenger replaced the tracked cloud on this step.
    - ``challenger_agreement``: the scan agreement of the challenger's heaviest cluster's mean
      pose (NaN without a challenger).
    """

    updated: bool
    resampled: bool
    zero_likelihood: bool
    ess: float
    n_particles: int
    spread_m: float
    scan_agreement: float
    odometry_jump_m: float
    tempering_scale: float = 1.0
    n_injected: int = 0
    log_w_slow: float = float("nan")
    log_w_fast: float = float("nan")
    n_kept: int = 0
    n_challenger: int = 0
    challenger_score: float = float("nan")
    switched: bool = False
    challenger_agreement: float = float("nan")


def odometry_jump_m(last_pose: F64, last_odom: F64, odom: F64, pose: F64) -> float:
    """Return the distance (m) from ``pose`` (3,) to ``last_pose`` (3,) moved by the odometry
    from ``last_odom`` to ``odom`` (3,)."""
    pred = compose_delta(last_pose, last_odom, odom)
    return float(math.hypot(pose[0] - pred[0], pose[1] - pred[1]))


def spread_m(mean_cov: F64) -> float:
    """Return sqrt of the trace of the xy block of a (3, 3) covariance (m)."""
    return float(math.sqrt(max(mean_cov[0, 0] + mean_cov[1, 1], 0.0)))
