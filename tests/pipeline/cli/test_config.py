"""`mcl config show` and `mcl config write-defaults`."""

from __future__ import annotations

from pathlib import Path

import pytest
from typer.testing import CliRunner

from pipeline.cli import app
from pipeline.config import DEFAULT_CONFIG_PATH

runner = CliRunner()


@pytest.fixture(scope="module")
def fast_toml(tmp_path_factory: pytest.TempPathFactory) -> Path:
    path = tmp_path_factory.mktemp("cfg") / "fast.toml"
    path.write_text('[filter]\nsensor_model = "likelihood_field"\n')
    return path


def test_config_show_prints_the_shipped_defaults() -> None:
    result = runner.invoke(app, ["config", "show"])
    assert result.exit_code == 0
    assert result.stdout == DEFAULT_CONFIG_PATH.read_text(encoding="utf-8")


def test_config_show_of_a_file(fast_toml: Path) -> None:
    result = runner.invoke(app, ["config", "show", "--config", str(fast_toml)])
    assert result.exit_code == 0
    assert 'sensor_model = "likelihood_field"' in result.stdout


def test_config_write_defaults(tmp_path: Path) -> None:
    out = tmp_path / "d.toml"
    result = runner.invoke(app, ["config", "write-defaults", str(out)])
    assert result.exit_code == 0 and out.read_text() == DEFAULT_CONFIG_PATH.read_text()
