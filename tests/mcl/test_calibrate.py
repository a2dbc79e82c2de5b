"""Calibration: EM for the beam model (Thrun Table 6.2) and ML of the odometry alphas.

Synthetic data drawn from known models, so the tests know the answer: EM recovers a known
mixture (including the truncated components near 0 and the exact max-range point mass), its
log-likelihood never falls and agrees with mcl.sensor.beam_probability; the alpha fit
recovers known alphas from motions drawn as mcl.motion's sampler draws them, and is exactly
zero on noise-free motion.
"""

from __future__ import annotations

import dataclasses
import math

import numba
import numpy as np
import pytest

from mcl.calibrate import (
    BeamIntrinsics,
    beam_log_likelihood,
    beam_responsibilities,
    fit_beam_model,
    fit_motion_alphas,
    model_slice,
    motion_residuals,
    motion_segments,
    sample_beam_model,
    sample_motion_residuals,
)
from mcl.motion import OdometryMotionParams, compose_delta, odometry_delta, sample_odometry_motion
from mcl.sensor import BeamModelParams, beam_probability

Z_MAX_M = 8.0
TRUE = BeamIntrinsics(
    z_hit=0.6, z_short=0.15, z_max=0.05, z_rand=0.2, sigma_hit_m=0.15, lambda_short_per_m=0.8
)


def draw(params: BeamIntrinsics, n: int, seed: int, lo: float = 0.3) -> tuple[np.ndarray, ...]:
    rng = np.random.Generator(np.random.PCG64(seed))
    zstar = rng.uniform(lo, Z_MAX_M, n)
    return sample_beam_model(zstar, params, Z_MAX_M, rng), zstar


@pytest.fixture(scope="module")
def mixture() -> tuple[np.ndarray, np.ndarray]:
    z, zs = draw(TRUE, 60_000, seed=11)
    return z, zs


def test_em_recovers_a_known_mixture(mixture: tuple[np.ndarray, np.ndarray]) -> None:
    z, zs = mixture
    fit = fit_beam_model(z, zs, Z_MAX_M)  # starts from the shipped defaults
    p = fit.params
    assert fit.converged and fit.iterations < 100
    np.testing.assert_allclose(p.weights(), TRUE.weights(), atol=0.01)
    assert p.sigma_hit_m == pytest.approx(TRUE.sigma_hit_m, rel=0.03)
    assert p.lambda_short_per_m == pytest.approx(TRUE.lambda_short_per_m, rel=0.1)
    # The fit explains the data at least as well as the truth (it is the ML estimate).
    assert fit.log_likelihood[-1] >= beam_log_likelihood(z, zs, TRUE, Z_MAX_M) - 1e-6


def test_em_log_likelihood_never_decreases(mixture: tuple[np.ndarray, np.ndarray]) -> None:
    z, zs = mixture
    start = BeamIntrinsics(0.25, 0.25, 0.25, 0.25, 2.0, 0.05)
    fit = fit_beam_model(z, zs, Z_MAX_M, start)
    ll = fit.log_likelihood
    assert ll.shape == (fit.iterations + 1,)
    assert np.all(np.diff(ll) >= -1e-9 * np.abs(ll[1:]))
    assert ll[-1] > ll[0] + 1000.0


def test_max_readings_are_the_point_mass_exactly(mixture: tuple[np.ndarray, np.ndarray]) -> None:
    z, zs = mixture
    fit = fit_beam_model(z, zs, Z_MAX_M)
    n_max = int(np.count_nonzero(z >= Z_MAX_M))
    assert fit.n_max_readings == n_max
    assert fit.params.z_max == pytest.approx(n_max / z.size, abs=1e-12)
    resp = beam_responsibilities(z, zs, fit.params, Z_MAX_M)
    np.testing.assert_allclose(resp.sum(axis=1), 1.0, atol=1e-12)
    at_max = z >= Z_MAX_M
    np.testing.assert_array_equal(resp[at_max], np.tile([0.0, 0.0, 1.0, 0.0], (n_max, 1)))
    assert np.all(resp[~at_max, 2] == 0.0)


def test_only_max_readings() -> None:
    z = np.full(100, Z_MAX_M)
    fit = fit_beam_model(z, np.linspace(1.0, 7.0, 100), Z_MAX_M)
    assert fit.params.weights() == (0.0, 0.0, 1.0, 0.0)
    assert fit.log_likelihood[-1] == 0.0


