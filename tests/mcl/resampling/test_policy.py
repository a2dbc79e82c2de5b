"""Resample policies: each predicate, their & / | combinations, and make_policy."""

from __future__ import annotations

import itertools

import pytest

from mcl.resampling.policy import (
    AllOf,
    AnyOf,
    EssBelow,
    EveryN,
    OnMotion,
    PolicyState,
    ResamplePolicy,
    make_policy,
)


def state(moved: bool = True, ess: float = 10.0, n: int = 100, k: int = 1) -> PolicyState:
    return PolicyState(moved=moved, ess=ess, n_particles=n, update_index=k)


def test_on_motion() -> None:
    assert OnMotion()(state(moved=True))
    assert not OnMotion()(state(moved=False))


@pytest.mark.parametrize(
    ("fraction", "ess", "n", "want"),
    [(0.5, 49.9, 100, True), (0.5, 50.0, 100, False), (0.5, 80.0, 100, False),
     (1.0, 99.99, 100, True), (1.0, 100.0, 100, False), (0.0, 0.5, 100, False)],
)  # fmt: skip
def test_ess_below(fraction: float, ess: float, n: int, want: bool) -> None:
    assert EssBelow(fraction)(state(ess=ess, n=n)) is want


def test_ess_below_default_is_half() -> None:
    assert EssBelow()(state(ess=4999, n=10_000)) and not EssBelow()(state(ess=5000, n=10_000))


@pytest.mark.parametrize(
    ("n", "hits"), [(1, [1, 2, 3, 4, 5, 6]), (2, [2, 4, 6]), (3, [3, 6]), (0, [1, 2, 3, 4, 5, 6])]
)
def test_every_n(n: int, hits: list[int]) -> None:
    assert [k for k in range(1, 7) if EveryN(n)(state(k=k))] == hits


def test_and_or_combinations() -> None:
    on, ess, every2 = OnMotion(), EssBelow(0.5), EveryN(2)
    both = on & ess
    either = on | ess
    assert isinstance(both, AllOf) and isinstance(either, AnyOf)
    for moved, low in itertools.product((False, True), repeat=2):
        s = state(moved=moved, ess=10.0 if low else 90.0, n=100)
        assert both(s) is (moved and low)
        assert either(s) is (moved or low)
    # Nesting: (moved & low ESS) | every 2nd update.
    p = (on & ess) | every2
    assert p(state(moved=False, ess=90.0, k=2))
    assert not p(state(moved=False, ess=90.0, k=3))
    assert p(state(moved=True, ess=10.0, k=3))
    # Chained & flattens nothing but still means "all".
    q = on & ess & every2
    assert q(state(moved=True, ess=10.0, k=4)) and not q(state(moved=True, ess=10.0, k=5))


def test_empty_combinations() -> None:
    assert AllOf(())(state()) is True  # nothing objects
    assert AnyOf(())(state()) is False  # nothing asks


def test_base_class_is_abstract() -> None:
    with pytest.raises(NotImplementedError):
        ResamplePolicy()(state())


@pytest.mark.parametrize("moved", [False, True])
@pytest.mark.parametrize("ess", [10.0, 90.0])
@pytest.mark.parametrize("k", [1, 2, 3])
@pytest.mark.parametrize("on_motion", [False, True])
@pytest.mark.parametrize("fraction", [None, 0.5])
@pytest.mark.parametrize("every_n", [1, 2])
def test_make_policy_is_the_conjunction_of_enabled_parts(
    moved: bool, ess: float, k: int, on_motion: bool, fraction: float | None, every_n: int
) -> None:
    s = state(moved=moved, ess=ess, n=100, k=k)
    want = (
        (moved or not on_motion)
        and (fraction is None or ess < fraction * 100)
        and (k % every_n == 0)
    )
    assert make_policy(on_motion, fraction, every_n)(s) is want


def test_make_policy_defaults() -> None:
    p = make_policy()
    assert p(state(moved=True, ess=10.0)) and not p(state(moved=False, ess=10.0))
    assert not p(state(moved=True, ess=60.0))
    assert make_policy(False, None, 1)(state(moved=False, ess=100.0))  # always resample
