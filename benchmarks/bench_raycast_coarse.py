"""Benchmark the coarse range table on the large map beside the PCDDT and the exact caster.

Run: ``.venv/bin/python benchmarks/bench_raycast_coarse.py [--map large|wean] [--poses 10000]
[--repeats 5] [--variants 4:u8,5:u8,6:u8,5:u16]``.
The large map is ``bench_raycast_large``'s (Wean upsampled to 0.03 m, 721 angle bins, 12 m);
``--map wean`` runs the 0.1 m Wean map (360 bins, 12 m) instead, a quick check. Each variant
``K:DTYPE`` is a coarse table of K x K-cell blocks with uint8 or uint16 ranges, queried from
the block's own sample ("own") and from the sample nearest each beam's line among the 3 x 3
blocks ("nbr", :mod:`mcl.raycast.coarse_neighbours`): build time at
the most threads (after a warm-up build on a small map), bytes, peak memory of the build, the
size of a cache entry written with ``np.save`` (with and without the cell index, which the
block labelling rebuilds from the map), accuracy against the exact caster (the along-ray
correction on, and off for comparison), and rays/s at 1 and 2 threads for uniform free poses
(uniform headings) and for particle-filter-like poses (8 clusters of sd 0.1 m and 0.05 rad,
poses grouped by cluster as after resampling), in one run with the PCDDT and exact casters.
180 beams at 1 degree. Times are the best of ``--repeats`` after a warm-up call.
"""

from __future__ import annotations

import argparse
import math
import os
import tempfile
import time
from functools import partial
from pathlib import Path
from typing import Any

import _common as C
import numba
import numpy as np

from mcl.raycast.cddt import build_cddt
from mcl.raycast.coarse_neighbours import (
    cast_coarse_nbr_many,
    coarse_nbr_args,
    coarse_neighbour_rows,
)
from mcl.raycast.coarse_table import (
    _label_blocks,
    build_coarse_table,
    cast_coarse_many,
    coarse_table_args,
)
from mcl.raycast.ray_map import prepare_ray_map
from mcl.raycast.registry import PreparedCaster, RayCaster, make_caster
from mcl.types import OccupancyGrid

COARSE = RayCaster("coarse", cast_coarse_many, "coarse", "coarse range table, own sample")
COARSE_NBR = RayCaster("coarse-nbr", cast_coarse_nbr_many, "coarse", "coarse table, 3x3 samples")
DTYPES: dict[str, type[np.unsignedinteger[Any]]] = {"u8": np.uint8, "u16": np.uint16}


def _rss_mb() -> tuple[float, float]:
    """Return (current, peak) resident memory of this process in MB (Linux /proc)."""
    got = {}
    for line in Path("/proc/self/status").read_text().splitlines():
        k, _, v = line.partition(":")
        if k in ("VmRSS", "VmHWM"):
            got[k] = float(v.split()[0]) / 1e3
    return got["VmRSS"], got["VmHWM"]


def _reset_peak() -> None:
    """Reset this process's peak resident memory (Linux: ``5`` to /proc/self/clear_refs)."""
    try:
        Path("/proc/self/clear_refs").write_text("5")
    except OSError:
        pass


def _stats(got: np.ndarray, exact: np.ndarray) -> list[str]:
    """Return [share within 0.1 m, median, p95, p99 abs error (m)] as text."""
    err = np.abs(got.astype(np.float64) - exact)
    q = np.quantile(err, [0.5, 0.95, 0.99])
    return [f"{np.mean(err <= 0.1 + 1e-6):.3f}", f"{q[0]:.4f}", f"{q[1]:.3f}", f"{q[2]:.3f}"]


def _uncorrected(t: Any, poses: np.ndarray, beams: np.ndarray, max_r: float) -> np.ndarray:
    """Return (N, B) the plain lookup at the pose's sample and nearest bin (no correction)."""
    ix = np.floor((poses[:, 0] - t.origin_x_m) / t.resolution_m).astype(np.int64)
    iy = np.floor((poses[:, 1] - t.origin_y_m) / t.resolution_m).astype(np.int64)
    row = t.cell_index[ix, iy]
    a = np.floor((poses[:, 2:3] + beams[None, :]) * (t.n_angles / (2 * math.pi)) + 0.5)
    q = t.ranges_q[row[:, None], a.astype(np.int64) % t.n_angles]
    out: np.ndarray = np.minimum(q * t.quantum_m, max_r)
    return out


