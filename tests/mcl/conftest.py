"""Shared fixtures for the filter tests: a synthetic room, the Wean map, robotdata1, range tables.

The room is a hand-made 6 m x 4 m grid at 0.05 m with one box inside (so that no rigid motion
maps the room onto itself); the Wean fixtures are session-scoped because reading the log and
building the range table take seconds. Tests under tests/mcl may import ``converters`` and
``pipeline`` for fixtures; the layering rule (tests/mcl/test_layering.py) is about the ``mcl``
package itself.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest

from mcl.raycast.ray_map import prepare_ray_map
from mcl.raycast.table import RangeTable, build_range_table
from mcl.sensors.scan_geometry import ScanGeometry
from mcl.types import OccupancyGrid, ScanSequence

# Synthetic room ------------------------------------------------------------------------------

ROOM_RES_M = 0.05
ROOM_SIZE_M = (6.0, 4.0)
ROOM_RANGE_MAX_M = 8.0  # beyond the room's diagonal (7.2 m): every ray hits a wall
ROOM_N_ANGLES = 360
# 180 beams at 1 degree from -90 degrees, like the Wean laser.
ROOM_GEOMETRY = ScanGeometry(-math.pi / 2, math.pi / 180, 180, ROOM_RANGE_MAX_M)
# The room's true robot pose: off every symmetry axis, not on a cell centre, heading ~ 20 deg.
ROOM_TRUE_POSE = np.array([2.13, 1.62, math.radians(21.0)])
ROOM_LASER_OFFSET = np.array([0.25, 0.0, 0.0])  # 25 cm forward, as the Wean robot


def room_grid() -> OccupancyGrid:
    """Return the 6 m x 4 m room: 0.1 m walls on every side and a 0.6 m x 0.4 m box inside."""
    nx, ny = (round(s / ROOM_RES_M) for s in ROOM_SIZE_M)
    occ = np.zeros((nx, ny))
    occ[:2, :] = occ[-2:, :] = 1.0
    occ[:, :2] = occ[:, -2:] = 1.0
    occ[80:92, 50:58] = 1.0  # box: x in [4.0, 4.6) m, y in [2.5, 2.9) m
    return OccupancyGrid(occ, np.zeros((nx, ny), dtype=bool), ROOM_RES_M)


def room_range_table(grid: OccupancyGrid | None = None) -> RangeTable:
    """Return the range table of the room (360 bins, 8 m), as the "table" caster needs it."""
    g = room_grid() if grid is None else grid
    return build_range_table(
        prepare_ray_map(g, 0.35), g.free_mask(0.35), ROOM_N_ANGLES, ROOM_RANGE_MAX_M
    )


@pytest.fixture(scope="session")
def room() -> OccupancyGrid:
    """The synthetic room grid."""
    return room_grid()


@pytest.fixture(scope="session")
def room_table(room: OccupancyGrid) -> RangeTable:
    """The room's range table."""
    return room_range_table(room)


# Wean Hall and robotdata1 ----------------------------------------------------------------------

WEAN_N_ANGLES = 360
WEAN_TABLE_MAX_RANGE_M = 81.91  # >= the log's 81.83 m range_max, as benchmarks/bench_raycast.py


@dataclass(frozen=True)
class WeanLog:
    """robotdata1 read back from an in-memory MCAP, with the Wean map it carries."""

    grid: OccupancyGrid
    scans: ScanSequence


def read_robotdata1() -> WeanLog:
    """Convert robotdata1 + the bundled map to MCAP in memory and read it back (converters)."""
    from converters.bundled import bundled_log_path, bundled_map_path
    from converters.convert import read_log_via_mcap

    log = read_log_via_mcap(bundled_log_path("robotdata1"), bundled_map_path())
    assert log.grid is not None
    return WeanLog(log.grid, log.scans)


@pytest.fixture(scope="session")
def robotdata1() -> WeanLog:
    """robotdata1 (713 scans) and the Wean map, read once per session."""
    return read_robotdata1()


@pytest.fixture(scope="session")
def range_cache_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A session-wide range-table cache folder (subprocess tests load the table from it)."""
    return tmp_path_factory.mktemp("range_cache")


@pytest.fixture(scope="session")
def wean_table(robotdata1: WeanLog, range_cache_dir: Path) -> RangeTable:
    """The Wean range table via pipeline.cache (built once per session, a few seconds)."""
    from pipeline.cache import load_or_build_range_table

    return load_or_build_range_table(
        robotdata1.grid, WEAN_N_ANGLES, WEAN_TABLE_MAX_RANGE_M, 0.35, cache_dir=range_cache_dir
    )
