"""Agreement between runs of one log (e.g. one per seed): their spread at common stamps."""

from __future__ import annotations

import itertools

import numpy as np

from mcl.types import F64, I64

__all__ = ["median_pairwise_distance_m"]


def median_pairwise_distance_m(trajectories: list[tuple[I64, F64]], after_t_ns: int) -> float:
    """Return the median distance (m) between runs' positions at common stamps >= after_t_ns.

    ``trajectories``: (t_ns (N_i,), pose (N_i, 3)) per run (e.g. one per seed). Pooled over
    every pair of runs and every stamp both have; NaN with fewer than two runs or no common
    stamp.
    """
    dists: list[F64] = []
    for (ta, pa), (tb, pb) in itertools.combinations(trajectories, 2):
        ta, tb = np.asarray(ta, dtype=np.int64), np.asarray(tb, dtype=np.int64)
        common, ia, ib = np.intersect1d(ta, tb, assume_unique=False, return_indices=True)
        keep = common >= after_t_ns
        if not keep.any():
            continue
        a = np.asarray(pa, dtype=np.float64)[ia[keep]]
        b = np.asarray(pb, dtype=np.float64)[ib[keep]]
        dists.append(np.hypot(a[:, 0] - b[:, 0], a[:, 1] - b[:, 1]))
    if not dists:
        return float("nan")
    return float(np.median(np.concatenate(dists)))
