"""The particle filter's update step: contracts checked with sensor stubs on the synthetic room.

Zero likelihood leaves the weights alone, the motion gate holds updates, the first scan updates,
resampling follows the policy and KLD-sampling, adaptive tempering bounds the ESS drop, and
augmented MCL's "mix" mode injects random particles holding their share.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from mcl.config import FilterConfig
from mcl.geometry import compose_delta
from mcl.localize import PreparedMap, prepare_map
from mcl.motion.odometry import OdometryMotionParams
from mcl.particles import Particles
from mcl.recovery.augmented import AugmentedParams
from mcl.resampling.hypotheses import HypothesisParams
from mcl.resampling.kld import KldParams
from mcl.types import Control, OccupancyGrid, Scan
from tests.mcl._filter_stubs import (
    FIXED,
    ConstSensor,
    DropSensor,
    XSensor,
    make_filter,
    odom,
    random_particles,
    room_scan,
)


@pytest.fixture(scope="module")
def room_pm(room: OccupancyGrid) -> PreparedMap:
    return prepare_map(room, FilterConfig())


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


def test_a_sudden_drop_in_fit_injects_random_particles_holding_their_share(
    room_pm: PreparedMap,
) -> None:
    aug = AugmentedParams(enabled=True, mode="mix", pool_particles=2000, start_when_converged=False)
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
    aug = AugmentedParams(enabled=True, mode="mix", pool_particles=2000, start_when_converged=True)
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


def test_a_scan_without_valid_readings_is_no_evidence(room_pm: PreparedMap) -> None:
    class Blind(ConstSensor):
        def nats_per_measurement(self, scan: Scan) -> float:
            return 0.0  # none of the beams it uses holds a valid reading

    p0 = random_particles(room_pm, 300)
    sensor = Blind(-1.0)
    pf = make_filter(room_pm, sensor, p0)
    scan = room_scan()
    pf.update(Control(odom(1.0), odom(1.0)), Scan(np.full_like(scan.ranges_m, np.nan), scan.offset))
    assert sensor.calls == 0
    assert pf.particles.log_w.tobytes() == p0.log_w.tobytes()
