"""Choosing the offline estimate's path: final candidates ranked by the configured score."""

from __future__ import annotations

from dataclasses import replace
from types import SimpleNamespace
from typing import Any

import numpy as np
import pytest

from mcl.config import FilterConfig
from mcl.geometry import compose_delta
from mcl.localize import prepare_map
from mcl.offline.best_path import best_smoothed_path, path_scorer
from mcl.offline.genealogy import GenealogyStep
from mcl.offline.smoothing import SmoothingParams
from mcl.offline.standing import first_moving_scan
from mcl.particles import Particles
from mcl.sensors.likelihood_field import LikelihoodFieldModel
from mcl.types import F64, Scan, ScanSequence
from tests.mcl.conftest import ROOM_GEOMETRY, room_grid

N_SCANS = 6


class PreferX:
    """Sensor stub: log-likelihood -|x - x0| per particle (prefers poses near x0)."""

    def __init__(self, x0: float) -> None:
        self.x0 = x0

    def log_likelihood(self, particles: Particles, scan: Scan, converged: bool = True) -> F64:
        out: F64 = -np.abs(particles.x - self.x0)
        return out

    def nats_per_measurement(self, scan: Scan) -> float:
        return 1.0


def scans() -> ScanSequence:
    return ScanSequence(
        t_ns=np.arange(N_SCANS, dtype=np.int64) * 100_000_000,
        odom=np.zeros((N_SCANS, 3)), laser_offset=np.zeros((N_SCANS, 3)),
        ranges_m=np.full((N_SCANS, 4), 1.0, dtype=np.float32), angle_min_rad=-0.5,
        angle_increment_rad=1.0 / 3.0, range_max_m=10.0,
    )  # fmt: skip


def fake_filter(sensor: Any, candidates: int = 24) -> Any:
    """Two lineages over every scan: cluster 0 at x = 0 (the heavier), cluster 1 at x = 5."""
    means = np.array([[0.0, 0.0, 0.0], [5.0, 1.0, 0.0]])
    weights = np.array([0.7, 0.3])
    steps = [
        GenealogyStep(k, means, weights, np.array([0, 1]) if k else np.array([-1, -1]))
        for k in range(N_SCANS)
    ]
    cfg = replace(FilterConfig(), smoothing=SmoothingParams(candidates=candidates))
    return SimpleNamespace(genealogy=steps, config=cfg, sensor=sensor)


def test_without_a_scorer_the_filters_own_model_ranks_the_paths() -> None:
    s = scans()
    path = best_smoothed_path(fake_filter(PreferX(5.0)), s, s.ranges_m.astype(float))
    np.testing.assert_array_equal(path[:, 0], 5.0)  # the lighter lineage explains the scans


def test_the_scorer_overrides_the_filters_model() -> None:
    s = scans()
    pf = fake_filter(PreferX(5.0))
    path = best_smoothed_path(pf, s, s.ranges_m.astype(float), PreferX(0.0))
    np.testing.assert_array_equal(path[:, 0], 0.0)
    np.testing.assert_array_equal(path[:, 1], 0.0)


def test_one_candidate_is_the_heaviest_final_cluster() -> None:
    s = scans()
    pf = fake_filter(PreferX(5.0), candidates=1)
    path = best_smoothed_path(pf, s, s.ranges_m.astype(float), PreferX(5.0))
    np.testing.assert_array_equal(path[:, 0], 0.0)


def test_path_scorer_is_a_sharp_untempered_end_point_model_or_the_filters() -> None:
    cfg = FilterConfig()
    pm = prepare_map(room_grid(), cfg)
    sensor = PreferX(0.0)
    lf = path_scorer(pm, cfg, sensor, ROOM_GEOMETRY)
    assert isinstance(lf, LikelihoodFieldModel)
    assert lf.params.sigma_hit_m == cfg.smoothing.sigma_hit_m == 0.1
    assert lf.params.tempering == 1.0
    assert lf.z_rand == pytest.approx(cfg.smoothing.z_rand)
    own = replace(cfg, smoothing=SmoothingParams(score="filter"))
    assert path_scorer(pm, own, sensor, ROOM_GEOMETRY) is sensor


@pytest.mark.parametrize(
    "kwargs",
    [{"candidates": 0}, {"score": "agreement"}, {"sigma_hit_m": 0.0}, {"z_rand": 1.0},
     {"n_beams_used": -1}],
)  # fmt: skip
def test_invalid_smoothing_settings_are_rejected(kwargs: dict[str, Any]) -> None:
    with pytest.raises(ValueError):
        SmoothingParams(**kwargs)


def room_drive_filter(score: str, refine: bool) -> tuple[Any, ScanSequence, F64]:
    """Two noisy copies of a drive through the room as the final lineages; (filter, scans,
    truth)."""
    from tests.mcl.offline.test_refine import case, perturbed

    truth, kw = case()
    n = truth.shape[0]
    copies = np.stack([perturbed(truth, 5), perturbed(truth, 6)])  # (2, N, 3)
    w = np.array([0.6, 0.4])
    root = np.array([-1, -1])
    steps = [GenealogyStep(k, copies[:, k].copy(), w, np.array([0, 1]) if k else root)
             for k in range(n)]  # fmt: skip
    cfg = replace(FilterConfig(), smoothing=SmoothingParams(score=score, refine=refine))
    s = ScanSequence(
        t_ns=np.arange(n, dtype=np.int64) * 100_000_000, odom=kw["odom"],
        laser_offset=kw["laser_offset"], ranges_m=kw["ranges_m"].astype(np.float32),
        angle_min_rad=ROOM_GEOMETRY.angle_min_rad,
        angle_increment_rad=ROOM_GEOMETRY.angle_increment_rad,
        range_max_m=ROOM_GEOMETRY.range_max_m,
    )  # fmt: skip
    return SimpleNamespace(genealogy=steps, config=cfg, sensor=PreferX(0.0)), s, truth


@pytest.mark.parametrize("score", ["refined", "end_point"])
def test_refined_candidates_lie_on_the_true_path(score: str) -> None:
    pf, s, truth = room_drive_filter(score, refine=True)
    pm = prepare_map(room_grid(), pf.config)
    scorer = path_scorer(pm, pf.config, pf.sensor, ROOM_GEOMETRY)
    path = best_smoothed_path(pf, s, s.ranges_m.astype(float), scorer, pm.agreement)
    assert np.max(np.hypot(*(path[:, :2] - truth[:, :2]).T)) < 0.01


def test_without_refinement_a_traced_copy_is_returned_as_it_is() -> None:
    pf, s, truth = room_drive_filter("end_point", refine=False)
    pm = prepare_map(room_grid(), pf.config)
    scorer = path_scorer(pm, pf.config, pf.sensor, ROOM_GEOMETRY)
    path = best_smoothed_path(pf, s, s.ranges_m.astype(float), scorer, pm.agreement)
    copies = [np.stack([st.means[c] for st in pf.genealogy]) for c in range(2)]
    m = first_moving_scan(s.odom, pf.config.motion)  # before it: the standing start
    assert 0 < m < len(s)
    assert any(np.array_equal(path[m:, :2], c[m:, :2]) for c in copies)
    for i in range(m):
        np.testing.assert_array_equal(path[i], compose_delta(path[m], s.odom[m], s.odom[i]))
    assert np.median(np.hypot(*(path[:, :2] - truth[:, :2]).T)) > 0.03


def test_the_refined_score_needs_refinement() -> None:
    with pytest.raises(ValueError, match="refine"):
        SmoothingParams(score="refined", refine=False)
