"""Errors against the truth on hand-made trajectories whose errors are known exactly."""

from __future__ import annotations

import math

import numpy as np
import pytest

from mcl.evaluation.interpolate import interpolate_poses
from mcl.evaluation.truth import first_settled_index, truth_metrics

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
