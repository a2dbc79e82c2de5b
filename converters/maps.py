"""Read a map in any supported format, chosen by the file name."""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

from converters.bee_map import read_bee_map
from converters.ros_map import load_ros_map
from mcl.types import OccupancyGrid


@dataclass(frozen=True)
class MapRead:
    """A map as read: the grid and one line per thing the user should know about it."""

    grid: OccupancyGrid
    warnings: tuple[str, ...] = ()


def load_map(path: str | os.PathLike[str]) -> MapRead:
    """Read a ROS map_server ``.yaml``/``.yml`` or a bee-map ``.dat`` (``.dat.gz``) map."""
    path = Path(path)
    if path.suffix.lower() in (".yaml", ".yml"):
        grid, warnings = load_ros_map(path)
        return MapRead(grid, warnings)
    return MapRead(read_bee_map(path))


def read_map(path: str | os.PathLike[str]) -> OccupancyGrid:
    """Read a ROS map_server ``.yaml``/``.yml`` map or a bee-map ``.dat`` (``.dat.gz``) map."""
    return load_map(path).grid
