"""Physical limits that every reader checks its input against, in SI units.

A value outside them is not a measurement of a robot in a building but a corrupt or hostile
file: the readers reject it with an InputError naming the file and line. The limits are
generous for any ground robot and keep every later structure bounded (a ROS 2 stamp holds
its seconds in an int32; the range table stores centimetres in a uint16).
"""

from __future__ import annotations

import math

from mcl.types import MAX_RANGE_M

__all__ = [
    "MAX_ABS_ANGLE_RAD",
    "MAX_ABS_POSITION_M",
    "MAX_MAP_CELLS",
    "MAX_RANGE_M",
    "MAX_RESOLUTION_M",
    "MAX_TIME_S",
    "MIN_RESOLUTION_M",
    "check_finite_in",
]

MAX_TIME_S = float(2**31 - 1)
"""Latest timestamp (s since the epoch): a ROS 2 ``builtin_interfaces/Time`` has int32 seconds."""
MAX_ABS_POSITION_M = 1.0e6
"""Largest |x| or |y| of a pose or map origin (1000 km)."""
MAX_ABS_ANGLE_RAD = 1.0e6
"""Largest |theta| of a pose (unwrapped headings are allowed, absurd ones are not)."""
# MAX_RANGE_M (mcl.types): the longest range a laser may declare as its maximum.
MIN_RESOLUTION_M = 1.0e-3
"""Finest map resolution (1 mm per cell)."""
MAX_RESOLUTION_M = 100.0
"""Coarsest map resolution (100 m per cell)."""
MAX_MAP_CELLS = 2**31 - 1
"""Most cells in one map (a ROS OccupancyGrid's int32-indexed data)."""


def check_finite_in(value: float, low: float, high: float) -> bool:
    """Return whether ``value`` is finite and in [low, high]."""
    return math.isfinite(value) and low <= value <= high
