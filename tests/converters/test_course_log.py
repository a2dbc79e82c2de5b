"""Tests for converters.course_log."""

from __future__ import annotations

import gzip
import math
from pathlib import Path

import numpy as np
import pytest

from converters.bundled import bundled_log_path
from converters.course_log import (
    LaserRecord,
    OdometryRecord,
    ReadStats,
    iter_records,
    max_range_reading_m,
    summarize_log,
)
from converters.errors import InputError

RANGES = " ".join(str(100 + k) for k in range(180))
O_LINE = "O 100.0 -50.0 0.5 1.25"
L_LINE = f"L 100.0 -50.0 0.5 121.939564 -38.014362 0.5 {RANGES} 1.5"


def write_log(tmp_path: Path, lines: list[str], name: str = "t.log") -> Path:
    path = tmp_path / name
    path.write_text("\n".join(lines) + "\n")
    return path


def test_parse_units_and_beams(tmp_path: Path) -> None:
    path = write_log(tmp_path, [O_LINE, "", "   ", L_LINE])
    stats = ReadStats()
    recs = list(iter_records(path, stats=stats))
    assert (stats.n_odometry, stats.n_laser, stats.n_skipped) == (1, 1, 0)
    odo, scan = recs
    assert odo == OdometryRecord(1_250_000_000, 1.0, -0.5, 0.5, 1)
    assert isinstance(scan, LaserRecord)
    assert scan.t_ns == 1_500_000_000 and scan.line == 4
    assert scan.ranges_m.dtype == np.float32 and scan.ranges_m.shape == (180,)
    # r1 is the rightmost beam (angle -pi/2), read in file order
    assert scan.ranges_m[0] == np.float32(1.0) and scan.ranges_m[179] == np.float32(2.79)
    x, y, theta = scan.laser_offset()
    assert x == pytest.approx(0.25, abs=1e-6) and y == pytest.approx(0.0, abs=1e-6)
    assert theta == 0.0


def test_gzip_and_streaming(tmp_path: Path) -> None:
    gz = tmp_path / "t.log.gz"
    gz.write_bytes(gzip.compress(f"{O_LINE}\n{L_LINE}\n".encode()))
    it = iter_records(gz)
    assert isinstance(next(it), OdometryRecord)
    assert isinstance(next(it), LaserRecord)


def test_bundled_logs_facts() -> None:
    # counts, max ranges and the constant laser offset, as SOURCES.md states
    expected = {1: (1505, 713, 81.83), 2: (3126, 2251, 81.91), 3: (1735, 1241, 81.91)}
    expected |= {4: (823, 600, 81.91), 5: (1262, 954, 81.91)}
    for n, (n_odo, n_laser, rmax) in expected.items():
        s = summarize_log(bundled_log_path(f"robotdata{n}"))
        assert (s.n_odometry, s.n_laser, s.n_skipped) == (n_odo, n_laser, 0)
        assert s.range_max_m == pytest.approx(rmax, abs=1e-5)
        assert s.laser_offset_spread_m < 2e-6 and s.laser_offset_spread_rad == 0.0
        assert s.constant_laser_offset() == (0.25, 0.0, 0.0)


def test_max_range_reading() -> None:
    assert max_range_reading_m(bundled_log_path("robotdata4")) == pytest.approx(81.91, abs=1e-5)


BAD_CASES = [
    ("O 1 2 3", "O line has 4 tokens, expected 5"),
    (f"L 1 2 3 4 5 6 {RANGES}", "L line has 187 tokens, expected 188"),
    ("O 1 two 3 4", "not a number: 'two'"),
    ("O 1 2 nan 4", "non-finite value 'nan' (NaN or inf)"),
    ("O 1 inf 0 4", "non-finite value 'inf' (NaN or inf)"),
    (L_LINE.replace(" 100 101 ", " 100 -101 "), "negative range -101 cm (beam 2)"),
    ("X 1 2 3 4", "unknown record type 'X' (expected 'O' or 'L')"),
    ("O 1 2 3 0.5", "timestamp goes backwards: 0.5 s after 1.25 s"),
]


