"""The Monte Carlo localization filter, built from parts (after Beluga's AMCL).

Parts: odometry motion model, sensor model, resampler, resample policy, estimator. One
``update(control, scan)`` step does motion -> weighting -> (policy) resampling -> estimate
(Thrun, Burgard, Fox 2005, Table 8.2; Dellaert et al. 1999).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Protocol

import numpy as np

from mcl.augmented import AugmentedParams, AugmentedState
from mcl.estimate import Estimate, EstimatorParams, cluster_labels, estimate_pose_labelled
from mcl.hypotheses import HypothesisParams, keep_hypotheses
from mcl.kld import KldParams, kld_count
from mcl.motion import OdometryMotionParams, compose_delta, odometry_delta, sample_odometry_motion
from mcl.particles import Particles
from mcl.policy import PolicyState, ResamplePolicy, make_policy
from mcl.resample import (
    RESAMPLERS,
    adaptive_tempering,
    effective_sample_size,
    normalized_weights,
)
from mcl.sensor import BeamModelParams, LikelihoodFieldParams, end_point_near_mask
from mcl.smooth import GenealogyStep, SmoothingParams, cluster_means, cluster_parents
from mcl.types import B1, F64, Control, OccupancyGrid, Scan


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


@dataclass(frozen=True)
class FilterConfig:
    """Every filter setting, with units; defaults are the configuration that localizes Wean.

    - ``n_particles``: particle count at initialization (and always, when KLD is disabled).
    - ``sensor_model``: "beam" (Thrun Table 6.1) or "likelihood_field" (Table 6.3).
    - ``ray_caster``: "table", "exact", "bresenham" or "marching" (beam model only).
    - ``occupied_threshold``: P(occupied) at or above which a cell stops a ray (the seed's 0.35).
    - ``init_max_occupancy``: global initialization samples cells with P(occupied) below this,
      and a particle whose centre is in any other cell scores the sensor model's floor.
    - ``resampler``: a name in mcl.resample.RESAMPLERS.
    - ``resample_on_motion``, ``resample_ess_fraction`` (None: off), ``resample_every_n``: policy.
    - ``adaptive_tempering_ess_ratio``: one scan may shrink the ESS by at most this factor;
      the sensor model's tempering is scaled down on steps where it would shrink it more
      (adaptive tempering, Jasra et al. 2011). None: off.
    - ``agreement_tolerance_m``: scan agreement counts end points within this of an obstacle.
    - ``hypotheses``: keep the heaviest clusters alive through resampling (mcl.hypotheses).
    - ``augmented``: random-particle injection of augmented MCL (mcl.augmented).
    - ``smoothing``: how the offline estimate picks its path (mcl.smooth, mcl.localize).
    """

    n_particles: int = 100_000
    sensor_model: str = "beam"
    ray_caster: str = "table"
    occupied_threshold: float = 0.35
    init_max_occupancy: float = 0.1
    resampler: str = "systematic"
    resample_on_motion: bool = True
    resample_ess_fraction: float | None = 0.5
    resample_every_n: int = 1
    adaptive_tempering_ess_ratio: float | None = 0.5
    agreement_tolerance_m: float = 0.2
    motion: OdometryMotionParams = field(default_factory=OdometryMotionParams)
    beam: BeamModelParams = field(default_factory=BeamModelParams)
    likelihood_field: LikelihoodFieldParams = field(default_factory=LikelihoodFieldParams)
    estimator: EstimatorParams = field(default_factory=EstimatorParams)
    kld: KldParams = field(default_factory=KldParams)
    hypotheses: HypothesisParams = field(default_factory=HypothesisParams)
    augmented: AugmentedParams = field(default_factory=AugmentedParams)
    smoothing: SmoothingParams = field(default_factory=SmoothingParams)

    def __post_init__(self) -> None:
        if self.n_particles < 1:
            raise ValueError(f"n_particles must be >= 1, got {self.n_particles}")
        if self.resampler not in RESAMPLERS:
            raise ValueError(f"unknown resampler {self.resampler!r}; known: {sorted(RESAMPLERS)}")

    def policy(self) -> ResamplePolicy:
        """Return the resample policy these settings describe."""
        return make_policy(
            self.resample_on_motion, self.resample_ess_fraction, self.resample_every_n
        )


class SensorLike(Protocol):
    """Structural type of a sensor model (see mcl.models): ``log_likelihood(p, scan) -> (N,)``."""

    def log_likelihood(self, particles: Particles, scan: Scan, converged: bool = True) -> F64:
        """Return tempered log p(scan | particle) per particle (N,); ``converged``: tracking."""
        ...


def nats_per_measurement(sensor: SensorLike, scan: Scan) -> float:
    """Return the factor turning the sensor's log-likelihood into nats per measurement.

    Sensor models may define ``nats_per_measurement(scan)`` (1 / (tempering x beams)); one
    that does not is taken to return nats per scan.
    """
    fn = getattr(sensor, "nats_per_measurement", None)
    return float(fn(scan)) if fn is not None else 1.0


@dataclass(frozen=True)
class FreeSpace:
    """Cells to sample global initializations from: int64 (F,) ix and iy, plus the grid geometry."""

    ix: np.ndarray
    iy: np.ndarray
    resolution_m: float
    origin_x_m: float
    origin_y_m: float

    @staticmethod
    def from_grid(grid: OccupancyGrid, max_occupancy: float) -> FreeSpace:
        """Return the known cells of ``grid`` with P(occupied) < max_occupancy."""
        mask: B1 = grid.free_mask(max_occupancy)
        ix, iy = np.nonzero(mask)
        if ix.size == 0:
            raise ValueError("the map has no free cells to initialize particles in")
        return FreeSpace(
            ix.astype(np.int64), iy.astype(np.int64), grid.resolution_m, grid.origin_x_m,
            grid.origin_y_m,
        )  # fmt: skip


def init_uniform_free(free: FreeSpace, n: int, rng: np.random.Generator) -> Particles:
    """Return n particles uniform over free cells, uniform heading (the seed's freespace init)."""
    k = rng.integers(0, free.ix.shape[0], size=n)
    u = rng.random((n, 3))
    x = free.origin_x_m + (free.ix[k] + u[:, 0]) * free.resolution_m
    y = free.origin_y_m + (free.iy[k] + u[:, 1]) * free.resolution_m
    theta = -math.pi + 2.0 * math.pi * u[:, 2]
    return Particles(x, y, theta, np.full(n, -math.log(n)))


def init_gaussian(pose: F64, cov: F64, n: int, rng: np.random.Generator) -> Particles:
    """Return n particles drawn from N(pose (3,), cov (3, 3)) (tracking mode)."""
    d = rng.multivariate_normal(np.zeros(3), np.asarray(cov, dtype=np.float64), size=n)
    theta = (pose[2] + d[:, 2] + math.pi) % (2.0 * math.pi) - math.pi
    return Particles(
        np.ascontiguousarray(pose[0] + d[:, 0]),
        np.ascontiguousarray(pose[1] + d[:, 1]),
        np.ascontiguousarray(theta),
        np.full(n, -math.log(n)),
    )


@dataclass(frozen=True)
class AgreementMap:
    """Obstacles for the scan agreement: distance (m) from each cell to the nearest obstacle,
    float64 (nx, ny), the uint8 (nx, ny) obstacle grid itself, and the geometry."""

    dist_m: F64
    occupied: np.ndarray
    resolution_m: float
    origin_x_m: float
    origin_y_m: float


def _alive(log_w: F64, ll: F64) -> B1:
    """Return bool (N,): particles whose prior x likelihood is positive (weight-0 particles,
    log_w = -1e300, and -inf likelihoods do not count); ``ll`` has no NaN."""
    post = log_w + ll
    out: B1 = np.isfinite(post) & (post > -1e299)
    return out


def _posterior(log_w: F64, ll: F64, alive: B1, ess_ratio: float | None) -> tuple[F64, float]:
    """Return (normalized log weights (N,), tempering scale) after weighting by ``ll`` (N,).

    The scale is adaptive tempering's (Jasra et al. 2011) when ``ess_ratio`` is set, else 1;
    particles not ``alive`` get the floor -1e300.
    """
    scale = 1.0
    if ess_ratio is not None:
        scale = adaptive_tempering(log_w, np.where(alive, ll, -1e300), ess_ratio)
    post = np.where(alive, log_w + scale * ll, -np.inf)
    out = post - normalized_weights(post)[1]
    return np.where(np.isfinite(out), out, -1e300), scale


def _median(values: list[float]) -> float:
    """Return the median of the finite values (0 when there are none)."""
    a = np.asarray(values, dtype=np.float64)
    a = a[np.isfinite(a)]
    return float(np.median(a)) if a.size else 0.0


class ParticleFilter:
    """Monte Carlo localization: particles plus the parts that move, weigh and resample them."""

    def __init__(
        self,
        config: FilterConfig,
        sensor: SensorLike,
        free: FreeSpace,
        agreement: AgreementMap,
        beam_angles_rad: F64,
        range_max_m: float,
        rng: np.random.Generator,
        particles: Particles | None = None,
    ) -> None:
        self.config = config
        self.sensor = sensor
        self.free = free
        self.agreement = agreement
        self.beam_angles_rad = np.ascontiguousarray(beam_angles_rad, dtype=np.float64)
        self.range_max_m = float(range_max_m)
        self.rng = rng
        self.policy = config.policy()
        self.resample = RESAMPLERS[config.resampler]
        self.alphas = config.motion.as_array()
        self.particles = (
            particles if particles is not None else init_uniform_free(free, config.n_particles, rng)
        )
        self.odom_ref: F64 | None = None  # odometry pose at the last applied update
        self.n_updates = 0
        self.last_estimate: Estimate | None = None
        self.last_odom: F64 | None = None
        self.last_health: StepHealth | None = None
        self.zero_likelihood_events = 0
        self.augmented = AugmentedState()
        self.injected = np.zeros(len(self.particles), dtype=np.bool_)  # injected at last resample
        # Augmented MCL's challenger cloud (mode "challenger"; None while the fit is good) and
        # its per-update scores against the tracker (nats per beam).
        self.challenger: Particles | None = None
        self._challenger_scores: list[float] = []
        self._tracker_agreement: list[float] = []  # the tracker's, beside each score
        self._challenger_agreements: list[float] = []  # at its heaviest cluster, per update
        self.challenger_agreement = math.nan  # on the last update with a challenger
        self.n_scans = 0  # update() calls so far (scans seen)
        # Clusters of every update and their parents (mcl.smooth), for the smoothed path.
        self.genealogy: list[GenealogyStep] = []
        self._ancestor_labels: np.ndarray | None = None  # cluster of each particle's ancestor

    def _moved(self, odom: F64) -> bool:
        assert self.odom_ref is not None
        _, trans, _ = odometry_delta(self.odom_ref, odom)
        dtheta = abs((odom[2] - self.odom_ref[2] + math.pi) % (2 * math.pi) - math.pi)
        m = self.config.motion
        return trans >= m.update_min_d_m or dtheta >= m.update_min_a_rad

    def update(self, control: Control, scan: Scan) -> Estimate:
        """Run one step: motion, sensor weighting, policy resampling; return the estimate.

        The motion gate (update_min_d_m / update_min_a_rad) composes odometry across scans
        until the robot has moved enough; a held scan reports the last estimate moved by the
        odometry since then. Health signals of the step are in ``last_health``.
        """
        odom = np.asarray(control.odom_cur, dtype=np.float64)
        first = self.odom_ref is None
        moved = False
        if first:
            self.odom_ref = odom.copy()
            do_update = True
        else:
            moved = self._moved(odom)
            do_update = moved
        p = self.particles
        n_injected = 0
        n_kept = 0
        switched = False
        challenger_score = float("nan")
        zero = False
        resampled = False
        ess = float("nan")
        tempering = 1.0
        if do_update:
            self.challenger_agreement = math.nan
            odom_from = self.odom_ref
            if moved:
                assert self.odom_ref is not None
                noise = self.rng.standard_normal((len(p), 3))
                nx, ny, nt = sample_odometry_motion(
                    p.x, p.y, p.theta, self.odom_ref, odom, self.alphas, noise
                )
                p = Particles(nx, ny, nt, p.log_w)
                self.odom_ref = odom.copy()
            converged = self.last_estimate is not None and self.last_estimate.converged
            ll = self.sensor.log_likelihood(p, scan, converged)
            ll = np.where(np.isnan(ll), -np.inf, ll)
            alive = _alive(p.log_w, ll)
            if not alive.any():
                zero = True
                self.zero_likelihood_events += 1
                log_w = p.log_w
            else:
                ess_ratio = self.config.adaptive_tempering_ess_ratio
                log_w, tempering = _posterior(p.log_w, ll, alive, ess_ratio)
                aug_params = self.config.augmented
                if aug_params.enabled and (converged or not aug_params.start_when_converged
                                           or self.augmented.log_w_slow is not None):
                    # Weighted-average likelihood of the scan (Table 8.3 line 6), per measurement.
                    log_avg = normalized_weights(np.where(alive, p.log_w + ll, -np.inf))[1]
                    per = log_avg * nats_per_measurement(self.sensor, scan)
                    self.augmented = self.augmented.updated(per, self.config.augmented)
                    if aug_params.mode == "challenger":
                        assert odom_from is not None
                        taken, challenger_score, n_injected = self._challenger_step(
                            p, scan, odom_from, odom, moved, per, converged
                        )
                        if taken is not None:  # the challenger replaces the tracked cloud
                            p, log_w, switched = taken, taken.log_w, True
            p = Particles(p.x, p.y, p.theta, log_w)
            w = p.weights()
            ess = effective_sample_size(w)
            self.n_updates += 1
            state = PolicyState(moved, ess, len(p), self.n_updates)
            est, labels, n_labels = estimate_pose_labelled(
                p.x, p.y, p.theta, w, self.config.estimator
            )
            means = self._record_genealogy(p, w, labels, n_labels)
            if self.policy(state):
                p, n_mixed, n_kept = self._resample(p, w, labels, n_labels, means)
                n_injected += n_mixed
                resampled = True
            else:
                self.injected = np.zeros(len(p), dtype=np.bool_)
                self._ancestor_labels = labels
            self.particles = p
        else:
            assert self.last_estimate is not None and self.last_odom is not None
            prev = self.last_estimate
            moved_pose = compose_delta(prev.pose, self.last_odom, odom)
            moved_mean = compose_delta(prev.mean_pose, self.last_odom, odom)
            est = Estimate(
                moved_pose, prev.cov, moved_mean, prev.mean_cov, prev.cluster_weight,
                prev.n_clusters, prev.converged,
            )  # fmt: skip
        jump = 0.0
        if self.last_estimate is not None and self.last_odom is not None:
            pred = compose_delta(self.last_estimate.pose, self.last_odom, odom)
            jump = float(math.hypot(est.pose[0] - pred[0], est.pose[1] - pred[1]))
        agreement = self.scan_agreement(est.pose, scan)
        spread = float(math.sqrt(max(est.mean_cov[0, 0] + est.mean_cov[1, 1], 0.0)))
        aug = self.augmented
        self.last_health = StepHealth(
            do_update, resampled, zero, ess, len(self.particles), spread, agreement, jump,
            tempering, n_injected,
            aug.log_w_slow if aug.log_w_slow is not None else float("nan"),
            aug.log_w_fast if aug.log_w_fast is not None else float("nan"),
            n_kept, len(self.challenger) if self.challenger is not None else 0,
            challenger_score, switched, self.challenger_agreement if do_update else math.nan,
        )  # fmt: skip
        self.last_estimate = est
        self.last_odom = odom.copy()
        self.n_scans += 1
        return est

    def _challenger_step(
        self,
        p: Particles,
        scan: Scan,
        odom_from: F64,
        odom_to: F64,
        moved: bool,
        per_tracker: float,
        converged: bool,
    ) -> tuple[Particles | None, float, int]:
        """Run augmented MCL's challenger for one update; return (the challenger's weighted
        particles if it takes over, else None; its score; poses drawn afresh from free space).

        ``p`` (N,) are the tracked particles after motion (prior weights), ``per_tracker``
        their average log-likelihood of ``scan`` per
        measurement (nats) under the sensor model of ``converged``. Both clouds are scored
        under the tracking model (``converged`` True; the tracker is scored again when it was
        weighted under the global one, which is too broad to tell a lost tracker from a
        found robot). A challenger starts from ``pool_particles`` poses drawn uniformly
        from free space when w_fast / w_slow is below the dead zone; it is moved by the same
        motion model, weighted (adaptively tempered, as the tracker) and resampled on its own
        with ``refresh_share`` fresh poses. When its score (its per-measurement average
        log-likelihood less the tracker's) averaged over the last ``confirm_updates`` exceeds
        ``switch_nats``, the tracker's median scan agreement over them is below
        ``switch_max_agreement`` and the challenger's (at its heaviest cluster) exceeds it by
        ``switch_agreement_gap``, it replaces the tracker: its weighted poses are returned.
        It is dropped
        once the tracker's fit is back above the dead zone (after at least
        ``confirm_updates``) or after ``max_updates``.
        """
        aug = self.config.augmented
        rng = self.rng
        c = self.challenger
        if c is None:
            if self.augmented.fit_ratio() >= aug.dead_zone:
                return None, float("nan"), 0
            c = init_uniform_free(self.free, aug.pool_particles, rng)
            n_fresh = len(c)
            self._challenger_scores = []
            self._tracker_agreement = []
            self._challenger_agreements = []
        elif moved:
            noise = rng.standard_normal((len(c), 3))
            cx, cy, ct = sample_odometry_motion(
                c.x, c.y, c.theta, odom_from, odom_to, self.alphas, noise
            )
            c = Particles(cx, cy, ct, c.log_w)
            n_fresh = 0
        else:
            n_fresh = 0
        npm = nats_per_measurement(self.sensor, scan)
        if not converged:
            llt = self.sensor.log_likelihood(p, scan, True)
            llt = np.where(np.isnan(llt), -np.inf, llt)
            per_tracker = normalized_weights(p.log_w + llt)[1] * npm
        ll = self.sensor.log_likelihood(c, scan, True)
        ll = np.where(np.isnan(ll), -np.inf, ll)
        alive = _alive(c.log_w, ll)
        if not alive.any():  # nothing fits anywhere: start afresh at the next low fit
            self.challenger = None
            return None, float("nan"), n_fresh
        log_avg = normalized_weights(np.where(alive, c.log_w + ll, -np.inf))[1]
        score = float(log_avg * npm - per_tracker)
        scores = self._challenger_scores
        scores.append(score)
        # The tracker's agreement on the previous scan (this scan's comes after its estimate).
        last = self.last_health
        self._tracker_agreement.append(last.scan_agreement if last is not None else math.nan)
        cw, _ = _posterior(c.log_w, ll, alive, self.config.adaptive_tempering_ess_ratio)
        c = Particles(c.x, c.y, c.theta, cw)
        w = c.weights()
        est_p = self.config.estimator
        labels, n_labels = cluster_labels(c.x, c.y, c.theta, est_p.cell_m, est_p.cell_rad)
        means, cluster_w = cluster_means(c.x, c.y, c.theta, w, labels, n_labels)
        self.challenger_agreement = self.scan_agreement(means[int(np.argmax(cluster_w))], scan)
        self._challenger_agreements.append(self.challenger_agreement)
        if len(scores) >= aug.confirm_updates:
            k = aug.confirm_updates
            tracker = _median(self._tracker_agreement[-k:])
            challenger = _median(self._challenger_agreements[-k:])
            better = (
                float(np.mean(scores[-k:])) > aug.switch_nats
                and tracker < aug.switch_max_agreement
                and challenger - tracker > aug.switch_agreement_gap
            )
            if better:
                # The challenger explains the recent scans better: it becomes the tracker, with
                # no ancestors in the tracked cloud. The smoothed path then jumps here, and
                # mcl.refine moves the jump back to where the scans stopped fitting the old
                # place (a challenger's own early history hops between look-alike places).
                self.challenger = None
                self.augmented = self.augmented.restarted()
                self._ancestor_labels = np.full(len(c), -1, dtype=np.int64)
                return c, score, n_fresh
            if self.augmented.fit_ratio() >= aug.dead_zone or len(scores) >= aug.max_updates:
                self.challenger = None
                return None, score, n_fresh
        n = aug.pool_particles
        n_new = int(round(aug.refresh_share * n))
        idx = self.resample(w, n - n_new, rng)
        fresh = init_uniform_free(self.free, n_new, rng)
        self.challenger = Particles(
            np.concatenate([c.x[idx], fresh.x]),
            np.concatenate([c.y[idx], fresh.y]),
            np.concatenate([c.theta[idx], fresh.theta]),
            np.full(n, -math.log(n)),
        )
        return None, score, n_fresh + n_new

    def _record_genealogy(self, p: Particles, w: F64, labels: np.ndarray, n_labels: int) -> F64:
        """Append this update's cluster means, weights and parents (mcl.smooth); return the
        means (n_labels, 3)."""
        means, cw = cluster_means(p.x, p.y, p.theta, w, labels, n_labels)
        anc = self._ancestor_labels
        if anc is not None and anc.shape[0] == len(p):
            parents = cluster_parents(labels, anc, w, n_labels)
        else:
            parents = np.full(n_labels, -1, dtype=np.int64)
        self.genealogy.append(GenealogyStep(self.n_scans, means, cw, parents))
        return means

    def _resample(
        self, p: Particles, w: F64, labels: np.ndarray, n_labels: int, means: F64 | None = None
    ) -> tuple[Particles, int, int]:
        """Return (resampled particles, number injected, clusters kept).

        ``labels`` (N,) and ``n_labels`` are the estimator's clusters of ``p`` (cluster_labels),
        ``means`` (n_labels, 3) their weighted mean poses (for distinct kept hypotheses).

        The count is N, or KLD-sized (Fox 2003) when enabled; the heaviest clusters are topped
        up to keep their hypotheses (mcl.hypotheses); when augmented MCL asks for a share q
        (Thrun Table 8.3), about q x max(pool, N) poses drawn uniformly from free space join
        them, holding q of the weight in total.
        """
        rng = self.rng
        k = self.config.kld
        candidates: np.ndarray | None = None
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
        n_main = n
        if candidates is not None:
            ancestors = np.sort(candidates[:n_main])
        else:
            ancestors = self.resample(w, n_main, rng)
        log_w = np.full(n_main, -math.log(n_main))
        n_kept = 0
        h = self.config.hypotheses
        if h.enabled:
            before = ancestors.shape[0]
            ancestors, log_w = keep_hypotheses(
                ancestors, p.log_w, labels, n_labels, h, self.resample, rng, means
            )
            n_kept = int(np.unique(labels[ancestors[before:]]).shape[0])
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
        return new, n_inject, n_kept

    def scan_agreement(self, pose: F64, scan: Scan) -> float:
        """Return the share of non-max beams whose end point is within tolerance of an obstacle."""
        a = self.agreement
        near = end_point_near_mask(
            np.asarray(pose, dtype=np.float64), scan.offset, self.beam_angles_rad,
            scan.ranges_m, self.range_max_m, a.occupied, a.resolution_m, a.origin_x_m,
            a.origin_y_m, self.config.agreement_tolerance_m,
        )  # fmt: skip
        valid = int((near >= 0).sum())
        if valid == 0:
            return float("nan")
        return float((near == 1).sum() / valid)
