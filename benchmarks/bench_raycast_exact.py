"""Benchmark the exact caster's empty-space skipping against the plain traversal, in turns.

Run: ``.venv/bin/python benchmarks/bench_raycast_exact.py [--poses 10000] [--repeats 5]
[--build-repeats 2] [--baseline REV] [--ranges 1.5,3,6,12,24] [--no-builds]``.

The plain traversal is ``mcl/raycast/exact.py`` (and the table modules) at git revision
``--baseline`` (default: the last revision without skipping), loaded beside the current code
(``_baseline.module_at``); both run in turns in this process on the same rays, and their
outputs are compared byte for byte. Times are the best (and median) of ``--repeats`` calls
after a warm-up, at 1 and 2 Numba threads; the load average is printed with each table (the
machine may be shared: the ratio is what survives other load).

Maps: the large map of ``bench_raycast_large`` (Wean at 0.03 m, 2530 x 1350 cells), 10,000
poses uniform in free cells with uniform headings x 180 beams at 1 degree, 12 m; its max range
varied (``--ranges``) for the cost's scaling; poses of a converged particle cloud (sd 5 cm,
0.02 rad); and Wean at 0.1 m at 81.83 m (``bench_raycast``). Builds: the Wean range table
(360 bins, 81.91 m) and the large map's coarse table (block 4, uint8, 721 bins, 12 m).
"""

from __future__ import annotations

import argparse
import math
import os
import sys
import time
from collections.abc import Callable
from types import ModuleType
from typing import Any

import _baseline
import _common as C
import numba
import numpy as np

from mcl.raycast import coarse_table, exact, table
from mcl.raycast.ray_map import RayMap, prepare_ray_map

BASELINE_REV = "7eaaaa6"  # the plain traversal (one grid step per column)
LARGE_MAX_RANGE_M = 12.0
WEAN_MAX_RANGE_M = 81.83
TABLE_ANGLES, TABLE_MAX_RANGE_M = 360, 81.91
COARSE_ANGLES, COARSE_BLOCK = 721, 4


def plain_modules(rev: str) -> tuple[ModuleType, ModuleType, ModuleType]:
    """Return exact.py, table.py and coarse_table.py at ``rev``, the tables on that exact.py."""
    old_exact = _baseline.module_at(rev, "mcl/raycast/exact.py")
    name = "mcl.raycast.exact"
    current = sys.modules[name]
    sys.modules[name] = old_exact  # the tables' ``from mcl.raycast.exact import`` finds it
    try:
        old_table = _baseline.module_at(rev, "mcl/raycast/table.py")
        old_coarse = _baseline.module_at(rev, "mcl/raycast/coarse_table.py")
    finally:
        sys.modules[name] = current
    return old_exact, old_table, old_coarse


def load() -> str:
    """Return the 1-minute load average as text."""
    return f"{os.getloadavg()[0]:.2f}"


def uniform_poses(rm: RayMap, n: int, seed: int = 0) -> np.ndarray:
    """Return (n, 3) poses uniform in free cells with uniform headings."""
    rng = np.random.default_rng(seed)
    fx, fy = np.nonzero(rm.occupied == 0)
    k = rng.integers(0, fx.size, n)
    res = rm.resolution_m
    return np.stack(
        [rm.origin_x_m + (fx[k] + rng.random(n)) * res,
         rm.origin_y_m + (fy[k] + rng.random(n)) * res, rng.uniform(-math.pi, math.pi, n)], 1,
    )  # fmt: skip


