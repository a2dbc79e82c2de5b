"""``mcl evaluate``: accuracy of a TUM trajectory against ground truth, or truth-free on a log.

- With ``--truth TRUTH.tum`` (e.g. from ``mcl simulate``): position and heading error over
  time, convergence, ATE RMSE after convergence, success and kidnap recovery
  (``mcl.evaluation.truth.truth_metrics``). The kidnap time comes from ``--kidnap-at`` or else from
  the truth file's ``# kidnap_at_s:`` comment, which ``mcl simulate --kidnap-at`` writes.
- With ``--log LOG``: the scan agreement of the estimate on every scan of the log (the
  filter's own truth-free signal, same tolerance and obstacle threshold as the run's config)
  and the estimate's jumps against odometry, judged as ``mcl run`` judges a run, with its
  constants (``pipeline.summary.LOCALIZED_*``): median agreement over the last 80% of the scans
  >= 0.85 and no jump > 0.5 m there (a TUM file does not say when the filter converged), and
  relocalization after a kidnap time.
"""

from __future__ import annotations

import math
import tempfile
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from converters.bag_assembly import BagOptions
from converters.errors import InputError
from mcl.evaluation.agreement import AgreementMetrics
from mcl.evaluation.truth import TruthMetrics
from mcl.types import F64

KIDNAP_COMMENT = "kidnap_at_s"
_N_WINDOWS = 10


@dataclass(frozen=True)
class TruthEvaluation:
    """An estimate evaluated against the truth: the files and the metrics."""

    estimate: Path
    truth: Path
    kidnap_at_s: float | None
    kidnap_from: str  # "option", "truth file" or "none"
    metrics: TruthMetrics


@dataclass(frozen=True)
class LogEvaluation:
    """An estimate evaluated on a log without truth: the inputs and the metrics."""

    estimate: Path
    log: str
    kidnap_at_s: float | None
    tolerance_m: float
    metrics: AgreementMetrics


def _read_estimate(path: Path) -> tuple[np.ndarray, F64]:
    from pipeline.trajectory import read_tum_ns

    if not path.is_file():
        raise InputError(path, "no such file")
    t_ns, pose = read_tum_ns(path)
    if t_ns.shape[0] == 0:
        raise InputError(path, "the trajectory has no poses")
    return t_ns, pose


def evaluate_truth(
    estimate: Path,
    truth: Path,
    *,
    kidnap_at_s: float | None = None,
    pos_tol_m: float = 0.5,
    heading_tol_deg: float = 10.0,
    share: float = 0.9,
) -> TruthEvaluation:
    """Return the truth metrics of the TUM ``estimate`` against the TUM ``truth``."""
    from mcl.evaluation.truth import truth_metrics
    from pipeline.trajectory import read_tum_comments

    est_t, est_pose = _read_estimate(estimate)
    tru_t, tru_pose = _read_estimate(truth)
    source = "option" if kidnap_at_s is not None else "none"
    if kidnap_at_s is None:
        text = read_tum_comments(truth).get(KIDNAP_COMMENT)
        if text:
            try:
                kidnap_at_s = float(text)
            except ValueError:
                raise InputError(truth, f"bad '{KIDNAP_COMMENT}' comment: {text!r}") from None
            source = "truth file"
    if not (pos_tol_m > 0 and heading_tol_deg > 0 and 0 < share <= 1):
        raise InputError(
            "tolerances", "need --pos-tol-m > 0, --heading-tol-deg > 0, 0 < --share <= 1"
        )
    try:
        m = truth_metrics(
            est_t, est_pose, tru_t, tru_pose,
            kidnap_t_ns=None if kidnap_at_s is None else round(kidnap_at_s * 1e9),
            pos_tol_m=pos_tol_m, heading_tol_rad=math.radians(heading_tol_deg), share=share,
        )  # fmt: skip
    except ValueError as exc:
        raise InputError(estimate, str(exc)) from None
    return TruthEvaluation(estimate, truth, kidnap_at_s, source, m)


