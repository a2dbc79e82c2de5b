"""Landmark map files: a plain-text list of landmarks in metres plus an optional cell grid.

Format ``mcl-landmark-map 1`` (UTF-8 text, one directive per line, tokens split on whitespace;
a line whose first non-blank character is ``#`` is a comment; blank lines are ignored)::

    mcl-landmark-map 1
    # id x_m y_m: map frame, metres; ids are distinct non-negative integers
    landmark 0 1.05 1.05
    landmark 1 8.95 1.55
    # optional grid: cell size (m), world position of the corner of cell (0, 0) (m), cells
    grid 0.1 0.0 0.0 100 100
    row ####...####
    ...

- The first directive is the magic ``mcl-landmark-map`` and the version ``1``.
- ``landmark ID X_M Y_M``: a landmark at (X_M, Y_M) metres in the map frame.
- ``grid RESOLUTION_M ORIGIN_X_M ORIGIN_Y_M NX NY`` (at most one) is followed by exactly NY
  ``row`` lines of NX cell characters each, the top row (largest y, iy = NY - 1) first, x
  increasing to the right, as the map looks from above. Cell characters: ``.`` or ``1`` free,
  ``#`` or ``0`` obstacle (the seed's 1 = free, 0 = obstacle), ``?`` unknown, ``L`` an
  obstacle cell holding a landmark. An ``L`` cell with no listed landmark inside it adds a
  landmark at the cell centre, with the next id above the largest one in use (cells taken top
  row first, left to right).

Grids are binary: the writer writes cells with P(occupied) >= 0.5 as obstacles, and ``L`` for
obstacle cells that hold a listed landmark. Writing then reading returns the same landmarks
(floats are written in their shortest round-trip form) and the same binary grid. The reader
raises ``InputError`` with "file:line: problem" on the first bad line.
"""

from __future__ import annotations

import io
import math
import os
from collections.abc import Iterable
from pathlib import Path
from typing import IO

import numpy as np

from converters.atomic import atomic_path
from converters.errors import InputError
from mcl.landmarks.map import LandmarkMap
from mcl.types import OccupancyGrid

MAGIC = "mcl-landmark-map"
VERSION = "1"
FREE_CHARS = ".1"
OBSTACLE_CHARS = "#0"
LANDMARK_CHAR = "L"
UNKNOWN_CHAR = "?"
_CELL_CHARS = FREE_CHARS + OBSTACLE_CHARS + LANDMARK_CHAR + UNKNOWN_CHAR


def _float(name: str, text: str, token: str, line: int) -> float:
    try:
        v = float(token)
    except ValueError:
        raise InputError(name, f"{text}: not a number: {token!r}", line) from None
    if not math.isfinite(v):
        raise InputError(name, f"{text}: must be finite, got {token!r}", line)
    return v


def _int(name: str, text: str, token: str, line: int) -> int:
    try:
        v = int(token)
    except ValueError:
        raise InputError(name, f"{text}: not an integer: {token!r}", line) from None
    return v


def _lines(source: str | os.PathLike[str] | IO[str] | IO[bytes]) -> tuple[str, list[str]]:
    """Return (display name, lines) of a path or a text or binary stream."""
    if isinstance(source, (str, os.PathLike)):
        name = str(source)
        try:
            data = Path(source).read_bytes()
        except FileNotFoundError:
            raise InputError(name, "no such file") from None
    else:
        name = str(getattr(source, "name", "<stream>"))
        raw = source.read()
        data = raw.encode() if isinstance(raw, str) else raw
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as exc:
        line = data[: exc.start].count(b"\n") + 1
        raise InputError(name, "not UTF-8 text", line) from None
    return name, text.splitlines()


