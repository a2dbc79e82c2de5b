"""The whole simulation: kidnapping fools odometry, seeds repeat, bad parameters are refused."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from mcl.geometry import compose
from mcl.sim.laser import LaserParams
from mcl.sim.obstacles import ObstacleParams
from mcl.sim.odometry import OdometryParams
from mcl.sim.simulate import SimulatedLog, SimulationParams, simulate
from tests.mcl.sim._data import sim, wean


def test_kidnap_teleports_the_truth_but_not_the_odometry() -> None:
    s = sim(8, 40.0, True, kidnap_at_s=20.0)
    assert s.kidnap_t_ns == 20 * 10**9 and s.kidnap_jump_m >= 10.0
    k = int(np.searchsorted(s.scan_t_ns, s.kidnap_t_ns))
    truth_step = np.hypot(*np.diff(s.truth_pose[:, :2], axis=0).T)
    odom_step = np.hypot(*np.diff(s.scan_odom[:, :2], axis=0).T)
    assert truth_step[k - 1] >= 9.0 and np.delete(truth_step, k - 1).max() < 0.1
    assert odom_step.max() < 0.1
    assert len(s.routes) == 2
    # Before the kidnapping, odometry and truth agree through the initial transform.
    mapped = compose(np.broadcast_to(s.odom_origin_in_map, s.scan_odom.shape), s.scan_odom)
    err = np.hypot(*(mapped[:, :2] - s.truth_pose[:, :2]).T)
    assert err[:k].max() < 1e-9 and err[k:].min() > 5.0


def test_same_seed_same_log() -> None:
    params = SimulationParams(duration_s=15.0, obstacles=ObstacleParams(enabled=True))
    a = simulate(wean(), params, np.random.default_rng(12))
    b = simulate(wean(), params, np.random.default_rng(12))
    c = simulate(wean(), params, np.random.default_rng(13))
    for f in dataclasses.fields(SimulatedLog):
        va, vb = getattr(a, f.name), getattr(b, f.name)
        if isinstance(va, np.ndarray):
            np.testing.assert_array_equal(va, vb)
    assert a.ranges_m.tobytes() == b.ranges_m.tobytes()
    assert not np.array_equal(a.truth_pose[:5], c.truth_pose[:5])


def test_bad_parameters_are_rejected() -> None:
    with pytest.raises(ValueError):
        SimulationParams(duration_s=10.0, kidnap_at_s=12.0)
    with pytest.raises(ValueError):
        LaserParams(p_short=0.6, p_max=0.3, p_rand=0.2)
    with pytest.raises(ValueError):
        OdometryParams().scaled(-1.0)
