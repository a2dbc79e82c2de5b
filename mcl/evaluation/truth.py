"""Errors of an estimate against ground truth: convergence, ATE, success, kidnap recovery.

Pure compute (arrays in, a dataclass out), for simulated logs. Times are int64 nanoseconds,
poses (N, 3) x_m, y_m, theta_rad in one frame (the map frame of ``mcl run --trajectory``), so
no alignment is done: an estimate off by a constant offset has exactly that error (unlike
evo's ATE, which aligns first).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from mcl.evaluation.interpolate import interpolate_poses
from mcl.geometry import wrap_angles
from mcl.types import B1, F64, I64

__all__ = ["TruthMetrics", "first_settled_index", "truth_metrics"]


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
    head = np.abs(wrap_angles(est[:, 2] - truth_at[:, 2]))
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
