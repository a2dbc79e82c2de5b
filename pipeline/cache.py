"""Bounded on-disk cache of prepared ray-casting maps: range tables, coarse tables, (P)CDDTs.

Layout: ``<cache_dir>/<kind>-<key>/`` (kind ``range_table``, ``coarse``, ``cddt`` or
``pcddt``) holding
one ``.npy`` per array and ``meta.json`` (parameters, shapes, dtypes, CRC-32 of each array).
An entry is written into a temporary sibling folder and renamed into place (atomic on one
file system), so readers never see a partial entry; an entry that fails to load or validate
is removed and rebuilt, never used. The cache holds at most ``MCL_CACHE_MAX_MB`` megabytes
(default :data:`DEFAULT_MAX_MB`): storing an entry evicts the least recently used ones
(a hit marks an entry used). The folder is ``$MCL_CACHE_DIR``, else ``~/.cache/wean-mcl``.
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import math
import os
import shutil
import tempfile
import time
import zlib
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from mcl.raycast.cddt import Cddt, build_cddt
from mcl.raycast.coarse_table import CoarseTable
from mcl.raycast.ray_map import prepare_ray_map
from mcl.raycast.table import RangeTable, build_range_table
from mcl.types import OccupancyGrid

__all__ = [
    "DEFAULT_MAX_MB",
    "FORMAT_VERSION",
    "CacheEntry",
    "cache_max_bytes",
    "cddt_key",
    "clear_cache",
    "coarse_key",
    "default_cache_dir",
    "list_entries",
    "load_or_build_cddt",
    "load_or_build_coarse",
    "load_or_build_range_table",
    "range_table_key",
]

FORMAT_VERSION = 1  # bump when the table's semantics or the files' layout change
CDDT_FORMAT_VERSION = 1  # bump when the CDDT's semantics or the files' layout change
COARSE_FORMAT_VERSION = 1  # bump when the coarse table's semantics or files change
DEFAULT_MAX_MB = 2048.0
_ENV = "MCL_CACHE_DIR"
_ENV_MAX = "MCL_CACHE_MAX_MB"
_KINDS = ("range_table", "coarse", "cddt", "pcddt")
_LOAD_ERRORS = (OSError, ValueError, KeyError, TypeError, EOFError)


def default_cache_dir() -> Path:
    """Return ``$MCL_CACHE_DIR`` if set, else ``~/.cache/wean-mcl``."""
    env = os.environ.get(_ENV)
    return Path(env).expanduser() if env else Path.home() / ".cache" / "wean-mcl"


def cache_max_bytes() -> int:
    """Return the cache's size cap in bytes: ``$MCL_CACHE_MAX_MB`` MB, else DEFAULT_MAX_MB."""
    from converters.errors import InputError

    text = os.environ.get(_ENV_MAX, "").strip()
    if not text:
        return int(DEFAULT_MAX_MB * 1e6)
    try:
        mb = float(text)
    except ValueError:
        raise InputError(_ENV_MAX, f"not a number: {text[:30]!r}") from None
    if not (math.isfinite(mb) and mb >= 0):
        raise InputError(_ENV_MAX, f"must be a finite number of MB >= 0, got {text[:30]!r}")
    return int(mb * 1e6)


@dataclass(frozen=True)
class CacheEntry:
    """One cache entry: its folder, kind, bytes on disk and last use (seconds since epoch)."""

    path: Path
    kind: str
    nbytes: int
    last_used_s: float


def _entry_kind(path: Path) -> str | None:
    """Return the kind of a cache entry folder name, None for anything else."""
    kind, sep, key = path.name.rpartition("-")
    return kind if sep and kind in _KINDS and len(key) == 32 else None


def list_entries(cache_dir: Path | None = None) -> list[CacheEntry]:
    """Return the cache's entries, least recently used first (temporaries excluded)."""
    root = Path(cache_dir) if cache_dir is not None else default_cache_dir()
    out = []
    with contextlib.suppress(OSError):
        for p in root.iterdir():
            kind = _entry_kind(p)
            if kind is None or not p.is_dir():
                continue
            with contextlib.suppress(OSError):
                size = sum(f.stat().st_size for f in p.iterdir() if f.is_file())
                out.append(CacheEntry(p, kind, size, p.stat().st_mtime))
    return sorted(out, key=lambda e: (e.last_used_s, e.path.name))


