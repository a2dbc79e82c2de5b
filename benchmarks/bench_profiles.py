"""Robot profiles: simulated ROS 2 bags of robots unlike Wean's, localized from global init.

Run from the repository root: ``.venv/bin/python benchmarks/bench_profiles.py``.

For each profile of ``--profiles`` (default: every one in ``mcl.sim.profiles``) and each of
``--seeds`` seeds (from ``--seed0``) it simulates the bag with ``mcl simulate --profile NAME``
(rosbag2 folder, map_server map at the profile's cell size and the truth TUM), runs
``mcl run BAG --map BAG.yaml --no-recording --trajectory EST.tum`` on it from global
initialization with the default configuration (both as subprocesses, as a user runs them;
one map cache per profile, so the first run of a profile pays for the map preparation), and
scores the trajectory with the project's evaluation (``pipeline.evaluate.evaluate_truth``):
localized (converged and the final pose within 0.5 m / 10 deg), ATE RMSE after convergence,
time to converge, and jumps: reported poses that move more than ``--jump-m`` against the
true motion between consecutive scans (``mcl.evaluation.agreement.odometry_jumps_m`` with
the truth as the odometry), over the whole run (the stationary start included: a reported
path that sits at the initial guess and then moves to the robot jumps) and after convergence.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO / "benchmarks"))
os.environ.setdefault("NUMBA_THREADING_LAYER", "workqueue")

import numpy as np  # noqa: E402
from _common import footer, header, print_table  # noqa: E402

from mcl.evaluation.agreement import odometry_jumps_m  # noqa: E402
from mcl.evaluation.interpolate import interpolate_poses  # noqa: E402
from mcl.sim.profiles import PROFILES  # noqa: E402
from pipeline.evaluate import evaluate_truth  # noqa: E402
from pipeline.trajectory import read_tum_ns  # noqa: E402

MCL = [sys.executable, "-m", "pipeline"]


@dataclass(frozen=True)
class Row:
    """One simulated bag and the filter's run on it."""

    profile: str
    seed: int
    localized: bool
    verdict: bool  # the run's own truth-free verdict ("localized" in its summary)
    ate_m: float | None
    converge_s: float | None
    n_jumps: int
    n_jumps_converged: int
    max_jump_m: float
    simulate_s: float
    run_s: float
    error: str


def _mcl(args: list[str], env: dict[str, str]) -> tuple[float, str]:
    """Run ``mcl ARGS``; return (wall seconds, '' or the last stderr line on failure)."""
    t0 = time.perf_counter()
    done = subprocess.run(MCL + args, capture_output=True, text=True, env=env, check=False)
    wall = time.perf_counter() - t0
    if done.returncode != 0:
        tail = (done.stderr or done.stdout).strip().splitlines()[-1:] or ["(no output)"]
        return wall, f"exit {done.returncode}: {tail[0][:160]}"
    return wall, ""


def jumps(
    est: Path, truth: Path, jump_m: float, converged_s: float | None
) -> tuple[int, int, float]:
    """Return (count, count from ``converged_s`` on, largest) of estimate moves beyond
    ``jump_m`` against the true motion (times relative to the first estimate)."""
    t_e, p_e = read_tum_ns(est)
    t_t, p_t = read_tum_ns(truth)
    at, inside = interpolate_poses(t_t, p_t, t_e)
    if inside.sum() < 2:
        return 0, 0, 0.0
    j = odometry_jumps_m(np.ascontiguousarray(p_e[inside]), np.ascontiguousarray(at[inside]))
    t_s = (t_e[inside] - t_e[inside][0]) / 1e9
    big = j > jump_m
    after = big & (t_s > converged_s) if converged_s is not None else np.zeros_like(big)
    return int(big.sum()), int(after.sum()), float(j.max())


def one(profile: str, seed: int, work: Path, args: argparse.Namespace) -> Row:
    """Simulate one bag, run the filter on it, score it."""
    env = dict(os.environ, MCL_CACHE_DIR=str(work / f"cache-{profile}"))
    bag = work / f"{profile}-{seed}"
    est = work / f"{profile}-{seed}.est.tum"
    summary_json = work / f"{profile}-{seed}.summary.json"
    sim_args = ["simulate", "--profile", profile, "-o", str(bag), "--seed", str(seed),
                "--storage", args.storage, "--no-progress"]  # fmt: skip
    if args.duration is not None:
        sim_args += ["--duration", str(args.duration)]
    sim_s, err = _mcl(sim_args, env)
    run_s = 0.0
    if not err:
        run_s, err = _mcl(["run", str(bag), "--map", f"{bag}.yaml", "--no-recording",
                           "--trajectory", str(est), "--summary-json", str(summary_json),
                           "--seed", str(seed), "--no-progress"],
                          env)  # fmt: skip
    if err:
        return Row(profile, seed, False, False, None, None, 0, 0, 0.0, sim_s, run_s, err)
    m = evaluate_truth(est, Path(f"{bag}.tum")).metrics
    n_j, n_jc, max_j = jumps(est, Path(f"{bag}.tum"), args.jump_m, m.time_to_converge_s)
    verdict = bool(json.loads(summary_json.read_text())["localized"])
    return Row(profile, seed, m.success, verdict, m.ate_rmse_m, m.time_to_converge_s, n_j,
               n_jc, max_j, sim_s, run_s, "")  # fmt: skip