def read_landmark_map(source: str | os.PathLike[str] | IO[str] | IO[bytes]) -> LandmarkMap:
    """Return the landmark map (landmarks in metres, optional grid) of a map file or stream."""
    name, lines = _lines(source)
    ids: list[int] = []
    xs: list[float] = []
    ys: list[float] = []
    id_line: dict[int, int] = {}
    seen_magic = False
    grid_spec: tuple[float, float, float, int, int] | None = None
    grid_line = 0
    rows: list[str] = []
    for k, raw in enumerate(lines, start=1):
        stripped = raw.strip()
        if not stripped or stripped.startswith("#"):
            continue
        tokens = stripped.split()
        key = tokens[0]
        if not seen_magic:
            if key != MAGIC:
                raise InputError(name, f"expected '{MAGIC} {VERSION}' first, got {key!r}", k)
            if len(tokens) != 2 or tokens[1] != VERSION:
                raise InputError(name, f"unsupported version line {stripped!r}", k)
            seen_magic = True
            continue
        if grid_spec is not None and len(rows) < grid_spec[4] and key != "row":
            raise InputError(
                name, f"expected {grid_spec[4] - len(rows)} more 'row' lines, got {key!r}", k
            )
        if key == "landmark":
            if len(tokens) != 4:
                raise InputError(name, "landmark needs ID X_M Y_M", k)
            lid = _int(name, "landmark id", tokens[1], k)
            if lid < 0:
                raise InputError(name, f"landmark id must be >= 0, got {lid}", k)
            if lid in id_line:
                raise InputError(name, f"landmark id {lid} already used on line {id_line[lid]}", k)
            id_line[lid] = k
            ids.append(lid)
            xs.append(_float(name, "landmark x_m", tokens[2], k))
            ys.append(_float(name, "landmark y_m", tokens[3], k))
        elif key == "grid":
            if grid_spec is not None:
                raise InputError(name, f"a second grid (the first is on line {grid_line})", k)
            if len(tokens) != 6:
                raise InputError(name, "grid needs RESOLUTION_M ORIGIN_X_M ORIGIN_Y_M NX NY", k)
            res = _float(name, "grid resolution_m", tokens[1], k)
            ox = _float(name, "grid origin_x_m", tokens[2], k)
            oy = _float(name, "grid origin_y_m", tokens[3], k)
            nx = _int(name, "grid nx", tokens[4], k)
            ny = _int(name, "grid ny", tokens[5], k)
            if not res > 0:
                raise InputError(name, f"grid resolution_m must be > 0, got {res}", k)
            if nx < 1 or ny < 1:
                raise InputError(name, f"grid size must be at least 1 x 1, got {nx} x {ny}", k)
            grid_spec, grid_line = (res, ox, oy, nx, ny), k
        elif key == "row":
            if grid_spec is None:
                raise InputError(name, "a row before any grid line", k)
            if len(rows) >= grid_spec[4]:
                raise InputError(name, f"more rows than the grid's {grid_spec[4]}", k)
            if len(tokens) != 2:
                raise InputError(name, "row needs one token of cell characters", k)
            cells = tokens[1]
            if len(cells) != grid_spec[3]:
                raise InputError(
                    name, f"row has {len(cells)} cells, the grid says {grid_spec[3]}", k
                )
            bad = sorted(set(cells) - set(_CELL_CHARS))
            if bad:
                raise InputError(name, f"unknown cell character {bad[0]!r} (use {_CELL_CHARS})", k)
            rows.append(cells)
        else:
            raise InputError(name, f"unknown directive {key!r} (landmark, grid, row)", k)
    if not seen_magic:
        raise InputError(name, f"empty file: no '{MAGIC} {VERSION}' line", max(len(lines), 1))
    if grid_spec is not None and len(rows) < grid_spec[4]:
        raise InputError(
            name, f"the grid needs {grid_spec[4]} rows, the file ends after {len(rows)}",
            max(len(lines), 1),
        )  # fmt: skip
    grid = None
    if grid_spec is not None:
        grid, ids, xs, ys = _grid(grid_spec, rows, ids, xs, ys)
    if not ids and grid is None:
        raise InputError(name, "no landmarks and no grid", max(len(lines), 1))
    return LandmarkMap(
        np.array(xs, dtype=np.float64), np.array(ys, dtype=np.float64),
        np.array(ids, dtype=np.int64), grid,
    )  # fmt: skip


