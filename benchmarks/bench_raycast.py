"""Benchmark the ray casters on Wean Hall and a large map, side by side with range_libc.

Run: ``.venv/bin/python benchmarks/bench_raycast.py [--poses 10000] [--repeats 3]
[--baseline REV] [--large] [--range-libc DIR|build|off]``.
10,000 random free-space poses (uniform in free cells, uniform heading) x 180 beams at
1 degree, max range 81.83 m. Times are the best of ``--repeats`` after a warm-up call
(JIT compile excluded); the table build is timed after a small warm-up build. With
``--baseline REV`` the exact and table casters (mcl/raycast/) at git revision REV are timed
in turns with the current ones on the same rays (the machine is shared: the ratio is what
survives other load) and their outputs compared byte for byte.

``--large`` adds the large map (``bench_raycast_large``): Wean upsampled to 0.03 m and
cropped to its known area, 721 angle bins, 12 m range (a 0.5 degree laser): time to
ready from an empty cache and from the cache, memory, and speed / accuracy of every caster
that fits, with range_libc's CDDT and PCDDT on one thread when it can be built
(``--range-libc build`` compiles ``../shared/vendor/range_libc`` in a temporary folder;
never a dependency).
"""

from __future__ import annotations

import argparse
import gzip
import math
import time
from pathlib import Path

import _baseline
import _common as C
import numba
import numpy as np

from mcl.raycast.cddt import build_cddt
from mcl.raycast.ray_map import RayMap, prepare_ray_map
from mcl.raycast.registry import AUTO, CASTER_NAMES, make_caster
from mcl.raycast.table import RangeTable, build_range_table, cast_table_many
from mcl.types import OccupancyGrid

REPO = Path(__file__).resolve().parents[1]
WEAN_PATHS = (
    REPO / "converters" / "data" / "wean" / "wean.dat.gz",
    Path("/work/shared/data/wean/wean.dat"),
)
MAX_RANGE_M = 81.83
TABLE_MAX_RANGE_M = 81.91


def read_wean() -> OccupancyGrid:
    """Return the Wean map (file values are P(free), -1 unknown, file row index = x)."""
    path = next(p for p in WEAN_PATHS if p.exists())
    opener = gzip.open if path.suffix == ".gz" else open
    with opener(path, "rt") as f:
        _, _, body = f.read().partition("global_map[0]:")
    first, _, rest = body.partition("\n")
    nx, ny = (int(v) for v in first.split())
    v = np.array(rest.split(), dtype=np.float64)[: nx * ny].reshape(nx, ny)
    unknown = v < 0
    return OccupancyGrid(np.where(unknown, 1.0, 1.0 - v), unknown, 0.1)


