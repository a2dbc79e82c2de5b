"""Option defaults come from the settings dataclasses, read only when a command needs them."""

from __future__ import annotations

import dataclasses
import os
import subprocess
import sys
from typing import Any

import typer
from typer.testing import CliRunner

from pipeline.cli import app
from pipeline.cli.defaults import FieldDefault, FlagDefault, field_value

runner = CliRunner()


def _options(command: str) -> dict[str, Any]:
    group: Any = typer.main.get_command(app)
    return {p.name or "": p for p in group.commands[command].params}


def test_importing_the_cli_imports_no_numba() -> None:
    code = "import sys, pipeline.cli; print('numba' in sys.modules, 'mcl' in sys.modules)"
    out = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, check=True
    ).stdout
    assert out.split() == ["False", "False"]


def test_field_value_reads_dataclass_fields_and_keywords() -> None:
    from mcl.config import FilterConfig
    from mcl.sim.simulate import SimulationParams
    from pipeline.evaluate import evaluate_truth

    assert field_value("mcl.config:FilterConfig.n_particles") == FilterConfig().n_particles
    assert field_value("mcl.sim.simulate:SimulationParams.laser.sigma_hit_m") == (
        SimulationParams().laser.sigma_hit_m
    )
    assert field_value("pipeline.evaluate:evaluate_truth(share)") == 0.9
    assert evaluate_truth.__kwdefaults__["share"] == 0.9
    lazy = FieldDefault("mcl.config:FilterConfig.n_particles", use=False, note="shipped: ")
    assert lazy() is None and str(lazy) == f"shipped: {FilterConfig().n_particles}"
    assert str(FlagDefault("mcl.sim.landmarks:LandmarkScenarioParams.with_bearing", "bearing")) == (
        "no-bearing"
    )


def test_simulate_defaults_are_the_simulators() -> None:
    from mcl.sim.simulate import SimulationParams

    sim = SimulationParams()
    opts = _options("simulate")
    duration = opts["duration"].default  # the profile's length, else the simulator's
    assert duration() is None and f"{sim.duration_s:g}" in str(duration)
    want = {
        "noise_sigma_m": sim.laser.sigma_hit_m,
        "short_prob": sim.laser.p_short, "max_prob": sim.laser.p_max,
        "rand_prob": sim.laser.p_rand, "people_per_100m": sim.obstacles.people_per_100m,
        "clearance_m": sim.route.clearance_m,
    }  # fmt: skip
    for name, value in want.items():
        default = opts[name].default
        assert callable(default) and default() == value, name


def test_landmark_defaults_are_the_configs() -> None:
    from mcl.landmarks.filter import LandmarkConfig
    from mcl.sim.landmarks import LandmarkScenarioParams

    cfg, sc = LandmarkConfig(), LandmarkScenarioParams()
    run = _options("run-landmarks")
    got = {k: run[k].default() for k in ("particles", "roughening", "roughening_k", "bearing")}
    assert got == {
        "particles": cfg.n_particles, "roughening": cfg.roughening.enabled,
        "roughening_k": cfg.roughening.k, "bearing": cfg.sensor.use_bearing,
    }  # fmt: skip
    sim = _options("simulate-landmarks")
    assert sim["steps"].default() == sc.n_steps
    assert dataclasses.fields(LandmarkScenarioParams)  # a dataclass


def test_help_is_readable_at_80_columns() -> None:
    env = {**os.environ, "COLUMNS": "80"}
    for command in ("run", "simulate", "calibrate", "batch", "run-landmarks"):
        result = runner.invoke(app, [command, "--help"], env=env, terminal_width=80)
        assert result.exit_code == 0, result.output
        lines = result.output.splitlines()
        assert max(len(line) for line in lines) <= 80, command
        assert "…" not in result.output, command
    result = runner.invoke(app, ["run", "--help"], env=env, terminal_width=80)
    for flag in ("--max-recorded-particles", "--progress / --no-progress", "--initial-pose"):
        assert flag in result.output
    assert "shipped:" in result.output
