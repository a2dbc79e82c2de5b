"""Tests for read_bag on bags written by rosbags' own writers: kinds, topics, TF, ranges, errors."""

from __future__ import annotations

import io
import math
import shutil
import sqlite3
from pathlib import Path

import numpy as np
import pytest

from converters.bag_reader import BagOptions, bag_kind, read_bag
from converters.errors import InputError
from converters.mcap_reader import read_mcap
from tests.converters import bag_factory as bf

S = 10**9
MS = 10**6
NAN = float("nan")
INF = float("inf")
CELLS = np.array([[0, 100, -1], [50, 0, 0]], dtype=np.int8)  # (height 2, width 3)


def ident(
    x: float = 0.0, y: float = 0.0, z: float = 0.0, yaw: float = 0.0, roll: float = 0.0
) -> tuple[float, ...]:
    return (x, y, z, *bf.quat(yaw, roll))


def odom_series(topic: str = "/odom", child: str = "base_link") -> list[bf.Msg]:
    """Odometry at 1, 2, 3 s: x 0 -> 1 -> 2, yaw 3.0 -> -3.0 -> -2.9 (crossing +-pi)."""
    return [
        bf.odom(topic, (k + 1) * S, "odom", child, float(k), 0.5 * k, yaw)
        for k, yaw in enumerate([3.0, -3.0, -2.9])
    ]


def scans(
    topic: str = "/scan",
    frame: str = "laser",
    ranges: list[float] | None = None,
    stamps: tuple[int, ...] = (1500 * MS, 2500 * MS),
    **kw: float,
) -> list[bf.Msg]:
    r = [1.0, 2.0, 3.0, 4.0, 5.0] if ranges is None else ranges
    return [bf.scan(topic, t, frame, r, **kw) for t in stamps]  # type: ignore[arg-type]


def static(*edges: tuple[str, str, tuple[float, ...]]) -> bf.Msg:
    return bf.tf("/tf_static", 0, list(edges))


def basic(scan_topic: str = "/scan", odom_topic: str = "/odom") -> list[bf.Msg]:
    """A bag with one scan topic, one odometry topic, a static laser mount and a map."""
    return [
        static(("base_link", "laser", ident(0.2, 0.1, 0.3, yaw=0.4))),
        bf.grid("/map", 0, CELLS, 0.05, (1.0, -2.0)),
        *odom_series(odom_topic),
        *scans(scan_topic),
    ]


def write(
    tmp: Path,
    msgs: list[bf.Msg],
    kind: str = "sqlite3",
    name: str = "bag",
    compression: str | None = None,
) -> Path:
    path = tmp / (f"{name}.bag" if kind == "rosbag1" else name)
    return bf.write_bag(
        path, sorted(msgs, key=lambda m: m.t_ns), kind=kind, compression=compression
    )


def angle_diff(a: float, b: float) -> float:
    return abs((a - b + math.pi) % (2 * math.pi) - math.pi)


KINDS = [
    ("sqlite3", None, False),
    ("mcap", None, False),
    ("sqlite3", None, True),
    ("mcap", None, True),
    ("sqlite3", "file", False),
    ("mcap", "message", False),
    ("sqlite3", "message", False),
    ("rosbag1", None, False),
    ("rosbag1", "lz4", False),
    ("rosbag1", "bz2", False),
]


