"""Resamplers: index invariants (hypothesis), expected counts, per-scheme count bounds, helpers.

Every test is parametrized over ``mcl.resampling.resamplers.RESAMPLERS`` so that a newly registered
resampler is checked without editing this file. Per-scheme bounds (Douc, Cappe, Moulines 2005):
systematic counts lie in {floor(m w), ceil(m w)}; stratified counts within one of those;
residual keeps at least floor(m w) copies.
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from mcl.resampling.resamplers import RESAMPLERS, guarded_cumsum, inverse_cdf

NAMES = sorted(RESAMPLERS)
EPS = 1e-9  # slack on m * w for float rounding in floor/ceil bounds


@st.composite
def weight_vectors(draw: st.DrawFn) -> np.ndarray:
    """Normalized weight vectors of 1..60 entries, some exactly zero, spanning 12 decades."""
    n = draw(st.integers(1, 60))
    raw = draw(
        st.lists(st.one_of(st.just(0.0), st.floats(1e-12, 1.0)), min_size=n, max_size=n).filter(
            lambda v: sum(v) > 0
        )
    )
    w = np.asarray(raw, dtype=np.float64)
    return w / w.sum()


def counts_of(idx: np.ndarray, n: int) -> np.ndarray:
    """Return int64 (n,) how often each particle was drawn."""
    return np.bincount(idx, minlength=n)


def test_registry_is_not_empty() -> None:
    assert {"multinomial", "systematic", "stratified", "residual"} <= set(RESAMPLERS)


@pytest.mark.parametrize("name", NAMES)
@settings(max_examples=100, deadline=None)
@given(w=weight_vectors(), m=st.integers(1, 300), seed=st.integers(0, 2**32 - 1))
def test_indices_in_range_sorted_and_of_length_m(
    name: str, w: np.ndarray, m: int, seed: int
) -> None:
    idx = RESAMPLERS[name](w, m, np.random.default_rng(seed))
    assert idx.shape == (m,)
    assert np.issubdtype(idx.dtype, np.integer)
    assert idx.min() >= 0 and idx.max() < w.shape[0]
    assert (np.diff(idx) >= 0).all(), "ancestors must come in non-decreasing order"
    assert (w[idx] > 0).all(), "a zero-weight particle was drawn"


@settings(max_examples=100, deadline=None)
@given(w=weight_vectors(), m=st.integers(1, 300), seed=st.integers(0, 2**32 - 1))
def test_systematic_counts_within_floor_and_ceil(w: np.ndarray, m: int, seed: int) -> None:
    c = counts_of(RESAMPLERS["systematic"](w, m, np.random.default_rng(seed)), w.shape[0])
    mw = m * w
    assert (c >= np.floor(mw - EPS)).all() and (c <= np.ceil(mw + EPS)).all()


@settings(max_examples=100, deadline=None)
@given(w=weight_vectors(), m=st.integers(1, 300), seed=st.integers(0, 2**32 - 1))
def test_stratified_counts_within_one_of_floor_and_ceil(w: np.ndarray, m: int, seed: int) -> None:
    # An interval of length m w (in strata) contains >= floor(m w) - 1 whole strata and meets
    # at most ceil(m w) + 1 of them; each stratum holds exactly one uniform.
    c = counts_of(RESAMPLERS["stratified"](w, m, np.random.default_rng(seed)), w.shape[0])
    mw = m * w
    assert (c >= np.floor(mw - EPS) - 1).all() and (c <= np.ceil(mw + EPS) + 1).all()


@settings(max_examples=100, deadline=None)
@given(w=weight_vectors(), m=st.integers(1, 300), seed=st.integers(0, 2**32 - 1))
def test_residual_keeps_the_integer_parts(w: np.ndarray, m: int, seed: int) -> None:
    c = counts_of(RESAMPLERS["residual"](w, m, np.random.default_rng(seed)), w.shape[0])
    assert (c >= np.floor(m * w - EPS)).all()


@pytest.mark.parametrize("name", NAMES)
@pytest.mark.parametrize("n", [10, 37])
def test_expected_counts(name: str, n: int) -> None:
    """Mean count of particle i over R draws is m w_i (unbiasedness), within 5 binomial std."""
    rng = np.random.default_rng(12345)
    w = rng.dirichlet(np.full(n, 0.7))
    m, reps = 25, 4000
    total = np.zeros(n)
    for _ in range(reps):
        total += counts_of(RESAMPLERS[name](w, m, rng), n)
    mean = total / reps
    # Multinomial count ~ Binomial(m, w): the other schemes have no larger variance per particle;
    # systematic's count is floor or ceil, variance f (1 - f) with f = frac(m w); take the max.
    f = m * w - np.floor(m * w)
    var = np.maximum(m * w * (1 - w), f * (1 - f))
    tol = 5.0 * np.sqrt(var / reps) + 1e-12
    assert np.all(np.abs(mean - m * w) <= tol), np.max(np.abs(mean - m * w) / tol)
    assert total.sum() == m * reps


@pytest.mark.parametrize("name", ["systematic", "residual"])
@pytest.mark.parametrize("n", [1, 2, 3, 7, 10, 49, 100, 1000, 4097, 10_000])
def test_equal_weights_reproduce_the_set(name: str, n: int) -> None:
    rng = np.random.default_rng(n)
    for _ in range(5):
        idx = RESAMPLERS[name](np.full(n, 1.0 / n), n, rng)
        np.testing.assert_array_equal(idx, np.arange(n))


@pytest.mark.parametrize("name", ["systematic", "residual"])
@settings(max_examples=60, deadline=None)
@given(n=st.integers(1, 5000), seed=st.integers(0, 2**32 - 1))
def test_equal_weights_reproduce_the_set_any_n(name: str, n: int, seed: int) -> None:
    # residual: m * (1/n) / sum(1/n) rounds to just below 1.0 for many n (e.g. 1000, 10000),
    # floor() then keeps no copy and the residual step degenerates to multinomial.
    idx = RESAMPLERS[name](np.full(n, 1.0 / n), n, np.random.default_rng(seed))
    np.testing.assert_array_equal(idx, np.arange(n))


@pytest.mark.parametrize("name", NAMES)
@pytest.mark.parametrize(("n", "hot"), [(1, 0), (5, 0), (5, 4), (100, 57)])
def test_one_hot_weights(name: str, n: int, hot: int) -> None:
    w = np.zeros(n)
    w[hot] = 1.0
    idx = RESAMPLERS[name](w, 50, np.random.default_rng(3))
    np.testing.assert_array_equal(idx, np.full(50, hot))


@pytest.mark.parametrize("name", NAMES)
def test_rejects_bad_input(name: str) -> None:
    rng = np.random.default_rng(0)
    with pytest.raises(ValueError):
        RESAMPLERS[name](np.array([]), 3, rng)
    with pytest.raises(ValueError):
        RESAMPLERS[name](np.array([0.5, 0.5]), 0, rng)


@pytest.mark.parametrize("name", NAMES)
def test_same_seed_same_indices(name: str) -> None:
    w = np.random.default_rng(1).dirichlet(np.ones(200))
    a = RESAMPLERS[name](w, 500, np.random.default_rng(99))
    b = RESAMPLERS[name](w, 500, np.random.default_rng(99))
    np.testing.assert_array_equal(a, b)


# Helpers ---------------------------------------------------------------------------------------


def test_guarded_cumsum_ends_at_exactly_one() -> None:
    n = 1000
    w = np.full(n, (1.0 - 1e-12) / n)
    assert w.sum() != 1.0
    c = guarded_cumsum(w)
    assert c[-1] == 1.0
    assert (np.diff(c) >= 0).all() and c[0] > 0
    # Sums slightly above one as well.
    c2 = guarded_cumsum(np.full(n, (1.0 + 1e-12) / n))
    assert c2[-1] == 1.0 and (c2 <= 1.0).all()


@settings(max_examples=100, deadline=None)
@given(w=weight_vectors())
def test_guarded_cumsum_property(w: np.ndarray) -> None:
    c = guarded_cumsum(w * (1.0 - 1e-12))
    assert c[-1] == 1.0 and (np.diff(c) >= 0).all() and (c <= 1.0).all()


def test_inverse_cdf_hand_values() -> None:
    c = np.array([0.25, 0.25, 0.75, 1.0])  # particle 1 has zero weight
    u = np.array([0.0, 0.2, 0.25, 0.5, 0.74, 0.75, 0.99])
    np.testing.assert_array_equal(inverse_cdf(c, u), [0, 0, 2, 2, 2, 3, 3])
