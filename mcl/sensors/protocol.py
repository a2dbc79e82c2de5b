"""The one sensor-model protocol the filter weighs particles through.

Every measurement model (beam, likelihood field, landmark) implements both methods; the
filter calls nothing else on a sensor (Thrun, Burgard & Fox, Probabilistic Robotics,
Table 8.2, line 5: ``w = p(z_t | x_t, m)``).
"""

from __future__ import annotations

from typing import Protocol

from mcl.particles import Particles
from mcl.types import F64, Scan


class SensorModel(Protocol):
    """Structural type of a sensor model: log-likelihoods of one scan for (N,) particles."""

    def log_likelihood(self, particles: Particles, scan: Scan, converged: bool = True) -> F64:
        """Return tempered log p(scan | particle) per particle (N,); ``converged``: tracking."""
        ...

    def nats_per_measurement(self, scan: Scan) -> float:
        """Return the factor turning log_likelihood into nats per measurement (0: the scan has
        no valid measurement, and the filter does not weigh it)."""
        ...