@pytest.mark.parametrize(("kind", "compression", "lone"), KINDS)
def test_every_kind_reads_the_same(
    tmp_path: Path, kind: str, compression: str | None, lone: bool
) -> None:
    path = write(tmp_path, basic("/front/scan", "/wheel/odom"), kind, compression=compression)
    if lone:
        path = bf.storage_file(path)
    expected_kind = (
        {"sqlite3": "db3", "mcap": "mcap"}[kind]
        if lone
        else ("rosbag1" if kind == "rosbag1" else "rosbag2")
    )
    assert bag_kind(path) == expected_kind
    log = read_bag(path)
    assert log.scan_topic == "/front/scan" and log.odom_source == "/wheel/odom"
    assert (log.odom_frame, log.base_frame, log.laser_frame) == ("odom", "base_link", "laser")
    s = log.scans
    np.testing.assert_array_equal(s.t_ns, [1500 * MS, 2500 * MS])
    # odometry interpolated at the stamps: halfway between the samples, yaw across +-pi
    np.testing.assert_allclose(s.odom[:, :2], [[0.5, 0.25], [1.5, 0.75]], atol=1e-12)
    assert angle_diff(s.odom[0, 2], math.pi) < 1e-12
    assert angle_diff(s.odom[1, 2], -2.95) < 1e-12
    np.testing.assert_allclose(s.laser_offset, [[0.2, 0.1, 0.4]] * 2, atol=1e-12)
    assert log.laser_offset_source == "tf_static"
    np.testing.assert_array_equal(s.ranges_m, [[1, 2, 3, 4, 5]] * 2)
    assert (s.angle_min_rad, s.angle_increment_rad) == (-1.0, 0.5)
    assert s.range_min_m == pytest.approx(0.1) and s.range_max_m == 10.0
    np.testing.assert_array_equal(log.odometry.t_ns, [S, 2 * S, 3 * S])
    assert log.grid is not None
    assert log.grid.shape == (3, 2) and log.grid.resolution_m == pytest.approx(0.05)
    assert (log.grid.origin_x_m, log.grid.origin_y_m) == (1.0, -2.0)
    np.testing.assert_array_equal(log.grid.unknown, CELLS.T < 0)
    np.testing.assert_allclose(log.grid.occupancy, [[0.0, 0.5], [1.0, 0.0], [1.0, 0.0]])
    assert log.warnings == ()


@pytest.mark.parametrize("definitions", [True, False])
def test_big_endian_cdr_with_and_without_definitions(tmp_path: Path, definitions: bool) -> None:
    folder = tmp_path / "bag"
    bf.write_bag(folder, sorted(basic(), key=lambda m: m.t_ns), big_endian=True)
    db3 = bf.storage_file(folder)
    if not definitions:  # as ROS 2 Humble records: the typestore fallback decodes
        with sqlite3.connect(db3) as con:
            con.execute("DELETE FROM message_definitions")
    lone = tmp_path / "lone.db3"
    shutil.copy(db3, lone)
    log = read_bag(lone)
    np.testing.assert_array_equal(log.scans.ranges_m, [[1, 2, 3, 4, 5]] * 2)
    np.testing.assert_allclose(log.scans.laser_offset, [[0.2, 0.1, 0.4]] * 2, atol=1e-12)
    np.testing.assert_allclose(log.scans.odom[:, :2], [[0.5, 0.25], [1.5, 0.75]], atol=1e-12)
    assert log.grid is not None and log.grid.shape == (3, 2)


def test_several_scan_topics_need_a_choice(tmp_path: Path) -> None:
    path = write(tmp_path, [*basic(), *scans("/rear/scan", ranges=[7.0] * 5)])
    with pytest.raises(InputError) as info:
        read_bag(path)
    assert str(info.value) == (
        f"{path}: several LaserScan topics (/rear/scan, /scan); choose one with --scan-topic"
    )
    log = read_bag(path, BagOptions(scan_topic="/rear/scan"))
    np.testing.assert_array_equal(log.scans.ranges_m, [[7.0] * 5] * 2)
    with pytest.raises(InputError, match=r"no LaserScan topic /nope \(LaserScan topics: /rear"):
        read_bag(path, BagOptions(scan_topic="/nope"))


def test_several_odometry_topics_need_a_choice(tmp_path: Path) -> None:
    other = [bf.odom("/gps/odom", t, "odom", "base_link", 5.0, 0.0, 0.0) for t in (S, 3 * S)]
    path = write(tmp_path, [*basic(), *other])
    with pytest.raises(InputError, match=r"several Odometry topics .*choose one with --odom-topic"):
        read_bag(path)
    log = read_bag(path, BagOptions(odom_topic="/gps/odom"))
    np.testing.assert_allclose(log.scans.odom[:, 0], [5.0, 5.0])


