"""The driven length of a simulated log, from its truth path."""

from __future__ import annotations

from types import SimpleNamespace
from typing import Any

import numpy as np
import pytest

from pipeline.simulate import SimulateOutcome, driven_length_m


def test_driven_length_is_the_truth_path_without_the_teleport() -> None:
    pose = np.array([[0.0, 0, 0], [1, 0, 0], [2, 0, 0], [20, 5, 0], [20, 6, 0]])
    t = np.arange(5, dtype=np.int64) * 100
    sim: Any = SimpleNamespace(truth_pose=pose, scan_t_ns=t, kidnap_t_ns=None)
    assert driven_length_m(sim) == float(2 + np.hypot(18, 5) + 1)
    sim.kidnap_t_ns = 250  # the robot is at the new pose from scan 3 on
    assert driven_length_m(sim) == 3.0


def test_summary_line() -> None:
    from pathlib import Path

    out = SimulateOutcome(Path("s.log"), Path("s.tum"), 60.0, 400, 900, 10.4, None, 30.0, 12.5)
    line = out.line()
    assert "drove 10.4 m" in line and "route" not in line and "kidnapped at 30.00 s" in line


def _read_bag(path: Any) -> dict[str, list[tuple[int, Any]]]:
    """Return topic -> [(record time ns, message)] read back by rosbags' AnyReader."""
    from rosbags.highlevel import AnyReader

    out: dict[str, list[tuple[int, Any]]] = {}
    with AnyReader([path]) as reader:
        types = {c.topic: c.msgtype for c in reader.connections}
        for conn, t, raw in reader.messages():
            out.setdefault(conn.topic, []).append((t, reader.deserialize(raw, conn.msgtype)))
    out["__types__"] = [(0, types)]
    return out


def _stamp(msg: Any) -> int:
    return int(msg.header.stamp.sec) * 10**9 + int(msg.header.stamp.nanosec)


def test_turtlebot_bag_reads_back_with_rosbags(tmp_path: Any) -> None:
    from mcl.sim.profiles import PROFILES
    from pipeline.simulate import simulate_bag
    from pipeline.trajectory import read_tum_ns

    prof = PROFILES["turtlebot4"]
    out = simulate_bag("turtlebot4", 2, tmp_path / "tb", storage="mcap", duration_s=12.0)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["tb", "tb.pgm", "tb.tum", "tb.yaml"]
    assert (tmp_path / "tb" / "metadata.yaml").is_file()
    assert list((tmp_path / "tb").glob("*.mcap"))
    bag = _read_bag(tmp_path / "tb")
    assert bag["__types__"][0][1] == {
        "/scan": "sensor_msgs/msg/LaserScan", "/odom": "nav_msgs/msg/Odometry",
        "/tf": "tf2_msgs/msg/TFMessage", "/tf_static": "tf2_msgs/msg/TFMessage",
    }  # fmt: skip
    scans = bag["/scan"]
    assert len(scans) == out.n_scans and 12 * 7 <= out.n_scans <= 12 * 8
    m = scans[0][1]
    assert m.header.frame_id == "rplidar_link" and len(m.ranges) == 720
    assert m.angle_min == np.float32(-np.pi) and m.range_min == np.float32(0.15)
    assert m.angle_increment > 0 and m.range_max == np.float32(12.0)
    stamps = np.array([_stamp(s) for _, s in scans])
    delay = round(prof.delivery_delay_s * 1e9)
    np.testing.assert_array_equal([t for t, _ in scans], stamps + delay)
    # The truth holds one pose per scan, at the scan's header stamp.
    t_truth, truth = read_tum_ns(tmp_path / "tb.tum")
    np.testing.assert_array_equal(t_truth, stamps)
    # No-returns are +inf; no finite reading reaches range_max.
    r = np.stack([np.asarray(s.ranges) for _, s in scans])
    assert 0.05 < np.isinf(r).mean() < 0.5 and np.nanmax(r[np.isfinite(r)]) < 12.0
    # Standing still for 10 s: truth and odometry do not move, then they do.
    t_rel = (stamps - stamps[0]) / 1e9
    still = t_rel < 9.5
    assert np.all(truth[still] == truth[0]) and not np.all(truth == truth[0])
    odom = bag["/odom"]
    assert odom[0][1].header.frame_id == "odom" and odom[0][1].child_frame_id == "base_footprint"
    o_t = np.array([_stamp(o) for _, o in odom])
    o_xy = np.array([[o.pose.pose.position.x, o.pose.pose.position.y] for _, o in odom])
    early = o_t < stamps[0] + 9.5e9
    assert early.sum() > 100 and np.all(o_xy[early] == o_xy[0])
    assert 15 <= len(odom) / 12.0 <= 25  # ~20 Hz
    tf = [m.transforms[0] for _, m in bag["/tf"]]
    assert {(x.header.frame_id, x.child_frame_id) for x in tf} == {("odom", "base_footprint")}
    # The static chain base_footprint -> base_link -> shell_link -> rplidar_link, yawed +90.
    ((_, static),) = bag["/tf_static"]
    edges = {(x.header.frame_id, x.child_frame_id): x.transform for x in static.transforms}
    assert set(edges) == {("base_footprint", "base_link"), ("base_link", "shell_link"),
                          ("shell_link", "rplidar_link")}  # fmt: skip
    q = edges[("shell_link", "rplidar_link")].rotation
    assert 2 * np.arctan2(q.z, q.w) == pytest.approx(np.pi / 2)
    # The map: trinary, the profile's cell size and free_thresh.
    yaml = (tmp_path / "tb.yaml").read_text()
    assert "mode: trinary" in yaml and "free_thresh: 0.25" in yaml and "resolution: 0.03" in yaml
    pgm = (tmp_path / "tb.pgm").read_bytes()
    assert set(np.unique(np.frombuffer(pgm[-10000:], dtype=np.uint8))) <= {0, 205, 254}


