"""The particle filter: update-step contracts, initialization, determinism, a real-log smoke run.

- Update contracts use sensor stubs on the synthetic room (tests/mcl/conftest.py): zero
  likelihood leaves the weights alone, the motion gate holds updates, the first scan updates.
- Determinism: the same seed gives bit-identical results with 1 and 2 Numba threads; the two
  runs are subprocesses with NUMBA_NUM_THREADS=1 / 2 (the thread pool is fixed at import).
- Smoke: the first 150 scans of robotdata1, default FilterConfig, seed 0, global init.
"""

from __future__ import annotations

import math
import os
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest

from mcl.filter import (
    Control,
    FilterConfig,
    FreeSpace,
    ParticleFilter,
    Particles,
    Scan,
    StepHealth,
    init_gaussian,
    init_uniform_free,
)
from mcl.kld import KldParams
from mcl.localize import PreparedMap, RunResult, prepare_map, run_filter
from mcl.motion import OdometryMotionParams, compose_delta
from mcl.raycast import RangeTable
from mcl.types import OccupancyGrid
from tests.mcl.conftest import (
    ROOM_GEOMETRY,
    ROOM_LASER_OFFSET,
    ROOM_RANGE_MAX_M,
    WEAN_N_ANGLES,
    WEAN_TABLE_MAX_RANGE_M,
    WeanLog,
    room_grid,
)

REPO = Path(__file__).resolve().parents[2]


FIXED = KldParams(enabled=False)  # a fixed particle count, for the count-sensitive checks


class ConstSensor:
    """Sensor stub: every particle gets ``value`` (may be -inf or NaN); counts its calls."""

    name = "const"

    def __init__(self, value: float) -> None:
        self.value = value
        self.calls = 0

    def log_likelihood(
        self, particles: Particles, scan: Scan, converged: bool = True
    ) -> np.ndarray:
        self.calls += 1
        return np.full(len(particles), self.value)


class XSensor(ConstSensor):
    """Sensor stub: log-likelihood -value (x - 3)^2, so that an update changes the weights."""

    def log_likelihood(
        self, particles: Particles, scan: Scan, converged: bool = True
    ) -> np.ndarray:
        self.calls += 1
        return -self.value * (particles.x - 3.0) ** 2


@pytest.fixture(scope="module")
def room_pm(room: OccupancyGrid) -> PreparedMap:
    return prepare_map(room, FilterConfig())


# Plain Bayes weighting (no adaptive tempering) so that weights can be checked exactly.
PLAIN = FilterConfig(adaptive_tempering_ess_ratio=None, n_particles=500, kld=FIXED)


def make_filter(
    pm: PreparedMap, sensor: ConstSensor, particles: Particles | None = None,
    config: FilterConfig | None = None, seed: int = 0,
) -> ParticleFilter:  # fmt: skip
    cfg = config if config is not None else PLAIN
    return ParticleFilter(
        cfg, sensor, pm.free, pm.agreement, ROOM_GEOMETRY.beam_angles_rad(), ROOM_RANGE_MAX_M,
        np.random.default_rng(seed), particles,
    )  # fmt: skip


def room_scan() -> Scan:
    return Scan(np.full(ROOM_GEOMETRY.n_beams, 2.0), ROOM_LASER_OFFSET.copy())


def odom(x: float, y: float = 0.0, th: float = 0.0) -> np.ndarray:
    return np.array([x, y, th])


def random_particles(pm: PreparedMap, n: int, seed: int = 1, uniform: bool = False) -> Particles:
    rng = np.random.default_rng(seed)
    p = init_uniform_free(pm.free, n, rng)
    if not uniform:
        w = rng.dirichlet(np.ones(n))
        p = Particles(p.x, p.y, p.theta, np.log(w))
    return p


# Zero likelihood -------------------------------------------------------------------------------


