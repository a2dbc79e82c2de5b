"""Running the laser filter: determinism, a real-log smoke run, the tables built in memory.

- Determinism: the same seed gives bit-identical results with 1 and 2 Numba threads, and with
  freshly compiled and cached kernels; the runs are subprocesses with NUMBA_NUM_THREADS=1 / 2
  (the thread pool is fixed at import).
- Smoke: the first 200 scans of robotdata1, default FilterConfig, seed 0, global init.
"""

from __future__ import annotations

import os
import subprocess
import sys
import textwrap
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from mcl.config import FilterConfig
from mcl.geometry import laser_poses
from mcl.initialization import init_uniform_free
from mcl.localize import (
    coarse_for_scan,
    geometry_of,
    laser_cells,
    laser_reach_m,
    make_sensor,
    prepare_map,
    run_filter,
)
from mcl.raycast.table import RangeTable
from mcl.run import RunResult
from mcl.sensors.beam_model import BeamModel
from mcl.types import OccupancyGrid, Scan
from tests.mcl.conftest import (
    WEAN_N_ANGLES,
    WEAN_TABLE_MAX_RANGE_M,
    WeanLog,
    room_grid,
)
from tests.mcl.offline.test_best_path import room_drive_filter

REPO = Path(__file__).resolve().parents[2]


DETERMINISM_SCRIPT = textwrap.dedent(
    """
    import sys, dataclasses
    import numpy as np
    import numba
    from pipeline.cache import load_or_build_range_table
    from mcl.config import FilterConfig
    from mcl.localize import prepare_map, run_filter
    from mcl.recovery.augmented import AugmentedParams
    from mcl.resampling.kld import KldParams
    from mcl.sensors.beam import BeamModelParams
    from mcl.types import OccupancyGrid, ScanSequence

    threads, inp, cache_dir, out = int(sys.argv[1]), sys.argv[2], sys.argv[3], sys.argv[4]
    assert numba.get_num_threads() == threads, numba.get_num_threads()
    d = np.load(inp)
    grid = OccupancyGrid(d["occupancy"], d["unknown"], float(d["resolution_m"]))
    scans = ScanSequence(
        d["t_ns"], d["odom"], d["laser_offset"], d["ranges_m"], float(d["angle_min_rad"]),
        float(d["angle_increment_rad"]), float(d["range_max_m"]), float(d["range_min_m"]))
    table = load_or_build_range_table(
        grid, int(d["n_angles"]), float(d["table_max_m"]), 0.35, cache_dir=cache_dir)
    beam = dataclasses.replace(BeamModelParams(), table_resolution_m=0.05)  # a faster table
    kld = KldParams(min_particles=500, max_particles=3000)  # adaptive, but small
    configs = {
        "beam-table": FilterConfig(n_particles=1500, beam=beam, kld=kld),
        "beam-exact": FilterConfig(
            n_particles=200, ray_caster="exact", beam=beam, kld=KldParams(enabled=False)),
        "likelihood_field": FilterConfig(
            n_particles=1500, sensor_model="likelihood_field", kld=kld),
        # augmented MCL's challenger from the first updates on: any scan that fits worse than
        # the recent average starts one (the textbook dead zone, w_fast the scan itself)
        "challenger": FilterConfig(
            n_particles=1500, beam=beam, kld=kld, augmented=AugmentedParams(
                dead_zone=1.0, alpha_slow=0.5, alpha_fast=1.0, start_when_converged=False,
                pool_particles=2000, confirm_updates=5)),
    }
    pm = prepare_map(grid, configs["beam-table"], table)  # same thresholds for all three
    arrays = {}
    for name, cfg in configs.items():
        last = {}
        def keep(i, pf, est):
            last["p"] = pf.particles
        r = run_filter(scans, pm, cfg, seed=7, on_step=keep)
        p = last["p"]
        for k, v in (("pose", r.pose), ("cov", r.cov), ("ess", r.ess), ("x", p.x), ("y", p.y),
                     ("theta", p.theta), ("log_w", p.log_w), ("resampled", r.resampled),
                     ("smoothed", r.smoothed_pose),
                     ("n_challenger", r.recovery.n_challenger),
                     ("challenger_score", r.recovery.challenger_score)):
            arrays[name + "/" + k] = v
    np.savez(out, **arrays)
    """
)


DETERMINISM_SCANS = 50  # ~20 still scans, then ~30 updates with motion and resampling


