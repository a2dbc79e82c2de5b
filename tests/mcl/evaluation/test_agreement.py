"""Truth-free signals: the agreement summary and jumps against odometry."""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pytest

from mcl.evaluation.agreement import agreement_metrics, odometry_jumps_m

S = 1_000_000_000  # ns per second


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
    kw: dict[str, Any] = {"min_agreement": 0.85, "last_fraction": 0.8, "max_jump_m": 0.5}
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
