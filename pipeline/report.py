"""``mcl report``: summarize a batch's results folder per log and configuration.

Reads every finished run under ``<results>/<config>/<log>/seed-<n>/`` (see ``pipeline.batch``)
and writes, each atomically, into ``<results>/``:

- ``summary.csv`` and ``summary.md``: one row per log and configuration;
- ``plots/trajectories-<log>.png``: every seed's trajectory over the map, one panel per
  configuration (thin before convergence, dashed for runs that did not succeed);
- ``plots/convergence.png``: the time-to-converge distribution of each configuration, one
  panel per log;
- ``comparison.rrd``: all seeds' trajectories on the map (``recordings.comparison``).

The columns:

- success rate over seeds: with truth (``<truth_dir>/<log>.tum``), ``mcl.metrics.truth_metrics``'
  ``success``; without, the run summary's ``localized`` verdict (``pipeline.run``). A failed
  run counts as not successful;
- time to converge (s from the first scan; median and interquartile range over the runs that
  converged): the truth's convergence time with truth, the filter's ``converged_t_s`` without;
- ATE (m; median over the runs that have one): ``truth_metrics``' ``ate_rmse_m``;
- scan agreement: median over runs of the median scan agreement over the last 80% of scans;
- cross-seed spread (m): ``mcl.metrics.median_pairwise_distance_m`` of the successful seeds'
  trajectories after the latest of their convergence times (``converged_index``); needs two
  successful seeds;
- particles: mean over runs of each run's mean particle count; wall: median seconds per run.
"""

from __future__ import annotations

import csv
import io
import math
import re
from collections.abc import Sequence
from dataclasses import dataclass, field
from decimal import Decimal, InvalidOperation
from pathlib import Path
from typing import Any

import numpy as np

from converters.atomic import atomic_path
from converters.errors import InputError
from mcl.types import F64, I64, OccupancyGrid

__all__ = [
    "GroupSummary",
    "ReportPaths",
    "RunRow",
    "collect_runs",
    "read_tum_ns",
    "render_csv",
    "render_markdown",
    "summarize",
    "write_report",
]

SUMMARY_CSV = "summary.csv"
SUMMARY_MD = "summary.md"
COMPARISON_RRD = "comparison.rrd"
PLOTS = "plots"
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


# ---------------------------------------------------------------------------------------------
# Reading
# ---------------------------------------------------------------------------------------------


def read_tum_ns(path: Path) -> tuple[I64, F64]:
    """Return (t_ns int64 (S,), pose float64 (S, 3) x_m, y_m, yaw_rad) of a planar TUM file.

    Stamps are parsed as decimals, so nanosecond stamps survive exactly; '#' lines are
    comments. Raise InputError naming the file and line on a malformed line.
    """
    t_ns: list[int] = []
    rows: list[list[float]] = []
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise InputError(path, "no such file") from None
    for k, line in enumerate(text.splitlines(), start=1):
        parts = line.split()
        if not parts or parts[0].startswith("#"):
            continue
        if len(parts) != 8:
            raise InputError(path, f"expected 8 fields (t x y z qx qy qz qw), got {len(parts)}", k)
        try:
            t_ns.append(int((Decimal(parts[0]) * 1_000_000_000).to_integral_value()))
            rows.append([float(v) for v in parts[1:]])
        except (InvalidOperation, ValueError):
            raise InputError(path, "not a number", k) from None
    if not rows:
        return np.zeros(0, dtype=np.int64), np.zeros((0, 3))
    d = np.asarray(rows, dtype=np.float64)
    qx, qy, qz, qw = d[:, 3], d[:, 4], d[:, 5], d[:, 6]
    yaw = np.arctan2(2.0 * (qw * qz + qx * qy), 1.0 - 2.0 * (qy * qy + qz * qz))
    return np.asarray(t_ns, dtype=np.int64), np.stack([d[:, 0], d[:, 1], yaw], axis=1)


def _opt_float(v: Any) -> float | None:
    return float(v) if isinstance(v, (int, float)) and math.isfinite(float(v)) else None


def _row_of(run_dir: Path) -> RunRow:
    """Return the RunRow of a finished run folder (truth columns not yet filled)."""
    from pipeline.batch import read_record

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
    from pipeline.batch import is_done

    if not results_dir.is_dir():
        raise InputError(results_dir, "no such results folder")
    rows = []
    for run_dir in results_dir.glob("*/*/seed-*"):
        if run_dir.is_dir() and _SEED_DIR.match(run_dir.name) and is_done(run_dir):
            rows.append(_row_of(run_dir))
    return sorted(rows, key=lambda r: (r.log, r.config, r.seed))


def load_trajectory(row: RunRow) -> tuple[I64, F64] | None:
    """Return a successful run's (t_ns (S,), pose (S, 3)), or None for a failed run."""
    from pipeline.batch import TRAJECTORY

    if not row.ok:
        return None
    return read_tum_ns(row.run_dir / TRAJECTORY)


