"""`mcl run` orchestration: inputs, outputs (TUM, results MCAP, JSON), verdict, options."""

from __future__ import annotations

import dataclasses
import json
import math
from collections import Counter
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory

from converters.bundled import bundled_map_path
from converters.convert import convert_log
from converters.errors import InputError
from converters.mcap_reader import read_mcap
from mcl.localize import RunResult
from pipeline import run as pr
from pipeline.results_mcap import (
    encode_pose_array,
    encode_pose_with_covariance_stamped,
    msgdef_text,
    planar_covariance_6x6,
)
from pipeline.trajectory import read_tum, tum_lines
from tests.recordings._data import fast_config, small_course_log


@pytest.fixture(scope="module")
def small_log(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return small_course_log(tmp_path_factory.mktemp("log") / "small.log")


@pytest.fixture(scope="module")
def outcome(small_log: Path, tmp_path_factory: pytest.TempPathFactory) -> pr.RunOutcome:
    out = tmp_path_factory.mktemp("out")
    options = pr.RunOptions(
        input=str(small_log),
        config=fast_config(2000),
        seed=3,
        output=out / "small.rrd",
        trajectory=out / "small.tum",
        mcap_out=out / "small_results.mcap",
        summary_json=out / "small.json",
        max_recorded_particles=300,
    )
    return pr.run(options)


def test_outputs_are_written(outcome: pr.RunOutcome) -> None:
    assert set(outcome.outputs) == {"recording", "trajectory", "mcap", "summary"}
    for path in outcome.outputs.values():
        assert path.is_file() and path.stat().st_size > 0
    leftovers = [p for p in outcome.outputs["recording"].parent.iterdir() if ".tmp" in p.name]
    assert leftovers == []
    assert outcome.input.kind == "course_log" and outcome.input.name == "small"


def test_tum_file_is_the_in_memory_trajectory(outcome: pr.RunOutcome) -> None:
    t_s, pose = read_tum(outcome.outputs["trajectory"])
    res = outcome.result
    assert len(t_s) == len(res.t_ns) == len(outcome.input.scans)
    np.testing.assert_allclose(t_s, res.t_ns / 1e9, rtol=0, atol=1e-9)
    np.testing.assert_allclose(pose[:, :2], res.pose[:, :2], rtol=1e-8, atol=1e-7)
    dyaw = (pose[:, 2] - res.pose[:, 2] + math.pi) % (2 * math.pi) - math.pi
    assert np.abs(dyaw).max() < 1e-7
    lines = outcome.outputs["trajectory"].read_text().splitlines()
    assert all(len(line.split()) == 8 for line in lines)
    assert lines[0].split()[3:6] == ["0", "0", "0"]  # z, qx, qy


def test_tum_lines_quaternion() -> None:
    (line,) = tum_lines(np.array([1_500_000_001]), np.array([[1.0, 2.0, math.pi / 2]]))
    t, x, y, z, qx, qy, qz, qw = line.split()
    assert t == "1.500000001" and (x, y, z, qx, qy) == ("1", "2", "0", "0", "0")
    assert float(qz) == pytest.approx(math.sin(math.pi / 4))
    assert float(qw) == pytest.approx(math.cos(math.pi / 4))


def test_summary_json(outcome: pr.RunOutcome) -> None:
    data = json.loads(outcome.outputs["summary"].read_text())
    assert data == json.loads(json.dumps(outcome.summary))
    assert data["n_scans"] == len(outcome.result.t_ns)
    assert data["n_particles"] == 2000 and data["seed"] == 3
    assert isinstance(data["localized"], bool) and isinstance(data["converged"], bool)
    assert data["localized"] == pr.localization_verdict(outcome.result)["localized"]
    assert set(data["seconds"]) == {
        "load", "prepare", "filter_setup", "filter", "step_hooks", "recording", "outputs", "wall"
    }  # fmt: skip
    line = outcome.summary_line()
    assert line.startswith("small: ") and "scans" in line and "particles" in line
    assert "mean scan agreement" in line and "wall time" in line


def test_smoothed_estimate_is_the_default_and_online_is_kept(
    outcome: pr.RunOutcome, small_log: Path
) -> None:
    """The outputs carry the smoothed path; the online estimate stays in the result and the
    summary; --estimate online gives the filter's estimate as the outputs' estimate."""
    res = outcome.result
    assert outcome.summary["estimate"] == "smoothed"
    assert res.smoothed_pose is not None and res.online_pose is not None
    np.testing.assert_array_equal(res.pose, res.smoothed_pose)
    online = pr.run(
        pr.RunOptions(
            input=str(small_log), config=fast_config(2000), seed=3, record=False,
            estimate="online",
        )
    )  # fmt: skip
    assert online.summary["estimate"] == "online" and online.result.online_pose is None
    # The same filter run: its online estimate is what the smoothed run kept.
    np.testing.assert_array_equal(online.result.pose, res.online_pose)
    assert online.result.smoothed_pose is None  # --estimate online skips the smoothing
    for key in ("localized", "n_jumps"):
        assert outcome.summary["online"][key] == online.summary[key]
    assert outcome.summary["online"]["final_pose"] == [float(v) for v in res.online_pose[-1]]
    # The smoothed verdict is judged on the smoothed path: its own agreement and jumps.
    jumps = pr.localization_verdict(res)["n_jumps"]
    assert outcome.summary["n_jumps"] == jumps
    with pytest.raises(InputError, match="--estimate"):
        pr.parse_estimate("best")
    with pytest.raises(ValueError, match="estimate"):
        pr.RunOptions(estimate="best")


def decoded(path: Path) -> tuple[Counter[str], dict[str, list[Any]]]:
    counts: Counter[str] = Counter()
    msgs: dict[str, list[Any]] = {}
    last = 0
    with open(path, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        for _schema, channel, message, msg in reader.iter_decoded_messages(log_time_order=False):
            assert message.log_time >= last  # written in log-time order
            last = message.log_time
            counts[channel.topic] += 1
            if channel.topic in ("/amcl_pose", "/particle_cloud", "/tf"):
                msgs.setdefault(channel.topic, []).append(msg)
    return counts, msgs


@pytest.fixture(scope="module")
def input_mcap(small_log: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The small log converted as `mcl run` does (its own conversion is temporary)."""
    mcap = tmp_path_factory.mktemp("in") / "small.mcap"
    convert_log(small_log, bundled_map_path(), mcap)
    return mcap


def test_results_mcap_has_input_topics_and_amcl_topics(
    outcome: pr.RunOutcome, input_mcap: Path
) -> None:
    counts, msgs = decoded(outcome.outputs["mcap"])
    with open(input_mcap, "rb") as f:
        source = Counter(ch.topic for _s, ch, _m in make_reader(f).iter_messages())
    res = outcome.result
    n_updates = int(res.updated.sum())
    assert counts["/amcl_pose"] == counts["/particle_cloud"] == n_updates
    for topic, n in source.items():
        extra = n_updates if topic == "/tf" else 0  # map -> odom per update
        assert counts[topic] == n + extra, topic
    steps = np.flatnonzero(res.updated)
    poses = msgs["/amcl_pose"]
    for k in (0, len(steps) // 2, len(steps) - 1):
        msg, i = poses[k], steps[k]
        assert msg.header.frame_id == "map"
        assert msg.header.stamp.sec * 10**9 + msg.header.stamp.nanosec == res.t_ns[i]
        p = msg.pose.pose
        assert (p.position.x, p.position.y) == pytest.approx(tuple(res.pose[i, :2]))
        yaw = math.atan2(2 * p.orientation.w * p.orientation.z, 1 - 2 * p.orientation.z**2)
        assert math.cos(yaw - res.pose[i, 2]) == pytest.approx(1.0)
        cov = np.array(msg.pose.covariance).reshape(6, 6)
        assert cov[0, 0] == pytest.approx(res.cov[i, 0, 0])
        assert cov[1, 5] == pytest.approx(res.cov[i, 1, 2])
        assert cov[5, 5] == pytest.approx(res.cov[i, 2, 2])
    assert all(len(m.poses) == 300 for m in msgs["/particle_cloud"])
    tf_frames = {(t.header.frame_id, t.child_frame_id) for m in msgs["/tf"] for t in m.transforms}
    assert ("map", "odom") in tf_frames


def test_results_mcap_reads_back_as_the_input(outcome: pr.RunOutcome, input_mcap: Path) -> None:
    a = read_mcap(input_mcap).scans
    b = read_mcap(outcome.outputs["mcap"]).scans
    np.testing.assert_array_equal(a.ranges_m, b.ranges_m)
    np.testing.assert_array_equal(a.odom, b.odom)


def test_course_log_and_its_mcap_give_the_same_run(
    outcome: pr.RunOutcome, input_mcap: Path
) -> None:
    again = pr.run(
        pr.RunOptions(input=str(input_mcap), config=fast_config(2000), seed=3, record=False)
    )
    assert again.input.kind == "mcap"
    np.testing.assert_array_equal(again.result.pose, outcome.result.pose)
    assert again.outputs == {}


def test_mcap_without_map_needs_map_option(small_log: Path, tmp_path: Path) -> None:
    mcap = tmp_path / "nomap.mcap"
    convert_log(small_log, None, mcap)
    with pytest.raises(InputError, match="no /map; give one with --map"):
        pr.load_input(str(mcap), None, tmp_path)
    loaded = pr.load_input(str(mcap), bundled_map_path(), tmp_path)
    assert loaded.grid.shape == (800, 800)
    with pytest.raises(InputError, match="no such map file"):
        pr.load_input(str(mcap), tmp_path / "missing.dat", tmp_path)


def test_unknown_input(tmp_path: Path) -> None:
    with pytest.raises(InputError, match="no such file or bundled log"):
        pr.load_input("robotdata9", None, tmp_path)


def test_tracking_mode_and_scan_slice(small_log: Path) -> None:
    start = (41.0, 40.0, 0.5)
    got = pr.run(
        pr.RunOptions(
            input=str(small_log), config=fast_config(300), record=False, initial_pose=start,
            scans=(0, 5),
        )
    )  # fmt: skip
    assert len(got.result.t_ns) == 5
    assert np.hypot(*(got.result.pose[0, :2] - start[:2])) < 1.5


def test_prepare_builds_a_table_only_for_the_table_caster(
    outcome: pr.RunOutcome, monkeypatch: pytest.MonkeyPatch
) -> None:
    import pipeline.cache

    calls: list[dict[str, Any]] = []

    def fake(grid: object, **kwargs: Any) -> None:
        calls.append(kwargs)

    monkeypatch.setattr(pipeline.cache, "load_or_build_range_table", fake)
    grid, scans = outcome.input.grid, outcome.input.scans
    pr.prepare(grid, scans, fast_config())
    assert calls == []
    cfg = dataclasses.replace(fast_config(), sensor_model="beam", ray_caster="table")
    pr.prepare(grid, scans, cfg)
    (kw,) = calls
    assert kw["n_angles"] == 360
    assert kw["max_range_m"] == pytest.approx(min(scans.range_max_m, 655.0))
    assert kw["occupied_threshold"] == cfg.occupied_threshold


def fake_result(
    agreement: list[float], converged: list[bool], jumps: list[float] | None = None
) -> RunResult:
    s = len(agreement)
    z = np.zeros(s)
    j = np.zeros(s) if jumps is None else np.array(jumps, dtype=np.float64)
    f = np.zeros(s, dtype=bool)
    return RunResult(
        t_ns=np.arange(s, dtype=np.int64), pose=np.zeros((s, 3)), cov=np.zeros((s, 3, 3)),
        converged=np.array(converged), updated=f, resampled=f, zero_likelihood=f, ess=z,
        n_particles=np.zeros(s, dtype=np.int64), spread_m=z, scan_agreement=np.array(agreement),
        odometry_jump_m=j, cluster_weight=z, compute_ms=z, seed=0, filter_seconds=0.0,
    )  # fmt: skip


def test_localization_verdict() -> None:
    good = [0.0, 0.1] + [0.9] * 8  # the first 20% do not count
    v = pr.localization_verdict(fake_result(good, [False] + [True] * 9))
    assert v["localized"] and v["converged"] and v["scan_agreement_median_last80"] == 0.9
    v = pr.localization_verdict(fake_result(good, [True] * 9 + [False]))
    assert not v["localized"] and not v["converged"]
    low = [0.9] * 2 + [0.8] * 5 + [0.95] * 3
    assert not pr.localization_verdict(fake_result(low, [True] * 10))["localized"]
    nan = [math.nan] * 2 + [0.9] * 4 + [math.nan] * 4
    assert pr.localization_verdict(fake_result(nan, [True] * 10))["localized"]


def test_localization_verdict_counts_jumps_over_the_judged_stretch() -> None:
    """Jumps count over the last 80% (or from an earlier final convergence), not only after
    the final convergence: flipping between basins until the last scans is not localized."""
    n = 20
    start = math.floor((1.0 - pr.LOCALIZED_LAST_FRACTION) * n)  # the tail's first scan
    good = [0.9] * n
    late = [False] * (n - 2) + [True] * 2  # converged only over the last two scans
    jump_mid = [0.0] * n
    jump_mid[n // 2] = 3.0
    v = pr.localization_verdict(fake_result(good, late, jump_mid))
    assert not v["localized"] and v["n_jumps"] == 1 and v["max_jump_m"] == 3.0
    assert v["jumps_judged_from_index"] == start
    # A jump in the first 20% while still searching does not count...
    early = [0.0] * n
    early[start - 1] = 4.0
    searching = [False] * start + [True] * (n - start)
    v = pr.localization_verdict(fake_result(good, searching, early))
    assert v["localized"] and v["n_jumps"] == 0
    # ...but one after an earlier final convergence does.
    v = pr.localization_verdict(fake_result(good, [True] * n, early))
    assert not v["localized"] and v["jumps_judged_from_index"] == 1 and v["n_jumps"] == 1
    # Jumps up to 0.5 m are odometry noise, not a lost estimate.
    small = [0.0] * n
    small[n // 2] = 0.5
    assert pr.localization_verdict(fake_result(good, [True] * n, small))["localized"]


@pytest.mark.parametrize(
    ("text", "expected"),
    [("10", (0, 10)), ("5:20", (5, 20)), (":20", (0, 20)), ("7:", (7, None))],
)
def test_parse_scan_range(text: str, expected: tuple[int, int | None]) -> None:
    assert pr.parse_scan_range(text) == expected


def test_parse_pose() -> None:
    assert pr.parse_pose("1,2.5,-0.5") == (1.0, 2.5, -0.5)
    for bad in ("1,2", "a,b,c", "1,2,nan", "1,2,3,4"):
        with pytest.raises(InputError, match="--initial-pose"):
            pr.parse_pose(bad)
    with pytest.raises(InputError, match="--scans"):
        pr.parse_scan_range("a:b")


def test_encoders_match_mcap_ros2() -> None:
    from mcap_ros2._dynamic import generate_dynamic

    for name, data, check in [
        (
            "geometry_msgs/msg/PoseWithCovarianceStamped",
            encode_pose_with_covariance_stamped(
                5_000_000_123, "map", (1.0, -2.0, 0.3), np.arange(9.0).reshape(3, 3)
            ),
            lambda m: (m.pose.pose.position.y, m.pose.covariance[35], m.header.stamp.nanosec),
        ),
        (
            "geometry_msgs/msg/PoseArray",
            encode_pose_array(7, "map", np.array([1.0, 2.0]), np.array([3.0, 4.0]), np.zeros(2)),
            lambda m: (len(m.poses), m.poses[1].position.y, m.poses[1].orientation.w),
        ),
        (
            "geometry_msgs/msg/PoseArray",
            encode_pose_array(7, "map", np.zeros(0), np.zeros(0), np.zeros(0)),
            lambda m: (len(m.poses), m.header.frame_id),
        ),
    ]:
        decoders = generate_dynamic(name, msgdef_text(name))  # type: ignore[no-untyped-call]
        msg = decoders[name](data)
        got = check(msg)
        if name.endswith("Stamped"):
            assert got == (-2.0, 8.0, 123)
        elif got[0] == 2:
            assert got == (2, 4.0, 1.0)
        else:
            assert got == (0, "map")
    cov = planar_covariance_6x6(np.arange(9.0).reshape(3, 3)).reshape(6, 6)
    assert cov[0, 5] == 2.0 and cov[5, 0] == 6.0 and cov[2, 2] == 0.0