def tf_odometry_bag() -> list[bf.Msg]:
    """No Odometry topic: odom -> base_footprint on /tf at 10 Hz, x = t, yaw = 0.1 t."""
    msgs = [
        static(
            ("base_footprint", "base_link", ident(0.05, 0.0, 0.1)),
            ("base_link", "laser", ident(0.2, yaw=0.5)),
        )
    ]
    for k in range(11):
        t = S + k * 100 * MS
        msgs.append(
            bf.tf("/tf", t, [("odom", "base_footprint", ident(0.1 * k, 0.0, yaw=0.01 * k))])
        )
    return msgs + scans(stamps=(1_250 * MS, 1_900 * MS), frame="laser")


def test_tf_only_odometry_with_base_footprint(tmp_path: Path) -> None:
    log = read_bag(write(tmp_path, tf_odometry_bag(), "mcap"))
    assert (log.odom_frame, log.base_frame) == ("odom", "base_footprint")
    assert log.odom_source == "/tf odom -> base_footprint"
    assert any("odometry from /tf odom -> base_footprint" in w for w in log.warnings)
    assert len(log.odometry.t_ns) == 11
    np.testing.assert_allclose(log.scans.odom, [[0.25, 0.0, 0.025], [0.9, 0.0, 0.09]], atol=1e-12)
    # the laser in base_footprint: the static chain base_footprint -> base_link -> laser
    np.testing.assert_allclose(log.scans.laser_offset, [[0.25, 0.0, 0.5]] * 2, atol=1e-12)


def test_tf_odometry_chain_completed_by_a_static_edge(tmp_path: Path) -> None:
    path = write(tmp_path, tf_odometry_bag())
    log = read_bag(path, BagOptions(base_frame="base_link"))
    assert log.base_frame == "base_link"
    # odom -> base_link = (odom -> base_footprint at the stamp) * (0.05, 0, 0)
    yaw = 0.025
    expected = [0.25 + 0.05 * math.cos(yaw), 0.05 * math.sin(yaw), yaw]
    np.testing.assert_allclose(log.scans.odom[0], expected, atol=1e-12)
    np.testing.assert_allclose(log.scans.laser_offset[0], [0.2, 0.0, 0.5], atol=1e-12)
    with pytest.raises(InputError, match=r"no /tf transform map -> base_link .*--odom-frame"):
        read_bag(path, BagOptions(odom_frame="map", base_frame="base_link"))


def test_three_deep_static_chain_with_yaw(tmp_path: Path) -> None:
    chain = static(
        ("base_link", "mount", ident(0.1, yaw=math.pi / 2)),
        ("mount", "bracket", ident(0.2)),
        ("bracket", "laser", ident(0.0, 0.05, yaw=0.3)),
    )
    log = read_bag(write(tmp_path, [chain, *odom_series(), *scans()]))
    # mount (0.1, 0, 90 deg) -> bracket (0.1, 0.2, 90 deg) -> laser (0.05, 0.2, 90 deg + 0.3)
    np.testing.assert_allclose(
        log.scans.laser_offset, [[0.05, 0.2, math.pi / 2 + 0.3]] * 2, atol=1e-12
    )


def test_base_frame_below_the_laser_parent(tmp_path: Path) -> None:
    # odometry of base_footprint, which hangs below base_link like the laser: a common parent
    chain = static(
        ("base_link", "base_footprint", ident(0.05, 0.0, -0.1)),
        ("base_link", "laser", ident(0.2, 0.0, 0.3, yaw=0.3)),
    )
    log = read_bag(write(tmp_path, [chain, *odom_series(child="base_footprint"), *scans()]))
    assert log.base_frame == "base_footprint" and log.laser_offset_source == "tf_static"
    np.testing.assert_allclose(log.scans.laser_offset, [[0.15, 0.0, 0.3]] * 2, atol=1e-12)


