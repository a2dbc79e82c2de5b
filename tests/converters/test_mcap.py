"""Tests for the MCAP writer and reader, the CDR encoders and convert_log (incl. the CLI)."""

from __future__ import annotations

import gzip
import io
import math
import os
import subprocess
import sys
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from mcap.reader import make_reader
from mcap_ros2._dynamic import serialize_dynamic
from mcap_ros2.writer import Writer as Ros2Writer
from rosbags.typesys import Stores, get_typestore

from converters import cdr
from converters import ros2_msgdefs as defs
from converters.bundled import bundled_log_names, bundled_log_path, bundled_map_path
from converters.convert import convert_log
from converters.course_log import LaserRecord, OdometryRecord, iter_records, summarize_log
from converters.errors import InputError
from converters.mcap_reader import interpolate_poses, read_mcap, read_records
from converters.mcap_writer import map_cells, write_mcap
from mcl.types import OccupancyGrid
from tests.converters.conftest import wean_grid

REPO = Path(__file__).resolve().parents[2]
COURSE_LOGS = [f"robotdata{n}" for n in range(1, 6)]


def to_mcap(name: str, grid: OccupancyGrid | None = None, dynamic: bool = False) -> bytes:
    path = bundled_log_path(name)
    summary = summarize_log(path)
    buf = io.BytesIO()
    write_mcap(
        buf,
        iter_records(path),
        grid,
        range_max_m=summary.range_max_m,
        laser_offset=None if dynamic else summary.constant_laser_offset(),
    )
    return buf.getvalue()


def angle_diff(a: float, b: float) -> float:
    return abs((a - b + math.pi) % (2 * math.pi) - math.pi)


@pytest.mark.parametrize("name", COURSE_LOGS)
def test_round_trip_every_record(name: str) -> None:
    original = list(iter_records(bundled_log_path(name)))
    range_max_m = max(float(r.ranges_m.max()) for r in original if isinstance(r, LaserRecord))
    buf = io.BytesIO()
    write_mcap(buf, original, None, range_max_m=range_max_m, laser_offset=(0.25, 0.0, 0.0))
    buf.seek(0)
    back = read_records(buf)
    assert len(back) == len(original)
    for a, b in zip(original, back, strict=True):
        assert type(a) is type(b)
        assert a.t_ns == b.t_ns
        assert abs(a.x_m - b.x_m) < 1e-6 and abs(a.y_m - b.y_m) < 1e-6
        assert angle_diff(a.theta_rad, b.theta_rad) < 1e-9
        if isinstance(a, LaserRecord):
            assert isinstance(b, LaserRecord)
            np.testing.assert_array_equal(a.ranges_m, b.ranges_m)
            # the laser pose is carried as the log's constant 25 cm offset on /tf_static; the
            # log's own laser poses agree with it to 1.3e-6 m (its printing noise)
            assert abs(a.laser_x_m - b.laser_x_m) < 2e-6
            assert abs(a.laser_y_m - b.laser_y_m) < 2e-6
            assert angle_diff(a.laser_theta_rad, b.laser_theta_rad) < 1e-9


def test_round_trip_dynamic_laser_offset_is_exact() -> None:
    original = [
        r for r in iter_records(bundled_log_path("robotdata4")) if isinstance(r, LaserRecord)
    ]
    log = read_mcap(io.BytesIO(to_mcap("robotdata4", dynamic=True)))
    assert log.laser_offset_source == "tf"
    back = [r for r in read_records(io.BytesIO(to_mcap("robotdata4", dynamic=True)))]
    back_scans = [r for r in back if isinstance(r, LaserRecord)]
    for a, b in zip(original, back_scans, strict=True):
        assert abs(a.laser_x_m - b.laser_x_m) < 1e-9 and abs(a.laser_y_m - b.laser_y_m) < 1e-9


