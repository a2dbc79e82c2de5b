"""Shared fixtures for the converter tests."""

from __future__ import annotations

import functools

from converters.bee_map import read_bee_map
from converters.bundled import bundled_map_path
from mcl.types import OccupancyGrid


@functools.cache
def wean_grid() -> OccupancyGrid:
    """Return the bundled Wean map, read once per test session."""
    return read_bee_map(bundled_map_path())