def test_tf_only_and_upside_down_bags(tmp_path: Any) -> None:
    from pipeline.simulate import simulate_bag

    simulate_bag("lidar270", 1, tmp_path / "w", duration_s=3.0)
    assert list((tmp_path / "w").glob("*.db3"))
    bag = _read_bag(tmp_path / "w")
    assert set(bag["__types__"][0][1]) == {"/scan", "/tf", "/tf_static"}  # odometry on /tf only
    r = np.stack([np.asarray(s.ranges) for _, s in bag["/scan"]])
    assert r.shape[1] == 1081 and 0 < np.isnan(r).mean() < 0.02
    assert {(t.transforms[0].header.frame_id, t.transforms[0].child_frame_id)
            for _, t in bag["/tf"]} == {("odom", "base_link")}  # fmt: skip
    simulate_bag("flipped180", 1, tmp_path / "f", duration_s=3.0)
    ((_, static),) = _read_bag(tmp_path / "f")["/tf_static"]
    q = {x.child_frame_id: x.transform.rotation for x in static.transforms}["laser"]
    assert abs(q.x) == pytest.approx(1.0)  # rolled by pi


def test_bag_outputs_are_refused_or_replaced_whole(tmp_path: Any) -> None:
    from converters.errors import InputError
    from pipeline.simulate import simulate_bag

    (tmp_path / "mine").mkdir()
    (tmp_path / "mine" / "notes.txt").write_text("keep")
    with pytest.raises(InputError, match="not a rosbag2"):
        simulate_bag("flipped180", 0, tmp_path / "mine", duration_s=2.0)
    with pytest.raises(InputError, match="unknown profile 'nope'; one of: turtlebot4"):
        simulate_bag("nope", 0, tmp_path / "x")
    first = simulate_bag("flipped180", 0, tmp_path / "b", duration_s=2.0)
    second = simulate_bag("flipped180", 0, tmp_path / "b", duration_s=3.0)
    assert second.n_scans > first.n_scans
    assert sorted(p.name for p in tmp_path.iterdir()) == ["b", "b.pgm", "b.tum", "b.yaml", "mine"]
    assert len(_read_bag(tmp_path / "b")["/scan"]) == second.n_scans


def test_cli_lists_the_profile_names() -> None:
    from mcl.sim.profiles import profile_names
    from pipeline.cli import sim

    assert tuple(sim._PROFILE_NAMES.split(", ")) == profile_names()
