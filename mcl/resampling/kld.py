"""KLD-sampling: adapt the particle count to the cloud's spread (Fox 2003; Thrun Table 8.4)."""

from __future__ import annotations

import math
from dataclasses import dataclass
from statistics import NormalDist

import numpy as np
from numba import njit

from mcl.params import param
from mcl.types import F64

__all__ = ["KldParams", "kld_bound", "kld_count"]


@dataclass(frozen=True)
class KldParams:
    """KLD-sampling settings (Fox 2003)."""

    enabled: bool = param(
        True, "KLD-sampling: adapt the particle count at each resampling to the cloud's "
        "spread; false keeps n_particles fixed.", unit="bool", source="Fox 2003",
    )  # fmt: skip
    min_particles: int = param(
        2_000, "Lower bound on the adapted particle count.", unit="count",
        source="AMCL min_particles",
    )  # fmt: skip
    max_particles: int = param(
        100_000, "Upper bound on the adapted particle count.", unit="count",
        source="AMCL max_particles",
    )  # fmt: skip
    epsilon: float = param(
        0.05, "Bound on the KL divergence between the sample and the true posterior.",
        unit="nats", source="epsilon, Fox 2003; AMCL kld_err",
    )  # fmt: skip
    confidence: float = param(
        0.99, "Probability 1 - delta that the bound holds; the standard normal quantile of it "
        "is used (AMCL passes its kld_z raw instead).", unit="probability 0.5..1",
        source="1 - delta, Fox 2003",
    )  # fmt: skip
    bin_m: float = param(
        0.5, "Histogram bin size in x and y for counting occupied bins.", unit="m",
        source="Delta, Fox 2003",
    )  # fmt: skip
    bin_rad: float = param(
        math.radians(10.0), "Histogram bin size in heading.", unit="rad",
        source="Delta, Fox 2003",
    )  # fmt: skip

    def __post_init__(self) -> None:
        if not 1 <= self.min_particles <= self.max_particles:
            raise ValueError("need 1 <= min_particles <= max_particles")
        if not 0 < self.epsilon < 1 or not 0.5 < self.confidence < 1:
            raise ValueError("need 0 < epsilon < 1 and 0.5 < confidence < 1")
        if not self.bin_m > 0 or not self.bin_rad > 0:
            raise ValueError("bin sizes must be positive")

    @property
    def z_quantile(self) -> float:
        """Return the upper 1 - delta quantile of the standard normal."""
        return float(NormalDist().inv_cdf(self.confidence))


@njit(cache=True)
def kld_bound(k: int, epsilon: float, z: float) -> float:
    """Return the particle count that bounds the KL error for k occupied bins (Fox 2003, eq. 14)."""
    if k <= 1:
        return 1.0
    a = 2.0 / (9.0 * (k - 1))
    b = 1.0 - a + math.sqrt(a) * z
    return (k - 1) / (2.0 * epsilon) * b * b * b


@njit(cache=True)
def kld_count(
    x: F64,
    y: F64,
    theta: F64,
    x0: float,
    y0: float,
    nbx: int,
    nby: int,
    bin_m: float,
    bin_rad: float,
    epsilon: float,
    z: float,
    n_min: int,
    n_max: int,
) -> int:
    """Return how many of the candidates (N,), taken in order, KLD-sampling keeps.

    Candidates are binned on an (x, y, theta) histogram over the map extent (positions outside
    are clamped to its border); sampling stops once the count reaches the bound for the bins
    occupied so far (Probabilistic Robotics Table 8.4).
    """
    nbt = max(1, int(math.ceil(2.0 * math.pi / bin_rad)))
    seen = np.zeros(nbx * nby * nbt, dtype=np.uint8)
    k = 0
    bound = 1.0
    n = min(x.shape[0], n_max)
    for i in range(n):
        bx = min(max(int((x[i] - x0) / bin_m), 0), nbx - 1)
        by = min(max(int((y[i] - y0) / bin_m), 0), nby - 1)
        bt = int(((theta[i] + math.pi) % (2.0 * math.pi)) / bin_rad) % nbt
        key = (bx * nby + by) * nbt + bt
        if seen[key] == 0:
            seen[key] = 1
            k += 1
            bound = kld_bound(k, epsilon, z)
        if i + 1 >= n_min and i + 1 >= bound:
            return i + 1
    return int(n)
