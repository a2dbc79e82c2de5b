"""The summary as CSV and Markdown text."""

from __future__ import annotations

import csv
import io
from collections.abc import Sequence
from typing import Any

from pipeline.report.summary import GroupSummary

__all__ = ["CSV_COLUMNS", "render_csv", "render_markdown"]

CSV_COLUMNS = (
    "log", "config", "runs", "failed", "successes", "success_rate", "success_basis",
    "converged", "converge_median_s", "converge_q1_s", "converge_q3_s", "ate_median_m",
    "scan_agreement_median", "spread_m", "particles_mean", "particles_max", "wall_median_s",
    "wall_total_s",
)  # fmt: skip


def _csv_value(v: Any) -> str:
    if v is None:
        return ""
    if isinstance(v, float):
        return f"{v:.6g}"
    return str(v)


def render_csv(groups: Sequence[GroupSummary]) -> str:
    """Return the summary as CSV text (one row per log x config; empty cells: no value)."""
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(CSV_COLUMNS)
    for g in groups:
        w.writerow([_csv_value(getattr(g, c)) for c in CSV_COLUMNS])
    return buf.getvalue()


def _f(v: float | None, digits: int = 2) -> str:
    return "-" if v is None else f"{v:.{digits}f}"


def render_markdown(groups: Sequence[GroupSummary], batch: dict[str, Any] | None = None) -> str:
    """Return the summary as a Markdown table (plus one line about the last batch)."""
    lines = ["# Batch summary", ""]
    if batch:
        wall = batch.get("wall_s")
        lines.append(
            f"Last batch: {batch.get('runs', '?')} runs ({batch.get('skipped', 0)} already done, "
            f"{batch.get('failed', 0)} failed), wall time "
            f"{wall if not isinstance(wall, (int, float)) else f'{wall:.1f}'} s "
            f"on {batch.get('n_workers', '?')} workers, {batch.get('cores', '?')} cores."
        )
        lines.append("")
    bases = {g.success_basis for g in groups}
    if bases - {"truth"}:
        from pipeline.summary import verdict_criteria_text

        lines.append(
            f"Success without truth: the run's `localized` verdict ({verdict_criteria_text()})."
        )
    if bases & {"truth", "mixed"}:
        lines.append(
            "Success with truth: `mcl.evaluation.truth.truth_metrics` against `<log>.tum`."
        )
    lines += [
        "",
        "| log | config | success | converge s, median [IQR] | ATE m | scan agreement "
        "| cross-seed spread m | particles (mean) | wall s/run |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for g in groups:
        conv = "-"
        if g.converge_median_s is not None:
            conv = (
                f"{g.converge_median_s:.1f} [{_f(g.converge_q1_s, 1)}, {_f(g.converge_q3_s, 1)}]"
                f" (n={g.converged})"
            )
        success = f"{g.successes}/{g.runs}"
        if g.failed:
            success += f" ({g.failed} failed)"
        particles = "-" if g.particles_mean is None else f"{g.particles_mean:.0f}"
        lines.append(
            f"| {g.log} | {g.config} | {success} | {conv} | {_f(g.ate_median_m)} "
            f"| {_f(g.scan_agreement_median, 3)} | {_f(g.spread_m)} | {particles} "
            f"| {_f(g.wall_median_s, 1)} |"
        )
    return "\n".join(lines) + "\n"