def _env(threads: int) -> dict[str, str]:
    env = dict(os.environ)
    env["NUMBA_NUM_THREADS"] = str(threads)
    env["PYTHONPATH"] = os.pathsep.join([str(REPO), env.get("PYTHONPATH", "")]).rstrip(os.pathsep)
    return env


def _determinism_inputs(robotdata1: WeanLog, tmp_path: Path) -> tuple[Path, Path]:
    """Write the determinism script and its input (map + first scans) to ``tmp_path``."""
    g, sc = robotdata1.grid, robotdata1.scans.slice(0, DETERMINISM_SCANS)
    inp = tmp_path / "input.npz"
    np.savez(
        inp, occupancy=g.occupancy, unknown=g.unknown, resolution_m=g.resolution_m,
        t_ns=sc.t_ns, odom=sc.odom, laser_offset=sc.laser_offset, ranges_m=sc.ranges_m,
        angle_min_rad=sc.angle_min_rad, angle_increment_rad=sc.angle_increment_rad,
        range_max_m=sc.range_max_m, range_min_m=sc.range_min_m, n_angles=WEAN_N_ANGLES,
        table_max_m=WEAN_TABLE_MAX_RANGE_M,
    )  # fmt: skip
    script = tmp_path / "det.py"
    script.write_text(DETERMINISM_SCRIPT)
    return inp, script


@pytest.mark.slow
def test_same_seed_is_bit_identical_with_1_and_2_threads(
    robotdata1: WeanLog, wean_table: RangeTable, range_cache_dir: Path, tmp_path: Path
) -> None:
    """Run the same seeded filters in two fresh processes (1 and 2 threads), compare bytes."""
    assert wean_table.n_angles == WEAN_N_ANGLES  # the fixture stored the table in the cache
    inp, script = _determinism_inputs(robotdata1, tmp_path)
    procs = {}
    for t in (1, 2):  # both at once: most of each run is single-threaded setup
        procs[t] = subprocess.Popen(
            [sys.executable, str(script), str(t), str(inp), str(range_cache_dir),
             str(tmp_path / f"t{t}.npz")],
            cwd=REPO, env=_env(t), stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
        )  # fmt: skip
    for t, proc in procs.items():
        out, _ = proc.communicate(timeout=300)
        assert proc.returncode == 0, f"NUMBA_NUM_THREADS={t}:\n{out}"
    a = np.load(tmp_path / "t1.npz")
    b = np.load(tmp_path / "t2.npz")
    assert sorted(a.files) == sorted(b.files) and len(a.files) == 44
    for k in a.files:
        assert a[k].dtype == b[k].dtype and a[k].shape == b[k].shape, k
        assert a[k].tobytes() == b[k].tobytes(), f"{k} differs between 1 and 2 threads"
    for name in ("beam-table", "beam-exact", "likelihood_field", "challenger"):
        pose = a[f"{name}/pose"]
        assert np.isfinite(pose).all() and np.ptp(pose[:, 0]) > 0.0  # the runs did something
        assert a[f"{name}/resampled"].any()
    assert a["challenger/n_challenger"].any()  # the challenger ran


SMOKE_SCANS = 200


SMOKE_SEED = 0


# No reference pose: the logs have no ground truth. With hypothesis keeping the default filter
# keeps the aliased corridor basins alive until the scans separate them. The smoke test checks
# convergence with 25 scans to spare, that the estimate stays in free space, and a floor on
# the scan agreement.
SMOKE_MIN_AGREEMENT = 0.65


TARGET_AGREEMENT = 0.8


@pytest.fixture(scope="module")
def smoke_run(robotdata1: WeanLog, wean_table: RangeTable) -> RunResult:
    cfg = FilterConfig()  # the defaults: beam model on the range table, global init
    pm = prepare_map(robotdata1.grid, cfg, wean_table)
    return run_filter(robotdata1.scans.slice(0, SMOKE_SCANS), pm, cfg, SMOKE_SEED)


def test_robotdata1_first_150_scans_converge(smoke_run: RunResult, robotdata1: WeanLog) -> None:
    r = smoke_run
    free = robotdata1.grid.free_mask(FilterConfig().init_max_occupancy)
    ix, iy = (np.floor(r.pose[-1, :2] / robotdata1.grid.resolution_m)).astype(int)
    assert len(r.pose) == SMOKE_SCANS and np.isfinite(r.pose).all()
    assert 0 <= r.converged_index < SMOKE_SCANS - 25, r.converged_index
    assert not r.zero_likelihood.any()
    assert free[ix, iy], r.pose[-1]  # the estimate is in known free space
    median = float(np.nanmedian(r.scan_agreement[-50:]))
    assert median >= SMOKE_MIN_AGREEMENT, median


