"""Read and write ROS map_server maps (a YAML file next to an 8-bit PGM image).

The image's row 0 is the top of the map (largest y) and its columns run along x, so cell
``[ix, iy]`` is pixel ``(row = height - 1 - iy, column = ix)``. A pixel value v (0..255)
gives p = (255 - v) / 255 (``negate: 0``) or v / 255 (``negate: 1``). In ``trinary`` mode
(the default) p > occupied_thresh is occupied (1.0), p < free_thresh free (0.0), anything
else unknown; in ``scale`` mode they give 1.0 / 0.0 and values in between
scale linearly, (p - free_thresh) / (occupied_thresh - free_thresh). A PGM has no alpha
channel, so in scale mode pixel 205 (map_saver's unknown; 50 when negated) marks unknown.
Only the YAML's flat ``key: value`` lines are parsed (no PyYAML needed).
"""

from __future__ import annotations

import os
import re
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from converters.atomic import atomic_path
from converters.errors import InputError
from converters.limits import (
    MAX_ABS_POSITION_M,
    MAX_MAP_CELLS,
    MAX_RESOLUTION_M,
    MIN_RESOLUTION_M,
    check_finite_in,
)
from mcl.types import OccupancyGrid

_REQUIRED = ("image", "resolution", "origin")


def _parse_yaml(path: Path) -> dict[str, str]:
    """Return the flat ``key: value`` pairs of a map YAML (comments and quotes removed)."""
    try:
        text = path.read_text()
    except UnicodeDecodeError:
        raise InputError(path, "map YAML is not text") from None
    except IsADirectoryError:
        raise InputError(path, "map YAML is a directory, not a file") from None
    out: dict[str, str] = {}
    for line_no, raw in enumerate(text.splitlines(), start=1):
        line = raw.split("#", 1)[0].strip()
        if not line:
            continue
        key, sep, value = line.partition(":")
        if not sep or not key.strip():
            raise InputError(path, f"expected 'key: value', got {line[:60]!r}", line_no)
        out[key.strip()] = value.strip().strip("'\"")
    missing = [k for k in _REQUIRED if k not in out]
    if missing:
        raise InputError(path, f"map YAML lacks {', '.join(missing)}")
    return out


def _number(path: Path, fields: dict[str, str], key: str, default: float | None = None) -> float:
    """Return a numeric YAML field, or raise InputError."""
    if key not in fields:
        if default is None:
            raise InputError(path, f"map YAML lacks {key}")
        return default
    try:
        return float(fields[key])
    except ValueError:
        raise InputError(path, f"{key} is not a number: {fields[key]!r}") from None


def _origin(path: Path, text: str) -> tuple[float, float, float]:
    """Parse ``[x, y, yaw]``."""
    parts = [p for p in re.split(r"[\s,\[\]]+", text) if p]
    try:
        x, y, yaw = (float(p) for p in parts)
    except ValueError:
        raise InputError(path, f"origin must be [x, y, yaw], got {text[:60]!r}") from None
    if not all(check_finite_in(v, -MAX_ABS_POSITION_M, MAX_ABS_POSITION_M) for v in (x, y, yaw)):
        raise InputError(
            path, f"origin [{x:g}, {y:g}, {yaw:g}] is not finite or beyond {MAX_ABS_POSITION_M:g} m"
        )
    return x, y, yaw


def read_pgm(path: Path) -> NDArray[np.uint8]:
    """Read an 8-bit binary (P5) or ASCII (P2) PGM image as (rows, columns) uint8."""
    try:
        data = path.read_bytes()
    except FileNotFoundError:
        raise InputError(path, "map image: no such file") from None
    except IsADirectoryError:
        raise InputError(path, "map image is a directory, not a file") from None
    except OSError as exc:
        raise InputError(path, f"map image: cannot read: {exc.strerror or exc}") from None
    tokens: list[bytes] = []
    pos = 0
    while len(tokens) < 4:
        m = re.compile(rb"\s*(#[^\n]*\n\s*)*(\S+)").match(data, pos)
        if m is None:
            raise InputError(path, "truncated PGM header")
        tokens.append(m.group(2))
        pos = m.end()
    magic = tokens[0]
    if magic not in (b"P5", b"P2"):
        raise InputError(path, f"not an 8-bit PGM (magic {magic[:4]!r}; need P5 or P2)")
    try:
        width, height, maxval = (int(t) for t in tokens[1:4])
    except ValueError:
        raise InputError(path, "bad PGM header") from None
    if width <= 0 or height <= 0 or not 0 < maxval < 256:
        raise InputError(path, f"unsupported PGM: {width}x{height}, maxval {maxval} (need 8 bit)")
    n = width * height
    if n > MAX_MAP_CELLS:
        raise InputError(path, f"PGM of {width}x{height} pixels is too large")
    if magic == b"P5":
        body = data[pos + 1 :]
        pixels = np.frombuffer(body, dtype=np.uint8)
        if pixels.size < n:
            raise InputError(path, f"PGM has {pixels.size} pixels, expected {n}")
        pixels = pixels[:n]
    else:
        try:
            pixels = np.array(data[pos:].split(), dtype=np.int64)
        except ValueError:
            raise InputError(path, "PGM pixel is not a number") from None
        if pixels.size != n or pixels.min(initial=0) < 0 or pixels.max(initial=0) > maxval:
            raise InputError(path, f"PGM has {pixels.size} valid pixels, expected {n}")
    if maxval != 255:
        pixels = np.rint(pixels.astype(np.float64) * 255.0 / maxval)
    return pixels.astype(np.uint8).reshape(height, width)


