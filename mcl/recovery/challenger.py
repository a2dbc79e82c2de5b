"""Augmented MCL's challenger: a second cloud that replaces the tracker once it fits better.

Sensor resetting with a validation gate (Lenser and Veloso 2000 reset from the sensor; the
averages w_slow and w_fast are Gutmann and Fox 2002's, mcl.recovery.augmented). When the
tracker's recent fit w_fast / w_slow drops below the dead zone, ``pool_particles`` poses are
drawn uniformly from free space. The challenger is moved and weighted like the tracker and
resampled on its own. Each update scores its per-measurement average likelihood against the
tracker's (the log Bayes factor of "the robot is somewhere the challenger's poses say" against
"where the tracker says", per beam). The challenger replaces the tracker only when it has
out-scored it by ``switch_nats`` on average over the last ``confirm_updates`` updates while the
tracker's median scan agreement is below ``switch_max_agreement`` and the challenger's exceeds
it by ``switch_agreement_gap``.

A fit that drops for a few seconds where the map is wrong (people, doors) starts a challenger.
A look-alike place may then out-score the tracker on the likelihood, but the tracker still ends
more of its beams near walls; the fit comes back and the challenger is dropped. After a
kidnapping the tracker keeps fitting badly, the challenger fits the walls better, and it takes
over. Without a scan agreement (NaN) the gap never holds and the challenger never takes over.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from mcl.diagnostics.agreement import Agreement
from mcl.estimation.estimate import EstimatorParams, cluster_labels
from mcl.initialization import FreeSpace, init_uniform_free
from mcl.motion.odometry import sample_motion
from mcl.offline.genealogy import cluster_means
from mcl.particles import Particles
from mcl.recovery.augmented import AugmentedParams
from mcl.resampling.resamplers import Resampler
from mcl.resampling.weights import alive_mask, log_likelihoods, normalized_weights, posterior
from mcl.sensors.protocol import SensorModel
from mcl.types import F64, Scan

__all__ = ["Challenger", "ChallengerStep"]


@dataclass(frozen=True)
class ChallengerStep:
    """One update of the challenger: ``taken`` its weighted particles when it replaces the
    tracker (else None), ``score`` (nats per beam, NaN: not scored), ``n_fresh`` poses drawn
    afresh from free space, ``agreement`` the scan agreement of its heaviest cluster (NaN)."""

    taken: Particles | None
    score: float = math.nan
    n_fresh: int = 0
    agreement: float = math.nan


def _median(values: list[float]) -> float:
    """Return the median of the finite values (0 when there are none)."""
    a = np.asarray(values, dtype=np.float64)
    a = a[np.isfinite(a)]
    return float(np.median(a)) if a.size else 0.0


class Challenger:
    """The challenger cloud and its recent scores; ``cloud`` is None while none runs.

    ``rng`` is the filter's Generator: the challenger's draws interleave with the tracker's.
    """

    def __init__(
        self,
        params: AugmentedParams,
        sensor: SensorModel,
        free: FreeSpace,
        alphas: F64,
        resample: Resampler,
        estimator: EstimatorParams,
        ess_ratio: float | None,
        agreement: Agreement | None,
        rng: np.random.Generator,
    ) -> None:
        self.params = params
        self.sensor = sensor
        self.free = free
        self.alphas = alphas
        self.resample = resample
        self.estimator = estimator
        self.ess_ratio = ess_ratio
        self.agreement = agreement
        self.rng = rng
        self.cloud: Particles | None = None
        self._scores: list[float] = []
        self._tracker_agreements: list[float] = []  # the tracker's, beside each score
        self._agreements: list[float] = []  # at the challenger's heaviest cluster

    def step(
        self,
        tracker: Particles,
        scan: Scan,
        odom_from: F64,
        odom_to: F64,
        moved: bool,
        per_tracker: float,
        converged: bool,
        fit_ratio: float,
        tracker_agreement: float,
    ) -> ChallengerStep:
        """Run the challenger for one update of the tracker.

        ``tracker`` (N,) are the tracked particles after motion (prior weights),
        ``per_tracker`` their average log-likelihood of ``scan`` per measurement (nats) under
        the sensor model of ``converged``, ``fit_ratio`` w_fast / w_slow after this update and
        ``tracker_agreement`` the tracker's scan agreement on the previous scan. Both clouds
        are scored under the tracking model (the tracker is scored again when it was weighted
        under the global one, which is too broad to tell a lost tracker from a found robot).
        The challenger is dropped once the tracker's fit is back above the dead zone (after at
        least ``confirm_updates``) or after ``max_updates``.
        """
        aug = self.params
        rng = self.rng
        c = self.cloud
        if c is None:
            if fit_ratio >= aug.dead_zone:
                return ChallengerStep(None)
            c = init_uniform_free(self.free, aug.pool_particles, rng)
            n_fresh = len(c)
            self._scores = []
            self._tracker_agreements = []
            self._agreements = []
        elif moved:
            c = sample_motion(c, odom_from, odom_to, self.alphas, rng)
            n_fresh = 0
        else:
            n_fresh = 0
        npm = self.sensor.nats_per_measurement(scan)
        if not converged:
            llt = log_likelihoods(self.sensor, tracker, scan, True)
            per_tracker = normalized_weights(tracker.log_w + llt)[1] * npm
        ll = log_likelihoods(self.sensor, c, scan, True)
        alive = alive_mask(c.log_w, ll)
        if not alive.any():  # nothing fits anywhere: start afresh at the next low fit
            self.cloud = None
            return ChallengerStep(None, n_fresh=n_fresh)
        log_avg = normalized_weights(np.where(alive, c.log_w + ll, -np.inf))[1]
        score = float(log_avg * npm - per_tracker)
        scores = self._scores
        scores.append(score)
        self._tracker_agreements.append(tracker_agreement)
        cw, _ = posterior(c.log_w, ll, alive, self.ess_ratio)
        c = Particles(c.x, c.y, c.theta, cw)
        w = c.weights()
        est = self.estimator
        labels, n_labels = cluster_labels(c.x, c.y, c.theta, est.cell_m, est.cell_rad)
        means, cluster_w = cluster_means(c.x, c.y, c.theta, w, labels, n_labels)
        agreement = math.nan
        if self.agreement is not None:
            agreement = self.agreement(means[int(np.argmax(cluster_w))], scan)
        self._agreements.append(agreement)
        if len(scores) >= aug.confirm_updates:
            k = aug.confirm_updates
            tracker_median = _median(self._tracker_agreements[-k:])
            challenger_median = _median(self._agreements[-k:])
            better = (
                float(np.mean(scores[-k:])) > aug.switch_nats
                and tracker_median < aug.switch_max_agreement
                and challenger_median - tracker_median > aug.switch_agreement_gap
            )
            if better:
                # The challenger explains the recent scans better: it becomes the tracker, with
                # no ancestors in the tracked cloud. The smoothed path then jumps here, and
                # mcl.offline moves the jump back to where the scans stopped fitting the old
                # place (a challenger's own early history hops between look-alike places).
                self.cloud = None
                return ChallengerStep(c, score, n_fresh, agreement)
            if fit_ratio >= aug.dead_zone or len(scores) >= aug.max_updates:
                self.cloud = None
                return ChallengerStep(None, score, n_fresh, agreement)
        n = aug.pool_particles
        n_new = int(round(aug.refresh_share * n))
        idx = self.resample(w, n - n_new, rng)
        fresh = init_uniform_free(self.free, n_new, rng)
        self.cloud = Particles(
            np.concatenate([c.x[idx], fresh.x]),
            np.concatenate([c.y[idx], fresh.y]),
            np.concatenate([c.theta[idx], fresh.theta]),
            np.full(n, -math.log(n)),
        )
        return ChallengerStep(None, score, n_fresh + n_new, agreement)