def test_robotdata1_agreement_reaches_the_target(smoke_run: RunResult) -> None:
    assert float(np.nanmedian(smoke_run.scan_agreement[-50:])) >= TARGET_AGREEMENT


def test_robotdata1_smoothed_path_follows_the_odometry(
    smoke_run: RunResult, robotdata1: WeanLog
) -> None:
    """The smoothed path is finite and, once the online filter has converged, moves as the
    odometry says (no jump over 0.5 m) and ends where the online estimate ends."""
    from mcl.evaluation.agreement import odometry_jumps_m

    sm = smoke_run.smoothed_pose
    assert sm is not None and sm.shape == smoke_run.pose.shape and np.isfinite(sm).all()
    odom = np.ascontiguousarray(robotdata1.scans.odom[:SMOKE_SCANS], dtype=np.float64)
    jumps = odometry_jumps_m(np.ascontiguousarray(sm), odom)
    ci = smoke_run.converged_index
    assert ci >= 0 and float(jumps[ci + 1 :].max()) <= 0.5
    assert float(np.hypot(*(sm[-1, :2] - smoke_run.pose[-1, :2]))) < 1.0


@pytest.mark.slow
def test_freshly_compiled_and_cached_kernels_give_identical_runs(
    robotdata1: WeanLog, wean_table: RangeTable, range_cache_dir: Path, tmp_path: Path
) -> None:
    """A cold Numba cache (kernels compiled now) and a warm one (loaded) give the same bytes.

    Regression: a fastmath (reassociating) sum in the fused beam kernel compiled differently
    when loaded from Numba's cache, so the first run on a fresh install differed from later ones.
    """
    inp, script = _determinism_inputs(robotdata1, tmp_path)
    env = _env(2)
    env["NUMBA_CACHE_DIR"] = str(tmp_path / "numba-cache")  # empty: the first run compiles
    for name in ("cold", "warm"):  # sequential: the warm run loads what the cold one cached
        proc = subprocess.run(
            [sys.executable, str(script), "2", str(inp), str(range_cache_dir),
             str(tmp_path / f"{name}.npz")],
            cwd=REPO, env=env, capture_output=True, text=True, timeout=600,
        )  # fmt: skip
        assert proc.returncode == 0, f"{name}:\n{proc.stdout}{proc.stderr}"
    assert any((tmp_path / "numba-cache").rglob("*.nbi")), "the cold run cached nothing"
    a = np.load(tmp_path / "cold.npz")
    b = np.load(tmp_path / "warm.npz")
    assert sorted(a.files) == sorted(b.files)
    for k in a.files:
        assert a[k].tobytes() == b[k].tobytes(), f"{k} differs between fresh and cached kernels"


def test_run_filter_without_smoothing_leaves_the_online_estimate_alone() -> None:
    _, s, _ = room_drive_filter("refined", refine=True)
    cfg = replace(FilterConfig(), n_particles=500, ray_caster="exact")
    pm = prepare_map(room_grid(), cfg)
    plain = run_filter(s, pm, cfg, 3, smooth=False)
    full = run_filter(s, pm, cfg, 3)
    assert plain.smoothed_pose is None
    assert full.smoothed_pose is not None and full.smoothed_pose.shape == (len(s), 3)
    np.testing.assert_array_equal(plain.pose, full.pose)


def test_the_table_caster_without_a_table_builds_the_cached_one(
    robotdata1: WeanLog, wean_table: RangeTable
) -> None:
    """With no range table the "table" sensor builds one in memory; it scores as the cached."""
    cfg = FilterConfig()
    geometry = geometry_of(robotdata1.scans)
    cached = make_sensor(prepare_map(robotdata1.grid, cfg, wean_table), cfg, geometry)
    built = make_sensor(prepare_map(robotdata1.grid, cfg), cfg, geometry)
    pm = prepare_map(robotdata1.grid, cfg)
    p = init_uniform_free(pm.free, 2000, np.random.default_rng(4))
    s = robotdata1.scans
    scan = Scan(s.ranges_m[10].astype(np.float64), s.laser_offset[10])
    for converged in (False, True):
        a = cached.log_likelihood(p, scan, converged)
        b = built.log_likelihood(p, scan, converged)
        assert a.tobytes() == b.tobytes()