def with_truth(row: RunRow, truth_dir: Path | None) -> RunRow:
    """Return ``row`` with its success, convergence time and ATE from truth where it exists."""
    import dataclasses

    base = dataclasses.replace(
        row, has_truth=False, success=row.localized, time_to_converge_s=row.converged_t_s,
        ate_rmse_m=None,
    )  # fmt: skip
    truth_path = truth_dir / f"{row.log}.tum" if truth_dir is not None else None
    if truth_path is None or not truth_path.is_file():
        return base
    if not row.ok:
        return dataclasses.replace(base, has_truth=True, success=False, time_to_converge_s=None)
    from mcl.metrics import truth_metrics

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


# ---------------------------------------------------------------------------------------------
# Summaries
# ---------------------------------------------------------------------------------------------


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
    from mcl.metrics import median_pairwise_distance_m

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


# ---------------------------------------------------------------------------------------------
# Rendering
# ---------------------------------------------------------------------------------------------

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
        lines.append(
            "Success without truth: the run's `localized` verdict (converged, median scan "
            "agreement over the last 80% >= 0.85)."
        )
    if bases & {"truth", "mixed"}:
        lines.append("Success with truth: `mcl.metrics.truth_metrics` against `<log>.tum`.")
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


# ---------------------------------------------------------------------------------------------
# Maps, plots, comparison recording
# ---------------------------------------------------------------------------------------------


def grid_for(row: RunRow, map_path: str | None) -> OccupancyGrid | None:
    """Return the map a run used: the batch's ``--map``, an MCAP input's /map, else the bundled
    Wean map; None if it cannot be read here."""
    from converters.bundled import bundled_map_path
    from converters.maps import read_map

    try:
        if map_path is not None:
            return read_map(map_path) if Path(map_path).is_file() else None
        src = Path(row.input)
        if src.is_file():
            from pipeline.run import is_mcap

            if is_mcap(src):
                from converters.mcap_reader import read_mcap

                return read_mcap(src).grid
        return read_map(bundled_map_path())
    except (InputError, OSError, ValueError):
        return None


def _spec_map(results_dir: Path, config: str) -> str | None:
    import json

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


def _savefig(fig: Any, path: Path) -> Path:
    with atomic_path(path) as tmp:
        fig.savefig(tmp, format="png", dpi=110)
    return path


def plot_trajectories(
    path: Path, log: str, rows: Sequence[RunRow], grid: OccupancyGrid | None
) -> Path:
    """Plot every seed's trajectory of one log over the map, one panel per config; save PNG.

    Before convergence (or for a run that never converged) a thin line; after it a thick one,
    dashed for a run that did not succeed.
    """
    from matplotlib.figure import Figure

    from recordings.comparison import seed_color
    from recordings.rerun_recording import map_image

    configs = sorted({r.config for r in rows})
    tracks = {(r.config, r.seed): load_trajectory(r) for r in rows}
    boxes = [_known_box(grid)] if grid is not None else []
    for tr in tracks.values():
        if tr is not None and tr[0].size:
            xy = tr[1]
            boxes.append((xy[:, 0].min(), xy[:, 1].min(), xy[:, 0].max(), xy[:, 1].max()))
    b = np.asarray(boxes) if boxes else np.array([[0.0, 0.0, 1.0, 1.0]])
    x_lim = (float(b[:, 0].min()) - 2.0, float(b[:, 2].max()) + 2.0)
    y_lim = (float(b[:, 1].min()) - 2.0, float(b[:, 3].max()) + 2.0)
    aspect = (y_lim[1] - y_lim[0]) / max(x_lim[1] - x_lim[0], 1e-9)
    panel_w = 6.5
    fig = Figure(
        figsize=(panel_w * len(configs), min(max(panel_w * aspect, 2.5), 12.0) + 0.9),
        layout="constrained",
    )
    axes = fig.subplots(1, len(configs), squeeze=False)[0]
    for ax, config in zip(axes, configs, strict=True):
        members = [r for r in rows if r.config == config]
        if grid is not None:
            w, h = grid.size_m
            x0, y0 = grid.origin_x_m, grid.origin_y_m
            ax.imshow(
                map_image(grid), cmap="gray", vmin=0, vmax=255, origin="lower",
                extent=(x0, x0 + w, y0, y0 + h), interpolation="nearest",
            )  # fmt: skip
        for r in members:
            tr = tracks[(r.config, r.seed)]
            if tr is None or tr[0].size == 0:
                continue
            xy = tr[1][:, :2]
            c = tuple(v / 255 for v in seed_color(r.seed)[:3])
            ci = r.converged_index if r.converged_index >= 0 else xy.shape[0]
            label = f"seed {r.seed}" + ("" if r.success else " (not successful)")
            ax.plot(
                xy[: ci + 1, 0], xy[: ci + 1, 1], color=c, lw=0.6, alpha=0.8,
                label=label if ci >= xy.shape[0] else None,
            )  # fmt: skip
            if ci < xy.shape[0]:
                ax.plot(
                    xy[ci:, 0], xy[ci:, 1], color=c, lw=1.6, ls="-" if r.success else "--",
                    label=label,
                )  # fmt: skip
        n_ok = sum(r.success for r in members)
        ax.set_title(f"{log} / {config}: {n_ok}/{len(members)} succeeded", fontsize=10)
        ax.set_xlabel("x (m)")
        ax.set_ylabel("y (m)")
        ax.set_xlim(*x_lim)
        ax.set_ylim(*y_lim)
        ax.set_aspect("equal")
        if len(members) <= 20 and ax.get_legend_handles_labels()[0]:
            ax.legend(fontsize=6, ncols=2, loc="best")
    return _savefig(fig, path)


