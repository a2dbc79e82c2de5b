"""Keeping hypotheses (Milstein et al. 2002): light clusters survive, weighted exactly."""

from __future__ import annotations

import numpy as np
import pytest

from mcl.resampling.hypotheses import HypothesisParams, cluster_log_weights, keep_hypotheses
from mcl.resampling.resamplers import RESAMPLERS


def two_clusters(
    n_a: int = 900, n_b: int = 100, w_b: float = 1e-6
) -> tuple[np.ndarray, np.ndarray]:
    """Return (log weights, labels): cluster 0 holds 1 - w_b of the mass, cluster 1 w_b."""
    labels = np.r_[np.zeros(n_a, np.int64), np.ones(n_b, np.int64)]
    w = np.r_[np.full(n_a, (1 - w_b) / n_a), np.full(n_b, w_b / n_b)]
    return np.log(w), labels


def test_cluster_log_weights_match_direct_sums() -> None:
    rng = np.random.default_rng(3)
    log_w = rng.normal(0, 30, 500)  # spans far beyond float64's exp range
    labels = rng.integers(0, 7, 500)
    got = cluster_log_weights(log_w, labels, 8)
    for c in range(7):
        v = log_w[labels == c]
        assert got[c] == pytest.approx(np.logaddexp.reduce(v), rel=1e-12)
    assert got[7] == -np.inf  # an empty label


@pytest.mark.parametrize("name", sorted(RESAMPLERS))
def test_light_cluster_is_topped_up_with_its_exact_weight(name: str) -> None:
    log_w, labels = two_clusters()
    w = np.exp(log_w)
    rng = np.random.default_rng(0)
    ancestors = RESAMPLERS[name](w, 1000, rng)
    assert (labels[ancestors] == 1).sum() == 0  # proportional resampling loses cluster 1
    params = HypothesisParams(min_particles=50)
    idx, out = keep_hypotheses(ancestors, log_w, labels, 2, params, RESAMPLERS[name], rng)
    lab = labels[idx]
    assert (lab == 1).sum() == 50
    assert np.exp(out).sum() == pytest.approx(1.0, rel=1e-12)
    # cluster 1 keeps exactly its share of the mass, spread evenly over its particles
    assert np.exp(out[lab == 1]).sum() == pytest.approx(1e-6, rel=1e-9)
    assert np.ptp(out[lab == 1]) == 0.0
    assert np.array_equal(idx[:1000], ancestors)


def test_nothing_changes_when_every_kept_cluster_is_populated() -> None:
    log_w, labels = two_clusters(500, 500, 0.5)
    w = np.exp(log_w)
    rng = np.random.default_rng(1)
    ancestors = RESAMPLERS["systematic"](w, 1000, rng)
    idx, out = keep_hypotheses(
        ancestors, log_w, labels, 2, HypothesisParams(min_particles=100),
        RESAMPLERS["systematic"], rng,
    )  # fmt: skip
    assert np.array_equal(idx, ancestors)
    assert np.all(out == -np.log(1000))


def test_only_the_heaviest_k_within_the_deficit_are_kept() -> None:
    # five clusters, weights 0.9, 1e-3, 1e-4, 1e-5 and exp(-2000) (beyond the deficit)
    shares = np.array([0.9, 1e-3, 1e-4, 1e-5])
    labels = np.repeat(np.arange(5), 20)
    log_w = np.repeat(np.r_[np.log(shares), -2000.0], 20) - np.log(20)
    w = np.exp(log_w - log_w.max())
    w /= w.sum()
    rng = np.random.default_rng(2)
    ancestors = RESAMPLERS["systematic"](w, 200, rng)
    p = HypothesisParams(max_hypotheses=3, min_particles=30, max_deficit_nats=1000.0)
    idx, _ = keep_hypotheses(ancestors, log_w, labels, 5, p, RESAMPLERS["systematic"], rng)
    counts = np.bincount(labels[idx], minlength=5)
    assert counts[1] >= 30 and counts[2] >= 30  # the 2nd and 3rd heaviest are kept
    assert counts[3] == 0 and counts[4] == 0  # 4th is beyond K, 5th beyond the deficit
    p_all = HypothesisParams(max_hypotheses=5, min_particles=30, max_deficit_nats=1000.0)
    idx, _ = keep_hypotheses(ancestors, log_w, labels, 5, p_all, RESAMPLERS["systematic"], rng)
    counts = np.bincount(labels[idx], minlength=5)
    assert counts[3] >= 30 and counts[4] == 0


def test_the_heaviest_clusters_take_the_slots_in_weight_order() -> None:
    # Clusters 1-3 are light; with K = 2 only cluster 0 and the heaviest light one are kept.
    labels = np.repeat(np.arange(4), 10)
    shares = np.array([0.97, 1e-3, 2e-2, 9e-3])
    log_w = np.repeat(np.log(shares), 10) - np.log(10)
    rng = np.random.default_rng(3)
    ancestors = np.zeros(40, dtype=np.int64)  # every ancestor in cluster 0
    p = HypothesisParams(max_hypotheses=2, min_particles=5)
    idx, _ = keep_hypotheses(ancestors, log_w, labels, 4, p, RESAMPLERS["systematic"], rng)
    counts = np.bincount(labels[idx], minlength=4)
    assert counts[2] == 5 and counts[1] == 0 and counts[3] == 0


def test_the_kept_sample_estimates_the_same_posterior() -> None:
    # A weighted mean over the kept sample matches the pre-resampling weighted mean.
    rng = np.random.default_rng(5)
    n = 4000
    labels = np.repeat(np.arange(4), n // 4)
    x = labels * 10.0 + rng.normal(0, 1, n)
    log_w = np.log(np.repeat([0.97, 0.02, 0.009, 0.001], n // 4)) + rng.normal(0, 0.3, n)
    w = np.exp(log_w - log_w.max())
    w /= w.sum()
    truth = float((w * x).sum())
    ancestors = RESAMPLERS["systematic"](w, n, rng)
    idx, out = keep_hypotheses(
        ancestors, log_w, labels, 4, HypothesisParams(min_particles=200),
        RESAMPLERS["systematic"], rng,
    )  # fmt: skip
    assert float((np.exp(out) * x[idx]).sum()) == pytest.approx(truth, abs=0.05)
