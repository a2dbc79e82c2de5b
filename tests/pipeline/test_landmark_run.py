"""Landmark localization through the CLI: simulate-landmarks, mcl run, run-landmarks, errors."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from converters.landmark_map import read_landmark_map
from pipeline.cli import app
from pipeline.landmark_run import LandmarkRunOptions, is_landmark_input, run_landmarks
from pipeline.trajectory import read_tum

runner = CliRunner()
STEPS = 60


@pytest.fixture(scope="module")
def scenario(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path]:
    tmp = tmp_path_factory.mktemp("lm")
    mcap, map_file = tmp / "scenario.mcap", tmp / "scenario_map.txt"
    args = ["simulate-landmarks", "-o", str(mcap), "--seed", "5", "--steps", str(STEPS),
            "--map-out", str(map_file)]  # fmt: skip
    result = runner.invoke(app, args)
    assert result.exit_code == 0, result.output
    assert f"{STEPS} steps, {STEPS * 6} measurements" in result.stdout
    return mcap, map_file


def test_mcl_run_localizes_a_landmark_mcap(scenario: tuple[Path, Path], tmp_path: Path) -> None:
    mcap, _ = scenario
    assert is_landmark_input(mcap) and not is_landmark_input(tmp_path / "missing.mcap")
    out = tmp_path / "o"
    args = [
        "run", str(mcap), "--particles", "1000", "--seed", "2", "--initial-pose", "2.5,2.5,0",
        "-o", str(out / "r.rrd"), "--trajectory", str(out / "r.tum"),
        "--summary-json", str(out / "r.json"), "--max-recorded-particles", "100",
        "--no-progress",
    ]  # fmt: skip
    result = runner.invoke(app, args)
    assert result.exit_code == 0, result.output
    s = json.loads((out / "r.json").read_text())
    assert s["n_steps"] == STEPS and s["n_particles"] == 1000 and s["seed"] == 2
    assert s["n_landmarks"] == 6 and s["localized"] is True
    assert s["position_error_mean_m"] < 0.08
    t, pose = read_tum(out / "r.tum")
    assert len(t) == STEPS
    np.testing.assert_allclose(pose[-1], s["final_pose"], atol=1e-6)
    assert (out / "r.rrd").stat().st_size > 0
    assert "scenario: 60 steps, 6 landmarks, 1000 particles" in result.stdout
    assert "mean position error" in result.stdout


def test_run_landmarks_with_a_map_file_from_a_global_start(
    scenario: tuple[Path, Path], tmp_path: Path
) -> None:
    mcap, map_file = scenario
    lmap = read_landmark_map(map_file)
    assert len(lmap) == 6 and lmap.grid is not None
    summary = tmp_path / "s.json"
    args = [
        "run-landmarks", str(mcap), "--map", str(map_file), "--particles", "1000",
        "--seed", "1", "--no-recording", "--no-progress", "--summary-json", str(summary),
    ]  # fmt: skip
    result = runner.invoke(app, args)
    assert result.exit_code == 0, result.output
    s = json.loads(summary.read_text())
    assert s["roughening"] is True and s["tempering_ess_ratio"] == 0.5
    assert s["outputs"] == {"summary": str(summary)}
    assert "+ roughening + tempering" in result.stdout
    # From a global start (no --initial-pose) the defaults localize.
    assert s["localized"] is True and s["position_error_mean_m"] < 0.08
    plain = [*args, "--no-roughening", "--tempering-ess-ratio", "0", "--steps", "10"]
    result = runner.invoke(app, plain)
    assert result.exit_code == 2  # run-landmarks has no --steps: typer's usage error
    result = runner.invoke(app, plain[:-2])
    assert result.exit_code == 0, result.output
    s = json.loads(summary.read_text())
    assert s["roughening"] is False and s["tempering_ess_ratio"] is None


def test_same_seed_same_run(scenario: tuple[Path, Path]) -> None:
    mcap, _ = scenario
    opts = LandmarkRunOptions(input=mcap, record=False, particles=300, seed=9, steps=(0, 20))
    a, b = run_landmarks(opts), run_landmarks(opts)
    assert len(a.sequence) == 20
    np.testing.assert_array_equal(a.result.run.pose, b.result.run.pose)


@pytest.mark.parametrize(
    ("extra", "message"),
    [
        (["--config", "x.toml"], "error: --config: laser filter settings do not apply"),
        (["--particles", "0"], "error: --particles: must be >= 1"),
        (["--map", "nope.txt"], "error: nope.txt: no such file"),
    ],
)
def test_bad_options_give_one_line_errors(
    scenario: tuple[Path, Path], extra: list[str], message: str
) -> None:
    mcap, _ = scenario
    result = runner.invoke(app, ["run", str(mcap), "--no-progress", "--no-recording", *extra])
    assert result.exit_code == 1
    lines = result.output.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith(message), result.output


def test_simulate_rejects_bad_parameters(tmp_path: Path) -> None:
    out = tmp_path / "x.mcap"
    result = runner.invoke(app, ["simulate-landmarks", "-o", str(out), "--landmarks", "12"])
    assert result.exit_code == 1 and "n_landmarks must be in 1..8" in result.output
    assert not out.exists()