@pytest.mark.parametrize(("bad", "problem"), BAD_CASES)
def test_bad_lines(tmp_path: Path, bad: str, problem: str) -> None:
    path = write_log(tmp_path, [O_LINE, bad, L_LINE])
    with pytest.raises(InputError) as info:
        list(iter_records(path))
    message = str(info.value)
    assert message == f"{path}:2: {problem}"
    assert info.value.line == 2


def test_skip_bad_lines_counts(tmp_path: Path) -> None:
    lines = [O_LINE] + [bad for bad, _ in BAD_CASES] + [L_LINE]
    path = write_log(tmp_path, lines)
    stats = ReadStats()
    recs = list(iter_records(path, skip_bad_lines=True, stats=stats))
    assert [type(r) for r in recs] == [OdometryRecord, LaserRecord]
    assert (stats.n_odometry, stats.n_laser, stats.n_skipped) == (1, 1, len(BAD_CASES))
    assert [e.split(": ", 1)[1] for e in stats.errors] == [p for _, p in BAD_CASES]
    assert summarize_log(path, skip_bad_lines=True).n_skipped == len(BAD_CASES)


def test_non_ascii_line(tmp_path: Path) -> None:
    path = tmp_path / "b.log"
    path.write_bytes(O_LINE.encode() + b"\n\xff\xfe\n")
    with pytest.raises(InputError, match=r"b\.log:2: line is not ASCII"):
        list(iter_records(path))


def test_laser_offset_wraps(tmp_path: Path) -> None:
    line = f"L 0 0 3.1 {25 * math.cos(3.1)} {25 * math.sin(3.1)} -3.1 {RANGES} 1"
    (scan,) = iter_records(write_log(tmp_path, [line]))
    assert isinstance(scan, LaserRecord)
    x, y, theta = scan.laser_offset()
    assert (x, y) == (pytest.approx(0.25), pytest.approx(0.0, abs=1e-12))
    assert theta == pytest.approx(2 * math.pi - 6.2)


@pytest.mark.parametrize(
    ("line", "problem", "line_no"),
    [
        (L_LINE.replace(" 1.5", " 1e300"), "timestamp 1e300 s is outside", 2),
        (O_LINE.replace("1.25", "-5"), "timestamp -5 s is outside", 2),
        (O_LINE.replace("1.25", "1e10"), "timestamp 1e10 s is outside", 2),
        (L_LINE.replace("L 100.0", "L 1e300"), "position 1e300 cm is beyond", 2),
        (O_LINE.replace("0.5", "1e7"), "angle 1e7 rad is beyond", 2),
    ],
)
def test_values_beyond_physical_limits(
    tmp_path: Path, line: str, problem: str, line_no: int
) -> None:
    path = write_log(tmp_path, [O_LINE.replace("1.25", "1.0"), line])
    with pytest.raises(InputError, match=problem) as info:
        list(iter_records(path))
    assert info.value.line == line_no


def test_a_huge_timestamp_is_skipped_on_its_own_line(tmp_path: Path) -> None:
    path = write_log(tmp_path, [O_LINE, L_LINE.replace(" 1.5", " 1e300"), L_LINE])
    stats = ReadStats()
    recs = list(iter_records(path, skip_bad_lines=True, stats=stats))
    assert len(recs) == 2 and stats.n_skipped == 1 and ":2:" in stats.errors[0]


def test_range_beyond_any_laser_is_a_max_reading(tmp_path: Path) -> None:
    huge = L_LINE.replace(" 100 101 102 ", " 100 1e40 100000 ", 1)
    path = write_log(tmp_path, [O_LINE, huge])
    [_, scan] = list(iter_records(path))
    assert isinstance(scan, LaserRecord)
    assert np.isinf(scan.ranges_m[1]) and np.isinf(scan.ranges_m[2])
    assert max_range_reading_m(path) == pytest.approx(2.79)


@pytest.mark.parametrize(
    "content",
    [
        b"\x1f\x8bgarbage" * 5,
        gzip.compress("".join(f"O 1 2 3 {k}\n" for k in range(500)).encode())[:200],
    ],
)
def test_damaged_gzip_is_one_input_error(tmp_path: Path, content: bytes) -> None:
    path = tmp_path / "t.log.gz"
    path.write_bytes(content)
    with pytest.raises(InputError, match="damaged or truncated gzip"):
        list(iter_records(path))