@pytest.mark.parametrize("value", [-np.inf, np.nan])
def test_zero_likelihood_leaves_weights_unchanged(room_pm: PreparedMap, value: float) -> None:
    p0 = random_particles(room_pm, 500)
    log_w0 = p0.log_w.copy()
    sensor = ConstSensor(value)
    pf = make_filter(room_pm, sensor, p0)
    est = pf.update(Control(odom(1.0), odom(1.0)), room_scan())  # first scan: no motion
    h = pf.last_health
    assert h is not None and h.updated and h.zero_likelihood and not h.resampled
    assert pf.zero_likelihood_events == 1 and sensor.calls == 1
    assert pf.particles.log_w.tobytes() == log_w0.tobytes()
    for a in (pf.particles.x, pf.particles.y, pf.particles.theta, pf.particles.log_w):
        assert not np.isnan(a).any()
    assert np.isfinite(est.pose).all() and np.isfinite(h.ess)


def test_zero_likelihood_after_motion_counts_again(room_pm: PreparedMap) -> None:
    p0 = random_particles(room_pm, 500, uniform=True)  # ESS = N: the policy will not resample
    sensor = ConstSensor(-np.inf)
    pf = make_filter(room_pm, sensor, p0)
    pf.update(Control(odom(1.0), odom(1.0)), room_scan())
    log_w = pf.particles.log_w.copy()
    x_before = pf.particles.x.copy()
    pf.update(Control(odom(1.0), odom(1.2)), room_scan())
    h = pf.last_health
    assert h is not None and h.updated and h.zero_likelihood
    assert pf.zero_likelihood_events == 2
    assert pf.particles.log_w.tobytes() == log_w.tobytes()
    assert not np.array_equal(pf.particles.x, x_before)  # the motion still applied
    assert not np.isnan(pf.particles.x).any()


def test_some_particles_impossible(room_pm: PreparedMap) -> None:
    """-inf for half the particles: they get weight 0, the rest share it; no NaN, no event."""

    class Half(ConstSensor):
        def log_likelihood(
            self, particles: Particles, scan: Scan, converged: bool = True
        ) -> np.ndarray:
            out = np.zeros(len(particles))
            out[::2] = -np.inf
            return out

    pf = make_filter(room_pm, Half(0.0), random_particles(room_pm, 500, uniform=True))
    pf.update(Control(odom(0.0), odom(0.0)), room_scan())
    h = pf.last_health
    assert h is not None and not h.zero_likelihood and pf.zero_likelihood_events == 0
    w = pf.particles.weights()
    assert not np.isnan(w).any() and not np.isnan(pf.particles.log_w).any()
    np.testing.assert_allclose(w[::2], 0.0, atol=1e-300)
    np.testing.assert_allclose(w[1::2], 1.0 / 250)
    assert h.ess == pytest.approx(250.0)


def test_zero_likelihood_where_the_weight_is(room_pm: PreparedMap) -> None:
    """Every particle with weight gets -inf; only weight-0 particles (log_w -1e300) survive.

    prior x likelihood is 0 everywhere, so this is a zero-likelihood step: the weights must
    stay as they were. (Weight-0 particles arise when a step maps -inf/NaN to -1e300 and the
    policy does not resample.) Currently the update renormalizes -1e300 + 0 against -inf and
    hands all the weight to the weight-0 particles, without flagging the event.
    """

    class KillTheLiving(ConstSensor):
        def log_likelihood(
            self, particles: Particles, scan: Scan, converged: bool = True
        ) -> np.ndarray:
            self.calls += 1
            return np.where(particles.log_w > -1e299, -np.inf, 0.0)

    p0 = random_particles(room_pm, 10, uniform=True)
    log_w0 = np.full(10, -math.log(5.0))
    log_w0[5:] = -1e300
    pf = make_filter(
        room_pm, KillTheLiving(0.0), Particles(p0.x, p0.y, p0.theta, log_w0),
        FilterConfig(adaptive_tempering_ess_ratio=None, n_particles=10, kld=FIXED),
    )  # fmt: skip
    pf.update(Control(odom(0.0), odom(0.0)), room_scan())
    h = pf.last_health
    assert h is not None and h.zero_likelihood and pf.zero_likelihood_events == 1
    np.testing.assert_allclose(pf.particles.weights(), [0.2] * 5 + [0.0] * 5)


