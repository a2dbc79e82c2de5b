"""The `mcl` CLI: run on a small course log, config commands, convert, one-line errors."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from typer.testing import CliRunner

from mcl.config import FilterConfig
from pipeline.cli import app
from tests.recordings._data import small_course_log

runner = CliRunner()

FAST_TOML = '[filter]\nsensor_model = "likelihood_field"\n' + (
    "[kld]\nenabled = false\n" if hasattr(FilterConfig(), "kld") else ""
)


@pytest.fixture(scope="module")
def small_log(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return small_course_log(tmp_path_factory.mktemp("log") / "small.log")


@pytest.fixture(scope="module")
def fast_toml(tmp_path_factory: pytest.TempPathFactory) -> Path:
    path = tmp_path_factory.mktemp("cfg") / "fast.toml"
    path.write_text(FAST_TOML)
    return path


def test_run_writes_every_output(small_log: Path, fast_toml: Path, tmp_path: Path) -> None:
    out = tmp_path / "o"
    args = [
        "run", str(small_log), "--particles", "500", "--seed", "2", "--config", str(fast_toml),
        "-o", str(out / "r.rrd"), "--trajectory", str(out / "r.tum"),
        "--mcap-out", str(out / "r.mcap"), "--summary-json", str(out / "r.json"),
        "--max-recorded-particles", "100", "--expected-ranges",
    ]  # fmt: skip
    result = runner.invoke(app, args)
    assert result.exit_code == 0, result.output
    summary = json.loads((out / "r.json").read_text())
    n = summary["n_scans"]
    assert n > 50 and summary["n_particles"] == 500 and summary["seed"] == 2
    assert len((out / "r.tum").read_text().splitlines()) == n
    assert (out / "r.rrd").stat().st_size > 0 and (out / "r.mcap").stat().st_size > 0
    assert f"small: {n} scans, 500 particles" in result.stdout
    assert "mean scan agreement" in result.stdout and "wall time" in result.stdout


def test_require_localized_fails_a_run_that_did_not(small_log: Path, fast_toml: Path) -> None:
    args = [
        "run", str(small_log), "--config", str(fast_toml), "--particles", "100", "--scans", "3",
        "--no-recording", "--no-progress", "--require-localized",
    ]  # fmt: skip
    result = runner.invoke(app, args)
    assert result.exit_code == 3, result.output
    assert "did not localize" in result.output


@pytest.mark.parametrize(
    ("args", "needle"),
    [
        (["run", "robotdata9"], "no such file or bundled log"),
        (["run", "robotdata1", "--initial-pose", "1,2"], "--initial-pose"),
        (["run", "robotdata1", "--config", "/nonexistent.toml"], "no such config file"),
        (["run", "robotdata1", "--scans", "x"], "--scans"),
        (["run", "robotdata1", "--particles", "0"], "--particles"),
        (["run", "robotdata1", "--connect", "localhost:9876"], "is not a viewer URL"),
        (["run", "robotdata1", "--spawn", "--connect", "rerun+http://h:1/proxy"], "not both"),
        (["run", "robotdata1", "--spawn", "--no-recording"], "drop --no-recording"),
    ],
)
def test_errors_are_one_line(args: list[str], needle: str) -> None:
    result = runner.invoke(app, [*args, "--no-progress"])
    assert result.exit_code == 1
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: ") and needle in lines[0], lines


def test_bad_config_key_names_file_and_key(tmp_path: Path) -> None:
    bad = tmp_path / "bad.toml"
    bad.write_text("[motion]\nalpha9 = 1.0\n")
    result = runner.invoke(app, ["run", "robotdata1", "--config", str(bad), "--no-progress"])
    assert result.exit_code == 1
    assert f"{bad}: [motion] unknown key 'alpha9'" in result.stderr


def test_convert_still_works(small_log: Path, tmp_path: Path) -> None:
    out = tmp_path / "c.mcap"
    result = runner.invoke(app, ["convert", str(small_log), "-o", str(out)])
    assert result.exit_code == 0, result.output
    assert out.is_file() and "small:" in result.stdout


def _rename_topics(src: Path, dst: Path, names: dict[str, str]) -> None:
    """Copy an MCAP, renaming channels' topics (a bag recorded with other topic names)."""
    from mcap.reader import make_reader
    from mcap.writer import Writer

    with src.open("rb") as f, dst.open("wb") as g:
        reader = make_reader(f)
        writer = Writer(g)
        writer.start(profile="ros2", library="test")
        schemas: dict[int, int] = {}
        channels: dict[int, int] = {}
        for schema, channel, message in reader.iter_messages():
            if schema is not None and schema.id not in schemas:
                schemas[schema.id] = writer.register_schema(
                    schema.name, schema.encoding, schema.data
                )
            if channel.id not in channels:
                channels[channel.id] = writer.register_channel(
                    names.get(channel.topic, channel.topic), channel.message_encoding,
                    schemas[schema.id] if schema is not None else 0, channel.metadata,
                )  # fmt: skip
            writer.add_message(
                channels[channel.id], message.log_time, message.data, message.publish_time
            )
        writer.finish()


def test_run_reads_a_bag_with_other_topic_names(
    small_log: Path, fast_toml: Path, tmp_path: Path
) -> None:
    ours = tmp_path / "ours.mcap"
    assert runner.invoke(app, ["convert", str(small_log), "-o", str(ours)]).exit_code == 0
    bag = tmp_path / "robot.mcap"
    _rename_topics(ours, bag, {"/scan": "/base_scan", "/odom": "/wheel_odom"})
    base = [
        "run", str(bag), "--config", str(fast_toml), "--particles", "100", "--scans", "5",
        "--no-recording", "--no-progress",
    ]  # fmt: skip
    found = runner.invoke(app, base)  # its one LaserScan and Odometry topics
    assert found.exit_code == 0 and "5 scans" in found.output, found.output
    missing = runner.invoke(app, [*base, "--scan-topic", "/scan"])
    assert missing.exit_code == 1 and "/base_scan" in missing.stderr, missing.output
    result = runner.invoke(
        app, [*base, "--scan-topic", "/base_scan", "--odom-topic", "/wheel_odom"]
    )
    assert result.exit_code == 0, result.output
    assert "5 scans" in result.output


@pytest.mark.parametrize(
    ("flag", "extra"),
    [("--scans", ["0:10"]), ("--mcap-out", ["OUT/x.mcap"]), ("--expected-ranges", [])],
)
def test_a_landmark_mcap_refuses_the_laser_only_flags(
    tmp_path: Path, flag: str, extra: list[str]
) -> None:
    scenario = tmp_path / "scenario.mcap"
    made = runner.invoke(app, ["simulate-landmarks", "-o", str(scenario), "--steps", "20"])
    assert made.exit_code == 0, made.output
    extra = [a.replace("OUT", str(tmp_path)) for a in extra]
    result = runner.invoke(app, ["run", str(scenario), flag, *extra, "--no-progress"])
    assert result.exit_code == 1, result.output
    assert "does not apply to a landmark MCAP" in result.stderr and flag in result.stderr
    assert not (tmp_path / "x.mcap").exists()
