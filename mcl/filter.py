"""The Monte Carlo localization filter, built from parts (after Beluga's AMCL).

One ``update(control, scan)`` step calls the parts in turn (Thrun, Burgard, Fox 2005, Table
8.2; Dellaert et al. 1999): the motion gate and the odometry motion model (mcl.motion), the
sensor model's weighting with adaptive tempering (mcl.resampling.weights), augmented MCL and its
challenger (mcl.recovery), the estimate (mcl.estimation), the genealogy of the clusters
(mcl.offline.genealogy), the resample policy and the resampling with KLD-sampling, kept
hypotheses and random particles (mcl.resampling), and the step's health (mcl.diagnostics).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from mcl.config import FilterConfig
from mcl.diagnostics.agreement import Agreement
from mcl.diagnostics.health import StepHealth, odometry_jump_m, spread_m
from mcl.estimation.estimate import Estimate, estimate_pose_labelled
from mcl.initialization import FreeSpace, init_uniform_free
from mcl.motion.odometry import moved_enough, sample_motion
from mcl.offline.genealogy import GenealogyStep, cluster_means, cluster_parents
from mcl.particles import Particles
from mcl.recovery.augmented import AugmentedState
from mcl.recovery.challenger import Challenger
from mcl.resampling.hypotheses import keep_hypotheses
from mcl.resampling.kld import kld_count
from mcl.resampling.policy import PolicyState
from mcl.resampling.resamplers import RESAMPLERS
from mcl.resampling.weights import (
    alive_mask,
    effective_sample_size,
    log_likelihoods,
    mean_log_likelihood,
    posterior,
)
from mcl.sensors.protocol import SensorModel
from mcl.types import B1, F64, I64, Control, Scan

__all__ = [
    "ParticleFilter",
]


@dataclass
class _Signals:
    """What the parts report during one update (becomes the step's StepHealth)."""

    resampled: bool = False
    zero_likelihood: bool = False
    ess: float = math.nan
    tempering_scale: float = 1.0
    n_injected: int = 0
    n_kept: int = 0
    challenger_score: float = math.nan
    switched: bool = False
    challenger_agreement: float = math.nan


class ParticleFilter:
    """Monte Carlo localization: particles plus the parts that move, weigh and resample them.

    ``free`` is where global initialization and random particles are drawn; ``agreement``
    (optional, e.g. mcl.diagnostics.agreement.ScanAgreement) scores the estimate against each
    scan for the health signals and gates augmented MCL's challenger (NaN without one).
    """

    def __init__(
        self,
        config: FilterConfig,
        sensor: SensorModel,
        free: FreeSpace,
        rng: np.random.Generator,
        particles: Particles | None = None,
        *,
        agreement: Agreement | None = None,
    ) -> None:
        self.config = config
        self.sensor = sensor
        self.free = free
        self.agreement = agreement
        self.rng = rng
        self.policy = config.policy()
        self.resample = RESAMPLERS[config.resampler]
        self.alphas = config.motion.as_array()
        self.particles = (
            particles if particles is not None else init_uniform_free(free, config.n_particles, rng)
        )
        self.odom_ref: F64 | None = None  # odometry pose at the last applied update
        self.n_updates = 0
        self.n_scans = 0  # update() calls so far (scans seen)
        self.last_estimate: Estimate | None = None
        self.last_odom: F64 | None = None
        self.last_health: StepHealth | None = None
        self.zero_likelihood_events = 0
        self.augmented = AugmentedState()
        self.injected: B1 = np.zeros(len(self.particles), dtype=np.bool_)  # at last resampling
        aug = config.augmented
        self._challenger: Challenger | None = None
        if aug.enabled and aug.mode == "challenger":
            self._challenger = Challenger(
                aug, sensor, free, self.alphas, self.resample, config.estimator,
                config.adaptive_tempering_ess_ratio, agreement, rng,
            )  # fmt: skip
        # Clusters of every update and their parents (mcl.offline.genealogy).
        self.genealogy: list[GenealogyStep] = []
        self._ancestor_labels: I64 | None = None  # cluster of each particle's ancestor

    @property
    def challenger(self) -> Particles | None:
        """Return augmented MCL's challenger cloud (None while the fit is good)."""
        return self._challenger.cloud if self._challenger is not None else None

    def scan_agreement(self, pose: F64, scan: Scan) -> float:
        """Return the agreement part's score of pose (3,) with ``scan`` (NaN without one)."""
        return self.agreement(pose, scan) if self.agreement is not None else math.nan

    def update(self, control: Control, scan: Scan) -> Estimate:
        """Run one step: motion, sensor weighting, recovery, estimate, resampling; return the
        estimate.

        The motion gate (update_min_d_m / update_min_a_rad) composes odometry across scans
        until the robot has moved enough; a held scan reports the last estimate moved by the
        odometry since then. Health signals of the step are in ``last_health``.
        """
        odom = np.asarray(control.odom_cur, dtype=np.float64)
        odom_from = self.odom_ref
        moved = odom_from is not None and moved_enough(odom_from, odom, self.config.motion)
        updated = odom_from is None or moved
        s = _Signals()
        if not updated:
            assert self.last_estimate is not None and self.last_odom is not None
            est = self.last_estimate.moved(self.last_odom, odom)
        else:
            p = self.particles
            if odom_from is None:
                odom_from = self.odom_ref = odom.copy()
            elif moved:
                p = sample_motion(p, odom_from, odom, self.alphas, self.rng)
                self.odom_ref = odom.copy()
            p = self._weigh(p, scan, odom_from, odom, moved, s)
            w = p.weights()
            s.ess = effective_sample_size(w)
            self.n_updates += 1
            est, labels, n_labels = estimate_pose_labelled(
                p.x, p.y, p.theta, w, self.config.estimator
            )
            self._record_genealogy(p, w, labels, n_labels)
            if self.policy(PolicyState(moved, s.ess, len(p), self.n_updates)):
                p = self._resample(p, w, labels, n_labels, s)
            else:
                self.injected = np.zeros(len(p), dtype=np.bool_)
                self._ancestor_labels = labels
            self.particles = p
        self.last_health = self._health(est, odom, scan, updated, s)
        self.last_estimate = est
        self.last_odom = odom.copy()
        self.n_scans += 1
        return est

    def _weigh(
        self, p: Particles, scan: Scan, odom_from: F64, odom: F64, moved: bool, s: _Signals
    ) -> Particles:
        """Return ``p`` (N,) weighted by the scan (or the challenger's particles that take
        over); prior weights are kept when no particle can explain the scan or it has no
        valid reading."""
        if self.sensor.nats_per_measurement(scan) == 0.0:  # no valid reading among those used
            return Particles(p.x, p.y, p.theta, p.log_w)
        converged = self.last_estimate is not None and self.last_estimate.converged
        ll = log_likelihoods(self.sensor, p, scan, converged)
        alive = alive_mask(p.log_w, ll)
        if not alive.any():
            s.zero_likelihood = True
            self.zero_likelihood_events += 1
            return Particles(p.x, p.y, p.theta, p.log_w)
        log_w, s.tempering_scale = posterior(
            p.log_w, ll, alive, self.config.adaptive_tempering_ess_ratio
        )
        aug = self.config.augmented
        if self.augmented.takes(aug, converged):
            # Weighted-average likelihood of the scan (Table 8.3 line 6), per measurement.
            per = mean_log_likelihood(p.log_w, ll, alive) * self.sensor.nats_per_measurement(scan)
            self.augmented = self.augmented.updated(per, aug)
            if self._challenger is not None:
                last = self.last_health
                r = self._challenger.step(
                    p, scan, odom_from, odom, moved, per, converged, self.augmented.fit_ratio(),
                    last.scan_agreement if last is not None else math.nan,
                )  # fmt: skip
                s.challenger_score, s.n_injected = r.score, r.n_fresh
                s.challenger_agreement = r.agreement
                if r.taken is not None:  # a new tracker, presumed good, with no ancestors
                    self.augmented = self.augmented.restarted()
                    self._ancestor_labels = np.full(len(r.taken), -1, dtype=np.int64)
                    s.switched = True
                    return r.taken
        return Particles(p.x, p.y, p.theta, log_w)

    def _health(
        self, est: Estimate, odom: F64, scan: Scan, updated: bool, s: _Signals
    ) -> StepHealth:
        """Return the health signals of this step."""
        jump = 0.0
        if self.last_estimate is not None and self.last_odom is not None:
            jump = odometry_jump_m(self.last_estimate.pose, self.last_odom, odom, est.pose)
        aug = self.augmented
        return StepHealth(
            updated, s.resampled, s.zero_likelihood, s.ess, len(self.particles),
            spread_m(est.mean_cov), self.scan_agreement(est.pose, scan), jump,
            s.tempering_scale, s.n_injected,
            aug.log_w_slow if aug.log_w_slow is not None else math.nan,
            aug.log_w_fast if aug.log_w_fast is not None else math.nan,
            s.n_kept, len(self.challenger) if self.challenger is not None else 0,
            s.challenger_score, s.switched, s.challenger_agreement,
        )  # fmt: skip

    def _record_genealogy(self, p: Particles, w: F64, labels: I64, n_labels: int) -> None:
        """Append this update's cluster means, weights and parents (mcl.offline.genealogy)."""
        means, cw = cluster_means(p.x, p.y, p.theta, w, labels, n_labels)
        anc = self._ancestor_labels
        if anc is not None and anc.shape[0] == len(p):
            parents = cluster_parents(labels, anc, w, n_labels)
        else:
            parents = np.full(n_labels, -1, dtype=np.int64)
        self.genealogy.append(GenealogyStep(self.n_scans, means, cw, parents))

    def _resample(self, p: Particles, w: F64, labels: I64, n_labels: int, s: _Signals) -> Particles:
        """Return the resampled particles; count the injected and kept into ``s``.

        ``labels`` (N,) and ``n_labels`` are the estimator's clusters of ``p`` (cluster_labels).

        The count is N, or KLD-sized (Fox 2003) when enabled; the heaviest clusters are topped
        up to keep their hypotheses (mcl.resampling.hypotheses); when augmented MCL asks for a
        share q (Thrun Table 8.3), about q x max(pool, N) poses drawn uniformly from free space
        join them, holding q of the weight in total.
        """
        rng = self.rng
        k = self.config.kld
        candidates: I64 | None = None
        if k.enabled:
            idx = self.resample(w, k.max_particles, rng)
            # KLD-sampling reads candidates in random order: shuffle the (sorted) ancestors.
            candidates = idx[rng.permutation(idx.shape[0])]
            f = self.free
            nbx = int(math.ceil((int(f.ix.max()) + 1) * f.resolution_m / k.bin_m)) + 1
            nby = int(math.ceil((int(f.iy.max()) + 1) * f.resolution_m / k.bin_m)) + 1
            c = candidates
            n = kld_count(
                p.x[c], p.y[c], p.theta[c], f.origin_x_m, f.origin_y_m, nbx, nby, k.bin_m,
                k.bin_rad, k.epsilon, k.z_quantile, k.min_particles, k.max_particles,
            )  # fmt: skip
        else:
            # The configured count, not len(p): kept hypotheses and injected poses come on top
            # of it at each resampling and must not compound from one to the next.
            n = self.config.n_particles
        aug = self.config.augmented
        share = self.augmented.injection_share(aug)
        n_inject = int(rng.binomial(max(n, aug.pool_particles), share)) if share > 0.0 else 0
        if candidates is not None:
            ancestors = np.sort(candidates[:n])
        else:
            ancestors = self.resample(w, n, rng)
        log_w = np.full(n, -math.log(n))
        h = self.config.hypotheses
        if h.enabled:
            before = ancestors.shape[0]
            ancestors, log_w = keep_hypotheses(
                ancestors, p.log_w, labels, n_labels, h, self.resample, rng
            )
            s.n_kept = int(np.unique(labels[ancestors[before:]]).shape[0])
        anc_labels = labels[ancestors]
        new = Particles(
            np.ascontiguousarray(p.x[ancestors]),
            np.ascontiguousarray(p.y[ancestors]),
            np.ascontiguousarray(p.theta[ancestors]),
            log_w,
        )
        injected = np.zeros(len(new), dtype=np.bool_)
        if n_inject > 0:
            r = init_uniform_free(self.free, n_inject, rng)
            # The mixture of Table 8.3: the random poses hold the injected share of the weight
            # in total, however many represent it (a pool larger than N covers the map).
            new = Particles(
                np.concatenate([new.x, r.x]),
                np.concatenate([new.y, r.y]),
                np.concatenate([new.theta, r.theta]),
                np.concatenate(
                    [new.log_w + math.log1p(-share), np.full(n_inject, math.log(share / n_inject))]
                ),
            )
            injected = np.concatenate([injected, np.ones(n_inject, dtype=np.bool_)])
            anc_labels = np.concatenate([anc_labels, np.full(n_inject, -1, dtype=np.int64)])
        self.injected = injected
        self._ancestor_labels = anc_labels
        s.resampled = True
        s.n_injected += n_inject
        return new
