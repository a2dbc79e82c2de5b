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
from pipeline import run as pr
from pipeline.cli.parsing import parse_estimate
from pipeline.summary import localization_verdict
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
    assert data["localized"] == localization_verdict(outcome.result)["localized"]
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
    jumps = localization_verdict(res)["n_jumps"]
    assert outcome.summary["n_jumps"] == jumps
    with pytest.raises(InputError, match="--estimate"):
        parse_estimate("best")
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
    # Rows only where the laser (0.25 m ahead) of a particle in a cell it can live in may be.
    rows = kw["rows"]
    assert rows.shape == grid.shape and not (rows & ~grid.free_mask(cfg.occupied_threshold)).any()
    assert rows[grid.free_mask(cfg.init_max_occupancy)].all()
    assert 0 < rows.sum() < grid.free_mask(cfg.occupied_threshold).sum()


def test_bad_output_path_fails_before_the_filter_and_changes_nothing(
    small_log: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    old = tmp_path / "old.rrd"
    old.write_text("the user's recording")
    (tmp_path / "tdir").mkdir()

    def no_filter(*args: Any, **kwargs: Any) -> None:
        raise AssertionError("the filter must not start")

    monkeypatch.setattr("mcl.localize.run_filter", no_filter)
    for trajectory, problem in ((tmp_path / "tdir", "is a directory"), (old, "the same file")):
        options = pr.RunOptions(
            input=str(small_log), config=fast_config(500), output=old, trajectory=trajectory
        )
        with pytest.raises(InputError, match=problem):
            pr.run(options)
        assert old.read_text() == "the user's recording"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["old.rrd", "tdir"]


def test_a_failing_output_leaves_every_target_as_it_was(
    small_log: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    old_tum = tmp_path / "t.tum"
    old_tum.write_text("old trajectory")

    def broken(*args: Any, **kwargs: Any) -> None:
        raise OSError(28, "No space left on device", str(tmp_path / "m.mcap"))

    monkeypatch.setattr("converters.results_mcap.write_results_mcap", broken)
    options = pr.RunOptions(
        input=str(small_log), config=fast_config(500), record=False, trajectory=old_tum,
        mcap_out=tmp_path / "m.mcap", summary_json=tmp_path / "s.json",
    )  # fmt: skip
    with pytest.raises(OSError, match="No space"):
        pr.run(options)
    assert old_tum.read_text() == "old trajectory"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["t.tum"]


def test_negative_seed_is_an_input_error(small_log: Path) -> None:
    with pytest.raises(InputError, match="--seed"):
        pr.run(pr.RunOptions(input=str(small_log), config=fast_config(500), seed=-1))