def clear_cache(cache_dir: Path | None = None) -> tuple[int, int]:
    """Remove every entry (and leftover temporaries); return (entries removed, bytes freed)."""
    root = Path(cache_dir) if cache_dir is not None else default_cache_dir()
    entries = list_entries(root)
    for e in entries:
        shutil.rmtree(e.path, ignore_errors=True)
    with contextlib.suppress(OSError):
        for p in root.iterdir():
            if p.is_dir() and p.name.startswith(".") and ".tmp-" in p.name:
                shutil.rmtree(p, ignore_errors=True)
    return len(entries), sum(e.nbytes for e in entries)


def _touch(entry: Path) -> None:
    """Mark an entry used now (its folder's mtime orders the LRU eviction)."""
    with contextlib.suppress(OSError):
        now = time.time()
        os.utime(entry, (now, now))


def _evict(root: Path, keep: Path, max_bytes: int) -> None:
    """Remove least recently used entries (never ``keep``) until the total fits ``max_bytes``."""
    entries = list_entries(root)
    total = sum(e.nbytes for e in entries)
    for e in entries:
        if total <= max_bytes:
            break
        if e.path == keep:
            continue
        shutil.rmtree(e.path, ignore_errors=True)
        total -= e.nbytes


def _key(fields: dict[str, Any]) -> str:
    """Return the 32-hex-digit key of a JSON-able description."""
    return hashlib.sha256(json.dumps(fields, sort_keys=True).encode()).hexdigest()[:32]


def _rows_hash(rows: NDArray[np.bool_] | None) -> str | None:
    """Return the SHA-256 of a (nx, ny) row mask's packed bits (None: every free cell)."""
    if rows is None:
        return None
    packed = np.packbits(np.ascontiguousarray(rows, dtype=bool), axis=None)
    return hashlib.sha256(packed.tobytes() + repr(rows.shape).encode()).hexdigest()


def range_table_key(
    grid: OccupancyGrid,
    n_angles: int,
    max_range_m: float,
    occupied_threshold: float,
    rows: NDArray[np.bool_] | None = None,
) -> str:
    """Return the hex key of a range table: map content hash + parameters + format version."""
    fields: dict[str, Any] = {
        "grid": grid.content_hash(),
        "n_angles": int(n_angles),
        "max_range_m": float(max_range_m).hex(),
        "occupied_threshold": float(occupied_threshold).hex(),
        "format": FORMAT_VERSION,
    }
    if rows is not None:
        fields["rows"] = _rows_hash(rows)
    return _key(fields)


def coarse_key(
    grid: OccupancyGrid,
    rows: NDArray[np.bool_],
    n_angles: int,
    max_range_m: float,
    occupied_threshold: float,
    block_cells: int,
    dtype: type[np.unsignedinteger[Any]],
) -> str:
    """Return the hex key of a coarse table: map, its rows, parameters and format version."""
    return _key(
        {
            "grid": grid.content_hash(),
            "rows": _rows_hash(rows),
            "n_angles": int(n_angles),
            "max_range_m": float(max_range_m).hex(),
            "occupied_threshold": float(occupied_threshold).hex(),
            "block_cells": int(block_cells),
            "dtype": np.dtype(dtype).name,
            "format": f"coarse-{COARSE_FORMAT_VERSION}",
        }
    )


def cddt_key(grid: OccupancyGrid, n_angles: int, pruned: bool, occupied_threshold: float) -> str:
    """Return the hex key of a (P)CDDT: map content hash + parameters + format version."""
    return _key(
        {
            "grid": grid.content_hash(),
            "n_angles": int(n_angles),
            "pruned": bool(pruned),
            "occupied_threshold": float(occupied_threshold).hex(),
            "format": f"cddt-{CDDT_FORMAT_VERSION}",
        }
    )


def _crc(a: np.ndarray) -> int:
    """Return the CRC-32 of an array's C-order bytes."""
    return zlib.crc32(np.ascontiguousarray(a).view(np.uint8).reshape(-1).data) & 0xFFFFFFFF


def _describe(arrays: dict[str, np.ndarray]) -> dict[str, Any]:
    """Return each array's shape and CRC-32 under ``<name>_shape`` and ``<name>_crc32``."""
    out: dict[str, Any] = {}
    for name, a in arrays.items():
        out[f"{name}_shape"] = list(a.shape)
        out[f"{name}_crc32"] = _crc(a)
    return out


