"""The large-map half of ``bench_raycast.py``: Wean at 0.03 m, the casters and range_libc.

Run through ``bench_raycast.py --large`` (or ``--no-wean --large`` for this part alone). The
map is the Wean map upsampled to 0.03 m (nearest cell) and cropped to the bounding box of its
known cells; 721 angle bins (a 0.5 degree laser's table layout) and a 12 m range. Poses are
where the filter asks: the laser, 0.25 m ahead of particles uniform in the cells a particle
can live in (P(occupied) below ``init_max_occupancy``), with uniform headings; 180 beams at 1
degree. The "auto" caster is the one ``pipeline.run.prepare`` prepares for such a laser.
"""

from __future__ import annotations

import math
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from types import ModuleType, SimpleNamespace
from typing import Any

import _common as C
import numba
import numpy as np

from mcl.types import OccupancyGrid

REPO = Path(__file__).resolve().parents[1]
RANGE_LIBC_SRC = REPO.parent / "shared" / "vendor" / "range_libc"
RES_M = 0.03
N_ANGLES = 721
MAX_RANGE_M = 12.0
LASER_X_M = 0.25  # the laser's offset ahead of the robot's centre (Wean's)


def large_wean() -> OccupancyGrid:
    """Return Wean upsampled to 0.03 m (nearest cell), cropped to its known cells' box."""
    from bench_raycast import read_wean

    g = read_wean()
    known = ~g.unknown
    xs, ys = np.flatnonzero(known.any(1)), np.flatnonzero(known.any(0))
    x0, x1, y0, y1 = xs[0], xs[-1] + 1, ys[0], ys[-1] + 1
    f = g.resolution_m / RES_M
    nx, ny = int((x1 - x0) * f), int((y1 - y0) * f)
    ix = x0 + np.floor((np.arange(nx) + 0.5) / f).astype(np.int64)
    iy = y0 + np.floor((np.arange(ny) + 0.5) / f).astype(np.int64)
    return OccupancyGrid(g.occupancy[np.ix_(ix, iy)], g.unknown[np.ix_(ix, iy)], RES_M)


def range_libc(spec: str) -> ModuleType | None:
    """Return the range_libc module: from DIR, built into a temporary folder, or None."""
    if spec == "off":
        return None
    if spec != "build":
        sys.path.insert(0, str(Path(spec)))
        import range_libc as rl  # type: ignore[import-not-found]

        return rl  # type: ignore[no-any-return]
    if not RANGE_LIBC_SRC.is_dir():
        print(f"# range_libc: no sources at {RANGE_LIBC_SRC}; skipped")
        return None
    tmp = Path(tempfile.mkdtemp(prefix="range_libc-"))
    shutil.copytree(RANGE_LIBC_SRC, tmp / "range_libc")
    wrapper = tmp / "range_libc" / "pywrapper"
    t0 = time.perf_counter()
    done = subprocess.run(
        [sys.executable, "setup_py3.py", "build_ext", "--inplace"], cwd=wrapper,
        capture_output=True, text=True, check=False,
    )  # fmt: skip
    if done.returncode != 0:
        tail = (done.stderr or done.stdout).strip().splitlines()[-1:]
        print(f"# range_libc: build failed ({' '.join(tail)}); skipped")
        return None
    print(f"# range_libc built from {RANGE_LIBC_SRC} in {wrapper} "
          f"({time.perf_counter() - t0:.0f} s, -O3 -march=native)")  # fmt: skip
    sys.path.insert(0, str(wrapper))
    import range_libc as rl

    return rl  # type: ignore[no-any-return]


def _rss_mb() -> tuple[float, float]:
    """Return (current, peak) resident memory of this process in MB (Linux /proc)."""
    got = {}
    for line in Path("/proc/self/status").read_text().splitlines():
        k, _, v = line.partition(":")
        if k in ("VmRSS", "VmHWM"):
            got[k] = float(v.split()[0]) / 1e3
    return got["VmRSS"], got["VmHWM"]


def _scans() -> Any:
    """Return the scan layout ``prepare`` reads: 0.5 degree bins, 12 m, the laser's offset."""
    inc = 2.0 * math.pi / N_ANGLES
    offset = np.array([[LASER_X_M, 0.0, 0.0]])
    return SimpleNamespace(angle_increment_rad=inc, range_max_m=MAX_RANGE_M, laser_offset=offset)


