"""Time `mcl run` end to end and per stage: filter vs recording vs the rest (warm Numba cache).

Run from the repository root: ``PYTHONPATH=. .venv/bin/python benchmarks/bench_run.py``.
It first runs the command once to warm the Numba and range-table caches, then times:

- the whole command as a subprocess (``python -m pipeline run LOG -o TMP.rrd``), imports and
  Numba cache loading included, with and without the recording;
- the stages of the in-process run (``pipeline.run.run``): load (convert + read), prepare
  (range table + maps), filter setup (sensor model + initial particles, inside
  run_filter), filter (the filter's own updates), step hooks (per-step particle
  snapshots + progress), recording (beam classes + .rrd), outputs (TUM, MCAP, JSON).
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from pipeline.run import RunOptions, run


def _cli(args: list[str]) -> float:
    start = time.perf_counter()
    env = dict(os.environ, PYTHONPATH=str(Path(__file__).resolve().parents[1]))
    subprocess.run([sys.executable, "-m", "pipeline", "run", *args], check=True, env=env,
                   stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)  # fmt: skip
    return time.perf_counter() - start


def main() -> None:
    """Print the timings table."""
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("log", nargs="?", default="robotdata1")
    parser.add_argument("--particles", type=int, default=None)
    parser.add_argument("--repeat", type=int, default=2, help="best of N for each measurement")
    args = parser.parse_args()
    extra = ["--particles", str(args.particles)] if args.particles else []
    with tempfile.TemporaryDirectory() as tmp:
        rrd = Path(tmp) / "run.rrd"
        _cli([args.log, "-o", str(rrd), "--no-progress", *extra])  # warm the caches
        full = min(_cli([args.log, "-o", str(rrd), "--no-progress", *extra])
                   for _ in range(args.repeat))  # fmt: skip
        bare = min(_cli([args.log, "--no-recording", "--no-progress", *extra])
                   for _ in range(args.repeat))  # fmt: skip
        print(f"end to end ({args.log}), best of {args.repeat}:")
        print(f"  mcl run {args.log} -o run.rrd      {full:7.2f} s")
        print(f"  mcl run {args.log} --no-recording  {bare:7.2f} s")
        print(f"  recording costs                   {full - bare:7.2f} s")
        print(f"  recording size                    {rrd.stat().st_size / 1e6:7.2f} MB")
        best = None
        for _ in range(args.repeat):
            outcome = run(RunOptions(input=args.log, output=rrd, particles=args.particles))
            if best is None or outcome.timings.wall < best.timings.wall:
                best = outcome
        assert best is not None
        t = best.timings
        print("in-process stages (s):")
        names = ("load", "prepare", "filter_setup", "filter", "step_hooks", "recording", "outputs")
        for name in names:
            print(f"  {name:<13} {getattr(t, name):7.2f}")
        other = t.wall - sum(getattr(t, name) for name in names)
        print(f"  {'(other)':<13} {other:7.2f}")
        print(f"  {'wall':<13} {t.wall:7.2f}")
        print(best.summary_line())


if __name__ == "__main__":
    main()
