"""The whole pipeline on a robot's bag: run, convert, batch, calibrate, evaluate; bad bags.

The bag is ``mcl simulate --profile flipped180`` (a rosbag2 folder, its map_server map and its
truth); the bad ones are written with rosbags' own writer (tests.converters.bag_factory).
"""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from pipeline.batch import jobs as pb
from pipeline.cli import app
from tests.converters import bag_factory as bf

runner = CliRunner()
S = 10**9
FAST = ["--particles", "300", "--scans", "0:12", "--no-progress"]


@pytest.fixture(scope="module")
def bag(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("bag") / "robot"
    args = ["simulate", "--profile", "flipped180", "--duration", "5", "--seed", "3", "-o", str(out),
            "--no-progress"]  # fmt: skip
    result = runner.invoke(app, args)
    assert result.exit_code == 0, result.output
    return out


def _trajectory(src: Path, bag: Path, out: Path, *extra: str) -> str:
    args = ["run", str(src), "--map", f"{bag}.yaml", "--no-recording", "--trajectory", str(out)]
    result = runner.invoke(app, [*args, *FAST, *extra])
    assert result.exit_code == 0, result.output
    assert "map_saver" not in result.stderr  # this profile's map keeps 205 unknown
    return out.read_text()


def test_a_bag_folder_its_db3_and_its_conversion_run_the_same(bag: Path, tmp_path: Path) -> None:
    folder = _trajectory(bag, bag, tmp_path / "folder.tum")
    assert len(folder.splitlines()) == 12
    (db3,) = bag.glob("*.db3")
    assert _trajectory(db3, bag, tmp_path / "db3.tum") == folder
    mcap = tmp_path / "robot.mcap"
    result = runner.invoke(app, ["convert", str(bag), "--map", f"{bag}.yaml", "-o", str(mcap)])
    assert result.exit_code == 0 and f"-> {mcap}" in result.output, result.output
    # the MCAP stores the poses as quaternions: the same run but for float rounding
    converted = _trajectory(mcap, bag, tmp_path / "mcap.tum")
    np.testing.assert_allclose(_numbers(converted), _numbers(folder), rtol=0, atol=1e-6)
    # the converted MCAP carries the map: it runs without --map too
    alone = runner.invoke(app, ["run", str(mcap), "--no-recording", *FAST])
    assert alone.exit_code == 0, alone.output


def _numbers(tum: str) -> np.ndarray:
    rows = [line.split() for line in tum.splitlines() if not line.startswith("#")]
    return np.array([[float(v) for v in row] for row in rows])


def test_results_mcap_of_a_rosbag2_input(bag: Path, tmp_path: Path) -> None:
    out = tmp_path / "results.mcap"
    args = ["run", str(bag), "--map", f"{bag}.yaml", "--no-recording", "--mcap-out", str(out)]
    result = runner.invoke(app, [*args, *FAST])
    assert result.exit_code == 0, result.output
    from converters.bag_reader import read_bag

    log = read_bag(out)
    assert {"/amcl_pose", "/particle_cloud", "/scan"} <= set(log.topics)


def test_evaluate_and_calibrate_take_a_bag(bag: Path, tmp_path: Path) -> None:
    est = tmp_path / "est.tum"
    _trajectory(bag, bag, est)
    result = runner.invoke(
        app, ["evaluate", str(est), "--log", str(bag), "--map", f"{bag}.yaml", "--json"]
    )
    assert result.exit_code == 0, result.output
    cfg = tmp_path / "cal.toml"
    args = ["calibrate", str(bag), "--map", f"{bag}.yaml", "--trajectory", f"{bag}.tum",
            "-o", str(cfg), "--no-motion", "--no-progress"]  # fmt: skip
    result = runner.invoke(app, args)
    assert result.exit_code == 0, result.output
    assert "[beam]" in cfg.read_text()


def test_a_batch_job_runs_a_bag_folder(bag: Path) -> None:
    cfgs = pb.load_config_specs([], particles=200)
    (job,) = pb.plan_jobs([str(bag)], (0,), cfgs, map_path=Path(f"{bag}.yaml"), scans=(0, 8))
    assert job.log_name == "robot" and Path(job.log).is_absolute()
    out = pb.run_job(job)
    assert out.ok, out.error
    assert out.t_ns is not None and len(out.t_ns) == 8


def _lone_scan_bag(tmp_path: Path, name: str, msgs: list[bf.Msg]) -> Path:
    return bf.write_bag(tmp_path / name, sorted(msgs, key=lambda m: m.t_ns))


def _odometry() -> list[bf.Msg]:
    return [bf.odom("/odom", k * S, "odom", "base_link", 0.1 * k, 0.0, 0.0) for k in (1, 2, 3)]


def _scan(topic: str = "/scan", frame: str = "base_link") -> bf.Msg:
    return bf.scan(topic, 2 * S, frame, [1.0, 2.0, 3.0], increment=0.1)


def _bad_inputs(bag: Path, tmp_path: Path) -> dict[str, tuple[Path, str]]:
    cut = tmp_path / "cut.db3"
    (db3,) = bag.glob("*.db3")
    data = db3.read_bytes()
    cut.write_bytes(data[: len(data) // 2])
    junk = tmp_path / "junk.bin"
    junk.write_bytes(bytes(range(256)) * 4)
    empty = tmp_path / "empty"
    empty.mkdir()
    return {
        "no scan": (_lone_scan_bag(tmp_path, "no_scan", _odometry()), "no sensor_msgs/LaserScan"),
        "no odometry": (_lone_scan_bag(tmp_path, "no_odom", [_scan()]), "no odometry"),
        "two scan topics": (
            _lone_scan_bag(tmp_path, "two", [*_odometry(), _scan("/front"), _scan("/rear")]),
            "--scan-topic",
        ),
        "broken tf": (
            _lone_scan_bag(tmp_path, "broken", [*_odometry(), _scan(frame="laser")]),
            "broken TF chain",
        ),
        "truncated db3": (cut, "cut.db3"),
        "folder": (empty, "not a rosbag2 folder"),
        "junk": (junk, "expected a course log"),
    }


@pytest.mark.parametrize(
    "case",
    ["no scan", "no odometry", "two scan topics", "broken tf", "truncated db3", "folder", "junk"],
)
def test_bad_bags_exit_1_with_one_line_and_write_nothing(
    bag: Path, tmp_path: Path, case: str
) -> None:
    path, match = _bad_inputs(bag, tmp_path)[case]
    out = tmp_path / "out"
    args = ["run", str(path), "--map", f"{bag}.yaml", "-o", str(out / "r.rrd"), "--trajectory",
            str(out / "r.tum"), "--no-progress"]  # fmt: skip
    result = runner.invoke(app, args)
    assert result.exit_code == 1, result.output
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: ") and match in lines[0], lines
    assert str(path) in lines[0]
    assert not out.exists()


def test_a_map_yaml_naming_a_missing_image(bag: Path, tmp_path: Path) -> None:
    yaml = tmp_path / "map.yaml"
    shutil.copy(f"{bag}.yaml", yaml)  # its image is named relative to the YAML: not here
    out = tmp_path / "r.tum"
    args = ["run", str(bag), "--map", str(yaml), "--trajectory", str(out), "--no-progress"]
    result = runner.invoke(app, args)
    assert result.exit_code == 1, result.output
    (line,) = result.stderr.strip().splitlines()
    assert str(yaml) in line and "not found" in line and not out.exists()


def test_a_robot_standing_still_first_is_localized_from_its_first_scan(tmp_path: Path) -> None:
    # the TurtleBot-like profile: 10 s standing, a 720-beam lidar yawed 90 degrees, 0.03 m map
    out = tmp_path / "tb"
    args = ["simulate", "--profile", "turtlebot4", "--duration", "16", "--seed", "1", "-o",
            str(out), "--no-progress"]  # fmt: skip
    assert runner.invoke(app, args).exit_code == 0
    est, summary = tmp_path / "est.tum", tmp_path / "s.json"
    args = ["run", str(out), "--map", f"{out}.yaml", "--no-recording", "--trajectory", str(est),
            "--summary-json", str(summary), "--no-progress"]  # fmt: skip
    result = runner.invoke(app, args)
    assert result.exit_code == 0, result.output
    assert "reads pixel 205 (map_saver's unknown) as free" in result.stderr
    assert json.loads(summary.read_text())["localized"] is True
    got, truth = _numbers(est.read_text()), _numbers(Path(f"{out}.tum").read_text())
    error_m = np.hypot(got[:, 1] - truth[:, 1], got[:, 2] - truth[:, 2])
    assert error_m.max() < 0.1  # the standing start included


def test_a_profile_at_a_chosen_resolution(tmp_path: Path) -> None:
    out = tmp_path / "coarse"
    args = ["simulate", "--profile", "flipped180", "--duration", "2", "--resolution", "0.1",
            "-o", str(out), "--no-progress"]  # fmt: skip
    result = runner.invoke(app, args)
    assert result.exit_code == 0, result.output
    assert "resolution: 0.1\n" in Path(f"{out}.yaml").read_text()
    refused = runner.invoke(app, ["simulate", "--resolution", "0.1", "-o", str(tmp_path / "a.log")])
    assert refused.exit_code == 1 and "applies only with --profile" in refused.stderr
