"""Importance weights: normalization, Kish's ESS, adaptive tempering, the posterior floor."""

from __future__ import annotations

import math

import numpy as np
import pytest

from mcl.resampling.weights import (
    adaptive_tempering,
    alive_mask,
    effective_sample_size,
    normalized_weights,
    posterior,
    tempered_ess,
)


def test_normalized_weights_and_ess() -> None:
    log_w = np.array([-1000.0, -1000.0 + math.log(3.0), -np.inf])
    w, log_z = normalized_weights(log_w)
    np.testing.assert_allclose(w, [0.25, 0.75, 0.0])
    assert log_z == pytest.approx(-1000.0 + math.log(4.0))
    assert effective_sample_size(np.full(8, 1 / 8)) == pytest.approx(8.0)
    assert effective_sample_size(np.array([1.0, 0.0, 0.0])) == pytest.approx(1.0)
    assert effective_sample_size(np.array([0.25, 0.75])) == pytest.approx(1 / (0.0625 + 0.5625))


def _ess_numpy(log_w: np.ndarray, ll: np.ndarray, scale: float) -> float:
    v = log_w + scale * ll
    e = np.exp(v - v.max())
    return float(e.sum() ** 2 / (e * e).sum())


def test_tempered_ess_matches_kish_and_is_thread_count_independent() -> None:
    """ESS of exp(log_w + s ll) is Kish's (sum w)^2 / sum w^2; same bits at 1 and 2 threads."""
    import numba

    rng = np.random.default_rng(5)
    n = 30_001
    log_w = rng.normal(0.0, 1.0, n)
    ll = rng.normal(-200.0, 30.0, n)
    before = numba.get_num_threads()
    out = []
    try:
        for t in (1, min(2, numba.config.NUMBA_NUM_THREADS)):
            numba.set_num_threads(t)
            out.append([tempered_ess(log_w, ll, s) for s in (0.0, 0.01, 0.3, 1.0)])
    finally:
        numba.set_num_threads(before)
    assert np.array(out[0]).tobytes() == np.array(out[1]).tobytes()
    for s, got in zip((0.0, 0.01, 0.3, 1.0), out[0], strict=True):
        assert got == pytest.approx(_ess_numpy(log_w, ll, s), rel=1e-9)
    assert tempered_ess(np.full(4, -np.inf), np.zeros(4), 1.0) == 0.0


def test_adaptive_tempering_keeps_the_ess_ratio() -> None:
    """The scale found keeps ESS >= ratio x ESS(prior); a flat likelihood is not tempered."""
    rng = np.random.default_rng(8)
    n = 10_000
    log_w = np.full(n, -math.log(n))
    assert adaptive_tempering(log_w, np.full(n, -50.0), 0.5) == 1.0
    ll = rng.normal(0.0, 40.0, n)
    s = adaptive_tempering(log_w, ll, 0.5)
    assert 1e-3 < s < 1.0
    base = _ess_numpy(log_w, ll, 0.0)
    assert _ess_numpy(log_w, ll, s) >= 0.5 * base
    assert _ess_numpy(log_w, ll, s * 1.01) < 0.5 * base  # the largest such scale, to bisection
    assert adaptive_tempering(log_w, ll * 1e6, 0.5) == 1e-3  # floor


def test_the_posterior_floors_dead_particles_and_keeps_the_living_normalized() -> None:
    log_w = np.log(np.full(4, 0.25))
    log_w[3] = -1e300  # a weight-0 particle
    ll = np.array([0.0, -np.inf, -1.0, 0.0])
    alive = alive_mask(log_w, ll)
    assert alive.tolist() == [True, False, True, False]
    out, scale = posterior(log_w, ll, alive, None)
    assert scale == 1.0
    np.testing.assert_array_equal(out[[1, 3]], -1e300)
    w = np.exp(out[alive])
    np.testing.assert_allclose(w.sum(), 1.0)
    np.testing.assert_allclose(w[0] / w[1], math.e)
