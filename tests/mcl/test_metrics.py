"""Accuracy metrics on hand-made trajectories whose errors are known exactly."""

from __future__ import annotations

import math

import numpy as np
import pytest

from mcl.metrics import (
    agreement_metrics,
    first_settled_index,
    interpolate_poses,
    median_pairwise_distance_m,
    odometry_jumps_m,
    truth_metrics,
)

S = 1_000_000_000  # ns per second


def _truth(n: int = 301, dt_s: float = 0.1) -> tuple[np.ndarray, np.ndarray]:
    """Return a truth trajectory: a slow arc, stamps every dt_s from 5 s (ns, (n, 3))."""
    t = 5 * S + np.arange(n, dtype=np.int64) * round(dt_s * S)
    s = np.arange(n) * dt_s
    pose = np.stack([10.0 + 0.4 * s, 20.0 + 0.1 * s, np.full(n, -3.1) + 0.05 * s], axis=1)
    pose[:, 2] = (pose[:, 2] + math.pi) % (2 * math.pi) - math.pi
    return t, pose


def test_offset_trajectory_has_that_ate_exactly() -> None:
    t, truth = _truth()
    est = truth.copy()
    est[:, 0] += 0.3
    est[:, 1] -= 0.4  # 0.5 m off... within the tolerance only when it is inclusive
    m = truth_metrics(t, est, t, truth, pos_tol_m=0.6)
    assert m.converged and m.time_to_converge_s == 0.0 and m.success
    assert m.ate_rmse_m == pytest.approx(0.5, abs=1e-12)
    np.testing.assert_allclose(m.position_error_m, 0.5, atol=1e-12)
    np.testing.assert_allclose(m.heading_error_rad, 0.0, atol=1e-12)
    # The same offset beyond the tolerance: never converged, no ATE, no success.
    far = truth_metrics(t, est, t, truth, pos_tol_m=0.45)
    assert not far.converged and far.ate_rmse_m is None and not far.success


def test_heading_error_wraps_around_pi() -> None:
    t, truth = _truth(3)
    truth[:, 2] = -math.pi + 0.01
    est = truth.copy()
    est[:, 2] = math.pi - 0.01
    m = truth_metrics(t, est, t, truth)
    np.testing.assert_allclose(m.heading_error_rad, 0.02, atol=1e-12)


def test_late_convergence_time_and_ate_after_it() -> None:
    t, truth = _truth()  # 30 s at 10 Hz
    est = truth.copy()
    lost = (t - t[0]) < 12 * S
    est[lost, 0] += 5.0
    est[~lost, 1] += 0.1
    m = truth_metrics(t, est, t, truth)
    assert m.converged and m.time_to_converge_s == pytest.approx(12.0, abs=1e-9)
    assert m.ate_rmse_m == pytest.approx(0.1, abs=1e-12)
    assert m.success and m.recovery_time_s is None
    assert m.t_s[0] == 0.0 and m.t_s[-1] == pytest.approx(30.0)


def test_convergence_tolerates_ten_percent_outliers_only() -> None:
    t, truth = _truth(200)
    est = truth.copy()
    est[::20, 0] += 3.0  # 5% of the poses off, from the start: still converged at 0
    m = truth_metrics(t, est, t, truth)
    assert m.time_to_converge_s == pytest.approx(0.1)  # pose 0 is an outlier: pose 1
    assert m.success
    est2 = truth.copy()
    est2[::5, 0] += 3.0  # 20% off everywhere: the rule can hold only near the end
    m2 = truth_metrics(t, est2, t, truth)
    assert m2.time_to_converge_s is not None and m2.time_to_converge_s > 15.0
    # The final pose off: not a success even when converged.
    est3 = truth.copy()
    est3[-1, 0] += 3.0
    m3 = truth_metrics(t, est3, t, truth)
    assert m3.converged and not m3.success


def test_kidnap_recovery_time() -> None:
    t, truth = _truth()  # 5 s .. 35 s
    est = truth.copy()
    rel = (t - t[0]) / S
    gone = (rel >= 20.0) & (rel < 27.0)
    est[gone, 0] += 10.0
    kid = int(t[0] + 20 * S)
    m = truth_metrics(t, est, t, truth, kidnap_t_ns=kid)
    assert m.time_to_converge_s == 0.0
    assert m.recovery_time_s == pytest.approx(7.0, abs=1e-9)
    assert m.kidnap_t_s == pytest.approx(20.0)
    assert m.ate_rmse_m == pytest.approx(0.0, abs=1e-12)  # the lost stretch is not counted
    assert m.success
    # Never recovered.
    est[rel >= 20.0, 0] += 10.0
    m2 = truth_metrics(t, est, t, truth, kidnap_t_ns=kid)
    assert m2.recovery_time_s is None and not m2.success and m2.converged
    # Without the kidnap time the late error is judged by the convergence rule instead.
    m3 = truth_metrics(t, est, t, truth)
    assert not m3.success