def _known_box(grid: OccupancyGrid) -> tuple[float, float, float, float]:
    """Return (x_min, y_min, x_max, y_max) in metres of the map's known cells (all if none)."""
    ix, iy = np.nonzero(~grid.unknown)
    nx, ny = grid.shape
    if ix.size == 0:
        ix, iy = np.array([0, nx - 1]), np.array([0, ny - 1])
    r = grid.resolution_m
    return (
        grid.origin_x_m + float(ix.min()) * r, grid.origin_y_m + float(iy.min()) * r,
        grid.origin_x_m + float(ix.max() + 1) * r, grid.origin_y_m + float(iy.max() + 1) * r,
    )  # fmt: skip


def plot_convergence(path: Path, rows: Sequence[RunRow]) -> Path:
    """Plot each config's time-to-converge distribution, one panel per log; save PNG."""
    from matplotlib.figure import Figure

    logs = sorted({r.log for r in rows})
    configs = sorted({r.config for r in rows})
    width = max(4.0, 1.6 * len(configs) + 1.5)
    fig = Figure(figsize=(width * len(logs), 4.0), layout="constrained")
    axes = fig.subplots(1, len(logs), squeeze=False)[0]
    rng = np.random.Generator(np.random.PCG64(0))  # jitter only; fixed so the plot is stable
    for ax, log in zip(axes, logs, strict=True):
        data, labels = [], []
        for k, config in enumerate(configs):
            members = [r for r in rows if r.log == log and r.config == config]
            ttc = [r.time_to_converge_s for r in members if r.time_to_converge_s is not None]
            data.append(ttc)
            labels.append(f"{config}\n{len(ttc)}/{len(members)} conv.")
            if ttc:
                x = k + 1 + rng.uniform(-0.12, 0.12, len(ttc))
                ax.scatter(x, ttc, s=10, alpha=0.7, zorder=3)
        if any(data):
            ax.boxplot([d if d else [np.nan] for d in data], widths=0.5, showfliers=False)
        ax.set_xticks(range(1, len(configs) + 1), labels, fontsize=8)
        ax.set_xlim(0.5, len(configs) + 0.5)
        ax.set_title(log, fontsize=10)
        ax.set_ylabel("time to converge (s)")
    return _savefig(fig, path)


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
                tracks.append(ComparisonTrack(r.config, r.seed, tr[0], tr[1], r.success))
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
    from pipeline.batch import read_batch_json

    batch = read_batch_json(results_dir) if results_dir.is_dir() else None
    if truth_dir is None and batch and batch.get("truth_dir"):
        candidate = Path(str(batch["truth_dir"]))
        truth_dir = candidate if candidate.is_dir() else None
    elif truth_dir is not None and not truth_dir.is_dir():
        raise InputError(truth_dir, "no such truth folder")
    rows = [with_truth(r, truth_dir) for r in collect_runs(results_dir)]
    groups = summarize(rows)
    csv_path = _write_text(results_dir / SUMMARY_CSV, render_csv(groups))
    md_path = _write_text(results_dir / SUMMARY_MD, render_markdown(groups, batch))
    traj: list[Path] = []
    conv: Path | None = None
    comp: Path | None = None
    if rows and (plots or recording):
        grids = _grids(results_dir, rows)
        if plots:
            for log in sorted({r.log for r in rows}):
                members = [r for r in rows if r.log == log]
                out = results_dir / PLOTS / f"trajectories-{_safe(log)}.png"
                traj.append(plot_trajectories(out, log, members, grids.get(log)))
            conv = plot_convergence(results_dir / PLOTS / "convergence.png", rows)
        if recording:
            comp = write_comparison_recording(results_dir / COMPARISON_RRD, rows, grids)
    return ReportPaths(csv_path, md_path, tuple(traj), conv, comp, tuple(groups))
