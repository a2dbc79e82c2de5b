"""Disk cache of range tables: hit, miss on other parameters, rebuild on corrupt entries."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import pipeline.cache as cache
from mcl.raycast.ray_map import prepare_ray_map
from mcl.raycast.table import build_range_table
from mcl.types import OccupancyGrid


def small_grid(wall_at: int = 6) -> OccupancyGrid:
    """Return a 12x9 grid at 0.1 m with one wall column."""
    occ = np.zeros((12, 9))
    occ[wall_at, :] = 1.0
    return OccupancyGrid(occ, np.zeros_like(occ, dtype=bool), 0.1, origin_x_m=-0.3)


def entries(root: Path) -> list[Path]:
    return sorted(p for p in root.iterdir())


def assert_same(a: object, b: object) -> None:
    for name in ("n_angles", "resolution_m", "origin_x_m", "origin_y_m", "max_range_m"):
        assert getattr(a, name) == getattr(b, name)
    np.testing.assert_array_equal(a.cell_index, b.cell_index)  # type: ignore[attr-defined]
    np.testing.assert_array_equal(a.ranges_cm, b.ranges_cm)  # type: ignore[attr-defined]


def test_build_then_hit(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    g = small_grid()
    first = cache.load_or_build_range_table(g, 16, 3.0, cache_dir=tmp_path)
    expected = build_range_table(prepare_ray_map(g), g.free_mask(0.35), 16, 3.0)
    assert_same(first, expected)
    (entry,) = entries(tmp_path)  # one entry, no temp folders left behind
    assert entry.name.startswith("range_table-")
    assert {p.name for p in entry.iterdir()} == {"cell_index.npy", "ranges_cm.npy", "meta.json"}

    def no_build(*args: object, **kwargs: object) -> None:
        raise AssertionError("cache hit must not rebuild")

    monkeypatch.setattr(cache, "build_range_table", no_build)
    again = cache.load_or_build_range_table(g, 16, 3.0, cache_dir=tmp_path)
    assert_same(again, first)
    assert again.ranges_cm.flags.c_contiguous and again.ranges_cm.dtype == np.uint16


def test_key_depends_on_map_and_parameters(tmp_path: Path) -> None:
    g = small_grid()
    cache.load_or_build_range_table(g, 16, 3.0, cache_dir=tmp_path)
    cache.load_or_build_range_table(g, 8, 3.0, cache_dir=tmp_path)
    cache.load_or_build_range_table(g, 16, 2.0, cache_dir=tmp_path)
    cache.load_or_build_range_table(g, 16, 3.0, occupied_threshold=0.5, cache_dir=tmp_path)
    other = cache.load_or_build_range_table(small_grid(wall_at=4), 16, 3.0, cache_dir=tmp_path)
    assert len(entries(tmp_path)) == 5
    assert other.ranges_cm.shape[0] == int(small_grid(wall_at=4).free_mask().sum())


@pytest.mark.parametrize("damage", ["truncate", "flip", "meta", "missing"])
def test_corrupt_entry_is_rebuilt(tmp_path: Path, damage: str) -> None:
    g = small_grid()
    good = cache.load_or_build_range_table(g, 16, 3.0, cache_dir=tmp_path)
    (entry,) = entries(tmp_path)
    ranges = entry / "ranges_cm.npy"
    if damage == "truncate":
        ranges.write_bytes(ranges.read_bytes()[:-7])
    elif damage == "flip":
        data = bytearray(ranges.read_bytes())
        data[-3] ^= 0xFF
        ranges.write_bytes(bytes(data))
    elif damage == "meta":
        (entry / "meta.json").write_text("{not json")
    else:
        ranges.unlink()
    again = cache.load_or_build_range_table(g, 16, 3.0, cache_dir=tmp_path)
    assert_same(again, good)
    # The rebuilt entry is valid again.
    assert_same(cache._load(entry, cache.range_table_key(g, 16, 3.0, 0.35), g, 16), good)


def test_default_dir_from_environment(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("MCL_CACHE_DIR", str(tmp_path / "c"))
    assert cache.default_cache_dir() == tmp_path / "c"
    cache.load_or_build_range_table(small_grid(), 8, 1.0)
    assert len(entries(tmp_path / "c")) == 1
    monkeypatch.delenv("MCL_CACHE_DIR")
    assert cache.default_cache_dir() == Path.home() / ".cache" / "wean-mcl"


def test_unwritable_cache_still_returns_table(tmp_path: Path) -> None:
    blocker = tmp_path / "file"
    blocker.write_text("not a folder")
    table = cache.load_or_build_range_table(small_grid(), 8, 1.0, cache_dir=blocker / "sub")
    assert table.ranges_cm.shape[1] == 8