def _cache(t: Any, nbr: np.ndarray, free: np.ndarray) -> tuple[float, float, float, float]:
    """Return (MB on disk with the cell index, MB without, s to save, s to load) of ``t``.

    Saved with ``np.save`` (raw arrays, as a cache entry would hold them: ranges, samples,
    neighbour rows, cell index); the load reads all but the cell index back and rebuilds it
    by the block labelling.
    """
    arrays = {"ranges_q": t.ranges_q, "sample_xy_m": t.sample_xy_m, "nbr_rows": nbr,
              "cell_index": t.cell_index}  # fmt: skip
    with tempfile.TemporaryDirectory() as d:
        sizes = {}
        t0 = time.perf_counter()
        for name, arr in arrays.items():
            p = Path(d) / f"{name}.npy"
            np.save(p, arr)
            sizes[name] = p.stat().st_size
        save_s = time.perf_counter() - t0
        t0 = time.perf_counter()
        got = [np.load(Path(d) / f"{name}.npy") for name in list(arrays)[:3]]
        index, _ = _label_blocks(free, t.block_cells)
        load_s = time.perf_counter() - t0
        assert got[0].shape == t.ranges_q.shape and (index == t.cell_index).all()
    total = sum(sizes.values())
    return total / 1e6, (total - sizes["cell_index"]) / 1e6, save_s, load_s


