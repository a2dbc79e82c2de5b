"""Augmented MCL's challenger: it takes over after a kidnapping, not where the map is wrong.

A robot turns in place in the synthetic room; a stub likelihood peaks at the true position and
the scans (for the scan agreement) are exact ray casts.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from mcl.config import FilterConfig
from mcl.diagnostics.health import StepHealth
from mcl.filter import ParticleFilter
from mcl.initialization import init_gaussian
from mcl.localize import PreparedMap, prepare_map
from mcl.particles import Particles
from mcl.recovery.augmented import AugmentedParams
from mcl.resampling.hypotheses import HypothesisParams
from mcl.types import Control, OccupancyGrid, Scan
from tests.mcl._filter_stubs import FIXED, ConstSensor, make_filter, odom
from tests.mcl.conftest import ROOM_GEOMETRY, ROOM_LASER_OFFSET, room_grid


@pytest.fixture(scope="module")
def room_pm(room: OccupancyGrid) -> PreparedMap:
    return prepare_map(room, FilterConfig())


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
    from mcl.geometry import laser_pose
    from mcl.raycast.registry import make_caster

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
    # offline estimate then moves the jump back to where the scans switch, mcl.offline.jumps).
    from mcl.offline.genealogy import smoothed_poses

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