def _load_arrays(entry: Path, names: dict[str, Any], meta: dict[str, Any]) -> dict[str, np.ndarray]:
    """Return the named arrays of ``entry``; raise ValueError unless dtype/shape/CRC match."""
    out = {}
    for name, dtype in names.items():
        a = np.load(entry / f"{name}.npy", allow_pickle=False)
        ok = (
            a.dtype == dtype
            and list(a.shape) == meta[f"{name}_shape"]
            and a.flags.c_contiguous
            and _crc(a) == meta[f"{name}_crc32"]
        )
        if not ok:
            raise ValueError(f"cache entry array {name} does not match its metadata")
        out[name] = a
    return out


def _read_meta(entry: Path, key: str, fmt: object) -> dict[str, Any]:
    """Return ``entry``'s metadata; raise ValueError if its format or key differ."""
    meta = json.loads((entry / "meta.json").read_text())
    if not isinstance(meta, dict) or meta.get("format") != fmt or meta.get("key") != key:
        raise ValueError("cache entry has another format or key")
    return meta


_TABLE_ARRAYS: dict[str, Any] = {"cell_index": np.int32, "ranges_cm": np.uint16}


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
        **_describe(_table_arrays(table)),
    }


def _load(entry: Path, key: str, grid: OccupancyGrid, n_angles: int) -> RangeTable:
    """Return the table stored in ``entry``; raise ValueError/OSError if anything is off."""
    meta = _read_meta(entry, key, FORMAT_VERSION)
    a = _load_arrays(entry, _TABLE_ARRAYS, meta)
    cell_index, ranges_cm = a["cell_index"], a["ranges_cm"]
    n_free = int(np.count_nonzero(cell_index >= 0))
    if cell_index.shape != grid.shape or ranges_cm.shape != (n_free, n_angles):
        raise ValueError("cache entry arrays do not match the map")
    return RangeTable(
        cell_index=cell_index,
        ranges_cm=ranges_cm,
        n_angles=int(meta["n_angles"]),
        resolution_m=float(meta["resolution_m"]),
        origin_x_m=float(meta["origin_x_m"]),
        origin_y_m=float(meta["origin_y_m"]),
        max_range_m=float(meta["max_range_m"]),
    )


def _store_arrays(arrays: dict[str, np.ndarray], meta: dict[str, Any], entry: Path) -> None:
    """Write arrays + meta to ``entry`` atomically (temp folder + rename); losing a race is fine."""
    entry.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{entry.name}.tmp-", dir=entry.parent))
    try:
        for name, a in arrays.items():
            np.save(tmp / f"{name}.npy", a, allow_pickle=False)
        (tmp / "meta.json").write_text(json.dumps(meta))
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


def _store_bounded(arrays: dict[str, np.ndarray], meta: dict[str, Any], entry: Path) -> None:
    """Store an entry unless it alone exceeds the cap, then evict down to the cap."""
    cap = cache_max_bytes()
    if sum(a.nbytes for a in arrays.values()) > cap:
        return
    with contextlib.suppress(OSError):
        _store_arrays(arrays, meta, entry)
        _evict(entry.parent, entry, cap)


def _table_arrays(table: RangeTable) -> dict[str, np.ndarray]:
    """Return a range table's arrays by file name."""
    return {"cell_index": table.cell_index, "ranges_cm": table.ranges_cm}


def _cached(entry: Path, load: Any) -> Any:
    """Return ``load(entry)`` marking the entry used; None (entry removed) if it is corrupt."""
    if not entry.is_dir():
        return None
    try:
        out = load(entry)
    except _LOAD_ERRORS:
        shutil.rmtree(entry, ignore_errors=True)  # corrupt or partial: rebuild
        return None
    _touch(entry)
    return out


