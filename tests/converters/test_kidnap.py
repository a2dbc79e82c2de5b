"""Kidnapping a course log by removing an interval of records (the seed's method)."""

from __future__ import annotations

import gzip
import io
import math
from pathlib import Path

import numpy as np
import pytest

from converters.bundled import bundled_log_path
from converters.course_log import LaserRecord, Record, iter_records
from converters.errors import InputError
from converters.kidnap import kidnap_log, parse_interval, remove_interval

LOG = b"""O 0.0 0.0 0.0 0.5
O 10.0 0.0 0.0 1.0

O 20.0 0.0 0.0 1.5
O 30.0 0.0 0.1 2.0
O 40.0 5.0 0.2 2.5
"""


def test_removes_t0_inclusive_to_t1_exclusive_and_copies_the_rest() -> None:
    out = io.BytesIO()
    rep = remove_interval(io.BytesIO(LOG), out, 1.0, 2.0)
    assert (rep.n_kept, rep.n_removed) == (3, 2)
    assert rep.first_removed_s == 1.0 and rep.last_removed_s == 1.5
    assert out.getvalue() == b"O 0.0 0.0 0.0 0.5\n\nO 30.0 0.0 0.1 2.0\nO 40.0 5.0 0.2 2.5\n"
    assert rep.jump_m == pytest.approx(0.30)  # 0 cm -> 30 cm: the odometry jumps


def test_recreates_the_hand_cut_kidnapped_robotdata1(tmp_path: Path) -> None:
    # MiaoYu1's variant deleted lines 1086-1102 (65.854075 .. 66.874440 s) and 1764-1771
    # (107.217096 .. 107.806781 s); the next lines are stamped 66.878210 and 107.810537 s.
    once = tmp_path / "once.log"
    twice = tmp_path / "twice.log.gz"
    r1 = kidnap_log(bundled_log_path("robotdata1"), once, 65.854, 66.875)
    r2 = kidnap_log(once, twice, 107.2, 107.81)
    assert (r1.n_removed, r2.n_removed) == (17, 8)
    want = gzip.open(bundled_log_path("robotdata1_kidnapped_MiaoYu1")).read()
    assert gzip.open(twice).read() == want
    assert r1.jump_m > 0.2 and r1.out_path == once


def test_odometry_unaware_moves_the_records_after_the_gap(tmp_path: Path) -> None:
    out = tmp_path / "u.log"
    rep = kidnap_log(bundled_log_path("robotdata1"), out, 60.0, 70.0, odometry_unaware=True)
    assert rep.jump_m == pytest.approx(0.0, abs=1e-6)
    src = list(iter_records(bundled_log_path("robotdata1")))
    dst = list(iter_records(out))
    before = [r for r in src if r.t_ns < 60 * 10**9]
    after_src = [r for r in src if r.t_ns >= 70 * 10**9]
    after_dst = dst[len(before) :]
    assert len(dst) == len(before) + len(after_src)
    last, first = before[-1], after_dst[0]
    assert math.hypot(first.x_m - last.x_m, first.y_m - last.y_m) < 1e-6
    assert abs(first.theta_rad - last.theta_rad) < 1e-6

    def steps(recs: list[Record]) -> np.ndarray:
        p = np.array([(r.x_m, r.y_m) for r in recs])
        out: np.ndarray = np.hypot(*np.diff(p, axis=0).T)
        return out

    np.testing.assert_allclose(steps(after_dst), steps(after_src), atol=1e-6)
    for a, b in zip(after_src, after_dst, strict=True):
        assert a.t_ns == b.t_ns
        if isinstance(a, LaserRecord):
            assert isinstance(b, LaserRecord)
            np.testing.assert_allclose(b.laser_offset(), a.laser_offset(), atol=1e-6)
            np.testing.assert_array_equal(a.ranges_m, b.ranges_m)


def test_bad_input() -> None:
    with pytest.raises(InputError, match="T0:T1"):
        parse_interval("12")
    with pytest.raises(InputError, match="T0 < T1"):
        parse_interval("5:3")
    assert parse_interval("1.5:2") == (1.5, 2.0)
    with pytest.raises(InputError, match=r"x.log:2: unknown record type 'Q'"):
        remove_interval(io.BytesIO(b"O 0 0 0 1\nQ 1 2\n"), io.BytesIO(), 0.0, 1.0, source="x.log")
    with pytest.raises(InputError, match=r"x.log:1: O line has 4 tokens"):
        remove_interval(io.BytesIO(b"O 0 0 1\n"), io.BytesIO(), 0.0, 1.0, source="x.log")


def test_empty_cut_and_overwrite_are_refused(tmp_path: Path) -> None:
    log = tmp_path / "a.log"
    log.write_bytes(LOG)
    with pytest.raises(InputError, match="nothing to remove"):
        kidnap_log(log, tmp_path / "b.log", 100.0, 200.0)
    assert not (tmp_path / "b.log").exists()
    with pytest.raises(InputError, match="overwrite"):
        kidnap_log(log, log, 1.0, 2.0)
