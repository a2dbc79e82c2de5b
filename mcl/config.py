"""Every filter setting in one frozen aggregate (the ``[filter]`` table and its sections)."""

from __future__ import annotations

from dataclasses import dataclass

from mcl.estimation.estimate import EstimatorParams
from mcl.motion.odometry import OdometryMotionParams
from mcl.offline.smoothing import SmoothingParams
from mcl.params import param
from mcl.raycast.registry import CASTER_NAMES, DEFAULT_MEMORY_BUDGET_MB
from mcl.recovery.augmented import AugmentedParams
from mcl.resampling.hypotheses import HypothesisParams
from mcl.resampling.kld import KldParams
from mcl.resampling.policy import ResamplePolicy, make_policy
from mcl.resampling.resamplers import RESAMPLERS
from mcl.sensors.beam import BeamModelParams
from mcl.sensors.likelihood_field import LikelihoodFieldParams

__all__ = ["SENSOR_MODELS", "FilterConfig"]

SENSOR_MODELS = ("beam", "likelihood_field")


def _check_ratio(name: str, value: object) -> None:
    """Raise ValueError unless ``value`` is None (off) or a number in (0, 1] (not a bool)."""
    if value is None:
        return
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not 0.0 < value <= 1.0:
        raise ValueError(f"{name} must be a number in (0, 1] or None (off), got {value!r}")