def test_read_mcap_sequences() -> None:
    data = to_mcap("robotdata1", wean_grid())
    log = read_mcap(io.BytesIO(data), require_map=True)
    scans = log.scans
    assert len(scans) == 713 and scans.n_beams == 180
    assert log.odometry.t_ns.shape == (1505,)
    assert scans.angle_min_rad == pytest.approx(-math.pi / 2)
    assert scans.angle_increment_rad == pytest.approx(math.pi / 180)
    assert scans.range_max_m == pytest.approx(81.83, abs=1e-5)
    assert scans.ranges_m.dtype == np.float32
    np.testing.assert_allclose(scans.laser_offset, np.tile([0.25, 0.0, 0.0], (713, 1)))
    assert log.n_scan_poses_from_tf == 713 and log.n_dropped_scans == 0
    assert (log.odom_frame, log.base_frame, log.laser_frame) == ("odom", "base_link", "laser")
    assert log.topics == ("/map", "/odom", "/scan", "/tf", "/tf_static")
    grid = log.grid
    assert grid is not None
    np.testing.assert_array_equal(grid.unknown, wean_grid().unknown)
    np.testing.assert_allclose(grid.occupancy, wean_grid().occupancy, atol=0.005 + 1e-12)


def test_file_is_standard_ros2_mcap() -> None:
    """An external reader (rosbags, ROS 2 Humble types) decodes every topic from our bytes."""
    typestore = get_typestore(Stores.ROS2_HUMBLE)
    grid = OccupancyGrid(
        occupancy=np.array([[0.0, 0.5, 1.0], [0.25, 1.0, 0.0]]),
        unknown=np.array([[False, False, True], [False, False, False]]),
        resolution_m=0.1,
        origin_x_m=1.0,
        origin_y_m=2.0,
    )
    data = to_mcap("robotdata4", grid)
    reader = make_reader(io.BytesIO(data))
    header = reader.get_header()
    assert header.profile == "ros2"
    summary = reader.get_summary()
    assert summary is not None and summary.statistics is not None
    assert {c.compression for c in summary.chunk_indexes} == {"zstd"}
    types = {c.topic: summary.schemas[c.schema_id].name for c in summary.channels.values()}
    assert types == {
        "/scan": "sensor_msgs/msg/LaserScan",
        "/odom": "nav_msgs/msg/Odometry",
        "/tf": "tf2_msgs/msg/TFMessage",
        "/tf_static": "tf2_msgs/msg/TFMessage",
        "/map": "nav_msgs/msg/OccupancyGrid",
    }
    seen: dict[str, Any] = {}
    last = -1
    for schema, channel, message in reader.iter_messages(log_time_order=False):
        assert schema is not None and schema.encoding == "ros2msg"
        assert message.log_time >= last and message.publish_time == message.log_time
        last = message.log_time
        msg = typestore.deserialize_cdr(message.data, schema.name)
        stamp = (msg.transforms[0] if channel.topic.startswith("/tf") else msg).header.stamp
        assert stamp.sec * 10**9 + stamp.nanosec == message.log_time
        seen.setdefault(channel.topic, msg)
    scan = seen["/scan"]
    assert (
        scan.header.frame_id == "laser" and len(scan.ranges) == 180 and len(scan.intensities) == 0
    )
    assert scan.angle_min == pytest.approx(-math.pi / 2)
    assert scan.angle_max == pytest.approx(-math.pi / 2 + 179 * math.pi / 180, abs=1e-6)
    assert scan.range_max == pytest.approx(81.91, abs=1e-5) and scan.range_min == 0.0
    odom = seen["/odom"]
    assert (odom.header.frame_id, odom.child_frame_id) == ("odom", "base_link")
    assert not odom.pose.covariance.any() and odom.twist.twist.linear.x == 0.0
    static = seen["/tf_static"].transforms[0]
    assert (static.header.frame_id, static.child_frame_id) == ("base_link", "laser")
    assert static.transform.translation.x == pytest.approx(0.25)
    tf = seen["/tf"].transforms[0]
    assert (tf.header.frame_id, tf.child_frame_id) == ("odom", "base_link")
    occ = seen["/map"]
    assert occ.header.frame_id == "map"
    assert (occ.info.width, occ.info.height) == (2, 3)  # width = nx (cells along x)
    assert occ.info.origin.position.x == 1.0 and occ.info.origin.position.y == 2.0
    # data[iy * width + ix] = grid[ix, iy]
    assert list(occ.data) == [0, 25, 50, 100, -1, 0]


def test_map_layout() -> None:
    grid = wean_grid()
    cells = map_cells(grid)
    nx = grid.shape[0]
    data = cells.ravel()
    rng = np.random.default_rng(0)
    for ix, iy in rng.integers(0, 800, size=(200, 2)):
        expected = -1 if grid.unknown[ix, iy] else round(grid.occupancy[ix, iy] * 100)
        assert data[iy * nx + ix] == expected


