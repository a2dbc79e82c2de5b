"""Read the course's "bee-map" occupancy map format (``wean.dat``) into an OccupancyGrid.

File layout: header lines ``robot_specifications->KEY VALUE`` (``global_mapsize_x/y`` in cm,
``resolution`` in cm per cell, ``autoshifted_x/y`` in cm), then ``global_map[0]: SIZE_Y SIZE_X``
and SIZE_X rows of SIZE_Y values. As in the course reader ``bee-map.c``, the file row is x and
the column is y. The values are P(cell is FREE) (corridors 1.0, walls 0.0) despite
``instruct.txt`` calling them occupancy; -1 marks unknown. ``bee-map.c`` stores ``1 - value``,
and so do we: occupancy = 1 - value, unknown cells hold occupancy 1.0.

The origin is taken as (autoshifted_x / 100, autoshifted_y / 100) metres: the header's
"autoshift" is the offset in cm that the map's cell (0, 0) was shifted by (0 for Wean, so
the Wean map spans [0, 80 m) x [0, 80 m) and log coordinates are used unchanged).
"""

from __future__ import annotations

import math
import os
from pathlib import Path

import numpy as np

from converters._open import read_bytes
from converters.errors import InputError
from converters.limits import (
    MAX_ABS_POSITION_M,
    MAX_MAP_CELLS,
    MAX_RESOLUTION_M,
    MIN_RESOLUTION_M,
    check_finite_in,
)
from converters.ros_map import check_has_free_cell
from mcl.types import B1, F64, OccupancyGrid

_KEY_PREFIX = b"robot_specifications->"
_MAP_PREFIX = b"global_map[0]:"


def _header_number(path: Path, value: bytes, key: str, line: int) -> float:
    """Parse one numeric header value or raise InputError."""
    try:
        number = float(value)
    except ValueError:
        raise InputError(
            path, f"header {key}: not a number: {value.decode(errors='replace')!r}", line
        ) from None
    if not math.isfinite(number):
        raise InputError(path, f"header {key}: not finite: {number}", line)
    return number


def _valid(values: F64) -> B1:
    """Return a mask of values that are -1 (unknown) or a probability in [0, 1]."""
    mask: B1 = (values == -1.0) | ((values >= 0.0) & (values <= 1.0))
    return mask


def _check_row(path: Path, row: bytes, line: int) -> None:
    """Raise InputError naming the first bad value of one map row, if any."""
    for tok in row.split():
        text = tok.decode(errors="replace")
        try:
            v = float(tok)
        except ValueError:
            raise InputError(path, f"map value is not a number: {text!r}", line) from None
        if not (v == -1.0 or 0.0 <= v <= 1.0):
            raise InputError(path, f"map value {text} is neither -1 (unknown) nor in [0, 1]", line)


def read_bee_map(path: str | os.PathLike[str]) -> OccupancyGrid:
    """Read a bee-map ``.dat`` (or ``.dat.gz``) file into an OccupancyGrid of P(occupied)."""
    path = Path(path)
    lines = read_bytes(path).split(b"\n")
    resolution_cm: float | None = None
    shift_cm = {"x": 0.0, "y": 0.0}
    size: tuple[int, int] | None = None
    first_row = 0
    for i, raw in enumerate(lines):
        text = raw.strip()
        if text.startswith(_MAP_PREFIX):
            parts = text[len(_MAP_PREFIX) :].split()
            try:
                size_y, size_x = int(parts[0]), int(parts[1])
            except (ValueError, IndexError):
                raise InputError(path, "expected 'global_map[0]: SIZE_Y SIZE_X'", i + 1) from None
            if size_x <= 0 or size_y <= 0 or len(parts) != 2:
                raise InputError(
                    path, "expected 'global_map[0]: SIZE_Y SIZE_X' with positive sizes", i + 1
                )
            size = (size_x, size_y)
            first_row = i + 1
            break
        if text.startswith(_KEY_PREFIX):
            key_value = text[len(_KEY_PREFIX) :].split()
            if len(key_value) != 2:
                raise InputError(
                    path, "header line must be 'robot_specifications->KEY VALUE'", i + 1
                )
            key = key_value[0].decode(errors="replace")
            if key == "resolution":
                resolution_cm = _header_number(path, key_value[1], key, i + 1)
            elif key in ("autoshifted_x", "autoshifted_y"):
                shift_cm[key[-1]] = _header_number(path, key_value[1], key, i + 1)
            elif key.startswith("global_mapsize_"):
                _header_number(path, key_value[1], key, i + 1)
    if size is None:
        raise InputError(path, "no 'global_map[0]: SIZE_Y SIZE_X' line (not a bee-map file?)")
    if resolution_cm is None:
        raise InputError(path, "header has no robot_specifications->resolution")
    if not check_finite_in(resolution_cm / 100.0, MIN_RESOLUTION_M, MAX_RESOLUTION_M):
        raise InputError(
            path,
            f"resolution {resolution_cm:g} cm is outside [{MIN_RESOLUTION_M * 100:g}, "
            f"{MAX_RESOLUTION_M * 100:g}] cm",
        )
    if max(abs(v) for v in shift_cm.values()) > MAX_ABS_POSITION_M * 100.0:
        raise InputError(path, f"autoshift is beyond {MAX_ABS_POSITION_M:g} m")
    if size[0] * size[1] > MAX_MAP_CELLS:
        raise InputError(path, f"map of {size[0]} x {size[1]} cells is too large")
    size_x, size_y = size
    rows = lines[first_row:]
    while rows and not rows[-1].strip():
        rows.pop()
    if len(rows) != size_x:
        raise InputError(
            path,
            f"map has {len(rows)} rows, header says {size_x}",
            first_row + min(len(rows), size_x),
        )
    tokens = [row.split() for row in rows]
    for k, row_tokens in enumerate(tokens):
        if len(row_tokens) != size_y:
            raise InputError(
                path, f"map row has {len(row_tokens)} values, expected {size_y}", first_row + k + 1
            )
    try:
        values = np.array(tokens, dtype=np.float64).reshape(size_x, size_y)
    except ValueError:
        values = None
    if values is None or not _valid(values).all():
        for k, row in enumerate(rows):
            _check_row(path, row, first_row + k + 1)
        raise InputError(path, "malformed map data")  # pragma: no cover - _check_row raises
    unknown = values == -1.0
    occupancy = np.where(unknown, 1.0, 1.0 - values)
    check_has_free_cell(path, occupancy, unknown)
    return OccupancyGrid(
        occupancy=occupancy,
        unknown=unknown,
        resolution_m=resolution_cm / 100.0,
        origin_x_m=shift_cm["x"] / 100.0,
        origin_y_m=shift_cm["y"] / 100.0,
    )