def _rotation(q: tuple[float, ...]) -> np.ndarray:
    x, y, z, w = q
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
            [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
            [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
        ]
    )


@pytest.mark.parametrize("increment", [0.5, -0.5])
def test_upside_down_mount_mirrors_the_beams(tmp_path: Path, increment: float) -> None:
    flip = ident(0.1, 0.02, 0.3, yaw=0.2, roll=math.pi)
    inner = ident(0.03, 0.04, 0.0, yaw=0.1)  # inside the flipped mount
    msgs = [static(("base_link", "mount", flip), ("mount", "laser", inner)), *odom_series()]
    ranges = [1.0, 2.0, 3.0, 4.0, 5.0]
    angle_min = -1.0 if increment > 0 else 1.0
    msgs += scans(ranges=ranges, angle_min=angle_min, increment=increment)
    log = read_bag(write(tmp_path, msgs))
    s = log.scans
    assert s.angle_increment_rad == 0.5
    # the end points in base_link, by 3D transforms of the original beams
    r_mount, r_inner = _rotation(flip[3:]), _rotation(inner[3:])
    angles = angle_min + increment * np.arange(5)
    ends_laser = np.stack(
        [np.multiply(ranges, np.cos(angles)), np.multiply(ranges, np.sin(angles)), np.zeros(5)],
        axis=1,
    )
    ends = (r_mount @ (r_inner @ ends_laser.T + np.array(inner[:3])[:, None])).T + flip[:3]
    x, y, yaw = s.laser_offset[0]
    beam = yaw + s.beam_angles_rad()
    planar = np.stack([x + s.ranges_m[0] * np.cos(beam), y + s.ranges_m[0] * np.sin(beam)], 1)
    got = {tuple(np.round(p, 9)) for p in planar}
    assert got == {tuple(np.round(e, 9)) for e in ends[:, :2]}
    # mirrored once (upside down) or twice (and a negative increment)
    order = slice(None, None, -1) if increment > 0 else slice(None)
    np.testing.assert_allclose(planar, ends[order, :2], atol=1e-9)


def test_negative_increment_is_reversed(tmp_path: Path) -> None:
    msgs = [static(("base_link", "laser", ident())), *odom_series()]
    msgs += scans(ranges=[1.0, 2.0, 3.0, 4.0, 5.0], angle_min=1.0, increment=-0.5)
    s = read_bag(write(tmp_path, msgs, "mcap")).scans
    np.testing.assert_array_equal(s.ranges_m[0], [5, 4, 3, 2, 1])
    assert (s.angle_min_rad, s.angle_increment_rad) == (-1.0, 0.5)


def test_rep117_readings_and_per_scan_range_max(tmp_path: Path) -> None:
    msgs = [static(("base_link", "laser", ident())), *odom_series()]
    msgs.append(
        bf.scan(
            "/scan",
            1500 * MS,
            "laser",
            [1.0, INF, NAN, 0.0, 0.05, -INF, 10.0, 12.0],
            increment=0.25,
            range_min=0.1,
            range_max=10.0,
        )
    )
    msgs.append(
        bf.scan(
            "/scan",
            2500 * MS,
            "laser",
            [9.0, 7.5, 8.0, 1.0, 1.0, 1.0, 1.0, 1.0],
            increment=0.25,
            range_min=0.1,
            range_max=8.0,
        )
    )
    log = read_bag(write(tmp_path, msgs))
    s = log.scans
    assert s.range_max_m == 10.0 and s.ranges_m.dtype == np.float32
    np.testing.assert_array_equal(s.ranges_m[0], [1, 10, NAN, NAN, NAN, NAN, 10, 10])
    np.testing.assert_array_equal(s.ranges_m[1], [10, 7.5, 10, 1, 1, 1, 1, 1])
    (line,) = [w for w in log.warnings if "readings" in w]
    assert line.startswith("31.2% of the readings are no return") and "25.0% invalid" in line