def main() -> None:
    """Print the benchmark table."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--poses", type=int, default=10_000)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--n-angles", type=int, default=360)
    ap.add_argument("--baseline", default=None, help="git revision to compare with, in turns")
    ap.add_argument("--large", action="store_true", help="also the large map (0.03 m)")
    ap.add_argument("--wean", action=argparse.BooleanOptionalAction, default=True)
    ap.add_argument("--range-libc", default="build", help="DIR with range_libc built, 'build', "
                    "or 'off'")  # fmt: skip
    C.add_layer_option(ap)
    args = ap.parse_args()
    C.set_layer(args.layer)
    if not args.wean:
        C.header("ray casting on a large map")
        import bench_raycast_large

        bench_raycast_large.run(args.poses, args.repeats, args.range_libc)
        C.footer()
        return
    C.header("ray casting on Wean: free-space poses x 180 beams")

    grid = read_wean()
    ray_map = prepare_ray_map(grid)
    free = grid.free_mask(0.35)
    rng = np.random.default_rng(0)
    fx, fy = np.nonzero(free)
    k = rng.integers(0, fx.size, args.poses)
    res = grid.resolution_m
    poses = np.stack(
        [(fx[k] + rng.random(k.size)) * res, (fy[k] + rng.random(k.size)) * res,
         rng.uniform(-math.pi, math.pi, k.size)], axis=1,
    )  # fmt: skip
    beams = np.deg2rad(np.arange(-90.0, 90.0, 1.0))
    n_rays = poses.shape[0] * beams.shape[0]
    max_threads = numba.config.NUMBA_NUM_THREADS
    threads = [t for t in (1, 2) if t <= max_threads]

    # Table build (warm the JIT on a few cells first).
    few = np.zeros_like(free)
    few[fx[:10], fy[:10]] = True
    build_range_table(ray_map, few, args.n_angles, TABLE_MAX_RANGE_M)
    build_s = {}
    table = None
    for t in threads:
        numba.set_num_threads(t)
        t0 = time.perf_counter()
        table = build_range_table(ray_map, free, args.n_angles, TABLE_MAX_RANGE_M)
        build_s[t] = time.perf_counter() - t0
    assert table is not None
    numba.set_num_threads(max_threads)

    build_cddt(ray_map, 8, True)  # warm
    cddts = {}
    for name in ("cddt", "pcddt"):
        times = []
        for t in threads:
            numba.set_num_threads(t)
            t0 = time.perf_counter()
            cddts[name] = build_cddt(ray_map, args.n_angles, name == "pcddt")
            times.append(f"{time.perf_counter() - t0:.2f} s at {t} thr")
        numba.set_num_threads(max_threads)
        print(f"{name} build on Wean: {', '.join(times)}; {cddts[name].nbytes / 1e6:.1f} MB")
    names = [n for n in CASTER_NAMES if n != AUTO]  # "auto" picks the table on Wean
    casters = {
        n: make_caster(n, ray_map=ray_map, range_table=table, cddt=cddts.get(n)) for n in names
    }
    exact = casters["exact"].cast_many(poses, beams, MAX_RANGE_M).astype(np.float64)
    print(f"Wean {grid.shape[0]}x{grid.shape[1]} @ {res} m, {fx.size} free cells; "
          f"{poses.shape[0]} poses x {beams.shape[0]} beams = {n_rays / 1e6:.2f} M rays; "
          f"mean exact range {exact.mean():.2f} m")  # fmt: skip
    head = " | ".join(f"M rays/s {t} thr" for t in threads)
    print(f"| caster | {head} | within 0.1 m of exact | p99 abs err (m) | mean abs err (m) |")
    print("|---" * (4 + len(threads)) + "|")
    for name, c in casters.items():
        c.cast_many(poses[:10], beams, MAX_RANGE_M)  # warm
        rates = []
        for t in threads:
            numba.set_num_threads(t)
            best = math.inf
            for _ in range(args.repeats):
                t0 = time.perf_counter()
                got = c.cast_many(poses, beams, MAX_RANGE_M)
                best = min(best, time.perf_counter() - t0)
            rates.append(n_rays / best / 1e6)
        numba.set_num_threads(max_threads)
        err = np.abs(got.astype(np.float64) - exact)
        within = float(np.mean(err <= res + 1e-6))
        cells = " | ".join(f"{r:8.1f}" for r in rates)
        print(f"| {name} | {cells} | {within:.3f} | {np.quantile(err, 0.99):.3f} "
              f"| {err.mean():.4f} |")  # fmt: skip
    builds = ", ".join(f"{build_s[t]:.2f} s at {t} thr" for t in threads)
    print(f"range table: n_angles={args.n_angles}, build {builds}; "
          f"{table.nbytes / 1e6:.1f} MB (ranges_cm {table.ranges_cm.nbytes / 1e6:.1f} MB uint16, "
          f"cell_index {table.cell_index.nbytes / 1e6:.1f} MB int32)")  # fmt: skip
    if args.baseline:
        compare_with(args.baseline, ray_map, table, poses, beams, args.repeats, threads)
    if args.large:
        import bench_raycast_large

        bench_raycast_large.run(args.poses, args.repeats, args.range_libc)
    C.footer()


def compare_with(
    rev: str, ray_map: RayMap, table: RangeTable, poses: np.ndarray, beams: np.ndarray,
    repeats: int, threads: list[int],
) -> None:  # fmt: skip
    """Time the exact and table casters at ``rev`` and now, in turns; check equal outputs."""
    old_exact = _baseline.module_at(rev, "mcl/raycast/exact.py", "mcl/raycast.py")
    old_table = _baseline.module_at(rev, "mcl/raycast/table.py", "mcl/raycast.py")
    n_rays = poses.shape[0] * beams.shape[0]
    targs = (table.cell_index, table.ranges_cm, table.n_angles, table.resolution_m,
             table.origin_x_m, table.origin_y_m)  # fmt: skip
    occ = (ray_map.occupied, ray_map.resolution_m, ray_map.origin_x_m, ray_map.origin_y_m)
    exact_now = make_caster("exact", ray_map=ray_map)
    pairs = {
        "exact": (lambda: old_exact.cast_exact_many(*occ, poses, beams, MAX_RANGE_M),
                  lambda: exact_now.cast_many(poses, beams, MAX_RANGE_M)),
        "table": (lambda: old_table.cast_table_many(*targs, poses, beams, MAX_RANGE_M),
                  lambda: cast_table_many(*targs, poses, beams, MAX_RANGE_M)),
    }  # fmt: skip
    print(f"# in turns with {rev} (best of {repeats}; M rays per wall s best / median, and per "
          "CPU s of all threads)")  # fmt: skip
    rows = []
    for name, (f_old, f_new) in pairs.items():
        same = f_old().tobytes() == f_new().tobytes()
        for t in threads:
            numba.set_num_threads(t)
            a, b = _baseline.interleaved([f_old, f_new], repeats)
            m = n_rays / 1e6
            rows.append([name, t, f"{m / a.best_s:.1f} / {m / a.median_s:.1f}",
                         f"{m / b.best_s:.1f} / {m / b.median_s:.1f}",
                         f"{m / a.best_cpu_s:.1f}", f"{m / b.best_cpu_s:.1f}",
                         f"{a.median_s / b.median_s:.2f}x", same])  # fmt: skip
        numba.set_num_threads(max(threads))
    C.print_table(["caster", "threads", f"{rev} wall", "now wall", f"{rev} per CPU s",
                   "now per CPU s", "speed-up (median)", "identical"], rows)  # fmt: skip


if __name__ == "__main__":
    main()
