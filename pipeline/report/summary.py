"""Summaries of a results folder: one per log x configuration, over its seeds."""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from mcl.types import F64, I64
from pipeline.report.runs import RunRow, load_trajectory

__all__ = ["GroupSummary", "cross_seed_spread_m", "summarize"]


@dataclass(frozen=True)
class GroupSummary:
    """The summary of one log x configuration over its seeds (see the module docstring)."""

    log: str
    config: str
    runs: int
    failed: int
    successes: int
    success_basis: str  # "truth", "localized" or "mixed"
    converged: int
    converge_median_s: float | None
    converge_q1_s: float | None
    converge_q3_s: float | None
    ate_median_m: float | None
    scan_agreement_median: float | None
    spread_m: float | None
    particles_mean: float | None
    particles_max: int | None
    wall_median_s: float | None
    wall_total_s: float

    @property
    def success_rate(self) -> float:
        """Return successes / runs (0 for no runs)."""
        return self.successes / self.runs if self.runs else 0.0


def _quartiles(values: Sequence[float]) -> tuple[float | None, float | None, float | None]:
    if not values:
        return None, None, None
    q1, med, q3 = np.percentile(np.asarray(values, dtype=np.float64), [25.0, 50.0, 75.0])
    return float(q1), float(med), float(q3)


def _median(values: Sequence[float]) -> float | None:
    return float(np.median(np.asarray(values, dtype=np.float64))) if values else None


def cross_seed_spread_m(rows: Sequence[RunRow]) -> float | None:
    """Return the median pairwise distance (m) between the successful seeds' trajectories.

    Compared after the latest of their convergence times (``converged_index``); seeds that
    never converged are left out. None with fewer than two such seeds.
    """
    tracks: list[tuple[I64, F64]] = []
    after: list[int] = []
    for row in rows:
        if not row.success or row.converged_index < 0:
            continue
        tr = load_trajectory(row)
        if tr is None or row.converged_index >= tr[0].shape[0]:
            continue
        tracks.append(tr)
        after.append(int(tr[0][row.converged_index]))
    if len(tracks) < 2:
        return None
    from mcl.evaluation.consistency import median_pairwise_distance_m

    d = float(median_pairwise_distance_m(tracks, max(after)))
    return d if math.isfinite(d) else None


def summarize(rows: Sequence[RunRow]) -> list[GroupSummary]:
    """Return one GroupSummary per (log, config) of ``rows`` (truth already applied)."""
    groups: dict[tuple[str, str], list[RunRow]] = {}
    for row in rows:
        groups.setdefault((row.log, row.config), []).append(row)
    out = []
    for (log, config), members in sorted(groups.items()):
        ttc = [r.time_to_converge_s for r in members if r.time_to_converge_s is not None]
        q1, med, q3 = _quartiles(ttc)
        truth = {r.has_truth for r in members}
        basis = "mixed" if len(truth) > 1 else ("truth" if truth == {True} else "localized")
        ok = [r for r in members if r.ok]
        pmax = [r.particles_max for r in ok if r.particles_max is not None]
        out.append(
            GroupSummary(
                log=log, config=config, runs=len(members),
                failed=sum(not r.ok for r in members),
                successes=sum(r.success for r in members), success_basis=basis,
                converged=len(ttc), converge_median_s=med, converge_q1_s=q1, converge_q3_s=q3,
                ate_median_m=_median([r.ate_rmse_m for r in members if r.ate_rmse_m is not None]),
                scan_agreement_median=_median(
                    [r.scan_agreement for r in ok if r.scan_agreement is not None]
                ),
                spread_m=cross_seed_spread_m(members),
                particles_mean=(
                    float(np.mean([r.particles_mean for r in ok if r.particles_mean is not None]))
                    if any(r.particles_mean is not None for r in ok) else None
                ),
                particles_max=max(pmax) if pmax else None,
                wall_median_s=_median([r.wall_s for r in ok]),
                wall_total_s=float(sum(r.wall_s for r in members)),
            )
        )  # fmt: skip
    return out
