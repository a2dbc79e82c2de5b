"""Augmented MCL's w_slow / w_fast bookkeeping, injection share and settings (Thrun Table 8.3)."""

from __future__ import annotations

import math

import pytest

from mcl.recovery.augmented import AugmentedParams, AugmentedState


def test_averages_follow_the_textbook_recursion() -> None:
    p = AugmentedParams(alpha_slow=0.01, alpha_fast=0.5)
    s = AugmentedState().updated(math.log(0.2), p)
    assert s.log_w_slow == pytest.approx(math.log(0.2)) and s.log_w_fast == s.log_w_slow
    s = s.updated(math.log(0.1), p)
    assert math.exp(s.log_w_slow or 0) == pytest.approx(0.2 + 0.01 * (0.1 - 0.2))
    assert math.exp(s.log_w_fast or 0) == pytest.approx(0.2 + 0.5 * (0.1 - 0.2))


def test_no_injection_while_the_fit_is_steady_or_improving() -> None:
    p = AugmentedParams(enabled=True, mode="mix")
    s = AugmentedState()
    assert s.injection_share(p) == 0.0
    for k in range(200):
        s = s.updated(-1.5 + 0.001 * k, p)
    assert s.injection_share(p) == 0.0


def test_a_sudden_drop_injects_and_recovery_stops_it() -> None:
    p = AugmentedParams(enabled=True, mode="mix", dead_zone=0.8, max_share=0.5)
    s = AugmentedState()
    for _ in range(300):
        s = s.updated(-1.5, p)
    for _ in range(10):
        s = s.updated(-4.0, p)  # kidnapped: the scans fit far worse
    share = s.injection_share(p)
    assert 0.0 < share <= 0.5
    ratio = math.exp((s.log_w_fast or 0) - (s.log_w_slow or 0))
    assert share == pytest.approx(min(1 - ratio, 0.5))
    for _ in range(100):
        s = s.updated(-1.5, p)
    assert s.injection_share(p) == 0.0


def test_min_share_is_a_floor_once_the_averages_have_begun() -> None:
    p = AugmentedParams(enabled=True, mode="mix", dead_zone=0.8, max_share=0.5, min_share=0.02)
    s = AugmentedState()
    assert s.injection_share(p) == 0.0  # not begun: nothing to compare
    for _ in range(300):
        s = s.updated(-1.5, p)
    assert s.injection_share(p) == 0.02  # a steady fit: only the trickle
    for _ in range(10):
        s = s.updated(-4.0, p)
    ratio = math.exp((s.log_w_fast or 0) - (s.log_w_slow or 0))
    assert s.injection_share(p) == pytest.approx(min(1 - ratio, 0.5))
    assert s.injection_share(p) > 0.02


def test_the_default_is_a_challenger_that_injects_nothing_into_the_tracked_cloud() -> None:
    # Measured on the Wean logs (docs/experiments.md): "mix" lures the cloud away.
    p = AugmentedParams()
    assert p.enabled and p.mode == "challenger"
    assert AugmentedState(-1.0, -9.0).injection_share(p) == 0.0


def test_disabled_never_injects() -> None:
    p = AugmentedParams(enabled=False)
    s = AugmentedState(-1.0, -9.0)
    assert s.injection_share(p) == 0.0


def test_invalid_rates_are_rejected() -> None:
    with pytest.raises(ValueError):
        AugmentedParams(alpha_slow=0.2, alpha_fast=0.1)
    with pytest.raises(ValueError):
        AugmentedParams(min_share=0.6, max_share=0.5)


@pytest.mark.parametrize(
    "kwargs",
    [
        {"mode": "both"},
        {"refresh_share": 1.0},
        {"confirm_updates": 0},
        {"confirm_updates": 50, "max_updates": 49},
        {"switch_nats": -0.1},
        {"switch_max_agreement": 0.0},
        {"switch_agreement_gap": 1.0},
        {"pool_particles": 0},
    ],
)
def test_invalid_challenger_settings_are_rejected(kwargs: dict[str, object]) -> None:
    with pytest.raises(ValueError):
        AugmentedParams(**kwargs)  # type: ignore[arg-type]


def test_the_fit_ratio_is_capped_at_one_and_restarting_resets_w_fast() -> None:
    assert AugmentedState().fit_ratio() == 1.0
    assert AugmentedState(-1.0, -0.5).fit_ratio() == 1.0
    s = AugmentedState(-1.0, -3.0)
    assert s.fit_ratio() == pytest.approx(math.exp(-2.0))
    assert s.restarted() == AugmentedState(-1.0, -1.0)


def test_challenger_mode_never_injects_into_the_tracked_cloud() -> None:
    s = AugmentedState(-1.0, -9.0)  # a fit far below the dead zone
    assert s.injection_share(AugmentedParams(mode="challenger")) == 0.0
    assert s.injection_share(AugmentedParams(mode="mix")) > 0.0
