"""ML of the odometry alphas (Thrun Table 5.6) from motions drawn with known alphas.

The fit recovers known alphas from motions drawn as mcl.motion's sampler draws them, is exactly
zero on noise-free motion, and leaves out residuals of an estimate that jumped.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from mcl.calibration.motion_alphas import (
    fit_motion_alphas,
    motion_residuals,
    motion_segments,
    sample_motion_residuals,
)
from mcl.geometry import compose_delta, odometry_delta
from mcl.motion.odometry import OdometryMotionParams, sample_odometry_motion


def chain(start: np.ndarray, deltas: np.ndarray) -> np.ndarray:
    """Return (M + 1, 3) poses from ``start`` through rot1-trans-rot2 deltas (M, 3)."""
    out = np.empty((deltas.shape[0] + 1, 3))
    out[0] = start
    for k, (r1, t, r2) in enumerate(deltas):
        h = out[k, 2] + r1
        out[k + 1] = [out[k, 0] + t * math.cos(h), out[k, 1] + t * math.sin(h),
                      (h + r2 + math.pi) % (2 * math.pi) - math.pi]  # fmt: skip
    return out


@pytest.fixture(scope="module")
def odometry() -> np.ndarray:
    rng = np.random.Generator(np.random.PCG64(4))
    m = 4000
    d = np.stack([rng.normal(0, 0.3, m), rng.uniform(0.0, 0.4, m), rng.normal(0, 0.3, m)], 1)
    return chain(np.array([1.0, -2.0, 0.3]), d)


def true_trajectory(
    odom: np.ndarray, params: OdometryMotionParams, seed: int
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    a, b = motion_segments(odom, params=params)
    assert np.array_equal(a[1:], b[:-1])
    hat = sample_motion_residuals(odom, a, b, params, np.random.Generator(np.random.PCG64(seed)))
    pose = np.full_like(odom, np.nan)
    pose[np.concatenate([[a[0]], b])] = chain(np.array([10.0, 5.0, 1.0]), hat)
    return pose, a, b


def test_alpha_fit_recovers_known_alphas(odometry: np.ndarray) -> None:
    true = OdometryMotionParams(alpha1=0.05, alpha2=0.3, alpha3=0.02, alpha4=0.004)
    pose, a, b = true_trajectory(odometry, true, seed=1)
    fit = fit_motion_alphas(motion_residuals(odometry, pose, a, b), true)
    got = fit.params.as_array()
    np.testing.assert_allclose(got, true.as_array(), rtol=0.12)
    assert fit.n_segments == a.size
    # Splitting rot1 and rot2 (exact trajectories) fits them as well.
    split = motion_residuals(odometry, pose, a, b, bearing_min_trans_m=0.01)
    assert split.split.mean() > 0.9
    np.testing.assert_allclose(fit_motion_alphas(split).params.as_array(), true.as_array(),
                               rtol=0.12)  # fmt: skip


def test_alpha_fit_matches_the_filter_sampler(odometry: np.ndarray) -> None:
    """Motions drawn by mcl.motion.odometry.sample_odometry_motion (one particle per segment)."""
    true = OdometryMotionParams(alpha1=0.02, alpha2=0.1, alpha3=0.03, alpha4=0.002)
    a, b = motion_segments(odometry, params=true)
    rng = np.random.Generator(np.random.PCG64(2))
    pose = np.full_like(odometry, np.nan)
    pose[a[0]] = [3.0, 4.0, -1.0]
    for s, e in zip(a, b, strict=True):
        p = pose[s]
        nx, ny, nt = sample_odometry_motion(
            p[:1], p[1:2], p[2:3], odometry[s], odometry[e], true.as_array(),
            rng.standard_normal((1, 3)),
        )  # fmt: skip
        pose[e] = [nx[0], ny[0], nt[0]]
    got = fit_motion_alphas(motion_residuals(odometry, pose, a, b)).params.as_array()
    np.testing.assert_allclose(got, true.as_array(), rtol=0.12)


def test_noise_free_motion_gives_zero_alphas(odometry: np.ndarray) -> None:
    """A trajectory that is the odometry moved rigidly has no residuals: alphas are 0."""
    a, b = motion_segments(odometry)
    pose = np.empty_like(odometry)
    pose[0] = [20.0, 30.0, 2.0]
    for k in range(1, odometry.shape[0]):
        pose[k] = compose_delta(pose[k - 1], odometry[k - 1], odometry[k])
    res = motion_residuals(odometry, pose, a, b)
    assert np.abs(res.e_trans_m).max() < 1e-9
    fit = fit_motion_alphas(res)
    assert np.all(fit.params.as_array() < 1e-9)


def test_segments_follow_the_motion_gate() -> None:
    """Steps of 1.1 cm: the 2 cm gate lets every second scan through, as the filter does."""
    odom = np.zeros((11, 3))
    odom[:, 0] = 0.011 * np.arange(11)
    gate = OdometryMotionParams(update_min_d_m=0.02, update_min_a_rad=10.0)
    a, b = motion_segments(odom, params=gate)
    assert a.tolist() == [0, 2, 4, 6, 8] and b.tolist() == [2, 4, 6, 8, 10]
    valid = np.ones(11, dtype=bool)
    valid[5] = False  # a scan without a pose in the middle of a segment does not matter
    valid[6] = False  # ...one at a segment end drops both segments touching it
    a, b = motion_segments(odom, valid, gate)
    assert a.tolist() == [0, 2, 8] and b.tolist() == [2, 4, 10]
    assert odometry_delta(odom[0], odom[2])[1] == pytest.approx(0.022)


def test_outliers_are_left_out(odometry: np.ndarray) -> None:
    true = OdometryMotionParams(alpha1=0.05, alpha2=0.3, alpha3=0.02, alpha4=0.004)
    pose, a, b = true_trajectory(odometry, true, seed=6)
    res = motion_residuals(odometry, pose, a, b)
    bad = res.e_trans_m.copy()
    bad[::200] += 1.0  # an estimate that jumped by a metre, now and then
    jumped = dataclasses.replace(res, e_trans_m=bad)
    fit = fit_motion_alphas(jumped)
    assert fit.n_outliers_trans >= bad[::200].size
    assert fit.params.alpha3 == pytest.approx(true.alpha3, rel=0.15)
    raw = fit_motion_alphas(jumped, outlier_sigma=math.inf)
    assert raw.params.alpha3 > 3 * true.alpha3
