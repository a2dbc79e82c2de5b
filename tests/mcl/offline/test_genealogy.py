"""The particle genealogy: cluster parents, means, the traced ancestral path."""

from __future__ import annotations

import math

import numpy as np
import pytest

from mcl.offline.genealogy import (
    GenealogyStep,
    cluster_means,
    cluster_parents,
    final_candidates,
    smoothed_poses,
)


def test_cluster_means_weighted_with_circular_heading() -> None:
    x = np.array([0.0, 2.0, 10.0, 12.0])
    y = np.array([0.0, 0.0, 5.0, 5.0])
    th = np.radians([179.0, -179.0, 10.0, 30.0])
    w = np.array([0.25, 0.25, 0.1, 0.4])
    labels = np.array([0, 0, 1, 1])
    means, sw = cluster_means(x, y, th, w, labels, 2)
    np.testing.assert_allclose(sw, [0.5, 0.5])
    np.testing.assert_allclose(means[0, :2], [1.0, 0.0])
    assert abs(means[0, 2]) == pytest.approx(math.pi, abs=1e-9)  # not 0: across the seam
    np.testing.assert_allclose(means[1, :2], [11.6, 5.0])
    assert means[1, 2] == pytest.approx(math.atan2(
        0.1 * math.sin(math.radians(10)) + 0.4 * math.sin(math.radians(30)),
        0.1 * math.cos(math.radians(10)) + 0.4 * math.cos(math.radians(30)),
    ))  # fmt: skip


def test_cluster_means_of_underflowed_weights_are_unweighted() -> None:
    means, sw = cluster_means(
        np.array([1.0, 3.0]), np.zeros(2), np.zeros(2), np.zeros(2), np.array([0, 0]), 1
    )
    assert sw[0] == 0.0 and means[0, 0] == pytest.approx(2.0)


def test_cluster_parents_take_the_heaviest_ancestor_cluster() -> None:
    labels = np.array([0, 0, 0, 1, 1, 2, 2])
    anc = np.array([5, 5, 3, 3, -1, -1, -1])
    w = np.array([0.1, 0.1, 0.3, 0.2, 0.25, 0.02, 0.03])
    # cluster 0: ancestors 5 (0.2) vs 3 (0.3) -> 3; cluster 1: real ancestor 3 wins over
    # injected ones even though they weigh more; cluster 2: injected only -> -1.
    np.testing.assert_array_equal(cluster_parents(labels, anc, w, 3), [3, 3, -1])


@pytest.mark.parametrize("n_prev", [3, 5000])
def test_cluster_parents_dense_and_sparse_paths_agree(n_prev: int) -> None:
    """The dense table (few clusters) and the sort-based path (many) give the same parents."""
    rng = np.random.default_rng(4)
    n = 2000
    labels = rng.integers(0, 40, n)
    anc = rng.integers(-1, n_prev, n)
    w = rng.uniform(0.0, 1.0, n)
    got = cluster_parents(labels, anc, w, 40)
    for c in range(40):
        m = (labels == c) & (anc >= 0)
        if not m.any():
            assert got[c] == -1
            continue
        tot = np.bincount(anc[m], weights=w[m])
        assert got[c] == int(np.argmax(tot))


def step(scan: int, means: list[list[float]], weights: list[float], parents: list[int]) -> (
    GenealogyStep
):  # fmt: skip
    return GenealogyStep(
        scan, np.array(means, dtype=np.float64), np.array(weights, dtype=np.float64),
        np.array(parents, dtype=np.int64),
    )  # fmt: skip


def test_smoothed_path_follows_the_final_winner_back_without_jumps() -> None:
    """Two hypotheses 18 m apart trade the lead; the online estimate jumps, the path not."""
    a = [[1.0 * k, 0.0, 0.0] for k in range(6)]  # hypothesis A moves +1 m per scan
    b = [[1.0 * k + 18.0, 0.0, 0.0] for k in range(6)]
    lead = [0.6, 0.4, 0.7, 0.3, 0.6, 0.2]  # A's weight: the lead flips every scan
    steps = []
    for k in range(6):
        # The cluster order changes from step to step; parents point at the right one.
        if k % 2 == 0:
            steps.append(step(k, [a[k], b[k]], [lead[k], 1 - lead[k]], [1, 0] if k else [-1, -1]))
        else:
            steps.append(step(k, [b[k], a[k]], [1 - lead[k], lead[k]], [1, 0]))
    odom = np.array([[1.0 * k, 0.0, 0.0] for k in range(6)])
    path = smoothed_poses(steps, odom, 6)  # final winner: B (weight 0.8)
    np.testing.assert_allclose(path[:, 0], [18.0, 19.0, 20.0, 21.0, 22.0, 23.0])
    path_a = smoothed_poses(steps, odom, 6, final_cluster=1)
    np.testing.assert_allclose(path_a[:, 0], [0.0, 1.0, 2.0, 3.0, 4.0, 5.0])
    np.testing.assert_array_equal(final_candidates(steps, 5), [0, 1])
    np.testing.assert_array_equal(final_candidates(steps, 1), [0])


def test_held_scans_follow_odometry_and_orphans_restart_at_the_heaviest() -> None:
    steps = [
        step(0, [[0.0, 0.0, 0.0], [50.0, 0.0, 0.0]], [0.9, 0.1], [-1, -1]),
        # scan 1 held (no update); scan 2: the only cluster was injected (no parent).
        step(2, [[30.0, 5.0, 0.5]], [1.0], [-1]),
    ]
    odom = np.array([[0.0, 0.0, 0.0], [0.5, 0.0, 0.0], [1.0, 0.0, 0.0], [1.0, 0.0, 0.0]])
    path = smoothed_poses(steps, odom, 4)
    np.testing.assert_allclose(path[0], [0.0, 0.0, 0.0])  # the heaviest of scan 0
    np.testing.assert_allclose(path[1], [0.5, 0.0, 0.0])  # moved by odometry
    np.testing.assert_allclose(path[2], [30.0, 5.0, 0.5])
    np.testing.assert_allclose(path[3], [30.0, 5.0, 0.5])  # held, no motion
    assert np.isnan(smoothed_poses([], odom, 4)).all()