# Motion gate and the first scan -----------------------------------------------------------------


def test_first_scan_updates_without_motion(room_pm: PreparedMap) -> None:
    p0 = random_particles(room_pm, 500, uniform=True)
    x0 = p0.x.copy()
    sensor = XSensor(1.0)
    pf = make_filter(room_pm, sensor, p0)
    pf.update(Control(odom(5.0, 1.0, 0.3), odom(5.0, 1.0, 0.3)), room_scan())
    h = pf.last_health
    assert h is not None and h.updated and sensor.calls == 1 and pf.n_updates == 1
    np.testing.assert_array_equal(pf.particles.x, x0)  # no motion applied on the first scan
    w = pf.particles.weights()
    np.testing.assert_allclose(w, np.exp(-((x0 - 3.0) ** 2)) / np.exp(-((x0 - 3.0) ** 2)).sum())


def test_motion_gate(room_pm: PreparedMap) -> None:
    """Below update_min_d_m / update_min_a_rad nothing runs; motion accumulates until it does."""
    cfg = FilterConfig(
        n_particles=300,
        adaptive_tempering_ess_ratio=None,
        kld=FIXED,
        motion=OdometryMotionParams(0.0, 0.0, 0.0, 0.0, update_min_d_m=0.02, update_min_a_rad=0.03),
    )
    sensor = ConstSensor(0.0)  # equal weights stay equal: ESS = N, so no resampling either
    pf = make_filter(room_pm, sensor, random_particles(room_pm, 300, uniform=True), cfg)
    o0 = odom(1.0, 2.0, 0.5)
    e0 = pf.update(Control(o0, o0), room_scan())
    assert sensor.calls == 1
    held = pf.particles
    # 1 cm: held. The reported estimate is the last one moved by odometry.
    o1 = o0 + np.array([0.01 * math.cos(0.5), 0.01 * math.sin(0.5), 0.0])
    e1 = pf.update(Control(o0, o1), room_scan())
    h = pf.last_health
    assert h is not None and not h.updated and not h.resampled and sensor.calls == 1
    assert pf.particles is held and pf.n_updates == 1
    np.testing.assert_allclose(e1.pose, compose_delta(e0.pose, o0, o1), atol=1e-12)
    # Another 1.5 cm: 2.5 cm since the last update, so it runs, moving by the whole 2.5 cm.
    o2 = o0 + np.array([0.025 * math.cos(0.5), 0.025 * math.sin(0.5), 0.0])
    pf.update(Control(o1, o2), room_scan())
    h = pf.last_health
    assert h is not None and h.updated and sensor.calls == 2 and pf.n_updates == 2
    assert not h.resampled
    for i in range(0, 300, 37):
        want = compose_delta(np.array([held.x[i], held.y[i], held.theta[i]]), o0, o2)
        got = [pf.particles.x[i], pf.particles.y[i], pf.particles.theta[i]]
        np.testing.assert_allclose(got, want, atol=1e-12)
    # Rotation: 0.02 rad held, 0.04 rad in total runs.
    o3 = o2 + np.array([0.0, 0.0, 0.02])
    pf.update(Control(o2, o3), room_scan())
    assert pf.last_health is not None and not pf.last_health.updated and sensor.calls == 2
    o4 = o2 + np.array([0.0, 0.0, 0.04])
    pf.update(Control(o3, o4), room_scan())
    assert pf.last_health is not None and pf.last_health.updated and sensor.calls == 3


