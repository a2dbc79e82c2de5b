"""Truth-free accuracy signals of an estimate: scan agreement and jumps against odometry.

Scan agreement of a pose is the share of non-max beams whose end point lies within a tolerance
of a map obstacle, as the filter's own health signal; a jump is the distance between an
estimate and the previous one moved by the odometry between them. ``agreement_metrics``
summarizes both over a log (real logs, where there is no truth). Times are int64 nanoseconds.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit, prange

from mcl.geometry import compose_delta
from mcl.sensors.end_point import end_point_near_mask
from mcl.types import F64, I64, ScanSequence

__all__ = [
    "AgreementMetrics",
    "agreement_metrics",
    "odometry_jumps_m",
    "path_signals",
    "scan_agreement_many",
]


@njit(cache=True, parallel=True)
def scan_agreement_many(  # type: ignore[no-untyped-def]
    poses, offsets, beam_angles_rad, ranges_m, range_max_m, occupied, resolution_m,
    origin_x_m, origin_y_m, tolerance_m,
):  # fmt: skip
    """Return float64 (S,): per scan, the share of non-max beams ending within tolerance of an
    obstacle (NaN with no such beam or a NaN pose), as the filter's scan agreement.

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