def load_or_build_range_table(
    grid: OccupancyGrid,
    n_angles: int,
    max_range_m: float,
    occupied_threshold: float = 0.35,
    cache_dir: Path | None = None,
    rows: NDArray[np.bool_] | None = None,
) -> RangeTable:
    """Return the range table of ``grid`` from the disk cache, building and storing it if absent.

    The table covers the (nx, ny) ``rows`` cells (default ``grid.free_mask(occupied_threshold)``;
    they must be free there) on the ray map ``prepare_ray_map(grid, occupied_threshold)``.
    Arrays are loaded fully into memory (writable, C-contiguous). An unwritable cache folder
    only costs the rebuild next time.
    """
    cache_max_bytes()  # a bad MCL_CACHE_MAX_MB fails before the build
    key = range_table_key(grid, n_angles, max_range_m, occupied_threshold, rows)
    root = Path(cache_dir) if cache_dir is not None else default_cache_dir()
    entry = root / f"range_table-{key}"
    hit = _cached(entry, lambda e: _load(e, key, grid, int(n_angles)))
    if hit is not None:
        return hit  # type: ignore[no-any-return]
    ray_map = prepare_ray_map(grid, occupied_threshold)
    free = grid.free_mask(occupied_threshold) if rows is None else rows
    table = build_range_table(ray_map, free, n_angles, max_range_m)
    _store_bounded(_table_arrays(table), _meta(table, key, occupied_threshold), entry)
    return table


_CDDT_ARRAYS: dict[str, Any] = {
    "offsets": np.int32, "z_q": np.uint16, "z_min": np.float64, "w_min": np.float64,
    "cos_a": np.float64, "sin_a": np.float64,
}  # fmt: skip


def _load_cddt(entry: Path, key: str, grid: OccupancyGrid, occupied_threshold: float) -> Cddt:
    """Return the (P)CDDT stored in ``entry``; raise ValueError/OSError if anything is off."""
    meta = _read_meta(entry, key, f"cddt-{CDDT_FORMAT_VERSION}")
    a = _load_arrays(entry, _CDDT_ARRAYS, meta)
    n_angles = a["cos_a"].shape[0]
    n_rows = int(meta["n_rows"])
    offsets = a["offsets"]
    ok = (
        offsets.shape == (n_angles * n_rows + 1,)
        and all(a[k].shape == (n_angles,) for k in ("z_min", "w_min", "sin_a"))
        and int(offsets[0]) == 0
        and int(offsets[-1]) == a["z_q"].shape[0]
        and bool(np.all(np.diff(offsets) >= 0))
    )
    if not ok:
        raise ValueError("cache entry arrays are inconsistent")
    ray_map = prepare_ray_map(grid, occupied_threshold)
    return Cddt(
        offsets=offsets, z_q=a["z_q"], z_min=a["z_min"], w_min=a["w_min"], cos_a=a["cos_a"],
        sin_a=a["sin_a"], n_rows=n_rows, z_scale=float(meta["z_scale"]),
        occupied=ray_map.occupied, resolution_m=ray_map.resolution_m,
        origin_x_m=ray_map.origin_x_m, origin_y_m=ray_map.origin_y_m,
        pruned=bool(meta["pruned"]),
    )  # fmt: skip


def load_or_build_cddt(
    grid: OccupancyGrid,
    n_angles: int,
    pruned: bool,
    occupied_threshold: float = 0.35,
    cache_dir: Path | None = None,
) -> Cddt:
    """Return the (P)CDDT of ``grid`` from the disk cache, building and storing it if absent."""
    cache_max_bytes()  # a bad MCL_CACHE_MAX_MB fails before the build
    key = cddt_key(grid, n_angles, pruned, occupied_threshold)
    root = Path(cache_dir) if cache_dir is not None else default_cache_dir()
    entry = root / f"{'pcddt' if pruned else 'cddt'}-{key}"
    hit = _cached(entry, lambda e: _load_cddt(e, key, grid, occupied_threshold))
    if hit is not None:
        return hit  # type: ignore[no-any-return]
    t = build_cddt(prepare_ray_map(grid, occupied_threshold), n_angles, pruned)
    arrays: dict[str, np.ndarray] = {k: getattr(t, k) for k in _CDDT_ARRAYS}
    meta = {
        "format": f"cddt-{CDDT_FORMAT_VERSION}", "key": key, "n_rows": t.n_rows,
        "z_scale": t.z_scale, "pruned": t.pruned, "occupied_threshold": occupied_threshold,
        **_describe(arrays),
    }  # fmt: skip
    _store_bounded(arrays, meta, entry)
    return t


