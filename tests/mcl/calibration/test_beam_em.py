"""EM for the beam model (Thrun Table 6.2) on data drawn from a known mixture.

EM recovers the mixture (including the truncated components near 0 and the exact max-range
point mass), its log-likelihood never falls and agrees with mcl.sensors.beam.beam_probability.
"""

from __future__ import annotations

import math

import numba
import numpy as np
import pytest

from mcl.calibration.beam_em import beam_log_likelihood, beam_responsibilities, fit_beam_model
from mcl.calibration.beam_mixture import BeamIntrinsics, sample_beam_model
from mcl.sensors.beam import BeamModelParams, beam_probability
from tests.mcl.calibration._data import TRUE, Z_MAX_M, draw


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
    """Below z_max the density is mcl.sensors.beam.beam_probability's; at z_max the point mass."""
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


def test_bad_inputs() -> None:
    with pytest.raises(ValueError, match="same size"):
        fit_beam_model(np.ones(3), np.ones(4), Z_MAX_M)
    with pytest.raises(ValueError, match="no measurements"):
        fit_beam_model(np.zeros(0), np.zeros(0), Z_MAX_M)
    with pytest.raises(ValueError, match=">= 0"):
        fit_beam_model(np.array([-1.0]), np.array([1.0]), Z_MAX_M)


def test_invalid_readings_are_skipped(mixture: tuple[np.ndarray, np.ndarray]) -> None:
    """NaN readings: the fit, log-likelihood and responsibilities of the data without them."""
    z, zs = mixture[0][:5000], mixture[1][:5000]
    bad = np.zeros(z.shape[0], dtype=bool)
    bad[::13] = True
    bad[100:160] = True
    z_nan = z.copy()
    z_nan[bad] = np.nan
    zs_nan = zs.copy()
    zs_nan[bad[::-1] & bad] = np.nan  # an invalid reading's expected range is not looked at
    got = fit_beam_model(z_nan, zs_nan, Z_MAX_M, max_iterations=20)
    want = fit_beam_model(z[~bad], zs[~bad], Z_MAX_M, max_iterations=20)
    assert got.params == want.params and got.n_measurements == int((~bad).sum())
    np.testing.assert_array_equal(got.log_likelihood, want.log_likelihood)
    assert got.n_max_readings == want.n_max_readings
    ll = beam_log_likelihood(z_nan, zs_nan, TRUE, Z_MAX_M)
    assert ll == beam_log_likelihood(z[~bad], zs[~bad], TRUE, Z_MAX_M)
    e = beam_responsibilities(z_nan, zs_nan, TRUE, Z_MAX_M)
    assert e.shape == (z.shape[0], 4) and np.isfinite(e).all()
    np.testing.assert_array_equal(e[bad], 0.0)
    np.testing.assert_array_equal(e[~bad], beam_responsibilities(z[~bad], zs[~bad], TRUE, Z_MAX_M))
    with pytest.raises(ValueError, match="no measurements"):
        fit_beam_model(np.full(4, np.nan), np.ones(4), Z_MAX_M)
    with pytest.raises(ValueError, match="finite"):
        fit_beam_model(np.array([1.0, np.inf]), np.ones(2), Z_MAX_M)
