"""The spread between runs of one log, on hand-made trajectories."""

from __future__ import annotations

import math

import numpy as np
import pytest

from mcl.evaluation.consistency import median_pairwise_distance_m

S = 1_000_000_000  # ns per second


def test_median_pairwise_distance() -> None:
    t = np.arange(10, dtype=np.int64) * S
    base = np.zeros((10, 3))
    runs = []
    for dx in (0.0, 1.0, 3.0):
        p = base.copy()
        p[:, 0] = dx
        p[:5, 1] = 100.0 * dx  # far apart before 5 s
        runs.append((t, p))
    assert median_pairwise_distance_m(runs, 5 * S) == pytest.approx(2.0)  # pairs 1, 3, 2
    assert median_pairwise_distance_m(runs, 0) > 2.0
    # Only common stamps count; one run or no common stamp: NaN.
    odd = (t[::2] + 1, runs[1][1][::2])
    assert math.isnan(median_pairwise_distance_m([runs[0], odd], 0))
    assert math.isnan(median_pairwise_distance_m(runs[:1], 0))
    assert median_pairwise_distance_m([runs[0], (t[::2], runs[2][1][::2])], 5 * S) == 3.0
