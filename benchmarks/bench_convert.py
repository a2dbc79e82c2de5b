"""Time converting each bundled course log (with the Wean map) to MCAP: best of 3.

Run from the repository root: ``PYTHONPATH=. .venv/bin/python benchmarks/bench_convert.py``.
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

from converters.bundled import bundled_log_path, bundled_map_path
from converters.convert import convert_log
from converters.mcap_reader import read_mcap

LOGS = [f"robotdata{n}" for n in range(1, 6)]


def main() -> None:
    """Print seconds (best of N), records per second and output size for each log."""
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--repeat", type=int, default=3)
    args = parser.parse_args()
    print(f"{'log':<12} {'records':>8} {'convert s':>10} {'records/s':>10} {'MB':>6} {'read s':>7}")
    with tempfile.TemporaryDirectory() as tmp:
        for name in LOGS:
            out = Path(tmp) / f"{name}.mcap"
            best = float("inf")
            for _ in range(args.repeat):
                start = time.perf_counter()
                report = convert_log(bundled_log_path(name), bundled_map_path(), out)
                best = min(best, time.perf_counter() - start)
            best_read = float("inf")
            for _ in range(args.repeat):
                start = time.perf_counter()
                read_mcap(out)
                best_read = min(best_read, time.perf_counter() - start)
            n = report.n_odometry + report.n_scans
            size_mb = out.stat().st_size / 1e6
            rate = n / best
            print(
                f"{name:<12} {n:>8} {best:>10.3f} {rate:>10.0f} {size_mb:>6.2f} {best_read:>7.3f}"
            )


if __name__ == "__main__":
    main()