def compare_casts(
    title: str, old: ModuleType, rm: RayMap, poses: np.ndarray, beams: np.ndarray,
    max_range_m: float, repeats: int, threads: list[int],
) -> None:  # fmt: skip
    """Print plain vs skipping (per call and prepared) M rays/s at each thread count."""
    occ = (rm.occupied, rm.resolution_m, rm.origin_x_m, rm.origin_y_m)
    exact.exact_map_args(rm.occupied[:2, :2].copy(), *occ[1:])  # load the JIT
    prep_s = C.best_time(lambda: exact.exact_map_args(*occ), 3)
    args = exact.exact_map_args(*occ)
    fns: list[Callable[[], Any]] = [
        lambda: old.cast_exact_many(*occ, poses, beams, max_range_m),
        lambda: exact.cast_exact_many(*occ, poses, beams, max_range_m),
        lambda: exact.cast_exact_prepared_many(*args, poses, beams, max_range_m),  # type: ignore[call-arg]
    ]
    outs = [f() for f in fns]
    same = all(o.tobytes() == outs[0].tobytes() for o in outs[1:])
    n_rays = poses.shape[0] * beams.shape[0]
    mean_cells = float(outs[0].astype(np.float64).mean()) / rm.resolution_m
    print(f"\n## {title}: {poses.shape[0]} poses x {beams.shape[0]} beams, {max_range_m:g} m, "
          f"mean range {mean_cells:.1f} cells; exact_map_args {prep_s * 1e3:.1f} ms (best of 3); "
          f"outputs identical: {same}")  # fmt: skip
    rows = []
    for t in threads:
        numba.set_num_threads(t)
        a, b, c = _baseline.interleaved(fns, repeats)
        m = n_rays / 1e6
        rows.append([t, f"{m / a.best_s:.1f} / {m / a.median_s:.1f}",
                     f"{m / b.best_s:.1f} / {m / b.median_s:.1f}",
                     f"{m / c.best_s:.1f} / {m / c.median_s:.1f}",
                     f"{a.best_s / c.best_s:.2f}x", load()])  # fmt: skip
    numba.set_num_threads(max(threads))
    C.print_table(["threads", "plain M rays/s best / median", "cast_exact_many (skip)",
                   "prepared (skip)", "speed-up (best, prepared)", "load"], rows)  # fmt: skip


def range_scaling(
    old: ModuleType, rm: RayMap, poses: np.ndarray, beams: np.ndarray, ranges: list[float],
    repeats: int, threads: int,
) -> None:  # fmt: skip
    """Print ns per ray of both traversals against the max range, on one thread."""
    occ = (rm.occupied, rm.resolution_m, rm.origin_x_m, rm.origin_y_m)
    args = exact.exact_map_args(*occ)
    n_rays = poses.shape[0] * beams.shape[0]
    numba.set_num_threads(1)
    rows = []
    for r in ranges:

        def plain(r: float = r) -> object:
            return old.cast_exact_many(*occ, poses, beams, r)

        def skip(r: float = r) -> object:
            return exact.cast_exact_prepared_many(*args, poses, beams, r)  # type: ignore[call-arg]

        a, b = _baseline.interleaved([plain, skip], repeats)
        cells = float(np.asarray(plain()).astype(np.float64).mean()) / rm.resolution_m
        rows.append([f"{r:g}", f"{r / rm.resolution_m:.0f}", f"{cells:.1f}",
                     f"{a.best_s / n_rays * 1e9:.1f}", f"{b.best_s / n_rays * 1e9:.1f}",
                     f"{a.best_s / b.best_s:.2f}x", load()])  # fmt: skip
    numba.set_num_threads(threads)
    print("\n## large map, one thread: cost against the max range")
    C.print_table(["max range m", "max cells", "mean range cells", "plain ns/ray",
                   "skip ns/ray", "speed-up", "load"], rows)  # fmt: skip


def compare_builds(
    title: str, build_old: Callable[[Any], Any], build_new: Callable[[Any], Any],
    free: np.ndarray, entries: Callable[[Any], np.ndarray], repeats: int, threads: list[int],
) -> None:  # fmt: skip
    """Print plain vs skipping build seconds in turns (after a small warm-up build)."""
    few = np.zeros_like(free)
    fx, fy = np.nonzero(free)
    few[fx[:64], fy[:64]] = True
    build_old(few)
    build_new(few)
    rows = []
    same = True
    for t in threads:
        numba.set_num_threads(t)
        best = [math.inf, math.inf]
        for _ in range(max(repeats, 1)):
            for k, f in enumerate((build_old, build_new)):
                t0 = time.perf_counter()
                got = f(free)
                best[k] = min(best[k], time.perf_counter() - t0)
                if k == 0:
                    ref = entries(got)
                else:
                    same = same and np.array_equal(entries(got), ref)
        rows.append([t, f"{best[0]:.2f}", f"{best[1]:.2f}", f"{best[0] / best[1]:.2f}x", load()])
    numba.set_num_threads(max(threads))
    print(f"\n## {title} (best of {repeats}); entries identical: {same}")
    C.print_table(["threads", "plain build s", "skip build s", "speed-up", "load"], rows)


