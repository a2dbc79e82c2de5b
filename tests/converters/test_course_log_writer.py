"""The course log writer: the reader gets back what was written, and the real logs come out
byte for byte."""

from __future__ import annotations

import gzip
import io
from pathlib import Path

import numpy as np
import pytest

from converters.bundled import bundled_log_path
from converters.course_log import LaserRecord, OdometryRecord, Record, iter_records
from converters.course_log_writer import (
    course_log_text,
    format_record,
    format_time,
    simulation_records,
    write_course_log,
    write_records,
)


def _records(seed: int = 0) -> list[Record]:
    rng = np.random.default_rng(seed)
    out: list[Record] = []
    t = 25_466_000
    for k in range(30):
        t += int(rng.integers(1, 200_000_000))
        x, y, th = rng.uniform(-50, 50), rng.uniform(-50, 50), rng.uniform(-np.pi, np.pi)
        if k % 3:
            out.append(OdometryRecord(t, x, y, th))
        else:
            ranges = rng.uniform(0, 81.91, 180).astype(np.float32)
            if k % 2:
                ranges = (np.round(ranges * 100) / 100).astype(np.float32)  # whole cm
            out.append(LaserRecord(t, x, y, th, x + 0.25, y, th, ranges))
    return out


def _same(a: Record, b: Record) -> None:
    assert type(a) is type(b) and a.t_ns == b.t_ns
    assert a.x_m == pytest.approx(b.x_m, abs=1e-8) and a.y_m == pytest.approx(b.y_m, abs=1e-8)
    assert a.theta_rad == pytest.approx(b.theta_rad, abs=1e-6)
    if isinstance(a, LaserRecord):
        assert isinstance(b, LaserRecord)
        assert a.laser_x_m == pytest.approx(b.laser_x_m, abs=1e-8)
        np.testing.assert_array_equal(a.ranges_m, b.ranges_m)  # float32, bit for bit


def test_round_trip_through_a_text_stream(tmp_path: Path) -> None:
    recs = _records()
    buf = io.StringIO()
    stats = write_records(buf, recs)
    assert (stats.n_odometry, stats.n_laser) == (20, 10)
    raw = io.BytesIO(buf.getvalue().encode("ascii"))
    path = tmp_path / "r.log"
    path.write_bytes(raw.getvalue())
    back = list(iter_records(path))
    assert len(back) == len(recs)
    for a, b in zip(recs, back, strict=True):
        _same(a, b)
    # Whole centimetres are written as integers, as in the real logs.
    assert " 8191 " in format_record(
        LaserRecord(1, 0, 0, 0, 0.25, 0, 0, np.full(180, 81.91, dtype=np.float32))
    )


def test_gzip_output_is_atomic_and_readable(tmp_path: Path) -> None:
    recs = _records(1)
    out = write_course_log(tmp_path / "sub" / "r.log.gz", recs)
    assert out.path == tmp_path / "sub" / "r.log.gz"
    assert gzip.open(out.path, "rt").read() == course_log_text(recs)
    for a, b in zip(recs, iter_records(out.path), strict=True):
        _same(a, b)
    assert [p.name for p in (tmp_path / "sub").iterdir()] == ["r.log.gz"]
    with pytest.raises(ValueError):
        write_course_log(tmp_path / "bad.log", [OdometryRecord(-5, 0.0, 0.0, 0.0)])
    assert not (tmp_path / "bad.log").exists()


@pytest.mark.parametrize("name", ["robotdata1", "robotdata4"])
def test_real_logs_are_written_back_byte_for_byte(name: str) -> None:
    path = bundled_log_path(name)
    original = gzip.open(path, "rt").read()
    assert course_log_text(iter_records(path)) == original


def test_format_time_keeps_every_nanosecond() -> None:
    rng = np.random.default_rng(2)
    for t in [0, 1, 999, 1000, 25_466_000, *rng.integers(0, 10**14, 200).tolist()]:
        assert round(float(format_time(int(t))) * 1e9) == t
    assert format_time(25_466_000) == "0.025466"
    assert format_time(1_000_000_001) == "1.000000001"


def test_simulation_records_interleave_in_time_order() -> None:
    from converters.bundled import bundled_map_path
    from converters.maps import read_map
    from mcl.sim.simulate import SimulationParams, simulate

    sim = simulate(
        read_map(bundled_map_path()), SimulationParams(duration_s=5.0), np.random.default_rng(0)
    )
    recs = list(simulation_records(sim))
    t = [r.t_ns for r in recs]
    assert t == sorted(t)
    scans = [r for r in recs if isinstance(r, LaserRecord)]
    assert len(scans) == sim.n_scans and len(recs) == sim.n_scans + sim.odom_t_ns.shape[0]
    for r in scans[:5]:
        np.testing.assert_allclose(r.laser_offset(), sim.laser_offset, atol=1e-12)