def test_encoders_match_mcap_ros2() -> None:
    """The fast CDR encoders produce the bytes mcap_ros2's generic encoder does."""

    def generic(schema: str, message: dict[str, Any]) -> bytes:
        encoder = serialize_dynamic(schema, defs.msgdef_text(schema))[schema]
        return bytes(encoder(message))

    t_ns = 12_345_678_901
    stamp = {"sec": 12, "nanosec": 345_678_901}
    yaw = 0.7
    quat = {"x": 0.0, "y": 0.0, "z": math.sin(yaw / 2), "w": math.cos(yaw / 2)}
    ranges = np.arange(180, dtype=np.float32) / 7
    angles = (-math.pi / 2, math.pi / 2 - math.pi / 180, math.pi / 180)
    assert cdr.encode_laser_scan(t_ns, "laser", angles, (0.0, 81.9), ranges) == generic(
        defs.LASER_SCAN,
        {
            "header": {"stamp": stamp, "frame_id": "laser"},
            "angle_min": angles[0],
            "angle_max": angles[1],
            "angle_increment": angles[2],
            "range_min": 0.0,
            "range_max": 81.9,
            "ranges": ranges.tolist(),
            "intensities": [],
        },
    )
    pose = {"position": {"x": 1.5, "y": -2.0, "z": 0.0}, "orientation": quat}
    assert cdr.encode_odometry(t_ns, "odom", "base_link", (1.5, -2.0, yaw)) == generic(
        defs.ODOMETRY,
        {
            "header": {"stamp": stamp, "frame_id": "odom"},
            "child_frame_id": "base_link",
            "pose": {"pose": pose, "covariance": [0.0] * 36},
            "twist": {"covariance": [0.0] * 36},
        },
    )
    transform = {"translation": {"x": 1.5, "y": -2.0, "z": 0.0}, "rotation": quat}
    one = {"header": {"stamp": stamp, "frame_id": "odom"}, "child_frame_id": "base_link"}
    expected_tf = generic(defs.TF_MESSAGE, {"transforms": [one | {"transform": transform}] * 2})
    poses = [(1.5, -2.0, yaw)] * 2
    assert cdr.TfEncoder([("odom", "base_link")] * 2).encode(t_ns, poses) == expected_tf
    assert cdr.encode_tf_message([(t_ns, "odom", "base_link", poses[0])] * 2) == expected_tf
    cells = np.array([[0, 50, -1], [100, 7, 0]], dtype=np.int8)
    assert cdr.encode_occupancy_grid(t_ns, "map", 0.1, (1.0, 2.0, 0.0), cells) == generic(
        defs.OCCUPANCY_GRID,
        {
            "header": {"stamp": stamp, "frame_id": "map"},
            "info": {
                "map_load_time": stamp,
                "resolution": 0.1,
                "width": 3,
                "height": 2,
                "origin": {"position": {"x": 1.0, "y": 2.0, "z": 0.0}, "orientation": {"w": 1.0}},
            },
            "data": cells.ravel().tolist(),
        },
    )


