"""Pose estimator: circular weighted mean, covariance, heaviest cluster, convergence flag."""

from __future__ import annotations

import math

import numpy as np
import pytest

from mcl.estimation.estimate import (
    Estimate,
    EstimatorParams,
    cluster_labels,
    estimate_pose,
    estimate_pose_labelled,
    weighted_mean_cov,
)


def ang_diff(a: float, b: float) -> float:
    return float((a - b + math.pi) % (2 * math.pi) - math.pi)


def test_heading_mean_across_the_seam() -> None:
    """179 deg and -179 deg average to 180 deg, not 0."""
    x = np.array([1.0, 3.0])
    y = np.array([2.0, 2.0])
    th = np.radians([179.0, -179.0])
    w = np.array([0.5, 0.5])
    mean, cov, sw = weighted_mean_cov(x, y, th, w, np.ones(2, dtype=np.bool_))
    assert sw == pytest.approx(1.0)
    assert abs(mean[2]) == pytest.approx(math.pi, abs=1e-9)
    np.testing.assert_allclose(mean[:2], [2.0, 2.0])
    # Heading deviations are +-1 deg around 180, not +-179 deg around 0.
    assert cov[2, 2] == pytest.approx(math.radians(1.0) ** 2, rel=1e-9)
    assert cov[0, 0] == pytest.approx(1.0) and cov[1, 1] == pytest.approx(0.0, abs=1e-12)
    # Estimator on the same cloud (one cluster across the seam).
    est = estimate_pose(x, y, th, w, EstimatorParams(cell_m=5.0))
    assert est.n_clusters == 1 and abs(est.pose[2]) == pytest.approx(math.pi, abs=1e-9)


def test_weighted_mean_uses_the_weights_and_mask() -> None:
    x = np.array([0.0, 10.0, 100.0])
    y = np.array([0.0, 0.0, 100.0])
    th = np.array([0.0, math.pi / 2, 3.0])
    w = np.array([3.0, 1.0, 50.0])
    mask = np.array([True, True, False])
    mean, cov, sw = weighted_mean_cov(x, y, th, w, mask)
    assert sw == pytest.approx(4.0)
    assert mean[0] == pytest.approx(2.5) and mean[1] == 0.0
    assert mean[2] == pytest.approx(math.atan2(1.0, 3.0))
    assert cov[0, 0] == pytest.approx(0.75 * 2.5**2 + 0.25 * 7.5**2)
    np.testing.assert_allclose(cov, cov.T)
    mean0, cov0, sw0 = weighted_mean_cov(x, y, th, w, np.zeros(3, dtype=np.bool_))
    assert sw0 == 0.0 and not mean0.any() and not cov0.any()


def test_covariance_of_a_known_gaussian() -> None:
    rng = np.random.default_rng(42)
    n = 200_000
    mu = np.array([12.0, -4.0, 3.0])  # heading near the seam
    a = np.array([[0.3, 0.0, 0.0], [0.1, 0.2, 0.0], [0.02, -0.01, 0.08]])
    cov = a @ a.T
    d = rng.multivariate_normal(np.zeros(3), cov, size=n)
    x, y = mu[0] + d[:, 0], mu[1] + d[:, 1]
    th = (mu[2] + d[:, 2] + math.pi) % (2 * math.pi) - math.pi
    w = np.full(n, 1.0 / n)
    mean, c, _ = weighted_mean_cov(x, y, th, w, np.ones(n, dtype=np.bool_))
    se = np.sqrt(np.diag(cov) / n)
    assert abs(mean[0] - mu[0]) < 5 * se[0] and abs(mean[1] - mu[1]) < 5 * se[1]
    assert abs(ang_diff(mean[2], mu[2])) < 5 * se[2] + 1e-4  # circular mean bias ~ var^2
    np.testing.assert_allclose(c, cov, atol=0.02 * float(np.max(np.diag(cov))))
    est = estimate_pose(x, y, th, w, EstimatorParams())
    np.testing.assert_allclose(est.mean_cov, c)
    assert est.n_clusters == 1 and est.cluster_weight == pytest.approx(1.0)
    np.testing.assert_allclose(est.cov, c, atol=1e-12)


def two_modes(weight_a: float, n: int = 20_000) -> tuple[np.ndarray, ...]:
    """Return (x, y, theta, w): modes A = (2, 3, 0.5) and B = (8, 3, -2.0), share weight_a at A."""
    rng = np.random.default_rng(7)
    na = n // 2
    x = np.concatenate([rng.normal(2.0, 0.1, na), rng.normal(8.0, 0.1, n - na)])
    y = rng.normal(3.0, 0.1, n)
    th = np.concatenate([rng.normal(0.5, 0.05, na), rng.normal(-2.0, 0.05, n - na)])
    w = np.concatenate([np.full(na, weight_a / na), np.full(n - na, (1 - weight_a) / (n - na))])
    return x, y, th, w