def test_truth_is_interpolated_to_estimate_stamps() -> None:
    t, truth = _truth(31, 1.0)  # 1 Hz truth; linear motion, heading crosses -pi
    half = t[:-1] + S // 2
    est, inside = interpolate_poses(t, truth, half)
    assert inside.all()
    m = truth_metrics(half, est, t, truth)
    np.testing.assert_allclose(m.position_error_m, 0.0, atol=1e-9)
    np.testing.assert_allclose(m.heading_error_rad, 0.0, atol=1e-9)
    # Halfway between headings -3.1 + ... that wrap: the shorter arc, not through 0.
    p, _ = interpolate_poses(
        np.array([0, 2 * S]), np.array([[0, 0, math.pi - 0.1], [0, 0, -math.pi + 0.1]]),
        np.array([S]),
    )  # fmt: skip
    assert abs(abs(p[0, 2]) - math.pi) < 1e-9
    # Estimates outside the truth's span are dropped; none inside is an error.
    early = np.concatenate([[t[0] - S], t])
    m2 = truth_metrics(early, np.vstack([truth[:1], truth]), t, truth)
    assert m2.n_poses == t.shape[0]
    with pytest.raises(ValueError, match="time span"):
        truth_metrics(t + 100 * S, truth, t, truth)


def test_first_settled_index() -> None:
    ok = np.array([0, 1, 0, 1, 1, 1, 1, 1, 1, 1, 1, 1], dtype=bool)
    assert first_settled_index(ok, 0.9) == 1  # 10 of the 11 from index 1
    assert first_settled_index(ok, 1.0) == 3
    assert first_settled_index(np.zeros(4, dtype=bool), 0.9) == -1
    assert first_settled_index(np.zeros(0, dtype=bool), 0.9) == -1


def test_median_pairwise_distance() -> None:
    t = np.arange(10, dtype=np.int64) * S
    base = np.zeros((10, 3))
    runs = []
    for dx in (0.0, 1.0, 3.0):
        p = base.copy()
        p[:, 0] = dx
        p[:5, 1] = 100.0 * dx  # far apart before 5 s
        runs.append((t, p))
    assert median_pairwise_distance_m(runs, 5 * S) == pytest.approx(2.0)  # pairs 1, 3, 2
    assert median_pairwise_distance_m(runs, 0) > 2.0
    # Only common stamps count; one run or no common stamp: NaN.
    odd = (t[::2] + 1, runs[1][1][::2])
    assert math.isnan(median_pairwise_distance_m([runs[0], odd], 0))
    assert math.isnan(median_pairwise_distance_m(runs[:1], 0))
    assert median_pairwise_distance_m([runs[0], (t[::2], runs[2][1][::2])], 5 * S) == 3.0


def test_agreement_summary_and_relocalization() -> None:
    n = 100
    t = np.arange(n, dtype=np.int64) * (S // 10)
    a = np.full(n, 0.95)
    a[40:60] = 0.3  # lost after a kidnap at 4 s, back at 6 s
    a[5] = np.nan
    jumps = np.zeros(n)
    jumps[40] = 7.0  # the kidnapping
    jumps[60] = 3.0  # the relocalization
    jumps[10] = 2.0  # before the last 80%: not counted
    kw = {"min_agreement": 0.85, "last_fraction": 0.8, "max_jump_m": 0.5}
    m = agreement_metrics(t, a, jumps, kidnap_t_ns=4 * S, **kw)
    assert m.n_evaluated == 99 and m.n_jumps == 0 and m.max_jump_m == 0.0
    assert m.scan_agreement_median_last == pytest.approx(0.95)
    assert m.localized and m.relocalized
    assert m.relocalization_time_s == pytest.approx(2.0)
    assert m.share_agreeing == pytest.approx(79 / 99)
    # Without the kidnap time both jumps count, and a jump means not localized.
    m1 = agreement_metrics(t, a, jumps, **kw)
    assert m1.n_jumps == 2 and m1.max_jump_m == 7.0 and not m1.localized
    assert m1.relocalized is None and m1.scan_agreement_median_last == pytest.approx(0.95)
    jumps[80] = 0.6  # a jump after the relocalization counts
    assert agreement_metrics(t, a, jumps, kidnap_t_ns=4 * S, **kw).n_jumps == 1
    a[60:] = 0.5
    m2 = agreement_metrics(t, a, jumps, kidnap_t_ns=4 * S, **kw)
    assert not m2.relocalized and m2.relocalization_time_s is None and not m2.localized


def test_odometry_jumps() -> None:
    odom = np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [2.0, 0.0, 0.0]])
    est = np.array([[5.0, 5.0, math.pi / 2], [5.0, 6.0, math.pi / 2], [5.0, 9.0, math.pi / 2]])
    np.testing.assert_allclose(odometry_jumps_m(est, odom), [0.0, 0.0, 2.0], atol=1e-12)