def main() -> None:
    """Print the comparison tables."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--poses", type=int, default=10_000)
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--build-repeats", type=int, default=2)
    ap.add_argument("--baseline", default=BASELINE_REV, help="revision of the plain traversal")
    ap.add_argument("--ranges", default="1.5,3,6,12,24", help="max ranges (m) for the scaling")
    ap.add_argument("--builds", action=argparse.BooleanOptionalAction, default=True)
    C.add_layer_option(ap)
    args = ap.parse_args()
    C.set_layer(args.layer)
    C.header("exact caster: empty-space skipping against the plain traversal, in turns")
    from bench_raycast import read_wean
    from bench_raycast_large import large_wean

    old_exact, old_table, old_coarse = plain_modules(args.baseline)
    threads = C.thread_counts([1, 2])
    beams = np.deg2rad(np.arange(-90.0, 90.0, 1.0))

    large = prepare_ray_map(large_wean())
    poses = uniform_poses(large, args.poses)
    compare_casts("large map (Wean at 0.03 m, 2530 x 1350), uniform free poses", old_exact,
                  large, poses, beams, LARGE_MAX_RANGE_M, args.repeats, threads)  # fmt: skip
    hot = poses.copy()
    rng = np.random.default_rng(1)
    hot[:, :2] = poses[0, :2] + rng.normal(0.0, 0.05, (poses.shape[0], 2))
    hot[:, 2] = poses[0, 2] + rng.normal(0.0, 0.02, poses.shape[0])
    compare_casts("large map, poses of a converged cloud (sd 5 cm, 0.02 rad)", old_exact,
                  large, hot, beams, LARGE_MAX_RANGE_M, args.repeats, threads)  # fmt: skip
    ranges = [float(v) for v in args.ranges.split(",") if v]
    range_scaling(old_exact, large, poses, beams, ranges, max(2, args.repeats // 2), max(threads))

    wean = prepare_ray_map(read_wean())
    compare_casts("Wean at 0.1 m (800 x 800), uniform free poses", old_exact, wean,
                  uniform_poses(wean, args.poses), beams, WEAN_MAX_RANGE_M, args.repeats,
                  threads)  # fmt: skip
    if args.builds:
        compare_builds(
            f"Wean range table build ({TABLE_ANGLES} bins, {TABLE_MAX_RANGE_M} m)",
            lambda f: old_table.build_range_table(wean, f, TABLE_ANGLES, TABLE_MAX_RANGE_M),
            lambda f: table.build_range_table(wean, f, TABLE_ANGLES, TABLE_MAX_RANGE_M),
            wean.occupied == 0, lambda t: t.ranges_cm, args.build_repeats, threads,
        )  # fmt: skip
        compare_builds(
            f"large map coarse table build (block {COARSE_BLOCK}, uint8, {COARSE_ANGLES} bins, "
            f"{LARGE_MAX_RANGE_M} m)",
            lambda f: old_coarse.build_coarse_table(
                large, f, COARSE_ANGLES, LARGE_MAX_RANGE_M, COARSE_BLOCK, np.uint8
            ),
            lambda f: coarse_table.build_coarse_table(
                large, f, COARSE_ANGLES, LARGE_MAX_RANGE_M, COARSE_BLOCK, np.uint8
            ),
            large.occupied == 0, lambda t: t.ranges_q, args.build_repeats, threads,
        )  # fmt: skip
    C.footer()


if __name__ == "__main__":
    main()