def check_has_free_cell(
    path: object, occupancy: NDArray[np.float64], unknown: NDArray[np.bool_]
) -> None:
    """Raise InputError unless some known cell is more likely free than occupied."""
    if not ((occupancy < 0.5) & ~unknown).any():
        raise InputError(path, "the map has no free cell (every cell is occupied or unknown)")


def read_ros_map(yaml_path: str | os.PathLike[str]) -> OccupancyGrid:
    """Read a ROS map_server map (YAML + PGM) into an OccupancyGrid indexed [ix, iy]."""
    path = Path(yaml_path)
    fields = _parse_yaml(path)
    resolution = _number(path, fields, "resolution")
    if not check_finite_in(resolution, MIN_RESOLUTION_M, MAX_RESOLUTION_M):
        raise InputError(
            path,
            f"resolution {resolution:g} m is outside [{MIN_RESOLUTION_M:g}, "
            f"{MAX_RESOLUTION_M:g}] m",
        )
    x0, y0, yaw = _origin(path, fields["origin"])
    if yaw != 0.0:
        raise InputError(path, f"origin yaw {yaw} is not supported (only 0)")
    negate = fields.get("negate", "0").lower() in ("1", "true", "yes")
    occupied_thresh = _number(path, fields, "occupied_thresh", 0.65)
    free_thresh = _number(path, fields, "free_thresh", 0.196)
    for key, value in (("occupied_thresh", occupied_thresh), ("free_thresh", free_thresh)):
        if not check_finite_in(value, 0.0, 1.0):
            raise InputError(path, f"{key} {value:g} is outside [0, 1]")
    mode = fields.get("mode", "trinary")
    if mode not in ("trinary", "scale"):
        raise InputError(path, f"mode {mode!r} is not supported (trinary or scale)")
    if not fields["image"]:
        raise InputError(path, "image is empty")
    pixels = read_pgm(path.parent / fields["image"])
    v = pixels.astype(np.float64)
    p = v / 255.0 if negate else (255.0 - v) / 255.0
    occupied, free = p > occupied_thresh, p < free_thresh
    if mode == "trinary":
        unknown = ~(occupied | free)
        occupancy = np.where(occupied, 1.0, 0.0)
    else:
        unknown = (pixels == (50 if negate else 205)) & ~(occupied | free)
        span = occupied_thresh - free_thresh
        scaled = np.clip((p - free_thresh) / span, 0.0, 1.0) if span > 0 else p
        occupancy = np.where(occupied, 1.0, np.where(free, 0.0, scaled))
    occupancy = np.where(unknown, 1.0, occupancy)
    check_has_free_cell(path, occupancy, unknown)
    # image rows run from the top (max y) down; columns are x: [row, col] -> [ix, iy]
    return OccupancyGrid(
        occupancy=np.ascontiguousarray(occupancy[::-1].T),
        unknown=np.ascontiguousarray(unknown[::-1].T),
        resolution_m=resolution,
        origin_x_m=x0,
        origin_y_m=y0,
    )


def write_ros_map(grid: OccupancyGrid, yaml_path: str | os.PathLike[str]) -> Path:
    """Write ``grid`` as a map_server map (``mode: scale``, P5 PGM beside the YAML); return it.

    Known cells round-trip within 1/255; unknown cells are written as 205, the map_server
    convention, and read back as unknown. Both files are written atomically.
    """
    path = Path(yaml_path)
    pgm_path = path.with_suffix(".pgm")
    occ = np.clip(grid.occupancy, 0.0, 1.0)
    pixels = np.rint(255.0 - occ * 255.0).astype(np.uint8)
    # 205 would read back as unknown: nudge known cells with that value to 204 or 206
    clash = (~grid.unknown) & (pixels == 205)
    pixels[clash] = np.where(occ[clash] > (255 - 205) / 255, 204, 206)
    pixels[grid.unknown] = 205
    image = np.ascontiguousarray(pixels.T[::-1])  # [ix, iy] -> [row from top, col]
    height, width = image.shape
    header = f"P5\n{width} {height}\n255\n".encode()
    _atomic_write(pgm_path, header + image.tobytes())
    text = (
        f"image: {pgm_path.name}\n"
        "mode: scale\n"
        f"resolution: {grid.resolution_m!r}\n"
        f"origin: [{grid.origin_x_m!r}, {grid.origin_y_m!r}, 0.0]\n"
        "negate: 0\n"
        "occupied_thresh: 1.0\n"
        "free_thresh: 0.0\n"
    )
    _atomic_write(path, text.encode())
    return path


def _atomic_write(path: Path, data: bytes) -> None:
    """Write ``data`` to ``path`` through a temporary file in the same directory."""
    with atomic_path(path) as tmp:
        tmp.write_bytes(data)
