"""`mcl cache info` and `mcl cache clear`."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from mcl.types import OccupancyGrid
from pipeline.cli import app

runner = CliRunner()


@pytest.fixture()
def filled(tmp_path: Path) -> Path:
    """Return a cache folder holding one range table and one PCDDT."""
    import pipeline.cache as cache

    occ = np.zeros((12, 9))
    occ[6, :] = 1.0
    g = OccupancyGrid(occ, np.zeros_like(occ, dtype=bool), 0.1)
    cache.load_or_build_range_table(g, 16, 3.0, cache_dir=tmp_path)
    cache.load_or_build_cddt(g, 16, True, cache_dir=tmp_path)
    return tmp_path


def test_info_lists_entries(filled: Path) -> None:
    result = runner.invoke(app, ["cache", "info", "--cache-dir", str(filled)])
    assert result.exit_code == 0, result.output
    lines = result.stdout.splitlines()
    assert lines[0].startswith(f"cache {filled}: 2 entries") and "MCL_CACHE_MAX_MB" in lines[0]
    assert sorted(line.split()[1] for line in lines[1:]) == ["pcddt", "range_table"]


def test_clear_then_info_from_environment(filled: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("MCL_CACHE_DIR", str(filled))
    result = runner.invoke(app, ["cache", "clear"])
    assert result.exit_code == 0 and result.stdout.startswith("removed 2 entries")
    assert list(filled.iterdir()) == []
    result = runner.invoke(app, ["cache", "info"])
    assert result.exit_code == 0 and f"cache {filled}: 0 entries" in result.stdout


def test_missing_folder_is_empty(tmp_path: Path) -> None:
    result = runner.invoke(app, ["cache", "info", "--cache-dir", str(tmp_path / "none")])
    assert result.exit_code == 0 and "0 entries" in result.stdout
