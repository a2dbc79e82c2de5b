"""The landmark filter: the shared ParticleFilter on landmark measurements, plus roughening.

Everything but the measurement model is the laser filter's: the odometry motion model
(mcl.motion), resamplers and policies (mcl.resampling), the estimators (mcl.estimation) and the
run loop (mcl.run). A step's measurements travel through ``ParticleFilter.update(control,
scan)`` as a ``LandmarkScan`` (a beamless Scan, mcl.sensors.landmark); against particle
impoverishment the particles are roughened after each resampling (Gordon, Salmond, Smith
1993, sec. 4.1; mcl.resampling.roughening).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from mcl.config import FilterConfig
from mcl.estimation.estimate import Estimate, EstimatorParams
from mcl.filter import ParticleFilter
from mcl.geometry import wrap_angles
from mcl.initialization import FreeSpace, init_gaussian, init_uniform_free
from mcl.landmarks.map import LandmarkMap, LandmarkSequence
from mcl.motion.odometry import OdometryMotionParams
from mcl.params import param
from mcl.particles import Particles
from mcl.resampling.kld import KldParams
from mcl.resampling.roughening import RougheningParams, roughen
from mcl.run import RunResult, run_steps
from mcl.sensors.landmark import LandmarkModel, LandmarkScan, LandmarkSensorParams
from mcl.types import F64, Control, Scan

__all__ = [
    "LandmarkAgreement",
    "LandmarkConfig",
    "LandmarkFilter",
    "LandmarkRunResult",
    "LandmarkStepCallback",
    "landmark_motion",
    "make_landmark_filter",
    "run_landmark_filter",
]


def landmark_motion() -> OdometryMotionParams:
    """Return the scenario's motion noise (alpha1..4 = 0.01, 0.001, 0.01, 0.001), no gate.

    With the gate at zero every step moves and resamples, as the seed's loop does.
    """
    return OdometryMotionParams(
        alpha1=0.01, alpha2=0.001, alpha3=0.01, alpha4=0.001, update_min_d_m=0.0,
        update_min_a_rad=0.0,
    )  # fmt: skip


def _roughening_on() -> RougheningParams:
    return RougheningParams(enabled=True)


@dataclass(frozen=True)
class LandmarkConfig:
    """Every landmark-filter setting, with units; defaults match the simulated scenario.

    Adaptive tempering (ESS ratio 0.5) keeps the first, very peaked likelihoods from
    collapsing the cloud onto one particle, and roughening lets a small cloud keep its
    diversity. ``plain()`` is the seed's algorithm without either.
    """

    n_particles: int = param(2000, "N (fixed: KLD-sampling is off).", unit="count")
    sensor: LandmarkSensorParams = param(
        doc="The landmark likelihood (Thrun Table 6.4).", factory=LandmarkSensorParams
    )
    motion: OdometryMotionParams = param(
        doc="The odometry motion model's noise (alpha1..4, Thrun Table 5.6) and its motion "
        "gate, shared with the laser filter.", factory=landmark_motion,
    )  # fmt: skip
    roughening: RougheningParams = param(
        doc="Jitter after resampling (Gordon 1993, K = 0.2).", factory=_roughening_on
    )
    resampler: str = param("systematic", "A name in mcl.resampling.resamplers.RESAMPLERS.")
    resample_ess_fraction: float | None = param(
        None, "Resample only when ESS < fraction N (None: after every move, as the seed does).",
        unit="fraction 0..1",
    )  # fmt: skip
    adaptive_tempering_ess_ratio: float | None = param(
        0.5, "The shared filter's adaptive tempering: one step may shrink the ESS by at most "
        "this factor (None: off, plain Bayes).", unit="ratio 0..1",
        source="Jasra et al. 2011",
    )  # fmt: skip
    init_max_occupancy: float = param(
        0.1, "Global initialization samples grid cells below this P(occupied).",
        unit="probability 0..1",
    )  # fmt: skip
    estimator: EstimatorParams = param(
        doc="Clustering of the pose estimate (mcl.estimation).", factory=EstimatorParams
    )
    agreement_sigmas: float = param(
        3.0, "The health signal counts ranges within this many sigma_range_m.", unit="sigmas"
    )

    def __post_init__(self) -> None:
        if self.n_particles < 1:
            raise ValueError(f"n_particles must be >= 1, got {self.n_particles}")
        r = self.adaptive_tempering_ess_ratio
        if r is not None and not 0.0 < r <= 1.0:
            raise ValueError(f"adaptive_tempering_ess_ratio must be in (0, 1] or None, got {r}")

    def plain(self) -> LandmarkConfig:
        """Return these settings as the seed's plain bootstrap filter: no tempering, roughening."""
        return dataclasses.replace(
            self, adaptive_tempering_ess_ratio=None,
            roughening=dataclasses.replace(self.roughening, enabled=False),
        )  # fmt: skip

    def filter_config(self) -> FilterConfig:
        """Return the shared filter's configuration: the plain bootstrap filter, this policy.

        No KLD-sampling, tempering only if asked for, and any other optional part of the shared
        filter that has an ``enabled`` switch (hypothesis keeping, random-particle injection)
        switched off, so that the landmark filter is the seed's algorithm plus roughening.
        """
        cfg = FilterConfig(
            n_particles=self.n_particles, resampler=self.resampler, resample_on_motion=True,
            resample_ess_fraction=self.resample_ess_fraction, resample_every_n=1,
            adaptive_tempering_ess_ratio=self.adaptive_tempering_ess_ratio,
            init_max_occupancy=self.init_max_occupancy,
            motion=self.motion, estimator=self.estimator, kld=KldParams(enabled=False),
        )  # fmt: skip
        off: dict[str, Any] = {}
        for f in dataclasses.fields(cfg):
            part = getattr(cfg, f.name)
            if dataclasses.is_dataclass(part) and getattr(part, "enabled", False) is True:
                off[f.name] = dataclasses.replace(part, enabled=False)  # type: ignore[type-var,misc]
        return dataclasses.replace(cfg, **off) if off else cfg


