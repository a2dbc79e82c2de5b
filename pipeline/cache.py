"""On-disk cache of range tables (``mcl.raycast.table.RangeTable``), keyed by map and parameters.

Layout: ``<cache_dir>/range_table-<key>/`` holding ``cell_index.npy``, ``ranges_cm.npy`` and
``meta.json`` (parameters, shapes, CRC-32 of each array). An entry is written into a temporary
sibling folder and renamed into place (atomic on one file system), so readers never see a
partial entry; an entry that fails to load or validate is removed and rebuilt.
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import os
import shutil
import tempfile
import zlib
from pathlib import Path
from typing import Any

import numpy as np

from mcl.raycast.ray_map import prepare_ray_map
from mcl.raycast.table import RangeTable, build_range_table
from mcl.types import OccupancyGrid

__all__ = [
    "FORMAT_VERSION",
    "default_cache_dir",
    "load_or_build_range_table",
    "range_table_key",
]

FORMAT_VERSION = 1  # bump when the table's semantics or the files' layout change
_ENV = "MCL_CACHE_DIR"


def default_cache_dir() -> Path:
    """Return ``$MCL_CACHE_DIR`` if set, else ``~/.cache/wean-mcl``."""
    env = os.environ.get(_ENV)
    return Path(env).expanduser() if env else Path.home() / ".cache" / "wean-mcl"


def range_table_key(
    grid: OccupancyGrid, n_angles: int, max_range_m: float, occupied_threshold: float
) -> str:
    """Return the hex key of a range table: map content hash + parameters + format version."""
    text = json.dumps(
        {
            "grid": grid.content_hash(),
            "n_angles": int(n_angles),
            "max_range_m": float(max_range_m).hex(),
            "occupied_threshold": float(occupied_threshold).hex(),
            "format": FORMAT_VERSION,
        },
        sort_keys=True,
    )
    return hashlib.sha256(text.encode()).hexdigest()[:32]


def _crc(a: np.ndarray) -> int:
    """Return the CRC-32 of an array's C-order bytes."""
    return zlib.crc32(np.ascontiguousarray(a).view(np.uint8).reshape(-1).data) & 0xFFFFFFFF


def _meta(table: RangeTable, key: str, occupied_threshold: float) -> dict[str, Any]:
    """Return the JSON-able description stored next to a table's arrays."""
    return {
        "format": FORMAT_VERSION,
        "key": key,
        "n_angles": table.n_angles,
        "resolution_m": table.resolution_m,
        "origin_x_m": table.origin_x_m,
        "origin_y_m": table.origin_y_m,
        "max_range_m": table.max_range_m,
        "occupied_threshold": float(occupied_threshold),
        "cell_index_shape": list(table.cell_index.shape),
        "ranges_cm_shape": list(table.ranges_cm.shape),
        "cell_index_crc32": _crc(table.cell_index),
        "ranges_cm_crc32": _crc(table.ranges_cm),
    }


def _load(entry: Path, key: str, grid: OccupancyGrid, n_angles: int) -> RangeTable:
    """Return the table stored in ``entry``; raise ValueError/OSError if anything is off."""
    meta = json.loads((entry / "meta.json").read_text())
    if meta.get("format") != FORMAT_VERSION or meta.get("key") != key:
        raise ValueError("cache entry has another format or key")
    cell_index = np.load(entry / "cell_index.npy", allow_pickle=False)
    ranges_cm = np.load(entry / "ranges_cm.npy", allow_pickle=False)
    n_free = int(np.count_nonzero(cell_index >= 0)) if cell_index.dtype == np.int32 else -1
    ok = (
        cell_index.dtype == np.int32
        and ranges_cm.dtype == np.uint16
        and cell_index.shape == grid.shape
        and list(cell_index.shape) == meta["cell_index_shape"]
        and ranges_cm.shape == (n_free, n_angles)
        and list(ranges_cm.shape) == meta["ranges_cm_shape"]
        and cell_index.flags.c_contiguous
        and ranges_cm.flags.c_contiguous
        and _crc(cell_index) == meta["cell_index_crc32"]
        and _crc(ranges_cm) == meta["ranges_cm_crc32"]
    )
    if not ok:
        raise ValueError("cache entry arrays do not match their metadata")
    return RangeTable(
        cell_index=cell_index,
        ranges_cm=ranges_cm,
        n_angles=int(meta["n_angles"]),
        resolution_m=float(meta["resolution_m"]),
        origin_x_m=float(meta["origin_x_m"]),
        origin_y_m=float(meta["origin_y_m"]),
        max_range_m=float(meta["max_range_m"]),
    )


def _store(table: RangeTable, entry: Path, key: str, occupied_threshold: float) -> None:
    """Write ``table`` to ``entry`` atomically (temp folder + rename); losing a race is fine."""
    entry.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{entry.name}.tmp-", dir=entry.parent))
    try:
        np.save(tmp / "cell_index.npy", table.cell_index, allow_pickle=False)
        np.save(tmp / "ranges_cm.npy", table.ranges_cm, allow_pickle=False)
        (tmp / "meta.json").write_text(json.dumps(_meta(table, key, occupied_threshold)))
        for f in tmp.iterdir():
            with open(f, "rb") as fh:
                os.fsync(fh.fileno())
        try:
            os.replace(tmp, entry)  # atomic; fails if another writer got there first
        except OSError:
            if not entry.is_dir():
                raise
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


def load_or_build_range_table(
    grid: OccupancyGrid,
    n_angles: int,
    max_range_m: float,
    occupied_threshold: float = 0.35,
    cache_dir: Path | None = None,
) -> RangeTable:
    """Return the range table of ``grid`` from the disk cache, building and storing it if absent.

    The table covers ``grid.free_mask(occupied_threshold)`` on the ray map
    ``prepare_ray_map(grid, occupied_threshold)``. Arrays are loaded fully into memory
    (writable, C-contiguous). An unwritable cache folder only costs the rebuild next time.
    """
    key = range_table_key(grid, n_angles, max_range_m, occupied_threshold)
    root = Path(cache_dir) if cache_dir is not None else default_cache_dir()
    entry = root / f"range_table-{key}"
    if entry.is_dir():
        try:
            return _load(entry, key, grid, int(n_angles))
        except (OSError, ValueError, KeyError, TypeError, EOFError):
            shutil.rmtree(entry, ignore_errors=True)  # corrupt or partial: rebuild
    ray_map = prepare_ray_map(grid, occupied_threshold)
    table = build_range_table(ray_map, grid.free_mask(occupied_threshold), n_angles, max_range_m)
    with contextlib.suppress(OSError):
        _store(table, entry, key, occupied_threshold)
    return table
