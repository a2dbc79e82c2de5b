"""Tests for converters.bee_map and converters.maps."""

from __future__ import annotations

import gzip
import time
from pathlib import Path

import numpy as np
import pytest

from converters.bee_map import read_bee_map
from converters.bundled import bundled_map_path
from converters.errors import InputError
from converters.maps import read_map

HEADER = (
    "robot_specifications->global_mapsize_x  30\n"
    "robot_specifications->global_mapsize_y  40\n"
    "robot_specifications->resolution        10\n"
    "robot_specifications->autoshifted_x     50\n"
    "robot_specifications->autoshifted_y     -20\n"
    "\n"
    "global_map[0]: 4 3\n"
)
# 3 rows (x) of 4 values (y); values are P(free)
ROWS = ["1.000 0.000 -1 0.250 ", "0.9 0.8 0.7 0.6", "-1.000 -1.000 1 0"]


def write_map(tmp_path: Path, rows: list[str], header: str = HEADER, name: str = "m.dat") -> Path:
    path = tmp_path / name
    path.write_text(header + "\n".join(rows) + "\n")
    return path


def test_small_map_shape_inversion_unknown(tmp_path: Path) -> None:
    grid = read_bee_map(write_map(tmp_path, ROWS))
    assert grid.shape == (3, 4)  # x along axis 0 = file rows
    assert grid.resolution_m == pytest.approx(0.1)
    assert (grid.origin_x_m, grid.origin_y_m) == (pytest.approx(0.5), pytest.approx(-0.2))
    expected_unknown = np.array([[0, 0, 1, 0], [0, 0, 0, 0], [1, 1, 0, 0]], dtype=bool)
    np.testing.assert_array_equal(grid.unknown, expected_unknown)
    # occupancy = 1 - P(free); unknown cells hold 1.0
    np.testing.assert_allclose(
        grid.occupancy,
        [[0.0, 1.0, 1.0, 0.75], [0.1, 0.2, 0.3, 0.4], [1.0, 1.0, 0.0, 1.0]],
        atol=1e-12,
    )


def test_gzip_detected_by_magic(tmp_path: Path) -> None:
    plain = write_map(tmp_path, ROWS)
    gz = tmp_path / "no_suffix"
    gz.write_bytes(gzip.compress(plain.read_bytes()))
    np.testing.assert_array_equal(read_bee_map(gz).occupancy, read_bee_map(plain).occupancy)
    assert read_map(gz).shape == (3, 4)


def test_wean_map() -> None:
    start = time.perf_counter()
    grid = read_map(bundled_map_path())
    elapsed = time.perf_counter() - start
    assert grid.shape == (800, 800)
    assert grid.resolution_m == pytest.approx(0.1)
    assert (grid.origin_x_m, grid.origin_y_m) == (0.0, 0.0)
    assert int(grid.unknown.sum()) == 466143  # SOURCES.md
    known = grid.occupancy[~grid.unknown]
    assert known.min() >= 0.0 and known.max() <= 1.0
    # corridors are free: most known cells are free (P(free) = 1 in the file)
    assert (known < 0.35).mean() > 0.5
    assert elapsed < 2.0


@pytest.mark.parametrize(
    ("rows", "header", "problem", "line"),
    [
        (ROWS[:2], HEADER, "map has 2 rows, header says 3", None),
        ([ROWS[0], "0.5 0.5 0.5", ROWS[2]], HEADER, "map row has 3 values, expected 4", 9),
        ([ROWS[0], ROWS[1], "1 1 abc 1"], HEADER, "not a number: 'abc'", 10),
        ([ROWS[0], "0.5 1.5 0.5 0.5", ROWS[2]], HEADER, "1.5 is neither -1", 9),
        ([ROWS[0], "0.5 nan 0.5 0.5", ROWS[2]], HEADER, "nan is neither -1", 9),
        (ROWS, HEADER.replace("resolution        10", "resolution  ten"), "not a number", 3),
        (ROWS, HEADER.replace("global_map[0]: 4 3\n", ""), "no 'global_map[0]", None),
        (ROWS, HEADER.replace("global_map[0]: 4 3", "global_map[0]: 4"), "SIZE_Y SIZE_X", 7),
        (ROWS, HEADER.replace("resolution        10", "resolution  0"), "is outside", None),
    ],
)
def test_bad_maps(
    tmp_path: Path, rows: list[str], header: str, problem: str, line: int | None
) -> None:
    path = write_map(tmp_path, rows, header)
    with pytest.raises(InputError) as info:
        read_bee_map(path)
    message = str(info.value)
    assert problem in message
    assert "\n" not in message
    if line is not None:
        assert message.startswith(f"{path}:{line}: ")
    else:
        assert message.startswith(f"{path}")