def _poses(grid: OccupancyGrid, n: int, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """Return (uniform free poses, clustered poses) (n, 3): the latter 8 clusters, grouped."""
    free = grid.free_mask(0.35)
    fx, fy = np.nonzero(free)
    res = grid.resolution_m
    rng = np.random.default_rng(seed)
    k = rng.integers(0, fx.size, n)
    uniform = np.stack(
        [grid.origin_x_m + (fx[k] + rng.random(n)) * res,
         grid.origin_y_m + (fy[k] + rng.random(n)) * res,
         rng.uniform(-math.pi, math.pi, n)], axis=1,
    )  # fmt: skip
    centres = uniform[rng.integers(0, n, 8)]
    which = np.sort(rng.integers(0, 8, 4 * n))
    cl = centres[which] + rng.normal(0.0, 1.0, (4 * n, 3)) * [0.1, 0.1, 0.05]
    ix = np.floor((cl[:, 0] - grid.origin_x_m) / res).astype(np.int64)
    iy = np.floor((cl[:, 1] - grid.origin_y_m) / res).astype(np.int64)
    ok = (ix >= 0) & (ix < free.shape[0]) & (iy >= 0) & (iy < free.shape[1])
    ok[ok] = free[ix[ok], iy[ok]]  # particles in free space, as the filter keeps them
    return uniform, np.ascontiguousarray(cl[ok][:n])


def main() -> None:
    """Print the benchmark tables."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--map", choices=["large", "wean"], default="large")
    ap.add_argument("--poses", type=int, default=10_000)
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--variants", default="4:u8,5:u8,6:u8,5:u16")
    args = ap.parse_args()
    C.header("coarse range table vs PCDDT and exact")
    if args.map == "large":
        from bench_raycast_large import MAX_RANGE_M, N_ANGLES, large_wean

        grid, n_angles, max_r = large_wean(), N_ANGLES, MAX_RANGE_M
    else:
        from bench_raycast import read_wean

        grid, n_angles, max_r = read_wean(), 360, 12.0
    t0 = time.perf_counter()
    rm = prepare_ray_map(grid)
    free = grid.free_mask(0.35)
    map_s = time.perf_counter() - t0
    print(f"# map {args.map}: {grid.shape[0]} x {grid.shape[1]} at {grid.resolution_m} m, "
          f"{int(free.sum())} free cells; {n_angles} bins, {max_r} m; {args.poses} poses x "
          f"180 beams; ray map + free mask {map_s:.2f} s")  # fmt: skip
    uniform, clustered = _poses(grid, args.poses, 0)
    beams = np.deg2rad(np.arange(-90.0, 90.0, 1.0))
    threads = C.thread_counts([1, 2])
    top = max(threads)
    numba.set_num_threads(top)

    small = prepare_ray_map(OccupancyGrid(np.zeros((20, 20)), np.zeros((20, 20), bool), 0.1))
    for dt in DTYPES.values():  # JIT warm-up (excluded from the build times)
        coarse_neighbour_rows(build_coarse_table(small, small.occupied == 0, 8, 1.0, 2, dt),
                              small.occupied)  # fmt: skip
    build_cddt(small, 8, True)

    casters: dict[str, PreparedCaster] = {"exact": make_caster("exact", ray_map=rm)}
    rows_build = []
    t0 = time.perf_counter()
    pc = build_cddt(rm, n_angles, True)
    rows_build.append(["pcddt", "", f"{time.perf_counter() - t0:.2f}", f"{pc.nbytes / 1e6:.1f}"])
    casters["pcddt"] = make_caster("pcddt", cddt=pc)
    tables = {}
    for spec in args.variants.split(","):
        k_s, dt_s = spec.split(":")
        k = int(k_s)
        rss0, _ = _rss_mb()
        _reset_peak()
        t0 = time.perf_counter()
        t = build_coarse_table(rm, free, n_angles, max_r, k, DTYPES[dt_s])
        build_s = time.perf_counter() - t0
        t0 = time.perf_counter()
        nbr = coarse_neighbour_rows(t, rm.occupied)
        nbr_s = time.perf_counter() - t0
        _, peak = _rss_mb()
        t0 = time.perf_counter()
        _label_blocks(free, k)
        label_s = time.perf_counter() - t0
        with_idx, without, save_s, load_s = _cache(t, nbr, free)
        name = f"k={k} {dt_s}"
        times = f"{build_s:.2f} (label {label_s:.2f}, nbr {nbr_s:.2f})"
        rows_build.append([name, f"{t.n_rows}", times,
                           f"{(t.nbytes + nbr.nbytes) / 1e6:.1f}", f"{max(peak - rss0, 0.0):.0f}",
                           f"{with_idx:.1f}", f"{without:.1f}", f"{save_s:.2f}",
                           f"{load_s:.2f}"])  # fmt: skip
        tables[f"{name} own"] = tables[f"{name} nbr"] = t
        casters[f"{name} own"] = PreparedCaster(COARSE, coarse_table_args(t))
        casters[f"{name} nbr"] = PreparedCaster(COARSE_NBR, coarse_nbr_args(t, nbr))
    print(f"\n## builds at {top} threads (load average {os.getloadavg()[0]:.2f})")
    C.print_table(["caster", "rows", "build s", "arrays MB", "build peak +MB",
                   "cache MB", "cache MB w/o index", "save s", "load s"],
                  [r + [""] * (9 - len(r)) for r in rows_build])  # fmt: skip

    for label, poses in (("uniform free poses", uniform), ("clustered poses", clustered)):
        n_rays = poses.shape[0] * beams.shape[0]
        exact = casters["exact"].cast_many(poses, beams, max_r).astype(np.float64)
        rows = []
        for name, c in casters.items():
            c.cast_many(poses[:10], beams, max_r)
            rates = []
            for th in threads:
                numba.set_num_threads(th)
                best = C.best_time(partial(c.cast_many, poses, beams, max_r), args.repeats)
                rates.append(f"{n_rays / best / 1e6:.1f}")
            numba.set_num_threads(top)
            got = c.cast_many(poses, beams, max_r)
            extra = ""
            if name.endswith("own"):
                plain = _uncorrected(tables[name], poses, beams, max_r)
                extra = _stats(plain, exact)[0]
            rows.append([name, *_stats(got, exact), extra, *rates])
        la = os.getloadavg()
        print(f"\n## {label}: {poses.shape[0]} x {beams.shape[0]} rays "
              f"(load average {la[0]:.2f} {la[1]:.2f} {la[2]:.2f}); own: the block's own "
              "sample; nbr: the sample nearest each beam's line of the 3 x 3 blocks")  # fmt: skip
        C.print_table(["caster", "within 0.1 m", "median err m", "p95 err m", "p99 err m",
                       "within 0.1 m w/o correction",
                       *(f"M rays/s {th} thr" for th in threads)], rows)  # fmt: skip


if __name__ == "__main__":
    main()
