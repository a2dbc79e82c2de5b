"""The finished runs of a batch's results folder, as the report sees them."""

from __future__ import annotations

import dataclasses
import math
import re
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from converters.errors import InputError
from mcl.types import F64, I64

__all__ = ["RunRow", "collect_runs", "load_trajectory", "with_truth"]

_SEED_DIR = re.compile(r"^seed-(\d+)$")


@dataclass(frozen=True)
class RunRow:
    """One finished run as the report sees it (times in s from the log's first scan).

    ``success`` is the truth metrics' verdict where truth exists, else ``localized``;
    ``time_to_converge_s`` and ``ate_rmse_m`` likewise (ATE only with truth).
    """

    config: str
    log: str
    seed: int
    run_dir: Path
    ok: bool
    error: str | None
    input: str
    localized: bool
    converged_index: int
    converged_t_s: float | None
    scan_agreement: float | None
    particles_mean: float | None
    particles_max: int | None
    wall_s: float
    has_truth: bool = False
    success: bool = False
    time_to_converge_s: float | None = None
    ate_rmse_m: float | None = None


def _opt_float(v: Any) -> float | None:
    return float(v) if isinstance(v, (int, float)) and math.isfinite(float(v)) else None


def _row_of(run_dir: Path) -> RunRow:
    """Return the RunRow of a finished run folder (truth columns not yet filled)."""
    from pipeline.batch.store import read_record

    rec = read_record(run_dir)
    s = rec.summary or {}
    pmax = s.get("n_particles_max")
    return RunRow(
        config=rec.config, log=rec.log, seed=int(rec.seed), run_dir=run_dir, ok=rec.ok,
        error=rec.error, input=rec.input, localized=bool(rec.ok and s.get("localized")),
        converged_index=int(s.get("converged_index", -1)) if rec.ok else -1,
        converged_t_s=_opt_float(s.get("converged_t_s")),
        scan_agreement=_opt_float(s.get("scan_agreement_median_last80")),
        particles_mean=_opt_float(s.get("n_particles_mean")),
        particles_max=int(pmax) if isinstance(pmax, int) else None,
        wall_s=float(rec.wall_s),
    )  # fmt: skip


def collect_runs(results_dir: Path) -> list[RunRow]:
    """Return the finished runs (a ``done`` marker) under ``results_dir``, sorted."""
    from pipeline.batch.store import is_done

    if not results_dir.is_dir():
        raise InputError(results_dir, "no such results folder")
    rows = []
    for run_dir in results_dir.glob("*/*/seed-*"):
        if run_dir.is_dir() and _SEED_DIR.match(run_dir.name) and is_done(run_dir):
            rows.append(_row_of(run_dir))
    return sorted(rows, key=lambda r: (r.log, r.config, r.seed))


def load_trajectory(row: RunRow) -> tuple[I64, F64] | None:
    """Return a successful run's (t_ns (S,), pose (S, 3)), or None for a failed run."""
    from pipeline.batch.layout import TRAJECTORY
    from pipeline.trajectory import read_tum_ns

    if not row.ok:
        return None
    return read_tum_ns(row.run_dir / TRAJECTORY)


def with_truth(row: RunRow, truth_dir: Path | None) -> RunRow:
    """Return ``row`` with its success, convergence time and ATE from truth where it exists."""
    base = dataclasses.replace(
        row, has_truth=False, success=row.localized, time_to_converge_s=row.converged_t_s,
        ate_rmse_m=None,
    )  # fmt: skip
    truth_path = truth_dir / f"{row.log}.tum" if truth_dir is not None else None
    if truth_path is None or not truth_path.is_file():
        return base
    if not row.ok:
        return dataclasses.replace(base, has_truth=True, success=False, time_to_converge_s=None)
    from mcl.evaluation.truth import truth_metrics
    from pipeline.trajectory import read_tum_ns

    est = load_trajectory(row)
    assert est is not None
    truth_t, truth_pose = read_tum_ns(truth_path)
    try:
        m = truth_metrics(est[0], est[1], truth_t, truth_pose)
    except ValueError as exc:  # e.g. the truth covers none of the run's stamps
        raise InputError(truth_path, f"{exc} (run {row.run_dir})") from None
    return dataclasses.replace(
        base, has_truth=True, success=bool(m.success), time_to_converge_s=m.time_to_converge_s,
        ate_rmse_m=m.ate_rmse_m,
    )  # fmt: skip
