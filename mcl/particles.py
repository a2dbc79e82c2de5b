"""The particle set: a struct of contiguous arrays, weights in log space."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from mcl.resampling.weights import normalized_weights
from mcl.types import F64

__all__ = ["Particles"]


@dataclass
class Particles:
    """Particle set as a struct of contiguous float64 arrays (N,): x_m, y_m, theta_rad, log_w."""

    x: F64
    y: F64
    theta: F64
    log_w: F64

    def __len__(self) -> int:
        return int(self.x.shape[0])

    def weights(self) -> F64:
        """Return the normalized weights (N,)."""
        return normalized_weights(self.log_w)[0]

    def take(self, idx: np.ndarray) -> Particles:
        """Return the particles at ``idx`` with equal weights (a new set)."""
        n = idx.shape[0]
        return Particles(
            np.ascontiguousarray(self.x[idx]),
            np.ascontiguousarray(self.y[idx]),
            np.ascontiguousarray(self.theta[idx]),
            np.full(n, -math.log(n)),
        )