@dataclass(frozen=True)
class LandmarkAgreement:
    """The landmark filter's agreement: the share of measured ranges within ``n_sigma``
    sigma_range_m of those predicted from the pose."""

    sensor: LandmarkModel
    n_sigma: float

    def __call__(self, pose: F64, scan: Scan) -> float:
        """Return the share of ``scan``'s ranges (a LandmarkScan) that pose (3,) explains."""
        if not isinstance(scan, LandmarkScan):
            raise TypeError("LandmarkFilter needs a LandmarkScan")
        return self.sensor.agreement(pose, scan, self.n_sigma)


class LandmarkFilter(ParticleFilter):
    """ParticleFilter on landmark measurements, with optional roughening after resampling.

    ``update(control, scan)`` takes a LandmarkScan; the health signal ``scan_agreement`` is
    the share of measured ranges within ``agreement_sigmas`` sigma of the estimate's.
    """

    def __init__(
        self,
        config: LandmarkConfig,
        sensor: LandmarkModel,
        free: FreeSpace,
        rng: np.random.Generator,
        particles: Particles | None = None,
    ) -> None:
        agreement = LandmarkAgreement(sensor, config.agreement_sigmas)
        super().__init__(config.filter_config(), sensor, free, rng, particles, agreement=agreement)
        self.landmark_config = config

    def update(self, control: Control, scan: Scan) -> Estimate:
        """Run one step of the shared filter, then roughen the particles if it resampled."""
        est = super().update(control, scan)
        r = self.landmark_config.roughening
        h = self.last_health
        if r.enabled and h is not None and h.resampled:
            self.particles = roughen(self.particles, r, self.rng)
        return est


@dataclass(frozen=True)
class LandmarkRunResult:
    """A landmark run: the shared per-step results plus the weighted means and the truth.

    ``run.scan_agreement`` is the landmark range agreement. ``mean_pose`` (S, 3) is the
    all-particle weighted mean (the seed's average); ``truth`` (S, 3) or None.
    """

    run: RunResult
    mean_pose: F64
    truth: F64 | None

    @property
    def position_error_m(self) -> F64 | None:
        """Return float64 (S,): distance from the estimate to the true position, or None."""
        if self.truth is None:
            return None
        out: F64 = np.hypot(
            self.run.pose[:, 0] - self.truth[:, 0], self.run.pose[:, 1] - self.truth[:, 1]
        )
        return out

    @property
    def heading_error_rad(self) -> F64 | None:
        """Return float64 (S,): |wrapped estimate heading - true heading|, or None."""
        if self.truth is None:
            return None
        d = wrap_angles(self.run.pose[:, 2] - self.truth[:, 2])
        out: F64 = np.abs(d)
        return out


LandmarkStepCallback = Callable[[int, LandmarkFilter, Estimate], None]


def make_landmark_filter(
    lmap: LandmarkMap,
    config: LandmarkConfig,
    rng: np.random.Generator,
    *,
    initial_pose: F64 | None = None,
    initial_cov: F64 | None = None,
) -> LandmarkFilter:
    """Return a filter on ``lmap``: uniform over free space, or around ``initial_pose`` (3,)."""
    free = lmap.free_space(config.init_max_occupancy)
    sensor = LandmarkModel(config.sensor, lmap)
    if initial_pose is not None:
        cov = initial_cov if initial_cov is not None else np.diag([0.25, 0.25, 0.07])
        particles = init_gaussian(np.asarray(initial_pose, float), cov, config.n_particles, rng)
    else:
        particles = init_uniform_free(free, config.n_particles, rng)
    return LandmarkFilter(config, sensor, free, rng, particles)


def run_landmark_filter(
    seq: LandmarkSequence,
    lmap: LandmarkMap,
    config: LandmarkConfig,
    seed: int,
    *,
    initial_pose: F64 | None = None,
    initial_cov: F64 | None = None,
    on_step: LandmarkStepCallback | None = None,
) -> LandmarkRunResult:
    """Run the landmark filter over every step; the seed fully determines the result.

    Global initialization over the map's free space unless ``initial_pose`` (3,) is given.
    ``on_step(i, filter, estimate)`` is called after each step (recordings, progress).
    """
    rng = np.random.Generator(np.random.PCG64(seed))
    pf = make_landmark_filter(lmap, config, rng, initial_pose=initial_pose, initial_cov=initial_cov)
    index = lmap.index_of(seq.ids)
    mean = np.zeros((len(seq), 3))

    def scan_at(i: int) -> LandmarkScan:
        a, b = int(seq.start[i]), int(seq.start[i + 1])
        return LandmarkScan.of(index[a:b], seq.range_m[a:b], seq.bearing_rad[a:b])

    def step(i: int, f: LandmarkFilter, est: Estimate) -> None:
        mean[i] = est.mean_pose
        if on_step is not None:
            on_step(i, f, est)

    run = run_steps(pf, seq.t_ns, seq.odom, scan_at, seed, step)
    truth = None if seq.truth is None else seq.truth.copy()
    return LandmarkRunResult(run, mean, truth)
