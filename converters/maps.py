"""Read a map in any supported format, chosen by the file name."""

from __future__ import annotations

import os
from pathlib import Path

from converters.bee_map import read_bee_map
from converters.ros_map import read_ros_map
from mcl.types import OccupancyGrid


def read_map(path: str | os.PathLike[str]) -> OccupancyGrid:
    """Read a ROS map_server ``.yaml``/``.yml`` map or a bee-map ``.dat`` (``.dat.gz``) map."""
    path = Path(path)
    if path.suffix.lower() in (".yaml", ".yml"):
        return read_ros_map(path)
    return read_bee_map(path)