def evaluate_log(
    estimate: Path,
    log: str,
    *,
    map_path: Path | None = None,
    config_path: Path | None = None,
    kidnap_at_s: float | None = None,
    topics: BagOptions | None = None,
) -> LogEvaluation:
    """Return the truth-free metrics of the TUM ``estimate`` on ``log`` (name, log or MCAP)."""
    from mcl.evaluation.agreement import agreement_metrics, path_signals
    from mcl.evaluation.interpolate import interpolate_poses
    from mcl.raycast.ray_map import prepare_ray_map
    from pipeline.config import load_config
    from pipeline.inputs import load_input
    from pipeline.summary import (
        LOCALIZED_LAST_FRACTION,
        LOCALIZED_MAX_JUMP_M,
        LOCALIZED_MIN_AGREEMENT,
    )

    est_t, est_pose = _read_estimate(estimate)
    cfg = load_config(config_path)
    with tempfile.TemporaryDirectory(prefix="mcl-evaluate-") as tmp:
        loaded = load_input(log, map_path, Path(tmp), topics)
    scans, grid = loaded.scans, loaded.grid
    if len(scans) == 0:
        raise InputError(loaded.source, "the log has no scans")
    pose, inside = interpolate_poses(est_t, est_pose, scans.t_ns)
    if not inside.any():
        raise InputError(estimate, "no estimate lies within the log's scan times")
    ray_map = prepare_ray_map(grid, cfg.occupied_threshold)
    agreement, jumps = path_signals(
        pose, scans, ray_map.occupied, ray_map.resolution_m, ray_map.origin_x_m,
        ray_map.origin_y_m, float(cfg.agreement_tolerance_m),
    )  # fmt: skip
    m = agreement_metrics(
        scans.t_ns, agreement, jumps,
        min_agreement=LOCALIZED_MIN_AGREEMENT, last_fraction=LOCALIZED_LAST_FRACTION,
        max_jump_m=LOCALIZED_MAX_JUMP_M,
        kidnap_t_ns=None if kidnap_at_s is None else round(kidnap_at_s * 1e9),
    )  # fmt: skip
    return LogEvaluation(estimate, log, kidnap_at_s, float(cfg.agreement_tolerance_m), m)


# ---------------------------------------------------------------------------------------------
# Reports
# ---------------------------------------------------------------------------------------------


def _f(v: float | None, fmt: str = ".3f", unit: str = "") -> str:
    return "-" if v is None or not math.isfinite(v) else f"{v:{fmt}}{unit}"


def _table(rows: list[tuple[str, str]]) -> list[str]:
    width = max(len(k) for k, _ in rows)
    return [f"{k:<{width}}  {v}" for k, v in rows]


def error_windows(m: TruthMetrics, n: int = _N_WINDOWS) -> list[dict[str, float]]:
    """Return per-window error summaries over time (n equal windows of the estimate's span)."""
    if m.n_poses == 0:
        return []
    edges = np.linspace(0.0, float(m.t_s[-1]), n + 1)
    idx = np.clip(np.searchsorted(edges, m.t_s, side="right") - 1, 0, n - 1)
    out = []
    for w in range(n):
        sel = idx == w
        if not sel.any():
            continue
        pe, he = m.position_error_m[sel], m.heading_error_rad[sel]
        out.append({
            "t_from_s": float(edges[w]),
            "t_to_s": float(edges[w + 1]),
            "position_error_median_m": float(np.median(pe)),
            "position_error_max_m": float(pe.max()),
            "heading_error_median_deg": float(np.degrees(np.median(he))),
            "within_share": float(m.within[sel].mean()),
        })  # fmt: skip
    return out


def truth_report(ev: TruthEvaluation) -> str:
    """Return the human table of a truth evaluation."""
    m = ev.metrics
    tol = f"{m.pos_tol_m:g} m and {math.degrees(m.heading_tol_rad):g} deg"
    rows = [
        ("estimate", str(ev.estimate)),
        ("truth", str(ev.truth)),
        ("poses evaluated", f"{m.n_poses} over {_f(float(m.t_s[-1]), '.1f', ' s')}"),
        ("tolerance", f"{tol}, {m.share:.0%} of the remaining poses"),
        ("converged", "yes" if m.converged else "no"),
        ("time to converge", _f(m.time_to_converge_s, ".2f", " s")),
        ("ATE RMSE after convergence", _f(m.ate_rmse_m, ".4f", " m")),
        ("position error median / max", (
            f"{np.median(m.position_error_m):.3f} / {m.position_error_m.max():.3f} m"
        )),
        ("heading error median / max", (
            f"{np.degrees(np.median(m.heading_error_rad)):.2f} / "
            f"{np.degrees(m.heading_error_rad.max()):.2f} deg"
        )),
        ("final error", (
            f"{m.final_position_error_m:.3f} m, {math.degrees(m.final_heading_error_rad):.2f} deg"
        )),
    ]  # fmt: skip
    if ev.kidnap_at_s is not None:
        rows.append(("kidnapped at", f"{ev.kidnap_at_s:.3f} s (from the {ev.kidnap_from})"))
        rows.append(("recovery time", _f(m.recovery_time_s, ".2f", " s")))
    rows.append(("success", "yes" if m.success else "no"))
    lines = _table(rows)
    lines.append("")
    lines.append("error over time:")
    lines.append(
        f"{'t (s)':>15}  {'pos med (m)':>11}  {'pos max (m)':>11}  {'head med (deg)':>14}  within"
    )
    for w in error_windows(m):
        lines.append(
            f"{w['t_from_s']:7.1f}-{w['t_to_s']:<7.1f}  {w['position_error_median_m']:11.3f}  "
            f"{w['position_error_max_m']:11.3f}  {w['heading_error_median_deg']:14.2f}  "
            f"{w['within_share']:6.0%}"
        )
    return "\n".join(lines)