def test_the_coarse_caster_tracks_the_room_drive() -> None:
    """ray_caster = "coarse" builds its table for the scans and tracks; a prepared one is equal."""
    _, s, truth = room_drive_filter("refined", refine=True)
    cfg = replace(
        FilterConfig(),
        n_particles=300,
        ray_caster="coarse",
        kld=replace(FilterConfig().kld, enabled=False),
    )
    grid = room_grid()
    pm = prepare_map(grid, cfg)
    sensor = make_sensor(pm, cfg, geometry_of(s))
    assert isinstance(sensor, BeamModel) and sensor.caster is not None
    assert sensor.caster.name == "coarse"
    start = {"initial_pose": truth[0], "initial_cov": np.diag([0.05**2, 0.05**2, 0.05**2])}
    built = run_filter(s, pm, cfg, 3, smooth=False, **start)
    err = np.hypot(*(built.pose[:, :2] - truth[:, :2]).T)
    assert err.max() < 0.25, err.max()
    coarse = coarse_for_scan(grid, cfg, s.angle_increment_rad, s.range_max_m)
    given = run_filter(s, prepare_map(grid, cfg, coarse=coarse), cfg, 3, smooth=False, **start)
    assert given.pose.tobytes() == built.pose.tobytes()


def _grey_room() -> OccupancyGrid:
    """Return the room with a grey patch off the drive: rays pass it, no particle lives in it."""
    g = room_grid()
    occ = g.occupancy.copy()
    occ[20:45, 2:20] = 0.2
    return OccupancyGrid(occ, g.unknown, g.resolution_m)


def test_laser_cells_hold_every_laser_of_a_live_particle() -> None:
    """Rows: free cells only, every cell a live particle's laser can be in, not the far grey."""
    g = _grey_room()
    cfg = FilterConfig()
    offset = np.array([0.3, -0.1, 0.4])
    reach = float(np.hypot(offset[0], offset[1]))
    rows = laser_cells(g, cfg, reach)
    free = g.free_mask(cfg.occupied_threshold)
    assert not (rows & ~free).any()
    assert laser_cells(g, cfg, None).tobytes() == free.tobytes()
    rng = np.random.default_rng(7)
    lx, ly = np.nonzero(g.free_mask(cfg.init_max_occupancy))
    k = rng.integers(0, lx.size, 50_000)
    res = g.resolution_m
    robots = np.stack([(lx[k] + rng.random(k.size)) * res, (ly[k] + rng.random(k.size)) * res,
                       rng.uniform(-np.pi, np.pi, k.size)], 1)  # fmt: skip
    lasers = laser_poses(robots, offset)
    ix, iy = np.floor(lasers[:, 0] / res).astype(int), np.floor(lasers[:, 1] / res).astype(int)
    inside = (0 <= ix) & (ix < g.shape[0]) & (0 <= iy) & (iy < g.shape[1])
    ix, iy = ix[inside], iy[inside]
    assert rows[ix, iy][free[ix, iy]].all()
    assert not rows[32, 9] and free[32, 9]  # the grey patch's middle: no laser reaches it
    assert rows.sum() < free.sum()


def test_a_table_over_the_laser_cells_leaves_the_filter_unchanged() -> None:
    """A range table of the laser's cells gives the filter's output bit for bit as one of all
    free cells; a coarse table of them (other blocks' samples) tracks as well."""
    _, s, truth = room_drive_filter("refined", refine=True)
    cfg = replace(
        FilterConfig(), n_particles=300, ray_caster="table",
        kld=replace(FilterConfig().kld, enabled=False),
    )  # fmt: skip
    g = _grey_room()
    start = {"initial_pose": truth[0], "initial_cov": np.diag([0.3**2, 0.3**2, 0.2**2])}
    reach = laser_reach_m(s)
    assert reach > 0.0
    few = prepare_map(g, cfg, laser_reach_m=reach)
    got = run_filter(s, few, cfg, 5, smooth=False, **start)
    ref = run_filter(s, prepare_map(g, cfg), cfg, 5, smooth=False, **start)
    assert got.pose.tobytes() == ref.pose.tobytes()
    assert got.ess.tobytes() == ref.ess.tobytes() and got.cov.tobytes() == ref.cov.tobytes()
    coarse = replace(cfg, ray_caster="coarse")
    got = run_filter(s, prepare_map(g, coarse, laser_reach_m=reach), coarse, 5, smooth=False,
                     **start)  # fmt: skip
    assert np.hypot(*(got.pose[:, :2] - truth[:, :2]).T).max() < 0.25