@pytest.mark.parametrize("weight_a", [0.6, 0.3])
def test_two_modes_report_the_heavier(weight_a: float) -> None:
    x, y, th, w = two_modes(weight_a)
    est = estimate_pose(x, y, th, w, EstimatorParams())
    heavy = np.array([2.0, 3.0, 0.5]) if weight_a > 0.5 else np.array([8.0, 3.0, -2.0])
    assert est.n_clusters == 2
    assert est.cluster_weight == pytest.approx(max(weight_a, 1 - weight_a), abs=1e-9)
    assert np.hypot(*(est.pose[:2] - heavy[:2])) < 0.05
    assert abs(ang_diff(est.pose[2], heavy[2])) < 0.01
    # The all-particle mean lies between the modes.
    assert est.mean_pose[0] == pytest.approx(2.0 * weight_a + 8.0 * (1 - weight_a), abs=0.05)
    assert not est.converged  # the heaviest cluster holds < 0.8 of the weight
    assert est.spread_m < 0.2


def test_cluster_labels_wrap_heading_and_split_far_cells() -> None:
    x = np.array([0.0, 0.1, 0.05, 5.0])
    y = np.zeros(4)
    th = np.radians([179.0, -179.0, 178.0, 0.0])
    labels, n = cluster_labels(x, y, th, 0.5, math.radians(30.0))
    assert n == 2
    assert labels[0] == labels[1] == labels[2] != labels[3]


@pytest.mark.parametrize(
    ("sd_m", "share_a", "want"),
    [(0.1, 1.0, True), (0.1, 0.9, True), (0.1, 0.7, False), (1.0, 1.0, False)],
)
def test_converged_flag(sd_m: float, share_a: float, want: bool) -> None:
    """Converged: heaviest cluster >= 0.8 of the weight and spread <= 0.5 m."""
    rng = np.random.default_rng(3)
    n = 20_000
    na = int(n * 0.5)
    x = np.concatenate([rng.normal(0.0, sd_m, na), rng.normal(30.0, 0.1, n - na)])
    y = np.concatenate([rng.normal(0.0, sd_m, na), rng.normal(0.0, 0.1, n - na)])
    th = rng.normal(0.0, 0.05, n)
    w = np.concatenate([np.full(na, share_a / na), np.full(n - na, (1 - share_a) / (n - na))])
    est = estimate_pose(x, y, th, w, EstimatorParams())
    assert isinstance(est, Estimate)
    assert est.converged is want
    if share_a == 1.0:
        assert est.spread_m == pytest.approx(sd_m, rel=0.05)


def test_unnormalized_weights() -> None:
    x, y, th, w = two_modes(0.6)
    a = estimate_pose(x, y, th, w, EstimatorParams())
    b = estimate_pose(x, y, th, 7.0 * w, EstimatorParams())
    np.testing.assert_allclose(a.pose, b.pose)
    assert a.cluster_weight == pytest.approx(b.cluster_weight)


def test_labelled_estimate_returns_the_clusters_it_used() -> None:
    """estimate_pose_labelled hands out cluster_labels' labels (the resampler reuses them)."""
    x, y, th, w = two_modes(0.6)
    est, labels, n = estimate_pose_labelled(x, y, th, w, EstimatorParams())
    want, want_n = cluster_labels(x, y, th, EstimatorParams().cell_m, EstimatorParams().cell_rad)
    assert n == want_n == est.n_clusters == 2
    np.testing.assert_array_equal(labels, want)
    plain = estimate_pose(x, y, th, w, EstimatorParams())
    assert plain.pose.tobytes() == est.pose.tobytes()
    assert plain.mean_cov.tobytes() == est.mean_cov.tobytes()


def test_weighted_mean_cov_is_the_same_at_any_thread_count() -> None:
    """The same bits with 1 and 2 Numba threads."""
    import numba

    rng = np.random.default_rng(11)
    n = 50_001
    x, y = rng.normal(3.0, 2.0, n), rng.normal(-1.0, 0.5, n)
    th = rng.uniform(-math.pi, math.pi, n)
    w = rng.uniform(0.0, 1.0, n)
    mask = rng.uniform(size=n) < 0.7
    before = numba.get_num_threads()
    out = []
    try:
        for t in (1, min(2, numba.config.NUMBA_NUM_THREADS)):
            numba.set_num_threads(t)
            mean, cov, sw = weighted_mean_cov(x, y, th, w, mask)
            out.append(mean.tobytes() + cov.tobytes() + np.float64(sw).tobytes())
    finally:
        numba.set_num_threads(before)
    assert out[0] == out[1]