def _grid(
    spec: tuple[float, float, float, int, int],
    rows: list[str],
    ids: list[int],
    xs: list[float],
    ys: list[float],
) -> tuple[OccupancyGrid, list[int], list[float], list[float]]:
    """Return the grid of the rows and the landmarks with those of unlisted ``L`` cells added."""
    res, ox, oy, nx, ny = spec
    chars = np.array([list(r) for r in rows]).reshape(ny, nx)[::-1].T  # [ix, iy]
    unknown = chars == UNKNOWN_CHAR
    obstacle = np.isin(chars, list(OBSTACLE_CHARS + LANDMARK_CHAR))
    occupancy = np.where(obstacle | unknown, 1.0, 0.0)
    grid = OccupancyGrid(occupancy, np.ascontiguousarray(unknown), res, ox, oy)
    have = {_cell(grid, x, y) for x, y in zip(xs, ys, strict=True)}
    next_id = max(ids) + 1 if ids else 0
    ids, xs, ys = list(ids), list(xs), list(ys)
    for iy in range(ny - 1, -1, -1):  # top row first, as in the file
        for ix in range(nx):
            if chars[ix, iy] == LANDMARK_CHAR and (ix, iy) not in have:
                ids.append(next_id)
                xs.append(ox + (ix + 0.5) * res)
                ys.append(oy + (iy + 0.5) * res)
                next_id += 1
    return grid, ids, xs, ys


def _cell(grid: OccupancyGrid, x_m: float, y_m: float) -> tuple[int, int]:
    """Return the (ix, iy) cell holding a point (may be off the grid)."""
    return (
        math.floor((x_m - grid.origin_x_m) / grid.resolution_m),
        math.floor((y_m - grid.origin_y_m) / grid.resolution_m),
    )


def format_landmark_map(lmap: LandmarkMap, comments: Iterable[str] = ()) -> str:
    """Return the text of ``lmap`` in format ``mcl-landmark-map 1`` (``comments`` on top)."""
    out = [f"# {c}" for c in comments]
    out += [f"{MAGIC} {VERSION}", "# landmark ID X_M Y_M (map frame, metres)"]
    for lid, x, y in zip(lmap.ids.tolist(), lmap.x_m.tolist(), lmap.y_m.tolist(), strict=True):
        out.append(f"landmark {lid} {float(x)!r} {float(y)!r}")
    g = lmap.grid
    if g is not None:
        nx, ny = g.shape
        chars = np.where(g.occupancy >= 0.5, "#", ".").astype("<U1")
        chars[g.unknown] = UNKNOWN_CHAR
        for x, y in zip(lmap.x_m.tolist(), lmap.y_m.tolist(), strict=True):
            ix, iy = _cell(g, x, y)
            if 0 <= ix < nx and 0 <= iy < ny and chars[ix, iy] == "#":
                chars[ix, iy] = LANDMARK_CHAR
        out.append("# grid RESOLUTION_M ORIGIN_X_M ORIGIN_Y_M NX NY; rows top (largest y) first")
        out.append(
            f"grid {float(g.resolution_m)!r} {float(g.origin_x_m)!r} {float(g.origin_y_m)!r} "
            f"{nx} {ny}"
        )
        for iy in range(ny - 1, -1, -1):
            out.append("row " + "".join(chars[:, iy].tolist()))
    return "\n".join(out) + "\n"


def dump_landmark_map(lmap: LandmarkMap, stream: IO[bytes]) -> None:
    """Write ``lmap`` as UTF-8 text to a binary stream (e.g. io.BytesIO)."""
    stream.write(format_landmark_map(lmap).encode("utf-8"))


def write_landmark_map(
    path: str | os.PathLike[str], lmap: LandmarkMap, comments: Iterable[str] = ()
) -> Path:
    """Write ``lmap`` to ``path`` atomically (temp file + rename); return the path."""
    out = Path(path)
    with atomic_path(out) as tmp:
        tmp.write_text(format_landmark_map(lmap, comments), encoding="utf-8")
    return out


def loads_landmark_map(text: str) -> LandmarkMap:
    """Return the landmark map of a file's text (reading ``<string>``)."""
    stream = io.StringIO(text)
    stream.name = "<string>"  # type: ignore[misc]
    return read_landmark_map(stream)