def test_resampling_follows_the_policy(room_pm: PreparedMap) -> None:
    """Moved + low ESS resamples (equal weights after); a held or unmoved step never does."""
    cfg = FilterConfig(adaptive_tempering_ess_ratio=None, n_particles=400, kld=FIXED)
    pf = make_filter(room_pm, XSensor(20.0), random_particles(room_pm, 400, uniform=True), cfg)
    pf.update(Control(odom(0.0), odom(0.0)), room_scan())
    h = pf.last_health
    assert h is not None and h.ess < 0.5 * 400 and not h.resampled  # low ESS, but not moved
    pf.update(Control(odom(0.0), odom(0.01)), room_scan())
    assert pf.last_health is not None and not pf.last_health.updated  # held by the gate
    pf.update(Control(odom(0.01), odom(0.5)), room_scan())
    h = pf.last_health
    assert h is not None and h.updated and h.ess < 0.5 * 400 and h.resampled
    np.testing.assert_allclose(pf.particles.log_w, -math.log(400))
    assert len(np.unique(pf.particles.x)) < 400  # duplicates of the heavy particles


def test_kld_resampling_sizes_the_set_within_bounds(room_pm: PreparedMap) -> None:
    kld = KldParams(enabled=True, min_particles=300, max_particles=5000)
    cfg = FilterConfig(adaptive_tempering_ess_ratio=None, n_particles=1000, kld=kld)
    pf = make_filter(room_pm, XSensor(20.0), random_particles(room_pm, 1000, uniform=True), cfg)
    pf.update(Control(odom(0.0), odom(0.0)), room_scan())
    pf.update(Control(odom(0.0), odom(0.5)), room_scan())
    h = pf.last_health
    assert h is not None and h.resampled
    n = len(pf.particles)
    assert kld.min_particles <= n <= kld.max_particles and h.n_particles == n
    np.testing.assert_allclose(pf.particles.log_w, -math.log(n))
    # The survivors come from the heavy band around x = 3 m (likelihood -20 (x - 3)^2).
    assert np.abs(pf.particles.x - 3.0 - 0.5 * math.cos(0.0)).max() < 1.5


# Initialization --------------------------------------------------------------------------------


def test_init_gaussian_mean_and_cov() -> None:
    rng = np.random.default_rng(0)
    pose = np.array([10.0, -2.0, 3.0])  # heading near the seam: samples wrap
    cov = np.array([[0.25, 0.05, 0.0], [0.05, 0.16, 0.01], [0.0, 0.01, 0.04]])
    n = 100_000
    p = init_gaussian(pose, cov, n, rng)
    assert len(p) == n and all(a.flags.c_contiguous for a in (p.x, p.y, p.theta, p.log_w))
    assert p.theta.min() >= -math.pi and p.theta.max() < math.pi
    assert (p.theta < 0).any()  # wrapped across +-pi
    np.testing.assert_allclose(p.log_w, -math.log(n))
    dth = (p.theta - pose[2] + math.pi) % (2 * math.pi) - math.pi
    d = np.stack([p.x - pose[0], p.y - pose[1], dth], axis=1)
    np.testing.assert_allclose(d.mean(axis=0), 0.0, atol=5 * math.sqrt(0.25 / n))
    np.testing.assert_allclose(np.cov(d.T), cov, atol=0.01)


def test_init_uniform_free_samples_only_free_cells(room: OccupancyGrid) -> None:
    cfg = FilterConfig()
    free = FreeSpace.from_grid(room, cfg.init_max_occupancy)
    n = 200_000
    p = init_uniform_free(free, n, np.random.default_rng(3))
    ix = np.floor((p.x - room.origin_x_m) / room.resolution_m).astype(int)
    iy = np.floor((p.y - room.origin_y_m) / room.resolution_m).astype(int)
    mask = room.free_mask(cfg.init_max_occupancy)
    assert mask[ix, iy].all()
    assert p.theta.min() >= -math.pi and p.theta.max() < math.pi
    assert abs(np.cos(p.theta).mean()) < 0.01 and abs(np.sin(p.theta).mean()) < 0.01
    # Uniform over free cells: per-cell counts ~ Poisson(n / F); none empty at ~23 per cell.
    counts = np.bincount(ix * room.shape[1] + iy, minlength=mask.size).reshape(room.shape)
    lam = n / mask.sum()
    assert (counts[mask] > 0).all() and (counts[~mask] == 0).all()
    assert counts[mask].var() == pytest.approx(lam, rel=0.1)
    np.testing.assert_allclose(p.log_w, -math.log(n))