def test_log_likelihood_is_the_filter_models() -> None:
    """Below z_max the density is mcl.sensor.beam_probability's; at z_max the point mass."""
    z, zs = draw(TRUE, 5000, seed=3)
    bp = BeamModelParams(
        z_hit=TRUE.z_hit, z_short=TRUE.z_short, z_max=TRUE.z_max, z_rand=TRUE.z_rand,
        sigma_hit_m=TRUE.sigma_hit_m, sigma_hit_global_m=TRUE.sigma_hit_m,
        lambda_short_per_m=TRUE.lambda_short_per_m,
    )  # fmt: skip
    below = z < Z_MAX_M
    expected = np.log(beam_probability(z[below], zs[below], bp, Z_MAX_M)).sum()
    expected += (~below).sum() * math.log(TRUE.z_max)
    assert beam_log_likelihood(z, zs, TRUE, Z_MAX_M) == pytest.approx(expected, rel=1e-12)


def test_truncated_components_near_zero() -> None:
    """Short expected ranges: the renormalized Gaussian and exponential are fit exactly.

    With z* in [0.05, 1] m, sigma 0.3 m and lambda 0.5 1/m the truncations are strong: the
    closed forms of Table 6.2, even at the true responsibilities, give sigma 7% low and lambda
    eight times too large.
    """
    true = BeamIntrinsics(0.7, 0.2, 0.02, 0.08, 0.3, 0.5)
    rng = np.random.Generator(np.random.PCG64(5))
    zs = rng.uniform(0.05, 1.0, 60_000)
    z = sample_beam_model(zs, true, Z_MAX_M, rng)
    p = fit_beam_model(z, zs, Z_MAX_M).params
    assert p.sigma_hit_m == pytest.approx(true.sigma_hit_m, rel=0.03)
    np.testing.assert_allclose(p.weights(), true.weights(), atol=0.02)
    assert p.lambda_short_per_m == pytest.approx(true.lambda_short_per_m, rel=0.25)


def test_em_is_deterministic_across_thread_counts(mixture: tuple[np.ndarray, np.ndarray]) -> None:
    z, zs = mixture
    a = fit_beam_model(z[:20_000], zs[:20_000], Z_MAX_M)
    threads = numba.get_num_threads()
    numba.set_num_threads(1)
    try:
        b = fit_beam_model(z[:20_000], zs[:20_000], Z_MAX_M)
    finally:
        numba.set_num_threads(threads)
    assert a.params == b.params
    np.testing.assert_array_equal(a.log_likelihood, b.log_likelihood)


def test_sampler_draws_the_mixture() -> None:
    """Readings drawn at z* = 4 m follow the model's CDF (Kolmogorov-Smirnov distance)."""
    rng = np.random.Generator(np.random.PCG64(8))
    z = np.sort(sample_beam_model(np.full(40_000, 4.0), TRUE, Z_MAX_M, rng))
    assert np.all((z >= 0) & (z <= Z_MAX_M))
    assert np.mean(z >= Z_MAX_M) == pytest.approx(TRUE.z_max, abs=0.005)
    step = 0.001
    grid = np.arange(0.0, Z_MAX_M, step) + step / 2
    sl = model_slice(TRUE, Z_MAX_M, 4.0, grid)
    cdf_model = np.cumsum(sl.total) * step  # at the grid cells' upper edges
    cdf_data = np.searchsorted(z, grid + step / 2, side="left") / z.size  # z < edge
    assert np.abs(cdf_model - cdf_data).max() < 0.01


def test_model_slice_integrates_to_one() -> None:
    grid = np.arange(0.0, Z_MAX_M, 0.001) + 0.0005
    sl = model_slice(TRUE, Z_MAX_M, 4.0, grid)
    assert sl.total.sum() * 0.001 + sl.max_mass == pytest.approx(1.0, abs=1e-4)
    z, zs = draw(TRUE, 20_000, seed=9)
    sl = model_slice(TRUE, Z_MAX_M, 4.0, grid, z, zs)
    assert sl.n_readings == int(np.sum(np.abs(zs - 4.0) <= sl.half_width_m))
    edges = np.linspace(0.0, Z_MAX_M, 81)
    assert sl.histogram(edges).sum() * 0.1 + sl.max_fraction == pytest.approx(1.0)


def test_bad_inputs() -> None:
    with pytest.raises(ValueError, match="same size"):
        fit_beam_model(np.ones(3), np.ones(4), Z_MAX_M)
    with pytest.raises(ValueError, match="no measurements"):
        fit_beam_model(np.zeros(0), np.zeros(0), Z_MAX_M)
    with pytest.raises(ValueError, match=">= 0"):
        fit_beam_model(np.array([-1.0]), np.array([1.0]), Z_MAX_M)


# ---------------------------------------------------------------------------------------------
# Odometry alphas
# ---------------------------------------------------------------------------------------------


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
    """Motions drawn by mcl.motion.sample_odometry_motion itself (one particle per segment)."""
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
