"""Sensor stubs and a room filter shared by the filter and challenger tests."""

from __future__ import annotations

import numpy as np

from mcl.config import FilterConfig
from mcl.diagnostics.agreement import ScanAgreement
from mcl.filter import ParticleFilter
from mcl.initialization import init_uniform_free
from mcl.localize import PreparedMap
from mcl.particles import Particles
from mcl.resampling.kld import KldParams
from mcl.types import Scan
from tests.mcl.conftest import ROOM_GEOMETRY, ROOM_LASER_OFFSET, ROOM_RANGE_MAX_M

FIXED = KldParams(enabled=False)  # a fixed particle count, for the count-sensitive checks


class ConstSensor:
    """Sensor stub: every particle gets ``value`` (may be -inf or NaN); counts its calls."""

    name = "const"

    def __init__(self, value: float) -> None:
        self.value = value
        self.calls = 0

    def log_likelihood(
        self, particles: Particles, scan: Scan, converged: bool = True
    ) -> np.ndarray:
        self.calls += 1
        return np.full(len(particles), self.value)

    def nats_per_measurement(self, scan: Scan) -> float:
        return 1.0


class XSensor(ConstSensor):
    """Sensor stub: log-likelihood -value (x - 3)^2, so that an update changes the weights."""

    def log_likelihood(
        self, particles: Particles, scan: Scan, converged: bool = True
    ) -> np.ndarray:
        self.calls += 1
        return -self.value * (particles.x - 3.0) ** 2


# Plain Bayes weighting (no adaptive tempering) so that weights can be checked exactly.
PLAIN = FilterConfig(adaptive_tempering_ess_ratio=None, n_particles=500, kld=FIXED)


def make_filter(
    pm: PreparedMap, sensor: ConstSensor, particles: Particles | None = None,
    config: FilterConfig | None = None, seed: int = 0,
) -> ParticleFilter:  # fmt: skip
    cfg = config if config is not None else PLAIN
    agreement = ScanAgreement(
        pm.agreement, ROOM_GEOMETRY.beam_angles_rad(), ROOM_RANGE_MAX_M, cfg.agreement_tolerance_m
    )
    return ParticleFilter(
        cfg, sensor, pm.free, np.random.default_rng(seed), particles, agreement=agreement
    )


def room_scan() -> Scan:
    return Scan(np.full(ROOM_GEOMETRY.n_beams, 2.0), ROOM_LASER_OFFSET.copy())


def odom(x: float, y: float = 0.0, th: float = 0.0) -> np.ndarray:
    return np.array([x, y, th])


def random_particles(pm: PreparedMap, n: int, seed: int = 1, uniform: bool = False) -> Particles:
    rng = np.random.default_rng(seed)
    p = init_uniform_free(pm.free, n, rng)
    if not uniform:
        w = rng.dirichlet(np.ones(n))
        p = Particles(p.x, p.y, p.theta, np.log(w))
    return p


class DropSensor(ConstSensor):
    """Sensor stub: every particle scores ``value`` per measurement until ``drop_at`` calls."""

    def __init__(self, value: float, dropped: float, drop_at: int) -> None:
        super().__init__(value)
        self.dropped = dropped
        self.drop_at = drop_at

    def log_likelihood(
        self, particles: Particles, scan: Scan, converged: bool = True
    ) -> np.ndarray:
        self.calls += 1
        v = self.value if self.calls <= self.drop_at else self.dropped
        return np.full(len(particles), v)

    def nats_per_measurement(self, scan: Scan) -> float:
        return 1.0