def _load_coarse(
    entry: Path, key: str, grid: OccupancyGrid, n_angles: int, dtype: type[np.unsignedinteger[Any]]
) -> tuple[CoarseTable, NDArray[np.int32]]:
    """Return the coarse table and neighbour rows in ``entry``; ValueError if anything is off."""
    meta = _read_meta(entry, key, f"coarse-{COARSE_FORMAT_VERSION}")
    names = {"cell_index": np.int32, "ranges_q": dtype, "sample_xy_m": np.float64}
    a = _load_arrays(entry, {**names, "nbr_rows": np.int32}, meta)
    n_rows = a["ranges_q"].shape[0]
    cell_index, nbr = a["cell_index"], a["nbr_rows"]
    ok = (
        cell_index.shape == grid.shape
        and a["ranges_q"].shape == (n_rows, n_angles)
        and a["sample_xy_m"].shape == (n_rows, 2)
        and nbr.shape == (n_rows, 8)
        and (n_rows == 0 or (int(cell_index.max()) < n_rows and int(nbr.max()) < n_rows))
        and int(cell_index.min(initial=-1)) >= -1
        and int(nbr.min(initial=-1)) >= -1
    )
    if not ok:
        raise ValueError("cache entry arrays do not match the map")
    t = CoarseTable(
        cell_index=cell_index, ranges_q=a["ranges_q"], sample_xy_m=a["sample_xy_m"],
        n_angles=int(n_angles), block_cells=int(meta["block_cells"]),
        quantum_m=float(meta["quantum_m"]), resolution_m=float(meta["resolution_m"]),
        origin_x_m=float(meta["origin_x_m"]), origin_y_m=float(meta["origin_y_m"]),
        max_range_m=float(meta["max_range_m"]),
    )  # fmt: skip
    return t, nbr


def load_or_build_coarse(
    grid: OccupancyGrid,
    rows: NDArray[np.bool_],
    n_angles: int,
    max_range_m: float,
    budget_mb: float,
    blocks: tuple[int, int],
    occupied_threshold: float = 0.35,
    cache_dir: Path | None = None,
) -> tuple[CoarseTable, NDArray[np.int32]]:
    """Return the coarse table of ``rows`` and its neighbour rows, from the disk cache or built.

    The table ``mcl.raycast.registry.coarse_plan`` picks for the (nx, ny) ``rows`` cells (free
    on ``prepare_ray_map(grid, occupied_threshold)``) within ``budget_mb`` MB and ``blocks``
    (smallest, largest side in cells); ValueError when none fits.
    """
    from mcl.raycast.coarse_neighbours import coarse_neighbour_rows
    from mcl.raycast.coarse_table import build_coarse_table
    from mcl.raycast.registry import require_coarse_plan

    cache_max_bytes()  # a bad MCL_CACHE_MAX_MB fails before the build
    plan = require_coarse_plan(rows, n_angles, max_range_m, grid.resolution_m, budget_mb, blocks)
    key = coarse_key(
        grid, rows, n_angles, max_range_m, occupied_threshold, plan.block_cells, plan.dtype
    )
    root = Path(cache_dir) if cache_dir is not None else default_cache_dir()
    entry = root / f"coarse-{key}"
    hit = _cached(entry, lambda e: _load_coarse(e, key, grid, int(n_angles), plan.dtype))
    if hit is not None:
        return hit  # type: ignore[no-any-return]
    ray_map = prepare_ray_map(grid, occupied_threshold)
    t = build_coarse_table(ray_map, rows, n_angles, max_range_m, plan.block_cells, plan.dtype)
    nbr = coarse_neighbour_rows(t, ray_map.occupied)
    arrays: dict[str, np.ndarray] = {
        "cell_index": t.cell_index, "ranges_q": t.ranges_q, "sample_xy_m": t.sample_xy_m,
        "nbr_rows": nbr,
    }  # fmt: skip
    meta = {
        "format": f"coarse-{COARSE_FORMAT_VERSION}", "key": key, "block_cells": t.block_cells,
        "quantum_m": t.quantum_m, "resolution_m": t.resolution_m, "origin_x_m": t.origin_x_m,
        "origin_y_m": t.origin_y_m, "max_range_m": t.max_range_m,
        "occupied_threshold": occupied_threshold, **_describe(arrays),
    }  # fmt: skip
    _store_bounded(arrays, meta, entry)
    return t, nbr
