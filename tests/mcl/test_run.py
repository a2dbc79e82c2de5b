"""The shared run loop: one update per step, the callback after each, arrays of every signal."""

from __future__ import annotations

import numpy as np

from mcl.estimation.estimate import Estimate
from mcl.filter import ParticleFilter
from mcl.localize import prepare_map
from mcl.run import run_steps
from mcl.types import Scan
from tests.mcl._filter_stubs import PLAIN, XSensor, make_filter, room_scan
from tests.mcl.conftest import room_grid


def test_run_steps_records_every_step_and_calls_back_after_each() -> None:
    pm = prepare_map(room_grid(), PLAIN)
    pf = make_filter(pm, XSensor(1.0))
    s = 6
    odom = np.stack([np.array([0.1 * k, 0.0, 0.05 * k]) for k in range(s)])
    seen: list[int] = []
    scans: list[int] = []

    def scan_at(i: int) -> Scan:
        scans.append(i)
        return room_scan()

    def on_step(i: int, f: ParticleFilter, est: Estimate) -> None:
        assert f is pf and f.n_scans == i + 1
        seen.append(i)

    r = run_steps(pf, np.arange(s, dtype=np.int64) * 10, odom, scan_at, 9, on_step)
    assert seen == scans == list(range(s))
    assert r.pose.shape == (s, 3) and r.cov.shape == (s, 3, 3) and r.seed == 9
    assert r.updated.all() and np.isfinite(r.ess).all() and (r.compute_ms >= 0).all()
    assert r.recovery is not None and r.recovery.n_challenger.shape == (s,)
    np.testing.assert_array_equal(r.t_ns, np.arange(s) * 10)
    np.testing.assert_array_equal(r.n_particles, len(pf.particles))


def test_an_empty_sequence_gives_empty_arrays() -> None:
    pm = prepare_map(room_grid(), PLAIN)
    r = run_steps(make_filter(pm, XSensor(1.0)), np.zeros(0, np.int64), np.zeros((0, 3)),
                  lambda i: room_scan(), 0)  # fmt: skip
    assert r.pose.shape == (0, 3) and r.converged_index == -1