def ready_times(grid: OccupancyGrid) -> Any:
    """Time ``pipeline.run.prepare`` + the sensor from an empty cache, then from the cache."""
    from mcl.config import FilterConfig
    from mcl.localize import make_sensor
    from mcl.sensors.scan_geometry import ScanGeometry
    from pipeline.cache import list_entries
    from pipeline.run import prepare

    cfg = FilterConfig()
    inc = 2.0 * math.pi / N_ANGLES
    scans = _scans()
    geometry = ScanGeometry(-math.pi / 2, inc, 361, MAX_RANGE_M)
    with tempfile.TemporaryDirectory() as d:
        rss0, _ = _rss_mb()
        for label in ("empty cache", "cache hit"):
            t0 = time.perf_counter()
            pm = prepare(grid, scans, cfg, Path(d))
            sensor = make_sensor(pm, cfg, geometry)
            dt = time.perf_counter() - t0
            size = float("nan")
            if pm.cddt is not None:
                size = pm.cddt.nbytes / 1e6
            elif pm.coarse is not None:
                size = (pm.coarse[0].nbytes + pm.coarse[1].nbytes) / 1e6
            rss, peak = _rss_mb()
            budget = cfg.ray_caster_memory_mb
            print(f"ready to localize ({label}): {dt:.2f} s, ray caster {pm.ray_caster} "
                  f"(auto, {budget:g} MB budget), caster arrays {size:.1f} MB; RSS "
                  f"+{rss - rss0:.0f} MB, peak +{peak - rss0:.0f} MB over the map")  # fmt: skip
            del sensor
        for e in list_entries(Path(d)):
            print(f"cache entry {e.kind}: {e.nbytes / 1e6:.1f} MB")
    return pm


def run(n_poses: int, repeats: int, range_libc_spec: str) -> None:
    """Print the large-map results."""
    from mcl.config import FilterConfig
    from mcl.geometry import laser_poses
    from mcl.localize import laser_cells
    from mcl.raycast.cddt import build_cddt, edge_cells
    from mcl.raycast.ray_map import prepare_ray_map
    from mcl.raycast.registry import make_caster, table_nbytes

    rl = range_libc(range_libc_spec)
    grid = large_wean()
    rm = prepare_ray_map(grid)
    cfg = FilterConfig()
    n_free = int(grid.free_mask(0.35).sum())
    rows = laser_cells(grid, cfg, LASER_X_M)
    print(f"\n## large map: Wean at {RES_M} m, {grid.shape[0]} x {grid.shape[1]} = "
          f"{grid.shape[0] * grid.shape[1] / 1e6:.2f} M cells, {n_free / 1e6:.2f} M free, "
          f"{int(edge_cells(rm.occupied).sum())} boundary obstacle cells; {N_ANGLES} angle "
          f"bins, {MAX_RANGE_M} m range")  # fmt: skip
    n_rows = int(rows.sum())
    print(f"cells a laser {LASER_X_M} m ahead of a particle can be in: {n_rows / 1e6:.2f} M; "
          f"their range table would be {table_nbytes(n_rows, N_ANGLES, grid.shape) / 1e6:.0f} "
          "MB: not built (over the budget)")  # fmt: skip
    pm = ready_times(grid)

    rng = np.random.default_rng(0)
    lx, ly = np.nonzero(grid.free_mask(cfg.init_max_occupancy))
    k = rng.integers(0, lx.size, n_poses)
    robots = np.stack(
        [(lx[k] + rng.random(k.size)) * RES_M, (ly[k] + rng.random(k.size)) * RES_M,
         rng.uniform(-math.pi, math.pi, k.size)], axis=1,
    )  # fmt: skip
    poses = laser_poses(robots, np.array([LASER_X_M, 0.0, 0.0]))
    beams = np.deg2rad(np.arange(-90.0, 90.0, 1.0))
    n_rays = poses.shape[0] * beams.shape[0]
    threads = C.thread_counts([1, 2])
    max_threads = numba.config.NUMBA_NUM_THREADS

    build_cddt(rm, 8, True)  # warm the JIT
    builds: dict[str, dict[int, float]] = {"cddt": {}, "pcddt": {}}
    structs = {}
    for name in builds:
        for t in threads:
            numba.set_num_threads(t)
            t0 = time.perf_counter()
            structs[name] = build_cddt(rm, N_ANGLES, name == "pcddt")
            builds[name][t] = time.perf_counter() - t0
    numba.set_num_threads(max_threads)
    for name, s in structs.items():
        times = ", ".join(f"{v:.2f} s at {t} thr" for t, v in builds[name].items())
        print(f"{name} build: {times}; {s.nbytes / 1e6:.1f} MB ({s.z_q.size / 1e6:.1f} M entries)")

    casters: dict[str, Any] = {}
    if pm.coarse is not None:
        casters[f"{pm.ray_caster} (auto)"] = make_caster(
            "coarse", coarse_table=pm.coarse[0], coarse_nbr_rows=pm.coarse[1]
        )
    casters |= {
        "exact": make_caster("exact", ray_map=rm),
        "cddt": make_caster("cddt", cddt=structs["cddt"]),
        "pcddt": make_caster("pcddt", cddt=structs["pcddt"]),
    }
    exact = casters["exact"].cast_many(poses, beams, MAX_RANGE_M).astype(np.float64)
    rates: dict[tuple[str, int], float] = {}
    rows = []
    for name, c in casters.items():
        c.cast_many(poses[:10], beams, MAX_RANGE_M)
        for t in threads:
            numba.set_num_threads(t)
            best = C.best_time(lambda c=c: c.cast_many(poses, beams, MAX_RANGE_M), repeats)
            rates[name, t] = n_rays / best / 1e6
        numba.set_num_threads(max_threads)
        got = c.cast_many(poses, beams, MAX_RANGE_M).astype(np.float64)
        rows.append([name, *_accuracy(got, exact), *(f"{rates[name, t]:.1f}" for t in threads)])
    if rl is not None:
        rows += _range_libc_rows(rl, rm, poses, beams, exact, repeats, rates)
    heads = ["caster", "within 0.1 m", "p99 abs err (m)", "mean abs err (m)"]
    heads += [f"M rays/s {t} thr" for t in threads]
    C.print_table(heads, [r + [""] * (len(heads) - len(r)) for r in rows])
    # A converged filter's particles: within a few centimetres of one pose (cache-friendly).
    hot = poses.copy()
    hot[:, :2] = poses[0, :2] + rng.normal(0.0, 0.05, (n_poses, 2))
    hot[:, 2] = poses[0, 2] + rng.normal(0.0, 0.02, n_poses)
    for name in [n for n in casters if n in ("pcddt", "exact") or n.endswith("(auto)")]:
        c = casters[name]
        got = []
        for t in threads:
            numba.set_num_threads(t)
            best = C.best_time(lambda c=c: c.cast_many(hot, beams, MAX_RANGE_M), repeats)
            got.append(f"{n_rays / best / 1e6:.1f} at {t} thr")
        numba.set_num_threads(max_threads)
        print(f"{name}, clustered poses (sd 5 cm, 0.02 rad): M rays/s {', '.join(got)}")
    for ours in ("cddt", "pcddt"):
        theirs = rates.get((f"range_libc {ours}", 1))
        if theirs:
            print(f"{ours}: {rates[ours, 1] / theirs:.1f}x range_libc's on one thread")
    print(f"exact caster mean range {exact.mean():.2f} m = {exact.mean() / RES_M:.0f} cells; "
          f"max {MAX_RANGE_M / RES_M:.0f} cells")  # fmt: skip


