"""Tests for converters.ros_map."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from converters.errors import InputError
from converters.maps import read_map
from converters.ros_map import read_ros_map, write_ros_map
from mcl.types import OccupancyGrid
from tests.converters.conftest import wean_grid


def write_yaml(tmp_path: Path, body: str, name: str = "map.yaml") -> Path:
    path = tmp_path / name
    path.write_text(body)
    return path


def test_hand_made_pgm_orientation(tmp_path: Path) -> None:
    # 3 columns (x) by 2 rows; row 0 is the TOP (max y). Black = occupied, white = free.
    (tmp_path / "m.pgm").write_bytes(
        b"P5\n# comment\n3 2\n255\n" + bytes([0, 255, 205, 255, 255, 0])
    )
    path = write_yaml(
        tmp_path,
        "image: m.pgm\nresolution: 0.5\norigin: [1.0, -2.0, 0.0]\nnegate: 0\n"
        "occupied_thresh: 0.65\nfree_thresh: 0.196  # comment\n",
    )
    grid = read_map(path)
    assert grid.shape == (3, 2)
    assert (grid.resolution_m, grid.origin_x_m, grid.origin_y_m) == (0.5, 1.0, -2.0)
    # top-left pixel (row 0, col 0) is ix=0, iy=1 (max y)
    assert grid.occupancy[0, 1] == 1.0 and not grid.unknown[0, 1]
    assert grid.unknown[2, 1]
    assert grid.occupancy[2, 0] == 1.0 and not grid.unknown[2, 0]
    assert grid.occupancy[0, 0] == 0.0 and grid.occupancy[1, 0] == 0.0
    assert grid.occupancy[1, 1] == 0.0


def test_ascii_pgm_and_negate(tmp_path: Path) -> None:
    (tmp_path / "a.pgm").write_text("P2\n2 1\n255\n0 255\n")
    path = write_yaml(tmp_path, "image: a.pgm\nresolution: 1\norigin: [0, 0, 0]\nnegate: 1\n")
    grid = read_ros_map(path)
    np.testing.assert_array_equal(grid.occupancy, [[0.0], [1.0]])


def test_write_read_round_trip(tmp_path: Path) -> None:
    rng = np.random.default_rng(1)
    occupancy = rng.random((7, 5))
    unknown = rng.random((7, 5)) < 0.2
    occupancy[unknown] = 1.0
    grid = OccupancyGrid(occupancy, unknown, 0.05, origin_x_m=-1.5, origin_y_m=2.25)
    path = write_ros_map(grid, tmp_path / "out" / "g.yaml")
    back = read_ros_map(path)
    assert back.shape == grid.shape
    np.testing.assert_array_equal(back.unknown, unknown)
    np.testing.assert_allclose(back.occupancy, occupancy, atol=1.5 / 255)
    assert (back.resolution_m, back.origin_x_m, back.origin_y_m) == (0.05, -1.5, 2.25)
    assert sorted(p.name for p in path.parent.iterdir()) == ["g.pgm", "g.yaml"]


def test_wean_round_trip(tmp_path: Path) -> None:
    grid = wean_grid()
    back = read_ros_map(write_ros_map(grid, tmp_path / "wean.yaml"))
    np.testing.assert_array_equal(back.unknown, grid.unknown)
    np.testing.assert_allclose(back.occupancy, grid.occupancy, atol=1.5 / 255)


@pytest.mark.parametrize(
    ("body", "problem"),
    [
        ("image: m.pgm\nresolution: 1\norigin: [0, 0, 0.5]\n", "yaw 0.5 is not supported"),
        ("image: m.pgm\norigin: [0, 0, 0]\n", "lacks resolution"),
        ("image: m.pgm\nresolution: x\norigin: [0, 0, 0]\n", "resolution is not a number"),
        ("image: m.pgm\nresolution: 1\norigin: [0, 0]\n", "origin must be [x, y, yaw]"),
        ("image: m.pgm\nresolution: 1\norigin: [0, 0, 0]\nmode: raw\n", "mode 'raw'"),
        ("image: gone.pgm\nresolution: 1\norigin: [0, 0, 0]\n", "no such file"),
        ("image: m.pgm\nresolution 1\n", "expected 'key: value'"),
    ],
)
def test_bad_yaml(tmp_path: Path, body: str, problem: str) -> None:
    (tmp_path / "m.pgm").write_bytes(b"P5\n1 1\n255\n\x00")
    with pytest.raises(InputError, match=problem.replace("[", r"\[").replace("]", r"\]")):
        read_ros_map(write_yaml(tmp_path, body))


def test_bad_pgm(tmp_path: Path) -> None:
    (tmp_path / "m.pgm").write_bytes(b"P6\n1 1\n255\n\x00\x00\x00")
    path = write_yaml(tmp_path, "image: m.pgm\nresolution: 1\norigin: [0, 0, 0]\n")
    with pytest.raises(InputError, match="need P5 or P2"):
        read_ros_map(path)
    (tmp_path / "m.pgm").write_bytes(b"P5\n2 2\n255\n\x00")
    with pytest.raises(InputError, match="expected 4"):
        read_ros_map(path)


_GOOD_PGM = b"P5\n2 1\n255\n\xfe\x00"  # one free, one occupied pixel


@pytest.mark.parametrize(
    ("body", "problem"),
    [
        ("resolution: inf\norigin: [0, 0, 0]\n", "resolution inf m is outside"),
        ("resolution: nan\norigin: [0, 0, 0]\n", "resolution nan m is outside"),
        ("resolution: 1e-300\norigin: [0, 0, 0]\n", "resolution 1e-300 m is outside"),
        ("resolution: 1\norigin: [nan, 0, 0]\n", "is not finite"),
        ("resolution: 1\norigin: [1e300, 0, 0]\n", "is not finite or beyond"),
        (
            "resolution: 1\norigin: [0, 0, 0]\noccupied_thresh: 2.0\n",
            "occupied_thresh 2 is outside",
        ),
        ("resolution: 1\norigin: [0, 0, 0]\nfree_thresh: nan\n", "free_thresh nan is outside"),
    ],
)
def test_values_out_of_range(tmp_path: Path, body: str, problem: str) -> None:
    (tmp_path / "m.pgm").write_bytes(_GOOD_PGM)
    with pytest.raises(InputError, match=problem):
        read_ros_map(write_yaml(tmp_path, "image: m.pgm\n" + body))


@pytest.mark.parametrize(
    ("pgm", "problem"),
    [
        (b"P5\n2 1\n255\n", "PGM has 0 pixels"),
        (b"P5\n2 1\n255\n\x00\x00", "no free cell"),
        (b"P5\n2 1\n255\n\xcd\xcd", "no free cell"),  # all unknown (205)
    ],
)
def test_unusable_images(tmp_path: Path, pgm: bytes, problem: str) -> None:
    (tmp_path / "m.pgm").write_bytes(pgm)
    with pytest.raises(InputError, match=problem):
        read_ros_map(write_yaml(tmp_path, "image: m.pgm\nresolution: 1\norigin: [0, 0, 0]\n"))


def test_image_that_is_a_directory(tmp_path: Path) -> None:
    (tmp_path / "m.pgm").mkdir()
    with pytest.raises(InputError, match="is a directory"):
        read_ros_map(write_yaml(tmp_path, "image: m.pgm\nresolution: 1\norigin: [0, 0, 0]\n"))
