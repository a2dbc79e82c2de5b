"""Accuracy metrics of a localization run: against ground truth, and without it.

Pure compute (arrays in, dataclasses out). With truth (simulated logs): position and heading
error over time, convergence, ATE RMSE after convergence, success, kidnap recovery. Without
truth (real logs): scan agreement of the estimate per scan (the share of non-max beams whose
end point lies within a tolerance of a map obstacle, as the filter's own health signal in
``mcl.filter.ParticleFilter.scan_agreement``), its summaries, and jumps of the estimate
against odometry.

Conventions: times are int64 nanoseconds, poses (N, 3) x_m, y_m, theta_rad in one frame (the
map frame of ``mcl run --trajectory``), so no alignment is done: an estimate off by a
constant offset has exactly that error (unlike evo's ATE, which aligns first).
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass

import numpy as np
from numba import njit, prange

from mcl.motion import compose_delta
from mcl.sensor import end_point_near_mask
from mcl.types import B1, F64, I64, ScanSequence

__all__ = [
    "AgreementMetrics",
    "TruthMetrics",
    "agreement_metrics",
    "first_settled_index",
    "interpolate_poses",
    "median_pairwise_distance_m",
    "odometry_jumps_m",
    "path_signals",
    "scan_agreement_many",
    "truth_metrics",
]


def _wrap(a: F64) -> F64:
    """Return angles wrapped to [-pi, pi)."""
    out: F64 = (np.asarray(a, dtype=np.float64) + math.pi) % (2.0 * math.pi) - math.pi
    return out


def interpolate_poses(t_ns: I64, pose: F64, query_ns: I64) -> tuple[F64, B1]:
    """Return (poses (Q, 3) at ``query_ns`` (Q,), bool (Q,) inside the stamps' span).

    Linear in x and y, along the shorter arc in theta; exact at matching stamps. Poses outside
    [t_ns[0], t_ns[-1]] are NaN. ``t_ns`` (N,) must be non-decreasing.
    """
    t = np.asarray(t_ns, dtype=np.int64)
    q = np.asarray(query_ns, dtype=np.int64)
    p = np.asarray(pose, dtype=np.float64).reshape(-1, 3)
    out = np.full((q.shape[0], 3), np.nan)
    if t.shape[0] == 0:
        return out, np.zeros(q.shape[0], dtype=bool)
    inside = (q >= t[0]) & (q <= t[-1])
    qi = q[inside]
    hi = np.clip(np.searchsorted(t, qi, side="left"), 0, t.shape[0] - 1)
    exact = t[hi] == qi
    lo = np.clip(hi - 1, 0, t.shape[0] - 1)
    span = (t[hi] - t[lo]).astype(np.float64)
    frac = np.where(
        exact | (span <= 0), 1.0, (qi - t[lo]).astype(np.float64) / np.maximum(span, 1.0)
    )
    a, b = p[lo], p[hi]
    res = np.empty((qi.shape[0], 3))
    res[:, 0] = a[:, 0] + frac * (b[:, 0] - a[:, 0])
    res[:, 1] = a[:, 1] + frac * (b[:, 1] - a[:, 1])
    res[:, 2] = _wrap(a[:, 2] + frac * _wrap(b[:, 2] - a[:, 2]))
    out[inside] = res
    return out, inside


def first_settled_index(ok: B1, share: float) -> int:
    """Return the first index i with ``ok[i]`` and at least ``share`` of ``ok[i:]`` true, or -1."""
    ok = np.asarray(ok, dtype=bool)
    n = ok.shape[0]
    if n == 0:
        return -1
    suffix_true = np.cumsum(ok[::-1])[::-1]
    remaining = n - np.arange(n)
    good = ok & (suffix_true >= share * remaining - 1e-9)
    idx = np.flatnonzero(good)
    return int(idx[0]) if idx.size else -1


@dataclass(frozen=True)
class TruthMetrics:
    """Errors of an estimate against the truth, and what they say about the run.

    - ``t_s`` (N,): estimate times relative to the first estimate, seconds (estimates outside
      the truth's time span are dropped).
    - ``position_error_m`` (N,), ``heading_error_rad`` (N,) (wrapped, absolute): at the
      estimate stamps, the truth interpolated there.
    - ``within`` (N,): both errors within tolerance.
    - ``converged`` / ``time_to_converge_s``: the first time from which the pose there and at
      least ``share`` of the remaining poses are within tolerance (before the kidnapping,
      when there is one); None if never.
    - ``ate_rmse_m``: RMSE of the position error over the converged poses: from convergence
      to the kidnapping and from recovery to the end (no alignment: same frame).
    - ``success``: converged, recovered (if kidnapped), and the final pose within tolerance.
      (From convergence on, at least ``share`` of the poses are within tolerance by the
      definition of convergence.)
    - ``recovery_time_s``: after the kidnap time, the first time (seconds after the kidnap)
      from which the pose and at least ``share`` of the remaining poses are within tolerance;
      None if no kidnapping or never recovered.
    - ``final_position_error_m`` / ``final_heading_error_rad``: the last pose's errors.
    """

    t_s: F64
    position_error_m: F64
    heading_error_rad: F64
    within: B1
    converged: bool
    time_to_converge_s: float | None
    ate_rmse_m: float | None
    success: bool
    recovery_time_s: float | None
    kidnap_t_s: float | None
    final_position_error_m: float
    final_heading_error_rad: float
    pos_tol_m: float
    heading_tol_rad: float
    share: float

    @property
    def n_poses(self) -> int:
        """Return N, the number of evaluated estimates."""
        return int(self.t_s.shape[0])


def truth_metrics(
    est_t_ns: I64,
    est_pose: F64,
    truth_t_ns: I64,
    truth_pose: F64,
    *,
    kidnap_t_ns: int | None = None,
    pos_tol_m: float = 0.5,
    heading_tol_rad: float = float(np.deg2rad(10.0)),
    share: float = 0.9,
) -> TruthMetrics:
    """Return the errors of estimates (N, 3) at ``est_t_ns`` (N,) against the truth (M, 3).

    The truth is interpolated to the estimate stamps (exact where they match, as for
    ``mcl simulate`` truth and ``mcl run --trajectory`` estimates). ``kidnap_t_ns`` is the
    time (same clock) of a kidnapping. Raise ValueError if no estimate lies in the truth's span.
    """
    if not (0.0 < share <= 1.0) or pos_tol_m <= 0 or heading_tol_rad <= 0:
        raise ValueError("share must be in (0, 1] and the tolerances > 0")
    est_t = np.asarray(est_t_ns, dtype=np.int64)
    est = np.asarray(est_pose, dtype=np.float64).reshape(-1, 3)
    truth_at, inside = interpolate_poses(truth_t_ns, truth_pose, est_t)
    if not inside.any():
        raise ValueError("no estimate lies within the truth's time span")
    est_t, est, truth_at = est_t[inside], est[inside], truth_at[inside]
    t0 = int(est_t[0])
    t_s = (est_t - t0).astype(np.float64) / 1e9
    pos = np.hypot(est[:, 0] - truth_at[:, 0], est[:, 1] - truth_at[:, 1])
    head = np.abs(_wrap(est[:, 2] - truth_at[:, 2]))
    ok = (pos <= pos_tol_m) & (head <= heading_tol_rad)
    n = ok.shape[0]
    k = n if kidnap_t_ns is None else int(np.searchsorted(est_t, int(kidnap_t_ns), side="left"))
    ci = first_settled_index(ok[:k], share)
    converged = ci >= 0
    tracked = np.zeros(n, dtype=bool)
    if converged:
        tracked[ci:k] = True
    recovery: float | None = None
    recovered = True
    if kidnap_t_ns is not None:
        ri = first_settled_index(ok[k:], share)
        recovered = ri >= 0
        if recovered:
            recovery = float(est_t[k + ri] - int(kidnap_t_ns)) / 1e9
            tracked[k + ri :] = True
    ate = float(np.sqrt(np.mean(pos[tracked] ** 2))) if tracked.any() else None
    return TruthMetrics(
        t_s=t_s,
        position_error_m=pos,
        heading_error_rad=head,
        within=ok,
        converged=bool(converged),
        time_to_converge_s=float(t_s[ci]) if converged else None,
        ate_rmse_m=ate,
        success=bool(converged and recovered and ok[-1]),
        recovery_time_s=recovery,
        kidnap_t_s=None if kidnap_t_ns is None else (int(kidnap_t_ns) - t0) / 1e9,
        final_position_error_m=float(pos[-1]),
        final_heading_error_rad=float(head[-1]),
        pos_tol_m=float(pos_tol_m),
        heading_tol_rad=float(heading_tol_rad),
        share=float(share),
    )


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


# ---------------------------------------------------------------------------------------------
# Without truth: scan agreement and odometry jumps
# ---------------------------------------------------------------------------------------------


@njit(cache=True, parallel=True)
def scan_agreement_many(  # type: ignore[no-untyped-def]
    poses, offsets, beam_angles_rad, ranges_m, range_max_m, occupied, resolution_m,
    origin_x_m, origin_y_m, tolerance_m,
):  # fmt: skip
    """Return float64 (S,): per scan, the share of non-max beams ending within tolerance of an
    obstacle (NaN with no such beam or a NaN pose), as ``ParticleFilter.scan_agreement``.

    ``poses`` (S, 3) robot poses, ``offsets`` (S, 3) laser offsets, ``ranges_m`` (S, B),
    ``occupied`` uint8 (nx, ny).
    """
    s = poses.shape[0]
    out = np.empty(s)
    for i in prange(s):
        if not (np.isfinite(poses[i, 0]) and np.isfinite(poses[i, 1]) and np.isfinite(poses[i, 2])):
            out[i] = np.nan
            continue
        near = end_point_near_mask(
            poses[i], offsets[i], beam_angles_rad, ranges_m[i], range_max_m, occupied,
            resolution_m, origin_x_m, origin_y_m, tolerance_m,
        )  # fmt: skip
        valid = 0
        hit = 0
        for j in range(near.shape[0]):
            if near[j] >= 0:
                valid += 1
            if near[j] == 1:
                hit += 1
        out[i] = hit / valid if valid > 0 else np.nan
    return out


@njit(cache=True)
def odometry_jumps_m(poses, odom):  # type: ignore[no-untyped-def]
    """Return float64 (S,): distance between each estimate (S, 3) and the previous one moved by
    the odometry (S, 3) between them (0 for the first), as the filter's odometry_jump_m."""
    s = poses.shape[0]
    out = np.zeros(s)
    for i in range(1, s):
        pred = compose_delta(poses[i - 1], odom[i - 1], odom[i])
        out[i] = math.hypot(poses[i, 0] - pred[0], poses[i, 1] - pred[1])
    return out


def path_signals(
    pose: F64,
    scans: ScanSequence,
    occupied: np.ndarray,
    resolution_m: float,
    origin_x_m: float,
    origin_y_m: float,
    tolerance_m: float,
) -> tuple[F64, F64]:
    """Return (scan agreement (S,), odometry jump m (S,)) of poses (S, 3) on ``scans``.

    The filter's per-step health signals, recomputed for any trajectory: ``occupied`` uint8
    (nx, ny) obstacle grid with its geometry, ``tolerance_m`` the agreement tolerance.
    """
    p = np.ascontiguousarray(pose, dtype=np.float64)
    agreement: F64 = scan_agreement_many(
        p, np.ascontiguousarray(scans.laser_offset, dtype=np.float64), scans.beam_angles_rad(),
        np.ascontiguousarray(scans.ranges_m, dtype=np.float64), float(scans.range_max_m),
        occupied, resolution_m, origin_x_m, origin_y_m, float(tolerance_m),
    )  # fmt: skip
    jumps: F64 = odometry_jumps_m(p, np.ascontiguousarray(scans.odom, dtype=np.float64))
    return agreement, jumps


@dataclass(frozen=True)
class AgreementMetrics:
    """Truth-free accuracy signals of an estimate on a log.

    - ``t_s`` (S,): scan times relative to the first scan; ``scan_agreement`` (S,): NaN
      where there is no estimate (outside its time span) or no valid beam.
    - ``odometry_jump_m`` (S,): the estimate's jump against odometry (NaN at gaps).
    - ``scan_agreement_mean``; ``scan_agreement_median_last``: median over the last
      ``last_fraction`` of the scans (as ``mcl run``'s verdict); ``localized``: that median is
      at least ``min_agreement`` (the TUM alone cannot say whether the filter converged).
    - ``share_agreeing``: share of evaluated scans with agreement >= ``min_agreement``.
    - ``n_jumps`` / ``max_jump_m``: over the same last share of the scans (less the stretch
      from a kidnapping to the relocalization), the scans where the estimate moves more than
      ``max_jump_allowed_m`` beyond what odometry explains, and the largest such move: a jump
      means the estimate was lost (``mcl run``'s verdict also counts them from its final
      convergence where that is earlier, which a TUM file does not record).
    - ``localized``: the tail median is at least ``min_agreement`` and there is no such jump.
    - ``relocalization_time_s``: after ``kidnap_t_s``, seconds until the first scan whose
      agreement and the median agreement over all later scans are both >= ``min_agreement``
      (None: not kidnapped, or never).
    """

    t_s: F64
    scan_agreement: F64
    odometry_jump_m: F64
    n_scans: int
    n_evaluated: int
    scan_agreement_mean: float | None
    scan_agreement_median_last: float | None
    localized: bool
    share_agreeing: float | None
    n_jumps: int
    max_jump_m: float
    kidnap_t_s: float | None
    relocalized: bool | None
    relocalization_time_s: float | None
    min_agreement: float
    last_fraction: float
    max_jump_allowed_m: float


def _median(a: F64) -> float | None:
    f = a[np.isfinite(a)]
    return float(np.median(f)) if f.size else None


def agreement_metrics(
    scan_t_ns: I64,
    agreement: F64,
    jumps_m: F64,
    *,
    min_agreement: float,
    last_fraction: float,
    max_jump_m: float,
    kidnap_t_ns: int | None = None,
) -> AgreementMetrics:
    """Return the summary of per-scan agreement (S,) and jumps (S,) at ``scan_t_ns`` (S,).

    The tail is ``[floor((1 - last_fraction) * S), S)``, as ``pipeline.run.localization_verdict``
    takes it; its median agreement is over the finite values.
    """
    t = np.asarray(scan_t_ns, dtype=np.int64)
    a = np.asarray(agreement, dtype=np.float64)
    j = np.asarray(jumps_m, dtype=np.float64)
    s = a.shape[0]
    t0 = int(t[0]) if s else 0
    finite = np.isfinite(a)
    start = math.floor((1.0 - last_fraction) * s)
    median_last = _median(a[start:])
    relocalized: bool | None = None
    reloc: float | None = None
    counted = np.zeros(s, dtype=bool)
    counted[start:] = True
    if kidnap_t_ns is not None:
        k = int(np.searchsorted(t, int(kidnap_t_ns), side="left"))
        relocalized = False
        counted[k:] = False
        after = a[k:]
        for i in range(after.shape[0]):
            if finite[k + i] and after[i] >= min_agreement:
                m = _median(after[i:])
                if m is not None and m >= min_agreement:
                    relocalized = True
                    reloc = float(t[k + i] - int(kidnap_t_ns)) / 1e9
                    counted[k + i + 1 :] = True
                    counted[:start] = False
                    break
    jf = j[counted & np.isfinite(j)]
    n_jumps = int((jf > max_jump_m).sum())
    return AgreementMetrics(
        t_s=(t - t0).astype(np.float64) / 1e9,
        scan_agreement=a,
        odometry_jump_m=j,
        n_scans=s,
        n_evaluated=int(finite.sum()),
        scan_agreement_mean=float(a[finite].mean()) if finite.any() else None,
        scan_agreement_median_last=median_last,
        localized=bool(median_last is not None and median_last >= min_agreement and n_jumps == 0),
        share_agreeing=float((a[finite] >= min_agreement).mean()) if finite.any() else None,
        n_jumps=n_jumps,
        max_jump_m=float(jf.max()) if jf.size else 0.0,
        kidnap_t_s=None if kidnap_t_ns is None else (int(kidnap_t_ns) - t0) / 1e9,
        relocalized=relocalized,
        relocalization_time_s=reloc,
        min_agreement=float(min_agreement),
        last_fraction=float(last_fraction),
        max_jump_allowed_m=float(max_jump_m),
    )
