"""Time the whole ``mcl run`` on a robot's bag: a 46 s TurtleBot-like rosbag2 on a 0.03 m map.

Run from the repository root: ``.venv/bin/python benchmarks/bench_bag_run.py [--seed 0]
[--repeat 2] [--storage sqlite3] [--cold-numba]``.

The bag is ``mcl simulate --profile turtlebot4`` (357 scans of a 720-beam, 360-degree lidar
yawed 90 degrees, 10 s standing still, ``/odom`` + ``/tf``; a map_server map of 0.03 m cells
whose ``free_thresh`` 0.25 reads map_saver's unknown 205 as free). Each run is the command a
user types, as a subprocess: ``mcl run BAG --map BAG.yaml -o OUT.rrd --summary-json S.json``
(the recording included). "empty cache": a new ``MCL_CACHE_DIR`` (the ray-casting structures
are built); "warm": the same cache again (best of ``--repeat``). ``--cold-numba`` also times a
run with a new ``NUMBA_CACHE_DIR`` (the first run after installing: every kernel compiles).
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO / "benchmarks"))
os.environ.setdefault("NUMBA_THREADING_LAYER", "workqueue")

from _common import footer, header, print_table  # noqa: E402

MCL = [sys.executable, "-m", "pipeline"]
STAGES = ("load", "prepare", "filter_setup", "filter", "recording", "outputs")


def _mcl(args: list[str], env: dict[str, str]) -> float:
    """Run ``mcl ARGS`` (raise on failure); return its wall seconds."""
    t0 = time.perf_counter()
    done = subprocess.run(MCL + args, capture_output=True, text=True, env=env, check=False)
    if done.returncode not in (0, 3):
        raise SystemExit(f"mcl {' '.join(args)} failed: {done.stderr.strip()[-300:]}")
    return time.perf_counter() - t0


def _dir_mb(path: Path) -> float:
    """Return the size of the files under ``path`` (MB)."""
    return sum(f.stat().st_size for f in path.rglob("*") if f.is_file()) / 1e6


def main() -> None:
    """Simulate the bag, time the runs, print the table."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--repeat", type=int, default=2, help="warm runs (the best is reported)")
    ap.add_argument("--storage", default="sqlite3", choices=("sqlite3", "mcap"))
    ap.add_argument("--cold-numba", action="store_true", help="also time a fresh Numba cache")
    args = ap.parse_args()
    header("mcl run on a 46 s TurtleBot-like bag (720 beams, 0.03 m map), recording included")
    with tempfile.TemporaryDirectory(prefix="bench-bag-") as tmp:
        work = Path(tmp)
        bag = work / "tb4"
        env = dict(os.environ, MCL_CACHE_DIR=str(work / "cache"))
        sim_s = _mcl(["simulate", "--profile", "turtlebot4", "-o", str(bag), "--seed",
                      str(args.seed), "--storage", args.storage, "--no-progress"], env)  # fmt: skip
        summary = work / "s.json"
        run = ["run", str(bag), "--map", f"{bag}.yaml", "-o", str(work / "tb4.rrd"),
               "--summary-json", str(summary), "--seed", str(args.seed),
               "--no-progress"]  # fmt: skip
        rows: list[list[object]] = []
        cases = [("empty cache", env)]
        cases += [("warm", env)] * max(args.repeat, 1)
        if args.cold_numba:
            numba_env = dict(
                env, NUMBA_CACHE_DIR=str(work / "numba"), MCL_CACHE_DIR=str(work / "c2")
            )
            cases.append(("empty cache, fresh Numba cache", numba_env))
        best_warm: list[object] | None = None
        for name, case_env in cases:
            wall = _mcl(run, case_env)
            s = json.loads(summary.read_text())
            sec = s["seconds"]
            verdict = "yes" if s["localized"] else "no"
            row: list[object] = [name, f"{wall:.1f}", *(f"{sec[k]:.2f}" for k in STAGES),
                                 s["ray_caster_used"], verdict]  # fmt: skip
            if name != "warm":
                rows.append(row)
            elif best_warm is None or wall < float(str(best_warm[1])):
                best_warm = row
        if best_warm is not None:
            rows.insert(1, best_warm)
        cache_mb = _dir_mb(work / "cache")
        width, height = (work / "tb4.pgm").read_bytes().split(maxsplit=3)[1:3]
        rrd_mb = (work / "tb4.rrd").stat().st_size / 1e6
    cells = int(width) * int(height)
    print(f"# simulate {sim_s:.1f} s; map {int(width)} x {int(height)} cells "
          f"({cells / 1e6:.2f} M); cache {cache_mb:.0f} MB; .rrd {rrd_mb:.1f} MB")  # fmt: skip
    print_table(["run", "wall s", *(f"{k} s" for k in STAGES), "caster", "localized"], rows)
    footer()


if __name__ == "__main__":
    main()