@dataclass(frozen=True)
class FilterConfig:
    """Every filter setting, with units; defaults are the configuration that localizes Wean."""

    n_particles: int = param(
        100_000, "Number of particles at initialization, and throughout when [kld] is "
        "disabled; `mcl run --particles` overrides it.", unit="count",
    )  # fmt: skip
    sensor_model: str = param(
        "beam", 'Sensor model: "beam" (Thrun et al. 2005, Table 6.1) or "likelihood_field" '
        "(Table 6.3).",
    )  # fmt: skip
    ray_caster: str = param(
        "auto", 'Ray caster for the beam model: "auto", "exact", "bresenham", "marching", '
        '"table", "cddt", "pcddt", "coarse". "table" looks ranges up in a precomputed range '
        'table (fastest); "cddt"/"pcddt" search a compressed directional distance transform '
        '(small on large maps); "coarse" looks up ranges tabled at one point per block of '
        "cells (coarse_block_m); the tables hold rows only for the cells a laser can be in. "
        '"auto" picks the range table if it fits ray_caster_memory_mb, else the coarse '
        "table, else the PCDDT, else exact.",
        source="Walsh and Karaman 2018 (CDDT, lookup table)",
    )  # fmt: skip
    coarse_block_m: float = param(
        0.12, 'Side of the "coarse" table\'s blocks, rounded to whole map cells (at least '
        "one); up to twice as large where the table would not fit ray_caster_memory_mb.",
        unit="m, > 0", source="Walsh and Karaman 2018 (lookup table discretization)",
    )  # fmt: skip
    ray_caster_memory_mb: float = param(
        DEFAULT_MEMORY_BUDGET_MB,
        'Memory budget of the ray caster\'s map arrays; "auto" builds nothing larger.',
        unit="MB (1e6 bytes), > 0",
    )  # fmt: skip
    occupied_threshold: float = param(
        0.35, "P(occupied) at or above which a map cell stops a ray and counts as an obstacle "
        "(unknown cells always do).", unit="probability 0..1",
    )  # fmt: skip
    init_max_occupancy: float = param(
        0.1, "Global initialization samples cells with P(occupied) below this; a particle "
        "whose centre lies in any other cell scores the sensor model's floor.",
        unit="probability 0..1",
    )  # fmt: skip
    resampler: str = param(
        "systematic", 'Resampling scheme: "multinomial", "systematic", "stratified", '
        '"residual".', source="Douc, Cappe and Moulines 2005",
    )  # fmt: skip
    resample_on_motion: bool = param(
        True, "Resample only on steps where the robot moved.", unit="bool",
        source="Thrun sec. 4.2.4; AMCL",
    )  # fmt: skip
    resample_ess_fraction: float | None = param(
        0.5, "Resample when the effective sample size falls below this fraction of the "
        "particle count; None (false in a config file) turns the ESS test off.",
        unit="fraction 0..1", source="Liu and Chen 1995",
    )  # fmt: skip
    resample_every_n: int = param(
        1, "Resample at most every n-th filter update.", unit="count, >= 1",
        source="AMCL resample_interval",
    )  # fmt: skip
    adaptive_tempering_ess_ratio: float | None = param(
        0.5, "One scan may shrink the ESS by at most this factor; the sensor model's "
        "tempering is scaled down on steps where it would shrink it more. None (false in a "
        "config file): off.", unit="ratio 0..1", source="adaptive tempering, Jasra et al. 2011",
    )  # fmt: skip
    agreement_tolerance_m: float = param(
        0.2, "Scan agreement counts a beam end point within this distance of an obstacle as "
        "explained.", unit="m",
    )  # fmt: skip
    motion: OdometryMotionParams = param(
        doc="The odometry motion model (Thrun Table 5.6) and its motion gate.",
        factory=OdometryMotionParams,
    )  # fmt: skip
    beam: BeamModelParams = param(doc="The beam model (Thrun Table 6.1).", factory=BeamModelParams)
    likelihood_field: LikelihoodFieldParams = param(
        doc="The likelihood-field model (Thrun Table 6.3).", factory=LikelihoodFieldParams
    )
    estimator: EstimatorParams = param(
        doc="Clustering and convergence of the pose estimate.", factory=EstimatorParams
    )
    kld: KldParams = param(doc="KLD-sampling (Fox 2003).", factory=KldParams)
    hypotheses: HypothesisParams = param(
        doc="Keep the heaviest clusters alive through resampling (Milstein et al. 2002).",
        factory=HypothesisParams,
    )  # fmt: skip
    augmented: AugmentedParams = param(
        doc="Random-particle injection of augmented MCL (Thrun Table 8.3) and its challenger.",
        factory=AugmentedParams,
    )  # fmt: skip
    smoothing: SmoothingParams = param(
        doc="How the offline estimate picks and refines its path (mcl.offline).",
        factory=SmoothingParams,
    )  # fmt: skip

    def __post_init__(self) -> None:
        if self.n_particles < 1:
            raise ValueError(f"n_particles must be >= 1, got {self.n_particles}")
        if self.resampler not in RESAMPLERS:
            raise ValueError(f"unknown resampler {self.resampler!r}; known: {sorted(RESAMPLERS)}")
        if self.ray_caster not in CASTER_NAMES:
            raise ValueError(f"unknown ray caster {self.ray_caster!r}; known: {list(CASTER_NAMES)}")
        if not 0.0 < self.ray_caster_memory_mb < float("inf"):
            raise ValueError(f"ray_caster_memory_mb must be > 0, got {self.ray_caster_memory_mb}")
        if not 0.0 < self.coarse_block_m < float("inf"):
            raise ValueError(f"coarse_block_m must be > 0, got {self.coarse_block_m}")
        _check_ratio("resample_ess_fraction", self.resample_ess_fraction)
        _check_ratio("adaptive_tempering_ess_ratio", self.adaptive_tempering_ess_ratio)
        for name in ("occupied_threshold", "init_max_occupancy"):
            value = getattr(self, name)
            if not 0.0 < value <= 1.0:
                raise ValueError(f"{name} must be a probability in (0, 1], got {value!r}")
        if self.resample_every_n < 1:
            raise ValueError(f"resample_every_n must be >= 1, got {self.resample_every_n}")
        if not 0.0 < self.agreement_tolerance_m < float("inf"):
            raise ValueError(f"agreement_tolerance_m must be > 0, got {self.agreement_tolerance_m}")

    def policy(self) -> ResamplePolicy:
        """Return the resample policy these settings describe."""
        return make_policy(
            self.resample_on_motion, self.resample_ess_fraction, self.resample_every_n
        )
