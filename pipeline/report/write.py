"""Write a report: summary CSV and Markdown, PNG plots and the comparison recording."""

from __future__ import annotations

import json
import re
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

from converters.atomic import StagedOutputs, atomic_path, check_output_paths
from converters.errors import InputError
from mcl.types import OccupancyGrid
from pipeline.report.plots import plot_convergence, plot_trajectories
from pipeline.report.render import render_csv, render_markdown
from pipeline.report.runs import RunRow, collect_runs, load_trajectory, with_truth
from pipeline.report.summary import GroupSummary, summarize

__all__ = ["ReportPaths", "grid_for", "write_report"]

SUMMARY_CSV = "summary.csv"
SUMMARY_MD = "summary.md"
COMPARISON_RRD = "comparison.rrd"
PLOTS = "plots"


@dataclass(frozen=True)
class ReportPaths:
    """The files ``write_report`` wrote (None: not written)."""

    csv: Path
    markdown: Path
    trajectory_plots: tuple[Path, ...] = ()
    convergence_plot: Path | None = None
    comparison: Path | None = None
    groups: tuple[GroupSummary, ...] = field(default_factory=tuple)

    def paths(self) -> tuple[Path, ...]:
        """Return every written file."""
        out = [self.csv, self.markdown, *self.trajectory_plots]
        out += [p for p in (self.convergence_plot, self.comparison) if p is not None]
        return tuple(out)


def grid_for(row: RunRow, map_path: str | None) -> OccupancyGrid | None:
    """Return the map a run used: the batch's ``--map``, a bag input's /map, else the bundled
    Wean map; None if it cannot be read here."""
    from converters.bundled import bundled_map_path
    from converters.maps import read_map

    try:
        if map_path is not None:
            return read_map(map_path) if Path(map_path).is_file() else None
        src = Path(row.input)
        if src.exists():
            from converters.bag_reader import bag_kind, read_bag

            if bag_kind(src) is not None:  # a bag's own /map (None without one)
                return read_bag(src).grid
        return read_map(bundled_map_path())
    except (InputError, OSError, ValueError):
        return None


def _spec_map(results_dir: Path, config: str) -> str | None:
    try:
        data = json.loads((results_dir / config / "spec.json").read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    value = data.get("map") if isinstance(data, dict) else None
    return str(value) if value else None


def _grids(results_dir: Path, rows: Sequence[RunRow]) -> dict[str, OccupancyGrid | None]:
    """Return log -> its map (read once per distinct source)."""
    cache: dict[tuple[str | None, str], OccupancyGrid | None] = {}
    out: dict[str, OccupancyGrid | None] = {}
    for row in rows:
        if row.log in out and out[row.log] is not None:
            continue
        mp = _spec_map(results_dir, row.config)
        key = (mp, row.input if mp is None and Path(row.input).is_file() else "")
        if key not in cache:
            cache[key] = grid_for(row, mp)
        out[row.log] = cache[key]
    return out


def write_comparison_recording(
    path: Path, rows: Sequence[RunRow], grids: dict[str, OccupancyGrid | None]
) -> Path:
    """Write the comparison .rrd of all successful-or-not runs that have a trajectory."""
    from recordings.comparison import ComparisonLog, ComparisonTrack, write_comparison

    logs = []
    for log in sorted({r.log for r in rows}):
        tracks = []
        for r in rows:
            if r.log != log:
                continue
            tr = load_trajectory(r)
            if tr is not None and tr[0].size:
                tracks.append(
                    ComparisonTrack(r.config, r.seed, tr[0], tr[1], r.success, r.converged_index)
                )
        logs.append(ComparisonLog(log, grids.get(log), tracks))
    return write_comparison(path, logs)


def _write_text(path: Path, text: str) -> Path:
    with atomic_path(path) as tmp:
        tmp.write_text(text, encoding="utf-8")
    return path


def _safe(name: str) -> str:
    return re.sub(r"[^A-Za-z0-9._-]+", "_", name)


def write_report(
    results_dir: Path,
    truth_dir: Path | None = None,
    *,
    plots: bool = True,
    recording: bool = True,
) -> ReportPaths:
    """Summarize ``results_dir``; write the CSV, Markdown, plots and comparison .rrd.

    ``truth_dir`` (default: the one the last batch was given, if any) holds ``<log>.tum``.
    """
    from pipeline.batch.store import read_batch_json

    batch = read_batch_json(results_dir) if results_dir.is_dir() else None
    if truth_dir is None and batch and batch.get("truth_dir"):
        candidate = Path(str(batch["truth_dir"]))
        truth_dir = candidate if candidate.is_dir() else None
    elif truth_dir is not None and not truth_dir.is_dir():
        raise InputError(truth_dir, "no such truth folder")
    rows = [with_truth(r, truth_dir) for r in collect_runs(results_dir)]
    groups = summarize(rows)
    targets: dict[str, Path] = {
        "csv": results_dir / SUMMARY_CSV,
        "md": results_dir / SUMMARY_MD,
    }
    logs = sorted({r.log for r in rows})
    if rows and plots:
        for log in logs:
            targets[f"traj {log}"] = results_dir / PLOTS / f"trajectories-{_safe(log)}.png"
        targets["conv"] = results_dir / PLOTS / "convergence.png"
    if rows and recording:
        targets["comp"] = results_dir / COMPARISON_RRD
    check_output_paths(targets)
    traj: list[Path] = []
    conv: Path | None = None
    comp: Path | None = None
    with StagedOutputs(targets) as staged:  # every file replaces its target only at the end
        _write_text(staged.temp("csv"), render_csv(groups))
        _write_text(staged.temp("md"), render_markdown(groups, batch))
        if rows and (plots or recording):
            grids = _grids(results_dir, rows)
            if plots:
                for log in logs:
                    members = [r for r in rows if r.log == log]
                    plot_trajectories(staged.temp(f"traj {log}"), log, members, grids.get(log))
                    traj.append(targets[f"traj {log}"])
                plot_convergence(staged.temp("conv"), rows)
                conv = targets["conv"]
            if recording:
                write_comparison_recording(staged.temp("comp"), rows, grids)
                comp = targets["comp"]
        staged.commit()
    csv_path, md_path = targets["csv"], targets["md"]
    return ReportPaths(csv_path, md_path, tuple(traj), conv, comp, tuple(groups))
