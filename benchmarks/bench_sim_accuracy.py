"""Accuracy on simulated Wean logs with ground truth: success, ATE, time to converge, recovery.

Run from the repository root: ``.venv/bin/python benchmarks/bench_sim_accuracy.py``.

For each of ``--logs`` K logs (seed ``--seed0 + i``) it simulates a Wean log with
``mcl.sim.simulate`` (duration uniform in [--min-duration, --max-duration] s, laser noise sigma
uniform in [--min-sigma, --max-sigma] m, person-sized dynamic obstacles on every other log),
writes it as a course log, and runs the filter through the normal path (course log -> MCAP
-> ``pipeline.run.run`` with no recording) from global initialization with the default
configuration (or ``--config``), once per filter seed. Then ``mcl.evaluation.truth.truth_metrics``:
success (converged, final pose within 0.5 m / 10 deg), ATE RMSE after convergence, time to
converge. ``--kidnap`` kidnaps each log at a uniform time in [40%, 60%] of its duration
(odometry unaware) and also reports the recovery rate within ``--recovery-limit`` s and the
recovery times. Numbers depend on the machine only through nothing: every run is seeded.
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import os
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO / "benchmarks"))
# As `mcl` does (pipeline.cli.use_fast_threading_layer): omp's spinning threads are slow here.
os.environ.setdefault("NUMBA_THREADING_LAYER", "workqueue")

import numpy as np  # noqa: E402
from _common import footer, header, print_table  # noqa: E402

from converters.bundled import bundled_map_path  # noqa: E402
from converters.course_log_writer import simulation_records, write_course_log  # noqa: E402
from converters.maps import read_map  # noqa: E402
from mcl.evaluation.truth import TruthMetrics, truth_metrics  # noqa: E402
from mcl.sim.laser import LaserParams  # noqa: E402
from mcl.sim.obstacles import ObstacleParams  # noqa: E402
from mcl.sim.simulate import SimulationParams, simulate  # noqa: E402
from mcl.types import OccupancyGrid  # noqa: E402
from pipeline.run import RunOptions, run  # noqa: E402
from pipeline.trajectory import read_tum_ns, write_tum  # noqa: E402


@dataclass(frozen=True)
class LogSpec:
    """One simulated log's settings."""

    index: int
    seed: int
    duration_s: float
    sigma_m: float
    people: bool
    kidnap_at_s: float | None


@dataclass(frozen=True)
class Row:
    """One filter run on one log."""

    spec: LogSpec
    filter_seed: int
    metrics: TruthMetrics
    localized: bool
    filter_s: float
    n_people: int


def log_specs(args: argparse.Namespace) -> list[LogSpec]:
    """Return the K log settings, drawn from ``--seed0`` (independent of the simulation)."""
    rng = np.random.default_rng(args.seed0)
    out = []
    for i in range(args.logs):
        duration = float(rng.uniform(args.min_duration, args.max_duration))
        sigma = float(rng.uniform(args.min_sigma, args.max_sigma))
        kidnap = float(rng.uniform(0.4, 0.6) * duration) if args.kidnap else None
        out.append(LogSpec(i, args.seed0 + i, round(duration, 1), round(sigma, 3), i % 2 == 1,
                           None if kidnap is None else round(kidnap, 1)))  # fmt: skip
    return out


def simulate_log(grid: OccupancyGrid, spec: LogSpec, folder: Path) -> tuple[Path, Path, int]:
    """Simulate one log; write it and its truth; return (log, truth, number of people)."""
    params = SimulationParams(
        duration_s=spec.duration_s,
        kidnap_at_s=spec.kidnap_at_s,
        laser=dataclasses.replace(LaserParams(), sigma_hit_m=spec.sigma_m),
        obstacles=dataclasses.replace(ObstacleParams(), enabled=spec.people),
    )
    sim = simulate(grid, params, np.random.default_rng(spec.seed))
    log = folder / f"sim{spec.index:02d}.log"
    truth = folder / f"sim{spec.index:02d}.tum"
    write_course_log(log, simulation_records(sim))
    comments = {"seed": str(spec.seed)}
    if sim.kidnap_t_ns is not None:
        comments["kidnap_at_s"] = f"{sim.kidnap_t_ns / 1e9:.6f}"
    write_tum(truth, sim.scan_t_ns, sim.truth_pose, comments)
    return log, truth, sim.n_people


def _git_head() -> str:
    try:
        head = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=REPO, text=True,
                              capture_output=True, check=True).stdout.strip()  # fmt: skip
        dirty = subprocess.run(["git", "status", "--porcelain", "--", "mcl", "pipeline",
                                "converters"], cwd=REPO, text=True, capture_output=True,
                               check=True).stdout.strip()  # fmt: skip
    except (OSError, subprocess.CalledProcessError):
        return "unknown"
    return head + (" (+ uncommitted changes in mcl/pipeline/converters)" if dirty else "")


def _fmt(v: float | None, spec: str) -> str:
    return "-" if v is None else format(v, spec)