def _fmt(v: float | None, spec: str) -> str:
    return "-" if v is None else format(v, spec)


def summary(rows: list[Row], profile: str) -> list[object]:
    """Return the table row of one profile."""
    rs = [r for r in rows if r.profile == profile]
    ates = [r.ate_m for r in rs if r.localized and r.ate_m is not None]
    conv = [r.converge_s for r in rs if r.localized and r.converge_s is not None]
    p = PROFILES[profile]
    return [
        profile, f"{p.n_beams} @ {p.fov_deg:.0f} deg", f"{p.map_resolution_m:g}", len(rs),
        f"{sum(r.localized for r in rs) / max(len(rs), 1):.0%}",
        f"{sum(r.verdict for r in rs)}/{len(rs)}",
        _fmt(float(np.median(ates)) if ates else None, ".3f"),
        _fmt(max(ates) if ates else None, ".3f"),
        _fmt(float(np.median(conv)) if conv else None, ".1f"),
        sum(r.n_jumps for r in rs), sum(r.n_jumps > 0 for r in rs),
        sum(r.n_jumps_converged for r in rs),
        f"{np.median([r.simulate_s for r in rs]):.1f}", f"{np.median([r.run_s for r in rs]):.1f}",
        f"{max(r.run_s for r in rs):.1f}",
    ]  # fmt: skip


def main() -> None:
    """Parse the options, run every profile x seed, print the table."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument(
        "--profiles",
        default=",".join(PROFILES),
        help=f"comma-separated profile names (default: {','.join(PROFILES)})",
    )
    ap.add_argument("--seeds", type=int, default=20, help="seeds per profile")
    ap.add_argument("--seed0", type=int, default=0, help="first seed")
    ap.add_argument("--storage", default="sqlite3", choices=("sqlite3", "mcap"))
    ap.add_argument(
        "--duration", type=float, default=None, help="bag length (s; default: the profile's)"
    )
    ap.add_argument(
        "--jump-m",
        type=float,
        default=0.5,
        help="a move this far beyond the true motion between scans is a jump (m)",
    )
    ap.add_argument(
        "--workdir",
        type=Path,
        default=None,
        help="keep the bags and trajectories here (default: a temporary folder)",
    )
    args = ap.parse_args()  # fmt: skip
    names = [n for n in args.profiles.split(",") if n]
    unknown = [n for n in names if n not in PROFILES]
    if unknown:
        ap.error(f"unknown profile(s) {', '.join(unknown)}; known: {', '.join(PROFILES)}")
    header("robot profiles: simulated bags, global initialization, default configuration")
    print(f"# {args.seeds} seeds from {args.seed0} per profile, storage {args.storage}")
    tmp = None
    if args.workdir is None:
        tmp = tempfile.TemporaryDirectory(prefix="bench-profiles-")
        work = Path(tmp.name)
    else:
        work = args.workdir
        work.mkdir(parents=True, exist_ok=True)
    rows: list[Row] = []
    for name in names:
        for seed in range(args.seed0, args.seed0 + args.seeds):
            row = one(name, seed, work, args)
            rows.append(row)
            extra = f" ERROR {row.error}" if row.error else ""
            print(f"# {name} seed {seed}: localized {row.localized}, ATE "
                  f"{_fmt(row.ate_m, '.3f')} m, converged {_fmt(row.converge_s, '.1f')} s, "
                  f"{row.n_jumps} jumps ({row.n_jumps_converged} after convergence, max "
                  f"{row.max_jump_m:.2f} m), run verdict {row.verdict}, simulate "
                  f"{row.simulate_s:.1f} s, run {row.run_s:.1f} s{extra}", flush=True)  # fmt: skip
    print()
    print_table(
        ["profile", "beams", "map m", "bags", "localized", "run verdict", "ATE med m", "ATE max m",
         "converge med s", "jumps", "bags w/ jump", "jumps conv", "sim s", "run med s",
         "run max s"],
        [summary(rows, n) for n in names],
    )  # fmt: skip
    footer()
    if tmp is not None:
        tmp.cleanup()


if __name__ == "__main__":
    main()