def _jf(v: float | None) -> float | None:
    return None if v is None or not math.isfinite(v) else float(v)


def _series(a: np.ndarray, digits: int = 4) -> list[float | None]:
    return [None if not math.isfinite(v) else round(float(v), digits) for v in a.tolist()]


def truth_json(ev: TruthEvaluation) -> dict[str, Any]:
    """Return the JSON-able dict of a truth evaluation (scalars, windows and the series)."""
    m = ev.metrics
    return {
        "estimate": str(ev.estimate),
        "truth": str(ev.truth),
        "n_poses": m.n_poses,
        "pos_tol_m": m.pos_tol_m,
        "heading_tol_rad": m.heading_tol_rad,
        "share": m.share,
        "converged": m.converged,
        "time_to_converge_s": _jf(m.time_to_converge_s),
        "ate_rmse_m": _jf(m.ate_rmse_m),
        "success": m.success,
        "kidnap_at_s": ev.kidnap_at_s,
        "kidnap_from": ev.kidnap_from,
        "recovery_time_s": _jf(m.recovery_time_s),
        "final_position_error_m": m.final_position_error_m,
        "final_heading_error_rad": m.final_heading_error_rad,
        "position_error_median_m": float(np.median(m.position_error_m)),
        "position_error_max_m": float(m.position_error_m.max()),
        "heading_error_median_rad": float(np.median(m.heading_error_rad)),
        "windows": error_windows(m),
        "series": {
            "t_s": _series(m.t_s, 6),
            "position_error_m": _series(m.position_error_m),
            "heading_error_rad": _series(m.heading_error_rad),
        },
    }


def log_report(ev: LogEvaluation) -> str:
    """Return the human table of a truth-free evaluation."""
    m = ev.metrics
    rows = [
        ("estimate", str(ev.estimate)),
        ("log", ev.log),
        ("scans evaluated", f"{m.n_evaluated} of {m.n_scans}"),
        ("agreement tolerance", f"{ev.tolerance_m:g} m"),
        ("scan agreement mean", _f(m.scan_agreement_mean)),
        (f"scan agreement median (last {m.last_fraction:.0%})", _f(m.scan_agreement_median_last)),
        (f"scans with agreement >= {m.min_agreement:g}", _f(m.share_agreeing, ".1%")),
        (
            f"jumps > {m.max_jump_allowed_m:g} m (last {m.last_fraction:.0%})",
            f"{m.n_jumps} (largest {m.max_jump_m:.2f} m)",
        ),
    ]
    if ev.kidnap_at_s is not None:
        rows.append(("kidnapped at", f"{ev.kidnap_at_s:.3f} s"))
        rows.append(("relocalized", "yes" if m.relocalized else "no"))
        rows.append(("relocalization time", _f(m.relocalization_time_s, ".2f", " s")))
    rows.append(
        (f"localized (median >= {m.min_agreement:g}, no jump)", "yes" if m.localized else "no")
    )
    return "\n".join(_table(rows))


def log_json(ev: LogEvaluation) -> dict[str, Any]:
    """Return the JSON-able dict of a truth-free evaluation (scalars and the series)."""
    m = ev.metrics
    return {
        "estimate": str(ev.estimate),
        "log": ev.log,
        "n_scans": m.n_scans,
        "n_evaluated": m.n_evaluated,
        "agreement_tolerance_m": ev.tolerance_m,
        "scan_agreement_mean": _jf(m.scan_agreement_mean),
        "scan_agreement_median_last80": _jf(m.scan_agreement_median_last),
        "min_agreement": m.min_agreement,
        "last_fraction": m.last_fraction,
        "share_agreeing": _jf(m.share_agreeing),
        "localized": m.localized,
        "n_jumps": m.n_jumps,
        "max_jump_m": m.max_jump_m,
        "max_jump_allowed_m": m.max_jump_allowed_m,
        "kidnap_at_s": ev.kidnap_at_s,
        "relocalized": m.relocalized,
        "relocalization_time_s": _jf(m.relocalization_time_s),
        "series": {
            "t_s": _series(m.t_s, 6),
            "scan_agreement": _series(m.scan_agreement),
            "odometry_jump_m": _series(m.odometry_jump_m),
        },
    }