def _accuracy(got: np.ndarray, exact: np.ndarray) -> list[str]:
    """Return [share within 0.1 m, p99 abs error, mean abs error] as text."""
    err = np.abs(got - exact)
    return [f"{np.mean(err <= 0.1 + 1e-6):.3f}", f"{np.quantile(err, 0.99):.3f}",
            f"{err.mean():.4f}"]  # fmt: skip


def _range_libc_rows(
    rl: ModuleType, rm: Any, poses: np.ndarray, beams: np.ndarray, exact: np.ndarray,
    repeats: int, rates: dict[tuple[str, int], float],
) -> list[list[str]]:  # fmt: skip
    """Build range_libc's CDDT and PCDDT, time them on one thread, return table rows."""
    omap = rl.PyOMap(np.ascontiguousarray(rm.occupied != 0))
    cells = np.ascontiguousarray(
        np.stack([(poses[:, 0] - rm.origin_x_m) / rm.resolution_m,
                  (poses[:, 1] - rm.origin_y_m) / rm.resolution_m, poses[:, 2]], 1),
        dtype=np.float32,
    )  # fmt: skip
    angles = beams.astype(np.float32)
    out = np.empty(cells.shape[0] * angles.shape[0], dtype=np.float32)
    max_cells = MAX_RANGE_M / rm.resolution_m
    rows = []
    t0 = time.perf_counter()
    cddt = rl.PyCDDTCast(omap, max_cells, N_ANGLES)
    t_build = time.perf_counter() - t0
    mem = cddt.memory() / 1e6
    for name in ("cddt", "pcddt"):
        if name == "pcddt":
            t0 = time.perf_counter()
            cddt.prune()
            t_build += time.perf_counter() - t0
            mem = cddt.memory() / 1e6
        best = C.best_time(lambda: cddt.calc_range_repeat_angles(cells, angles, out), repeats)
        rates[f"range_libc {name}", 1] = cells.shape[0] * angles.shape[0] / best / 1e6
        got = np.minimum(out.reshape(cells.shape[0], -1) * rm.resolution_m, MAX_RANGE_M)
        rows.append([f"range_libc {name}", *_accuracy(got.astype(np.float64), exact),
                     f"{rates[f'range_libc {name}', 1]:.1f}"])  # fmt: skip
        print(f"range_libc {name}: build {t_build:.2f} s (one thread), {mem:.1f} MB")
    return rows