def test_free_space_needs_free_cells() -> None:
    g = OccupancyGrid(np.ones((4, 4)), np.zeros((4, 4), dtype=bool), 0.1)
    with pytest.raises(ValueError):
        FreeSpace.from_grid(g, 0.1)


# Determinism across thread counts --------------------------------------------------------------

DETERMINISM_SCRIPT = textwrap.dedent(
    """
    import sys, dataclasses
    import numpy as np
    import numba
    from pipeline.cache import load_or_build_range_table
    from mcl.augmented import AugmentedParams
    from mcl.filter import FilterConfig
    from mcl.kld import KldParams
    from mcl.localize import prepare_map, run_filter
    from mcl.sensor import BeamModelParams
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


def test_same_seed_same_run_in_process(room_pm: PreparedMap) -> None:
    """Two filters with the same seed step identically; another seed differs."""

    def run(seed: int) -> np.ndarray:
        pf = make_filter(
            room_pm,
            XSensor(1.0),
            None,
            FilterConfig(adaptive_tempering_ess_ratio=None, n_particles=300, kld=FIXED),
            seed,
        )
        prev = odom(0.0)
        out = []
        for k in range(8):
            cur = odom(0.1 * k, 0.02 * k, 0.05 * k)
            out.append(pf.update(Control(prev, cur), room_scan()).pose)
            prev = cur
        return np.array(out)

    assert run(5).tobytes() == run(5).tobytes()
    assert run(5).tobytes() != run(6).tobytes()


# Augmented MCL ---------------------------------------------------------------------------------


class DropSensor(ConstSensor):
    """Sensor stub: every particle scores ``value`` per measurement until ``drop_at`` calls."""

    def __init__(self, value: float, dropped: float, drop_at: int) -> None:
        super().__init__(value)
        self.dropped = dropped
        self.drop_at = drop_at

    def log_likelihood(
        self, particles: Particles, scan: Scan, converged: bool = True
    ) -> np.ndarray:
        self.calls += 1
        v = self.value if self.calls <= self.drop_at else self.dropped
        return np.full(len(particles), v)

    def nats_per_measurement(self, scan: Scan) -> float:
        return 1.0


def test_a_sudden_drop_in_fit_injects_random_particles_holding_their_share(
    room_pm: PreparedMap,
) -> None:
    from mcl.augmented import AugmentedParams
    from mcl.hypotheses import HypothesisParams

    aug = AugmentedParams(
        enabled=True, mode="mix", pool_particles=2000, start_when_converged=False
    )
    cfg = FilterConfig(
        adaptive_tempering_ess_ratio=None, n_particles=500, kld=FIXED, augmented=aug,
        resample_ess_fraction=None,
        hypotheses=HypothesisParams(enabled=False),
    )  # fmt: skip
    pf = make_filter(room_pm, DropSensor(-1.5, -4.0, 150), config=cfg)
    prev = odom(0.0)
    injected = []
    for k in range(1, 200):
        cur = odom(0.01 * (k % 2), 0.0, 0.05 * k)  # turning in place: every step moves
        pf.update(Control(prev, cur), room_scan())
        prev = cur
        h = pf.last_health
        assert h is not None
        injected.append(h.n_injected)
        if h.n_injected:
            share = pf.augmented.injection_share(aug)
            w = pf.particles.weights()
            assert pf.injected.sum() == h.n_injected
            assert float(w[pf.injected].sum()) == pytest.approx(share, rel=1e-9)
            assert np.isfinite(h.log_w_fast) and h.log_w_fast < h.log_w_slow
    assert sum(injected[:149]) == 0  # a steady fit never injects
    assert sum(injected[150:]) > 0  # the drop does
    # without KLD the count is the configured one plus at most one resampling's injection
    assert len(pf.particles) <= 500 + aug.max_share * aug.pool_particles * 1.2


def test_start_when_converged_waits_for_the_first_converged_update(room_pm: PreparedMap) -> None:
    from mcl.augmented import AugmentedParams
    from mcl.hypotheses import HypothesisParams

    aug = AugmentedParams(
        enabled=True, mode="mix", pool_particles=2000, start_when_converged=True
    )
    cfg = FilterConfig(
        adaptive_tempering_ess_ratio=None, n_particles=500, kld=FIXED, augmented=aug,
        resample_ess_fraction=None, hypotheses=HypothesisParams(enabled=False),
    )  # fmt: skip
    # A flat likelihood never concentrates the cloud: the filter never converges, so the
    # averages never begin and the drop at update 150 injects nothing (the textbook rule does,
    # in the test above).
    pf = make_filter(room_pm, DropSensor(-1.5, -4.0, 150), config=cfg)
    prev = odom(0.0)
    for k in range(1, 200):
        cur = odom(0.01 * (k % 2), 0.0, 0.05 * k)
        est = pf.update(Control(prev, cur), room_scan())
        prev = cur
        assert not est.converged
        assert pf.last_health is not None and pf.last_health.n_injected == 0
    assert pf.augmented.log_w_slow is None


class PoseSensor(ConstSensor):
    """Sensor stub: -0.5 ((d / 0.3 m)^2 + (a / 0.2 rad)^2) per measurement, d the distance to
    ``target`` (x_m, y_m) and a the heading error to ``heading_rad``, floored at -20, plus
    ``offset`` for every particle alike (a scan that fits nowhere well)."""

    def __init__(self, target: tuple[float, float]) -> None:
        super().__init__(0.0)
        self.target = target
        self.heading_rad = 0.0
        self.offset = 0.0

    def log_likelihood(
        self, particles: Particles, scan: Scan, converged: bool = True
    ) -> np.ndarray:
        self.calls += 1
        d = np.hypot(particles.x - self.target[0], particles.y - self.target[1])
        a = (particles.theta - self.heading_rad + math.pi) % (2 * math.pi) - math.pi
        return np.maximum(-0.5 * ((d / 0.3) ** 2 + (a / 0.2) ** 2), -20.0) + self.offset

    def nats_per_measurement(self, scan: Scan) -> float:
        return 1.0


CHALLENGER_A = (1.5, 1.0)
CHALLENGER_B = (4.8, 1.2)
CHALLENGER_STEPS = 150


def challenger_scans(kidnap: bool) -> list[Scan]:
    """Return exact room scans of a robot turning in place at CHALLENGER_A (heading 0.05 k at
    step k), carried to CHALLENGER_B at step 80 when ``kidnap``."""
    from mcl.raycast import make_caster
    from mcl.sensor import laser_pose

    caster = make_caster("exact", room_grid())
    poses = []
    for k in range(1, CHALLENGER_STEPS + 1):
        x, y = CHALLENGER_B if kidnap and k >= 80 else CHALLENGER_A
        poses.append(laser_pose(x, y, 0.05 * k, ROOM_LASER_OFFSET))
    ranges = caster.cast_many(
        np.array(poses), ROOM_GEOMETRY.beam_angles_rad(), ROOM_GEOMETRY.range_max_m
    )
    return [Scan(r.astype(np.float64), ROOM_LASER_OFFSET.copy()) for r in ranges]


def challenger_run(
    room_pm: PreparedMap, *, kidnap: bool, seed: int = 0, **augmented: float
) -> tuple[np.ndarray, list[StepHealth], ParticleFilter]:
    """Track CHALLENGER_A for 80 updates, then either be kidnapped to CHALLENGER_B or see 30
    scans that fit nowhere (offset -10 nats); return the poses (150, 3), health, filter.

    The likelihood is PoseSensor's; the scans (for the scan agreement) are exact."""
    from mcl.augmented import AugmentedParams
    from mcl.hypotheses import HypothesisParams

    aug = AugmentedParams(
        enabled=True, pool_particles=3000, confirm_updates=10, max_updates=60, **augmented
    )  # type: ignore[arg-type]
    cfg = FilterConfig(
        adaptive_tempering_ess_ratio=None, n_particles=500, kld=FIXED, augmented=aug,
        hypotheses=HypothesisParams(enabled=False),
    )  # fmt: skip
    sensor = PoseSensor(CHALLENGER_A)
    start = init_gaussian(
        np.array([*CHALLENGER_A, 0.0]), np.diag([0.01, 0.01, 0.01]), 500,
        np.random.default_rng(seed + 100),
    )  # fmt: skip
    pf = make_filter(room_pm, sensor, start, config=cfg, seed=seed)
    scans = challenger_scans(kidnap)
    prev = odom(0.0)
    poses, health = [], []
    for k in range(1, CHALLENGER_STEPS + 1):
        if kidnap and k == 80:
            sensor.target = CHALLENGER_B
        sensor.offset = -10.0 if not kidnap and 80 <= k < 110 else 0.0
        sensor.heading_rad = 0.05 * k
        cur = odom(0.0, 0.0, 0.05 * k)  # turning in place: every step moves
        poses.append(pf.update(Control(prev, cur), scans[k - 1]).pose)
        prev = cur
        assert pf.last_health is not None
        health.append(pf.last_health)
    return np.array(poses), health, pf


def test_the_challenger_takes_over_after_a_kidnapping(room_pm: PreparedMap) -> None:
    poses, health, pf = challenger_run(room_pm, kidnap=True)
    switched = [k for k, h in enumerate(health) if h.switched]
    assert len(switched) == 1
    # No challenger while the fit is steady; it starts after the kidnapping and takes over
    # once it has out-scored the tracker over confirm_updates (10) updates.
    assert all(h.n_challenger == 0 and not np.isfinite(h.challenger_score) for h in health[:79])
    first = next(k for k, h in enumerate(health) if h.n_challenger > 0)
    assert 79 <= first < switched[0] and switched[0] - first >= 9
    assert all(h.challenger_score > 2.5 for h in health[switched[0] - 9 : switched[0] + 1])
    assert np.hypot(*(poses[-1, :2] - np.array(CHALLENGER_B))) < 0.3
    assert np.hypot(*(poses[78, :2] - np.array(CHALLENGER_A))) < 0.3
    # After the switch the fit is good again: the challenger is gone for good.
    assert all(h.n_challenger == 0 for h in health[switched[0] :])
    assert all(h.n_injected == 0 for h in health[switched[0] + 1 :])
    # The genealogy starts afresh at the switch: the traced path jumps there from A to B (the
    # offline estimate then moves the jump back to where the scans switch, mcl.refine).
    from mcl.smooth import smoothed_poses

    odoms = np.array([odom(0.0, 0.0, 0.05 * k) for k in range(1, 151)])
    path = smoothed_poses(pf.genealogy, odoms, 150)
    near_b = np.hypot(path[:, 0] - CHALLENGER_B[0], path[:, 1] - CHALLENGER_B[1]) < 0.3
    near_a = np.hypot(path[:, 0] - CHALLENGER_A[0], path[:, 1] - CHALLENGER_A[1]) < 0.3
    assert near_a[:79].all() and near_b[switched[0] :].all()


def test_a_scan_that_fits_nowhere_starts_a_challenger_that_never_takes_over(
    room_pm: PreparedMap,
) -> None:
    poses, health, _ = challenger_run(room_pm, kidnap=False)
    assert not any(h.switched for h in health)
    # w_fast falls below half of w_slow some 23 updates into the drop
    assert any(h.n_challenger > 0 for h in health[100:112])
    assert all(h.challenger_score < 2.5 for h in health if np.isfinite(h.challenger_score))
    assert health[-1].n_challenger == 0  # dropped once the fit was back
    assert np.hypot(*(poses[-1, :2] - np.array(CHALLENGER_A))) < 0.3


def test_a_tracker_that_still_fits_the_walls_is_not_replaced(room_pm: PreparedMap) -> None:
    # With switch_max_agreement tiny, any scan agreement of the tracker counts as a good fit.
    _, health, _ = challenger_run(room_pm, kidnap=True, switch_max_agreement=1e-9)
    assert not any(h.switched for h in health)
    # The challenger out-scored the tracker as in the kidnapping above; only the gate held.
    scores = np.array([h.challenger_score for h in health[80:]])
    assert np.nanmax(scores) > 2.5 and any(h.n_challenger > 0 for h in health[80:])


def test_a_challenger_that_fits_the_walls_no_better_is_not_taken(room_pm: PreparedMap) -> None:
    _, health, _ = challenger_run(room_pm, kidnap=True, switch_agreement_gap=0.99)
    assert not any(h.switched for h in health)
    ch = np.array([h.challenger_agreement for h in health[80:]])
    tr = np.array([h.scan_agreement for h in health[80:]])
    # The gap the default (0.1) asks for is there: the challenger fits B's scans, the tracker
    # at A does not.
    assert np.nanmedian(ch) - np.nanmedian(tr) > 0.3


def test_the_challenger_run_repeats_bit_for_bit(room_pm: PreparedMap) -> None:
    a, _, _ = challenger_run(room_pm, kidnap=True, seed=3)
    b, _, _ = challenger_run(room_pm, kidnap=True, seed=3)
    assert a.tobytes() == b.tobytes()


# Real-log smoke test ---------------------------------------------------------------------------

SMOKE_SCANS = 200
SMOKE_SEED = 0
# No reference pose: the logs have no ground truth. With hypothesis keeping the default filter
# keeps the aliased corridor basins alive until the scans separate them, and on the whole log
# settles on one trajectory for every seed (session 4: all 20 seeds within 0.06 m of each
# other, ending near (39.9, 41.5); seed 0 converges at scan 103). The smoke test checks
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
    from mcl.metrics import odometry_jumps_m

    sm = smoke_run.smoothed_pose
    assert sm is not None and sm.shape == smoke_run.pose.shape and np.isfinite(sm).all()
    odom = np.ascontiguousarray(robotdata1.scans.odom[:SMOKE_SCANS], dtype=np.float64)
    jumps = odometry_jumps_m(np.ascontiguousarray(sm), odom)
    ci = smoke_run.converged_index
    assert ci >= 0 and float(jumps[ci + 1 :].max()) <= 0.5
    assert float(np.hypot(*(sm[-1, :2] - smoke_run.pose[-1, :2]))) < 1.0


def test_adaptive_tempering_bounds_the_ess_drop(room_pm: PreparedMap) -> None:
    """A peaked likelihood may shrink the ESS by at most the configured ratio per scan."""
    cfg = FilterConfig(adaptive_tempering_ess_ratio=0.8, n_particles=1000, kld=FIXED)
    pf = make_filter(room_pm, XSensor(50.0), random_particles(room_pm, 1000, uniform=True), cfg)
    pf.update(Control(odom(0.0), odom(0.0)), room_scan())
    h = pf.last_health
    assert h is not None and 0.0 < h.tempering_scale < 1.0
    assert h.ess == pytest.approx(0.8 * 1000, rel=1e-3)
    plain = make_filter(
        room_pm, XSensor(50.0), random_particles(room_pm, 1000, uniform=True),
        FilterConfig(adaptive_tempering_ess_ratio=None, n_particles=1000, kld=FIXED),
    )  # fmt: skip
    plain.update(Control(odom(0.0), odom(0.0)), room_scan())
    assert plain.last_health is not None and plain.last_health.ess < 0.5 * 1000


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
