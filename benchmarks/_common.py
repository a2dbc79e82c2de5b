"""Shared helpers for the filter benchmarks: data loading, particles, timing, table printing.

Importing this module puts the repository root on ``sys.path`` so that the benchmarks run as
``.venv/bin/python benchmarks/X.py`` from the root without installing the package.
"""

from __future__ import annotations

import argparse
import math
import os
import platform
import sys
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
if str(REPO) not in sys.path:
    sys.path.insert(0, str(REPO))

import numba  # noqa: E402
import numpy as np  # noqa: E402

from mcl.initialization import FreeSpace  # noqa: E402
from mcl.particles import Particles  # noqa: E402
from mcl.raycast.table import RangeTable  # noqa: E402
from mcl.types import OccupancyGrid, ScanSequence  # noqa: E402

N_ANGLES = 360  # range-table angle bins (1 degree), as benchmarks/bench_raycast.py
TABLE_MAX_RANGE_M = 81.91  # >= robotdata1's 81.83 m range_max


@dataclass(frozen=True)
class WeanData:
    """The Wean map, a log's scans and the range table."""

    grid: OccupancyGrid
    scans: ScanSequence
    table: RangeTable
    load_s: float
    table_s: float


def load_wean(log_name: str = "robotdata1", cache_dir: str | None = None) -> WeanData:
    """Read a bundled log + the Wean map via an in-memory MCAP, and the cached range table."""
    from converters.bundled import bundled_log_path, bundled_map_path
    from converters.convert import read_log_via_mcap
    from pipeline.cache import load_or_build_range_table

    t0 = time.perf_counter()
    log = read_log_via_mcap(bundled_log_path(log_name), bundled_map_path())
    assert log.grid is not None
    t1 = time.perf_counter()
    table = load_or_build_range_table(
        log.grid, N_ANGLES, TABLE_MAX_RANGE_M, 0.35,
        cache_dir=Path(cache_dir) if cache_dir else None,
    )  # fmt: skip
    return WeanData(log.grid, log.scans, table, t1 - t0, time.perf_counter() - t1)


def random_free_particles(free: FreeSpace, n: int, seed: int = 0) -> Particles:
    """Return n particles uniform over ``free`` cells with uniform heading, equal weights."""
    rng = np.random.default_rng(seed)
    k = rng.integers(0, free.ix.shape[0], n)
    x = free.origin_x_m + (free.ix[k] + rng.random(n)) * free.resolution_m
    y = free.origin_y_m + (free.iy[k] + rng.random(n)) * free.resolution_m
    th = rng.uniform(-math.pi, math.pi, n)
    return Particles(x, y, th, np.full(n, -math.log(n)))


def add_layer_option(ap: argparse.ArgumentParser) -> None:
    """Add ``--layer``: the Numba threading layer (default: Numba's choice, usually omp)."""
    ap.add_argument(
        "--layer", choices=["default", "omp", "tbb", "workqueue"], default="default",
        help="Numba threading layer; with omp, OMP_WAIT_POLICY=PASSIVE is worth trying on "
        "a shared machine (libgomp's default active wait spins on every region)",
    )  # fmt: skip


def set_layer(name: str) -> None:
    """Select the Numba threading layer; call before the first parallel kernel runs."""
    if name != "default":
        numba.config.THREADING_LAYER = name


def thread_counts(requested: Sequence[int]) -> list[int]:
    """Return the requested Numba thread counts that this process can use."""
    return [t for t in requested if 1 <= t <= numba.config.NUMBA_NUM_THREADS]


def best_time(fn: Callable[[], object], repeats: int, min_s: float = 0.0) -> float:
    """Return the best wall time (s) of ``repeats`` calls of ``fn`` (at least one)."""
    best = float("inf")
    start = time.perf_counter()
    k = 0
    while k < max(repeats, 1) or time.perf_counter() - start < min_s:
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
        k += 1
    return best


def print_table(headers: Sequence[str], rows: Sequence[Sequence[object]]) -> None:
    """Print rows as a fixed-width text table (right-aligned, floats as given)."""
    cells = [[str(h) for h in headers]] + [[str(c) for c in r] for r in rows]
    widths = [max(len(r[i]) for r in cells) for i in range(len(headers))]
    for j, r in enumerate(cells):
        print("  ".join(c.rjust(w) for c, w in zip(r, widths, strict=True)))
        if j == 0:
            print("  ".join("-" * w for w in widths))


def header(title: str) -> None:
    """Print the benchmark title, machine and load (the machine may be shared)."""
    la = os.getloadavg()
    print(f"# {title}")
    print(
        f"# {platform.processor() or platform.machine()}, {os.cpu_count()} CPUs, "
        f"numba {numba.__version__} (max threads {numba.config.NUMBA_NUM_THREADS}), "
        f"numpy {np.__version__}"
    )
    print(f"# mcl sources sha256 {mcl_source_hash()}")
    print(f"# load average at start: {la[0]:.2f} {la[1]:.2f} {la[2]:.2f}", end="")
    print(f"; OMP_WAIT_POLICY={os.environ['OMP_WAIT_POLICY']}" if "OMP_WAIT_POLICY" in os.environ
          else "")  # fmt: skip


def mcl_source_hash() -> str:
    """Return a short sha256 of mcl/**/*.py: which filter code a result was measured on."""
    import hashlib

    h = hashlib.sha256()
    root = REPO / "mcl"
    for f in sorted(root.rglob("*.py")):
        h.update(f.relative_to(root).as_posix().encode() + b"\0" + f.read_bytes())
    return h.hexdigest()[:12]


def footer() -> None:
    """Print the load average at the end."""
    la = os.getloadavg()
    layer = numba.threading_layer() if _pool_started() else "not started"
    print(f"# load average at end: {la[0]:.2f} {la[1]:.2f} {la[2]:.2f}; threading layer {layer}")


def _pool_started() -> bool:
    try:
        numba.threading_layer()
    except ValueError:
        return False
    return True