def _robot_bag(with_chain: bool = True) -> bytes:
    """Write a bag the way a robot would: generic encoder, no tf at scan stamps."""
    buf = io.BytesIO()
    writer = Ros2Writer(buf)
    scan_schema = writer.register_msgdef(defs.LASER_SCAN, defs.msgdef_text(defs.LASER_SCAN))
    odom_schema = writer.register_msgdef(defs.ODOMETRY, defs.msgdef_text(defs.ODOMETRY))
    tf_schema = writer.register_msgdef(defs.TF_MESSAGE, defs.msgdef_text(defs.TF_MESSAGE))

    def stamp(t_ns: int) -> dict[str, int]:
        return {"sec": t_ns // 10**9, "nanosec": t_ns % 10**9}

    def tf(parent: str, child: str, x: float, yaw: float) -> dict[str, Any]:
        rot = {"z": math.sin(yaw / 2), "w": math.cos(yaw / 2)}
        return {
            "header": {"stamp": stamp(0), "frame_id": parent},
            "child_frame_id": child,
            "transform": {"translation": {"x": x}, "rotation": rot},
        }

    if with_chain:
        static = [tf("base_footprint", "mount", 0.1, math.pi / 2), tf("/mount", "lidar", 0.2, 0.0)]
        writer.write_message("/tf_static", tf_schema, {"transforms": static}, 0)
    # odom at 1 s, 2 s, 3 s: x 0 -> 1 -> 2, yaw 3.0 -> -3.0 (crossing +-pi)
    for k, yaw in enumerate([3.0, -3.0, -2.9]):
        t = (k + 1) * 10**9
        q = {"z": math.sin(yaw / 2), "w": math.cos(yaw / 2)}
        odom = {
            "header": {"stamp": stamp(t), "frame_id": "odom"},
            "child_frame_id": "base_footprint",
            "pose": {"pose": {"position": {"x": float(k)}, "orientation": q}},
        }
        writer.write_message("/odom", odom_schema, odom, t)
    for t in [500_000_000, 1_500_000_000, 3_000_000_000, 3_500_000_000]:
        scan = {
            "header": {"stamp": stamp(t), "frame_id": "lidar"},
            "angle_min": -1.0,
            "angle_max": 1.0,
            "angle_increment": 0.5,
            "range_min": 0.1,
            "range_max": 10.0,
            "ranges": [1.0, float("inf"), float("nan"), 0.05, 20.0],
        }
        writer.write_message("/scan", scan_schema, scan, t)
    writer.finish()
    return buf.getvalue()


def test_generic_bag_interpolates_and_chains_static_tf() -> None:
    log = read_mcap(io.BytesIO(_robot_bag()))
    assert (log.odom_frame, log.base_frame, log.laser_frame) == ("odom", "base_footprint", "lidar")
    assert log.n_scan_poses_from_tf == 0 and log.n_scan_poses_interpolated == 2
    assert log.n_dropped_scans == 2  # 0.5 s and 3.5 s are outside the odometry span
    np.testing.assert_array_equal(log.scans.t_ns, [1_500_000_000, 3_000_000_000])
    x, _, yaw = log.scans.odom[0]
    assert x == pytest.approx(0.5)
    assert angle_diff(yaw, math.pi) < 1e-9  # shortest arc from 3.0 to -3.0 passes pi
    assert log.laser_offset_source == "tf_static"
    np.testing.assert_allclose(log.scans.laser_offset[0], [0.1, 0.2, math.pi / 2], atol=1e-12)
    # REP 117: inf and beyond range_max are no return (max range), NaN and below range_min
    # are invalid (NaN)
    np.testing.assert_array_equal(log.scans.ranges_m[0], [1.0, 10.0, np.nan, np.nan, 10.0])
    assert log.grid is None


def test_generic_bag_without_tf_is_a_broken_chain() -> None:
    with pytest.raises(InputError, match=r"broken TF chain: .*'base_footprint' .*'lidar'"):
        read_mcap(io.BytesIO(_robot_bag(with_chain=False)))


def test_interpolate_poses_clamps() -> None:
    t = np.array([0, 10], dtype=np.int64)
    pose = np.array([[0.0, 0.0, 0.0], [10.0, -10.0, 1.0]])
    out = interpolate_poses(np.array([-5, 5, 10, 15], dtype=np.int64), t, pose)
    np.testing.assert_allclose(out[:, 0], [0.0, 5.0, 10.0, 10.0])
    np.testing.assert_allclose(out[:, 2], [0.0, 0.5, 1.0, 1.0])


def test_missing_topic_lists_present(tmp_path: Path) -> None:
    path = tmp_path / "no_odom.mcap"
    buf = io.BytesIO()
    scan = LaserRecord(5, 0.0, 0.0, 0.0, 0.25, 0.0, 0.0, np.ones(180, dtype=np.float32))
    write_mcap(buf, [scan], None, range_max_m=1.0, laser_offset=(0.25, 0.0, 0.0))
    path.write_bytes(buf.getvalue())
    # without /odom the scan's pose comes from the odom -> base_link transform on /tf
    log = read_mcap(path)
    assert log.odom_source == "/tf odom -> base_link" and len(log.scans) == 1
    with pytest.raises(InputError) as info:
        read_mcap(path, odom_topic="/odom")
    assert str(info.value) == (
        f"{path}: no Odometry topic /odom (Odometry topics: none; topics present: /scan, /tf, "
        "/tf_static)"
    )
    with pytest.raises(InputError, match="no messages on topic /map"):
        read_mcap(io.BytesIO(to_mcap("robotdata4")), require_map=True)
    with pytest.raises(InputError, match=r"no LaserScan topic /laser \(LaserScan topics: /scan"):
        read_mcap(io.BytesIO(to_mcap("robotdata4")), scan_topic="/laser")


def test_not_an_mcap(tmp_path: Path) -> None:
    path = tmp_path / "x.mcap"
    path.write_bytes(b"hello, not an mcap file at all" * 3)
    with pytest.raises(InputError, match="not a readable MCAP"):
        read_mcap(path)
    with pytest.raises(InputError, match="no such file"):
        read_mcap(tmp_path / "missing.mcap")


def test_writer_rejects_decreasing_times() -> None:
    recs = [OdometryRecord(10, 0.0, 0.0, 0.0, 1), OdometryRecord(5, 0.0, 0.0, 0.0, 2)]
    with pytest.raises(ValueError, match="decrease"):
        write_mcap(io.BytesIO(), recs, None, range_max_m=1.0)


def test_convert_log(tmp_path: Path) -> None:
    out = tmp_path / "deep" / "dir" / "r4.mcap"
    report = convert_log(bundled_log_path("robotdata4"), bundled_map_path(), out)
    assert out.is_file() and report.out_path == out
    assert (report.n_odometry, report.n_scans, report.n_skipped) == (823, 600, 0)
    assert report.laser_offset == (0.25, 0.0, 0.0)
    assert report.summary().startswith(f"robotdata4: 823 odometry + 600 scans -> {out} (")
    assert sorted(os.listdir(out.parent)) == ["r4.mcap"]
    log = read_mcap(out, require_map=True)
    assert len(log.scans) == 600 and log.grid is not None and log.grid.shape == (800, 800)


def _bad_log(tmp_path: Path) -> Path:
    text = gzip.decompress(bundled_log_path("robotdata4").read_bytes()).decode().splitlines()
    text[100] = "O 1 2 x 3"
    path = tmp_path / "bad.log"
    path.write_text("\n".join(text) + "\n")
    return path


def test_convert_log_error_leaves_nothing(tmp_path: Path) -> None:
    bad = _bad_log(tmp_path)
    out_dir = tmp_path / "out"
    with pytest.raises(InputError, match=r"bad\.log:101: not a number: 'x'"):
        convert_log(bad, None, out_dir / "bad.mcap")
    assert not (out_dir / "bad.mcap").exists()
    assert not out_dir.exists() or list(out_dir.iterdir()) == []
    report = convert_log(bad, None, out_dir / "bad.mcap", skip_bad_lines=True)
    assert report.n_skipped == 1 and report.n_odometry + report.n_scans == 823 + 600 - 1
    assert "skipped 1 bad line" in report.summary()
    assert sorted(os.listdir(out_dir)) == ["bad.mcap"]


def test_convert_error_mid_write_removes_temp(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    import converters.convert as convert_module

    def failing_write(out: Any, records: Any, *args: Any, **kwargs: Any) -> None:
        out.write(b"partial")
        raise InputError("x.log", "boom", 3)

    monkeypatch.setattr(convert_module, "write_mcap", failing_write)
    out = tmp_path / "o" / "r4.mcap"
    with pytest.raises(InputError, match="boom"):
        convert_log(bundled_log_path("robotdata4"), None, out)
    assert list(out.parent.iterdir()) == []


def _cli(args: list[str], cwd: Path) -> subprocess.CompletedProcess[str]:
    from pipeline.cli import app

    env = dict(os.environ, PYTHONPATH=str(REPO))
    # typer folds a single-command app into that command: then there is no "convert" word
    prefix = ["convert"] if len(app.registered_commands) > 1 else []
    return subprocess.run(
        [sys.executable, "-m", "pipeline", *prefix, *args],
        cwd=cwd,
        env=env,
        capture_output=True,
        text=True,
        timeout=120,
    )


def test_cli_bad_log_exits_1_with_one_line(tmp_path: Path) -> None:
    bad = _bad_log(tmp_path)
    result = _cli([str(bad), "-o", str(tmp_path / "o.mcap")], tmp_path)
    assert result.returncode == 1
    assert result.stderr.strip().splitlines() == [f"error: {bad}:101: not a number: 'x'"]
    assert not (tmp_path / "o.mcap").exists()


def test_cli_converts_bundled_name_to_runs(tmp_path: Path) -> None:
    result = _cli(["robotdata4"], tmp_path)
    assert result.returncode == 0, result.stderr
    assert (tmp_path / "runs" / "robotdata4.mcap").is_file()
    assert result.stdout.startswith("robotdata4: 823 odometry + 600 scans -> ")


def test_all_bundled_names_convert() -> None:
    assert set(COURSE_LOGS) < set(bundled_log_names())