def test_scan_frame_is_base_frame_needs_no_tf(tmp_path: Path) -> None:
    log = read_bag(write(tmp_path, [*odom_series(), *scans(frame="base_link")]))
    assert log.laser_offset_source == "identity" and not log.scans.laser_offset.any()


def test_scans_without_frame_id_sit_at_the_base(tmp_path: Path) -> None:
    log = read_bag(write(tmp_path, [*odom_series(), *scans(frame="")]))
    assert log.laser_frame == "base_link" and not log.scans.laser_offset.any()
    assert "the scans have no frame_id: the laser is taken to be at base_link" in log.warnings


def test_dynamic_laser_tf_at_and_between_stamps(tmp_path: Path) -> None:
    moving = [
        bf.tf("/tf", t, [("base_link", "laser", ident(x))])
        for t, x in ((1500 * MS, 0.1), (2000 * MS, 0.2), (3000 * MS, 0.4))
    ]
    log = read_bag(write(tmp_path, [*moving, *odom_series(), *scans()]))
    assert log.laser_offset_source == "tf"
    np.testing.assert_allclose(log.scans.laser_offset[:, 0], [0.1, 0.3], atol=1e-12)


def test_scans_outside_the_odometry_are_dropped(tmp_path: Path) -> None:
    msgs = [*odom_series(), *scans(frame="base_link", stamps=(500 * MS, 1500 * MS, 3500 * MS))]
    log = read_bag(write(tmp_path, msgs))
    np.testing.assert_array_equal(log.scans.t_ns, [1500 * MS])
    assert log.n_dropped_scans == 2
    assert "dropped 2 of 3 scans outside the odometry's time span" in log.warnings


def test_scans_of_another_geometry_are_dropped(tmp_path: Path) -> None:
    odd = bf.scan("/scan", 2000 * MS, "base_link", [1.0, 2.0, 3.0])
    log = read_bag(write(tmp_path, [*odom_series(), *scans(frame="base_link"), odd]))
    assert len(log.scans) == 2 and log.scans.n_beams == 5 and log.n_dropped_scans == 1
    assert "dropped 1 scan whose beam count, angles or frame differ from the others" in (
        log.warnings
    )


def test_an_unusable_map_is_ignored_unless_required(tmp_path: Path) -> None:
    bad_map = bf.grid("/map", 0, CELLS, 1e-30, (0.0, 0.0))
    path = write(tmp_path, [bad_map, *odom_series(), *scans(frame="base_link")])
    log = read_bag(path)
    assert log.grid is None
    assert any(w.startswith("the map on /map is not used: resolution") for w in log.warnings)
    _one_line_error(path, "topic /map: resolution", BagOptions(require_map=True))


def _one_line_error(path: Path, match: str, options: BagOptions | None = None) -> str:
    with pytest.raises(InputError, match=match) as info:
        read_bag(path, options or BagOptions())
    text = str(info.value)
    assert "\n" not in text and text.startswith(str(path))
    return text


def test_bad_bags_are_one_line_errors(tmp_path: Path) -> None:
    no_scan = write(tmp_path, odom_series(), name="no_scan")
    _one_line_error(no_scan, r"no sensor_msgs/LaserScan topic \(topics present: /odom\)")
    no_odom = write(tmp_path, scans(frame="base_link"), name="no_odom")
    _one_line_error(no_odom, r"no odometry: no nav_msgs/Odometry topic and no /tf")
    wrong_tf = [*scans(frame="base_link"), static(("map", "odom", ident()))]
    text = _one_line_error(write(tmp_path, wrong_tf, name="wrong_tf"), "no /tf transform")
    assert "odom -> base_footprint or base_link" in text and "static map->odom" in text
    broken = [*odom_series(), *scans(frame="laser"), static(("base_link", "imu", ident()))]
    text = _one_line_error(write(tmp_path, broken, name="broken"), "broken TF chain")
    assert "'base_link'" in text and "'laser'" in text and "static base_link->imu" in text
    silent = [*odom_series(), *scans(frame="laser")]
    _one_line_error(write(tmp_path, silent, name="silent"), "broken TF chain")
    no_map = write(tmp_path, [*odom_series(), *scans(frame="base_link")], name="no_map")
    _one_line_error(no_map, "no messages on topic /map", BagOptions(require_map=True))


