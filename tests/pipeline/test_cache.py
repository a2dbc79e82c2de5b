"""Disk cache of range tables: hit, miss on other parameters, rebuild on corrupt entries."""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any

import numpy as np
import pytest

import pipeline.cache as cache
from converters.errors import InputError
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


def test_cddt_build_then_hit_and_kinds(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    from mcl.raycast.cddt import build_cddt

    g = small_grid()
    first = cache.load_or_build_cddt(g, 16, True, cache_dir=tmp_path)
    expected = build_cddt(prepare_ray_map(g), 16, True)
    assert first.z_q.tobytes() == expected.z_q.tobytes()
    cache.load_or_build_cddt(g, 16, False, cache_dir=tmp_path)
    kinds = sorted(e.kind for e in cache.list_entries(tmp_path))
    assert kinds == ["cddt", "pcddt"]

    def no_build(*args: object, **kwargs: object) -> None:
        raise AssertionError("cache hit must not rebuild")

    monkeypatch.setattr(cache, "build_cddt", no_build)
    again = cache.load_or_build_cddt(g, 16, True, cache_dir=tmp_path)
    assert again.pruned and again.z_q.tobytes() == first.z_q.tobytes()
    assert again.offsets.tobytes() == first.offsets.tobytes()
    assert again.occupied.tobytes() == first.occupied.tobytes()


@pytest.mark.parametrize("damage", ["flip", "missing", "offsets"])
def test_corrupt_cddt_entry_is_rebuilt(tmp_path: Path, damage: str) -> None:
    g = small_grid()
    good = cache.load_or_build_cddt(g, 16, False, cache_dir=tmp_path)
    (entry,) = entries(tmp_path)
    z = entry / "z_q.npy"
    if damage == "flip":
        data = bytearray(z.read_bytes())
        data[-1] ^= 0x01
        z.write_bytes(bytes(data))
    elif damage == "missing":
        (entry / "offsets.npy").unlink()
    else:  # arrays consistent with their CRCs but not with each other
        np.save(entry / "offsets.npy", good.offsets[:-1])
        meta = json.loads((entry / "meta.json").read_text())
        meta["offsets_shape"] = [good.offsets.size - 1]
        meta["offsets_crc32"] = cache._crc(good.offsets[:-1])
        (entry / "meta.json").write_text(json.dumps(meta))
    again = cache.load_or_build_cddt(g, 16, False, cache_dir=tmp_path)
    assert again.z_q.tobytes() == good.z_q.tobytes()
    assert again.offsets.tobytes() == good.offsets.tobytes()


def test_size_cap_evicts_least_recently_used(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    g = small_grid()
    cache.load_or_build_range_table(g, 16, 3.0, cache_dir=tmp_path)
    (a,) = entries(tmp_path)
    size = cache.list_entries(tmp_path)[0].nbytes
    os.utime(a, (1.0, 1.0))  # long unused
    cache.load_or_build_range_table(g, 8, 3.0, cache_dir=tmp_path)
    b = next(p for p in entries(tmp_path) if p != a)
    os.utime(b, (2.0, 2.0))
    cache.load_or_build_range_table(g, 16, 3.0, cache_dir=tmp_path)  # a hit: a is used now
    assert a.stat().st_mtime > 2.0
    # Room for two entries of this size: storing a third evicts b, the least recently used.
    monkeypatch.setenv("MCL_CACHE_MAX_MB", str(2.5 * size / 1e6))
    cache.load_or_build_range_table(g, 16, 2.0, cache_dir=tmp_path)
    names = {p.name for p in entries(tmp_path)}
    assert a.name in names and b.name not in names and len(names) == 2
    assert sum(e.nbytes for e in cache.list_entries(tmp_path)) <= 2.5 * size
    # An entry larger than the whole cap is not stored (and evicts nothing).
    monkeypatch.setenv("MCL_CACHE_MAX_MB", str(0.5 * size / 1e6))
    t = cache.load_or_build_range_table(g, 32, 3.0, cache_dir=tmp_path)
    assert t.n_angles == 32 and {p.name for p in entries(tmp_path)} == names


def test_cap_from_environment(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.delenv("MCL_CACHE_MAX_MB", raising=False)
    assert cache.cache_max_bytes() == int(cache.DEFAULT_MAX_MB * 1e6)
    monkeypatch.setenv("MCL_CACHE_MAX_MB", "12.5")
    assert cache.cache_max_bytes() == 12_500_000
    for bad in ("lots", "nan", "inf", "-1"):  # refused with one line, before any build
        monkeypatch.setenv("MCL_CACHE_MAX_MB", bad)
        with pytest.raises(InputError, match="MCL_CACHE_MAX_MB"):
            cache.cache_max_bytes()
        with pytest.raises(InputError, match="MCL_CACHE_MAX_MB"):
            cache.load_or_build_range_table(small_grid(), 16, 3.0, cache_dir=Path("/nonexistent"))


def test_clear_removes_entries_and_temporaries(tmp_path: Path) -> None:
    g = small_grid()
    cache.load_or_build_range_table(g, 16, 3.0, cache_dir=tmp_path)
    cache.load_or_build_cddt(g, 16, True, cache_dir=tmp_path)
    (tmp_path / ".range_table-x.tmp-abc").mkdir()  # a crashed writer's leftover
    (tmp_path / "notes.txt").write_text("not ours")
    n, nbytes = cache.clear_cache(tmp_path)
    assert n == 2 and nbytes > 0
    assert [p.name for p in entries(tmp_path)] == ["notes.txt"]
    assert cache.clear_cache(tmp_path / "absent") == (0, 0)


def test_pipeline_caches_what_auto_picks(tmp_path: Path) -> None:
    """pipeline.run.prepare: "auto" within budget -> table entry; over it -> coarse entry."""
    import dataclasses
    import math
    from types import SimpleNamespace

    from mcl.config import FilterConfig
    from pipeline.run import prepare

    g = small_grid()
    scans: Any = SimpleNamespace(
        angle_increment_rad=2 * math.pi / 16, range_max_m=3.0, laser_offset=np.zeros((2, 3))
    )
    pm = prepare(g, scans, FilterConfig(), tmp_path / "a")
    assert pm.ray_caster == "table" and pm.range_table is not None and pm.cddt is None
    assert [e.kind for e in cache.list_entries(tmp_path / "a")] == ["range_table"]
    tiny = dataclasses.replace(FilterConfig(), ray_caster_memory_mb=0.001)
    pm = prepare(g, scans, tiny, tmp_path / "b")
    assert pm.ray_caster == "exact" and pm.range_table is None and pm.cddt is None
    assert cache.list_entries(tmp_path / "b") == []
    table_mb = (int(g.free_mask().sum()) * 16 * 2 + 12 * 9 * 4) / 1e6
    small = dataclasses.replace(FilterConfig(), ray_caster_memory_mb=table_mb * 0.99)
    pm = prepare(g, scans, small, tmp_path / "c")
    assert pm.ray_caster == "coarse" and pm.coarse is not None and pm.range_table is None
    assert [e.kind for e in cache.list_entries(tmp_path / "c")] == ["coarse"]
    again = prepare(g, scans, small, tmp_path / "c").coarse
    assert again is not None and again[0].ranges_q.tobytes() == pm.coarse[0].ranges_q.tobytes()
    assert again[1].tobytes() == pm.coarse[1].tobytes()
    pcddt = dataclasses.replace(FilterConfig(), ray_caster="pcddt")
    pm = prepare(g, scans, pcddt, tmp_path / "d")
    assert pm.ray_caster == "pcddt" and pm.cddt is not None and pm.cddt.pruned
    assert [e.kind for e in cache.list_entries(tmp_path / "d")] == ["pcddt"]


def test_coarse_entries_are_keyed_by_their_rows_and_rebuilt_when_corrupt(tmp_path: Path) -> None:
    """A coarse entry per row mask and block range; a damaged one is rebuilt, never used."""
    g = small_grid()
    free = g.free_mask()
    part = free.copy()
    part[:, :4] = False
    t, nbr = cache.load_or_build_coarse(g, free, 16, 3.0, 1.0, (1, 2), cache_dir=tmp_path / "a")
    cache.load_or_build_coarse(g, part, 16, 3.0, 1.0, (1, 2), cache_dir=tmp_path / "a")
    cache.load_or_build_coarse(g, free, 16, 3.0, 1.0, (2, 4), cache_dir=tmp_path / "a")
    assert [e.kind for e in cache.list_entries(tmp_path / "a")] == ["coarse"] * 3
    t_part, _ = cache.load_or_build_coarse(g, part, 16, 3.0, 1.0, (1, 2), cache_dir=tmp_path / "a")
    assert (t_part.cell_index[:, :4] == -1).all() and t_part.n_rows < t.n_rows
    cache.load_or_build_coarse(g, free, 16, 3.0, 1.0, (1, 2), cache_dir=tmp_path / "b")
    (entry,) = [e.path for e in cache.list_entries(tmp_path / "b")]
    victim = entry / "nbr_rows.npy"
    victim.write_bytes(victim.read_bytes()[:-8] + b"\x7f" * 8)  # rows past the table's end
    got, got_nbr = cache.load_or_build_coarse(
        g, free, 16, 3.0, 1.0, (1, 2), cache_dir=tmp_path / "b"
    )
    assert got.ranges_q.tobytes() == t.ranges_q.tobytes() and got_nbr.tobytes() == nbr.tobytes()
    assert np.load(victim).tobytes() == nbr.tobytes()  # the entry was rebuilt
    with pytest.raises(ValueError, match="no coarse range table"):
        cache.load_or_build_coarse(g, free, 16, 3.0, 1e-6, (1, 2), cache_dir=tmp_path)
