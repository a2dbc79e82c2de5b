"""The run loop shared by every filter: one update per step, per-step results as arrays."""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import TypeVar

import numpy as np

from mcl.estimation.estimate import Estimate
from mcl.filter import ParticleFilter
from mcl.types import B1, F64, I64, Control, Scan

__all__ = ["RecoverySeries", "RunResult", "StepCallback", "run_steps"]


@dataclass(frozen=True)
class RecoverySeries:
    """Per-scan signals of the robustness parts, over S scans.

    ``n_injected`` int64 (S,) random particles injected by augmented MCL; ``log_w_slow``,
    ``log_w_fast`` float64 (S,) its long- and short-term average likelihood per measurement
    (nats, NaN before the first update); ``n_kept`` int64 (S,) clusters topped up to keep
    their hypothesis; ``tempering_scale`` float64 (S,) the adaptive tempering factor;
    ``n_challenger`` int64 (S,) poses in augmented MCL's challenger cloud, ``challenger_score``
    float64 (S,) its per-measurement log-likelihood less the tracker's (nats per beam, NaN
    without one), ``switched`` bool (S,) where it replaced the tracked cloud,
    ``challenger_agreement`` float64 (S,) the scan agreement of its heaviest cluster (NaN
    without one).
    """

    n_injected: I64
    log_w_slow: F64
    log_w_fast: F64
    n_kept: I64
    tempering_scale: F64
    n_challenger: I64
    challenger_score: F64
    switched: B1
    challenger_agreement: F64


@dataclass(frozen=True)
class RunResult:
    """Per-scan results of a run, struct of arrays over S scans.

    ``pose`` (S, 3) the estimate x_m, y_m, theta_rad (the filter's heaviest cluster; the
    smoothed path after ``smoothed_view``), ``cov`` (S, 3, 3) the heaviest cluster's;
    ``converged``, ``updated``, ``resampled``, ``zero_likelihood`` bool (S,); ``ess``,
    ``n_particles``, ``spread_m``, ``scan_agreement``, ``odometry_jump_m``, ``cluster_weight``,
    ``compute_ms`` float64 (S,). ``converged_index`` is the first scan from which the filter
    stays converged to the end (-1 if never). ``smoothed_pose`` (S, 3): the offline
    path-space estimate, the most likely ancestral path of a final cluster
    (mcl.offline.best_path; None from ``run_filter(..., smooth=False)``).
    ``online_pose`` (S, 3) is set by ``smoothed_view`` (the filtered estimate it replaced).
    """

    t_ns: I64
    pose: F64
    cov: F64
    converged: B1
    updated: B1
    resampled: B1
    zero_likelihood: B1
    ess: F64
    n_particles: I64
    spread_m: F64
    scan_agreement: F64
    odometry_jump_m: F64
    cluster_weight: F64
    compute_ms: F64
    seed: int
    filter_seconds: float
    recovery: RecoverySeries | None = None
    smoothed_pose: F64 | None = None
    online_pose: F64 | None = None

    @property
    def converged_index(self) -> int:
        """Return the first scan index from which ``converged`` holds to the end, or -1."""
        c = self.converged
        if c.size == 0 or not c[-1]:
            return -1
        bad = np.nonzero(~c)[0]
        return int(bad[-1] + 1) if bad.size else 0


StepCallback = Callable[[int, ParticleFilter, Estimate], None]
Filter = TypeVar("Filter", bound=ParticleFilter)


def run_steps(
    pf: Filter,
    t_ns: I64,
    odom: F64,
    scan_at: Callable[[int], Scan],
    seed: int,
    on_step: Callable[[int, Filter, Estimate], None] | None = None,
) -> RunResult:
    """Run ``pf.update`` once per step and return the per-step results.

    Step i moves the filter by the odometry ``odom[i - 1] -> odom[i]`` ((S, 3); none at step 0)
    and weighs it by ``scan_at(i)``; ``t_ns`` (S,) are the step times. ``on_step(i, filter,
    estimate)`` is called after each step (recordings, progress); ``compute_ms`` excludes it.
    """
    s = t_ns.shape[0]
    pose = np.zeros((s, 3))
    cov = np.zeros((s, 3, 3))
    flags = np.zeros((4, s), dtype=np.bool_)
    vals = np.zeros((6, s))
    n_part = np.zeros(s, dtype=np.int64)
    counts = np.zeros((3, s), dtype=np.int64)  # injected, kept, challenger poses
    rec = np.zeros((5, s))  # log_w_slow, log_w_fast, tempering, challenger score, agreement
    switched = np.zeros(s, dtype=np.bool_)
    t_start = time.perf_counter()
    prev = odom[0] if s else np.zeros(3)
    for i in range(s):
        t0 = time.perf_counter()
        est = pf.update(Control(prev, odom[i]), scan_at(i))
        prev = odom[i]
        h = pf.last_health
        assert h is not None
        pose[i] = est.pose
        cov[i] = est.cov
        flags[:, i] = (est.converged, h.updated, h.resampled, h.zero_likelihood)
        n_part[i] = h.n_particles
        counts[:, i] = (h.n_injected, h.n_kept, h.n_challenger)
        rec[:, i] = (
            h.log_w_slow, h.log_w_fast, h.tempering_scale, h.challenger_score,
            h.challenger_agreement,
        )  # fmt: skip
        switched[i] = h.switched
        vals[:5, i] = (h.ess, h.spread_m, h.scan_agreement, h.odometry_jump_m, est.cluster_weight)
        vals[5, i] = (time.perf_counter() - t0) * 1e3
        if on_step is not None:
            on_step(i, pf, est)
    return RunResult(
        t_ns=t_ns.copy(), pose=pose, cov=cov, converged=flags[0], updated=flags[1],
        resampled=flags[2], zero_likelihood=flags[3], ess=vals[0], n_particles=n_part,
        spread_m=vals[1], scan_agreement=vals[2], odometry_jump_m=vals[3],
        cluster_weight=vals[4], compute_ms=vals[5], seed=int(seed),
        filter_seconds=time.perf_counter() - t_start,
        recovery=RecoverySeries(
            counts[0], rec[0], rec[1], counts[1], rec[2], counts[2], rec[3], switched, rec[4]
        ),
    )  # fmt: skip