def main() -> None:
    """Simulate, localize, evaluate; print per-run rows and the summary."""
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--logs", type=int, default=20, help="number of simulated logs")
    ap.add_argument("--seed0", type=int, default=1000, help="first simulation seed")
    ap.add_argument("--filter-seeds", type=int, default=1, help="filter seeds per log")
    ap.add_argument("--min-duration", type=float, default=120.0)
    ap.add_argument("--max-duration", type=float, default=360.0)
    ap.add_argument("--min-sigma", type=float, default=0.08)
    ap.add_argument("--max-sigma", type=float, default=0.15)
    ap.add_argument("--kidnap", action="store_true", help="kidnap every log at 40-60%%")
    ap.add_argument("--recovery-limit", type=float, default=20.0, help="s, for the rate")
    ap.add_argument("--particles", type=int, default=None, help="override n_particles")
    ap.add_argument("--config", type=Path, default=None, help="filter TOML (default: shipped)")
    ap.add_argument("--keep", type=Path, default=None, help="keep logs/truth/estimates here")
    args = ap.parse_args()

    header("simulated Wean logs: accuracy against ground truth")
    print(f"# commit {_git_head()}")
    specs = log_specs(args)
    grid = read_map(bundled_map_path())
    rows: list[Row] = []
    with tempfile.TemporaryDirectory(prefix="bench-sim-") as tmp:
        folder = args.keep if args.keep is not None else Path(tmp)
        folder.mkdir(parents=True, exist_ok=True)
        for spec in specs:
            log, truth, n_people = simulate_log(grid, spec, folder)
            truth_t, truth_pose = read_tum_ns(truth)
            kid = None if spec.kidnap_at_s is None else round(spec.kidnap_at_s * 1e9)
            for fs in range(args.filter_seeds):
                est = folder / f"sim{spec.index:02d}_seed{fs}.tum" if args.keep else None
                t0 = time.perf_counter()
                out = run(RunOptions(input=str(log), record=False, seed=fs, config_path=args.config,
                                     particles=args.particles, trajectory=est))  # fmt: skip
                wall = time.perf_counter() - t0
                m = truth_metrics(out.result.t_ns, out.result.pose, truth_t, truth_pose,
                                  kidnap_t_ns=kid)  # fmt: skip
                row = Row(spec, fs, m, bool(out.summary["localized"]), wall, n_people)
                rows.append(row)
                print(
                    f"log {spec.index:2d} seed {fs}: {spec.duration_s:5.1f} s, sigma "
                    f"{spec.sigma_m:.3f} m, {n_people:2d} people -> "
                    f"{'success' if m.success else 'FAIL   '} converge "
                    f"{_fmt(m.time_to_converge_s, '6.2f')} s, ATE {_fmt(m.ate_rmse_m, '.4f')} m"
                    + (f", recovery {_fmt(m.recovery_time_s, '.2f')} s" if kid is not None else "")
                    + f" ({wall:.0f} s wall)",
                    flush=True,
                )
    print()
    table = []
    for r in rows:
        m = r.metrics
        cells = [
            r.spec.index, r.filter_seed, f"{r.spec.duration_s:.0f}", f"{r.spec.sigma_m:.3f}",
            r.n_people, _fmt(m.time_to_converge_s, ".2f"), _fmt(m.ate_rmse_m, ".4f"),
            f"{m.final_position_error_m:.3f}", "yes" if m.success else "no",
            "yes" if r.localized else "no",
        ]  # fmt: skip
        if args.kidnap:
            cells.insert(9, _fmt(m.recovery_time_s, ".2f"))
        table.append(cells)
    heads = ["log", "seed", "dur s", "sigma m", "people", "converge s", "ATE m", "final m",
             "success", "localized*"]  # fmt: skip
    if args.kidnap:
        heads.insert(9, "recovery s")
    print_table(heads, table)
    print("* localized: mcl run's truth-free verdict (converged, median scan agreement >= 0.85)")
    print()
    n = len(rows)
    ok = [r for r in rows if r.metrics.success]
    conv = [r.metrics.time_to_converge_s for r in rows]
    conv_all = [math.inf if c is None else c for c in conv]
    ates = [r.metrics.ate_rmse_m for r in ok if r.metrics.ate_rmse_m is not None]
    pooled = [r.metrics.position_error_m[r.metrics.within] for r in ok]
    print(f"runs: {n} ({len(specs)} logs x {args.filter_seeds} filter seeds)")
    print(f"success rate: {len(ok)}/{n} = {len(ok) / max(n, 1):.1%}  (target >= 95%)")
    if ates:
        print(f"ATE RMSE after convergence (successful runs): median {np.median(ates):.4f} m, "
              f"max {max(ates):.4f} m  (target <= 0.08 m)")  # fmt: skip
        allerr = np.concatenate(pooled) if pooled else np.zeros(0)
        if allerr.size:
            print(f"  pooled over their poses within tolerance: "
                  f"{math.sqrt(float(np.mean(allerr**2))):.4f} m")  # fmt: skip
    print(f"median time to converge (all runs, never = inf): {np.median(conv_all):.2f} s"
          "  (target <= 10 s)")  # fmt: skip
    for label, group in (("without people", False), ("with people", True)):
        g = [r for r in ok if r.spec.people == group and r.metrics.ate_rmse_m is not None]
        if g:
            a = [float(r.metrics.ate_rmse_m) for r in g if r.metrics.ate_rmse_m is not None]
            med = [float(np.median(r.metrics.position_error_m[r.metrics.within])) for r in g]
            print(f"  {label}: {len(g)} successful runs, ATE median {np.median(a):.4f} m "
                  f"(max {max(a):.4f}), median position error {np.median(med):.4f} m")  # fmt: skip
    if args.kidnap:
        rec = [r.metrics.recovery_time_s for r in rows]
        within = [t for t in rec if t is not None and t <= args.recovery_limit]
        print(f"recovered within {args.recovery_limit:g} s: {len(within)}/{n} = "
              f"{len(within) / max(n, 1):.1%}  (target >= 90%)")  # fmt: skip
        got = [t for t in rec if t is not None]
        if got:
            print(f"recovery time (recovered runs): median {np.median(got):.2f} s, "
                  f"max {max(got):.2f} s")  # fmt: skip
    print(
        f"filter wall time: {sum(r.filter_s for r in rows):.0f} s total "
        "(shared 2-core machine: noisy)"
    )
    footer()


if __name__ == "__main__":
    main()