@pytest.mark.parametrize("kind", ["sqlite3", "mcap", "rosbag1"])
def test_truncated_files_are_input_errors(tmp_path: Path, kind: str) -> None:
    msgs = [*basic(), *scans(stamps=tuple(1000 * MS + k * 10 * MS for k in range(150)))]
    path = write(tmp_path, msgs, kind)
    file = path if kind == "rosbag1" else bf.storage_file(path)
    data = file.read_bytes()
    for cut in (len(data) // 2, len(data) - 10):
        cut_file = tmp_path / f"cut{file.suffix}"
        cut_file.write_bytes(data[:cut])
        _one_line_error(cut_file, "not a readable|is not a valid")


def test_metadata_naming_a_missing_file(tmp_path: Path) -> None:
    path = write(tmp_path, basic())
    bf.storage_file(path).unlink()
    _one_line_error(path, "not a readable rosbag2 folder")


def test_not_a_bag(tmp_path: Path) -> None:
    text_file = tmp_path / "notes.txt"
    text_file.write_text("hello\n")
    assert bag_kind(text_file) is None and bag_kind(tmp_path) is None
    _one_line_error(text_file, "is not a ROS bag; expected a ROS bag: a rosbag2 folder")
    _one_line_error(tmp_path, "is a folder without metadata.yaml")
    fake = tmp_path / "fake.db3"
    fake.write_bytes(b"\x00" * 64)
    _one_line_error(fake, "is not a valid rosbag2 SQLite file")
    _one_line_error(tmp_path / "missing.mcap", "no such file or folder")


def test_mcap_stream_reads_like_the_file(tmp_path: Path) -> None:
    mcap = bf.storage_file(write(tmp_path, basic(), "mcap"))
    a, b = read_bag(mcap), read_mcap(io.BytesIO(mcap.read_bytes()))
    for f in ("t_ns", "odom", "laser_offset", "ranges_m"):
        np.testing.assert_array_equal(getattr(a.scans, f), getattr(b.scans, f))
    assert b.source == "<stream>" and b.grid is not None
    with pytest.raises(InputError, match=r"^<stream>: not a readable MCAP file"):
        read_mcap(io.BytesIO(mcap.read_bytes()[:-20]))


def test_kind_is_found_by_content_not_name(tmp_path: Path) -> None:
    path = write(tmp_path, basic(), "mcap")
    renamed = tmp_path / "recording.dat"
    shutil.copy(bf.storage_file(path), renamed)
    assert bag_kind(renamed) == "mcap" and bag_kind(path / "metadata.yaml") == "rosbag2"
    assert len(read_bag(renamed).scans) == 2
    assert len(read_bag(path / "metadata.yaml").scans) == 2


def test_zero_is_a_reading_where_range_min_is_zero(tmp_path: Path) -> None:
    msgs = [static(("base_link", "laser", ident())), *odom_series()]
    msgs.append(
        bf.scan(
            "/scan",
            1500 * MS,
            "laser",
            [0.0, 2.0, -1.0, NAN],
            increment=0.25,
            range_min=0.0,
            range_max=10.0,
        )
    )
    s = read_bag(write(tmp_path, msgs)).scans
    np.testing.assert_array_equal(s.ranges_m[0], [0.0, 2.0, NAN, NAN])


def test_odometry_topic_and_frames_are_one_or_the_other(tmp_path: Path) -> None:
    path = write(tmp_path, basic())
    with pytest.raises(InputError, match="give one or the other"):
        read_bag(path, BagOptions(odom_topic="/odom", base_frame="base_footprint"))
