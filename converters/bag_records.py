"""Decode the four message types the bag reader uses into small records.

``sensor_msgs/LaserScan``, ``nav_msgs/Odometry``, ``tf2_msgs/TFMessage`` and
``nav_msgs/OccupancyGrid`` in little-endian CDR (what ROS 2 records) go through direct numpy
decoders (a generic decoder takes seconds per log); anything else (ROS 1 serialization,
big-endian CDR) goes through the message objects a ``rosbags`` typestore deserializes.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from converters import cdr
from converters.tf_tree import Pose2D, planar_pose

__all__ = [
    "KIND_OF_TYPE",
    "MapMsg",
    "OdomMsg",
    "ScanMsg",
    "TfMsg",
    "decode_cdr",
    "from_object",
]

KIND_OF_TYPE = {
    "sensor_msgs/msg/LaserScan": "scan",
    "nav_msgs/msg/Odometry": "odom",
    "tf2_msgs/msg/TFMessage": "tf",
    "tf/msg/tfMessage": "tf",
    "nav_msgs/msg/OccupancyGrid": "map",
}
"""The message types read, by their normalized (``pkg/msg/Type``) name."""


@dataclass(frozen=True)
class ScanMsg:
    """One sensor_msgs/LaserScan: header stamp and frame, angles (rad), limits (m), ranges."""

    t_ns: int
    frame: str
    angle_min_rad: float
    angle_max_rad: float
    angle_increment_rad: float
    range_min_m: float
    range_max_m: float
    ranges_m: NDArray[np.float32]


@dataclass(frozen=True)
class TfMsg:
    """One geometry_msgs/TransformStamped in the plane."""

    t_ns: int
    parent: str
    child: str
    pose: Pose2D
    upside_down: bool


@dataclass(frozen=True)
class OdomMsg:
    """One nav_msgs/Odometry pose in the plane, with its frames."""

    t_ns: int
    frame: str
    child: str
    pose: Pose2D


@dataclass(frozen=True)
class MapMsg:
    """One nav_msgs/OccupancyGrid: resolution (m), size, origin (x, y, z, qx, qy, qz, qw)."""

    resolution_m: float
    width: int
    height: int
    origin: tuple[float, float, float, float, float, float, float]
    data: NDArray[np.int8]


def _frame(name: str) -> str:
    """Return a tf frame name without a leading slash."""
    return name.lstrip("/")


def _scan_cdr(data: bytes) -> ScanMsg:
    r = cdr.CdrReader(data)
    t_ns, frame = r.time_ns(), r.string()
    amin, amax, inc, _ti, _st, rmin, rmax = r.unpack(cdr.SCAN_FIELDS, 4)
    return ScanMsg(t_ns, _frame(frame), amin, amax, inc, rmin, rmax, r.array("<f4", 4))


def _odom_cdr(data: bytes) -> OdomMsg:
    r = cdr.CdrReader(data)
    t_ns, frame, child = r.time_ns(), r.string(), r.string()
    return OdomMsg(t_ns, _frame(frame), _frame(child), planar_pose(r.pose())[0])


def _tf_cdr(data: bytes) -> list[TfMsg]:
    r = cdr.CdrReader(data)
    out = []
    for _ in range(r.uint32()):
        t_ns, parent, child = r.time_ns(), r.string(), r.string()
        pose, flipped = planar_pose(r.pose())
        out.append(TfMsg(t_ns, _frame(parent), _frame(child), pose, flipped))
    return out


def _map_cdr(data: bytes) -> MapMsg:
    r = cdr.CdrReader(data)
    r.time_ns()
    r.string()
    r.time_ns()
    resolution, width, height = r.unpack(cdr.MAP_INFO, 4)
    origin = r.pose()
    return MapMsg(resolution, width, height, origin, r.array("i1", 1))


_CDR: dict[str, Callable[[bytes], Any]] = {
    "scan": _scan_cdr,
    "odom": _odom_cdr,
    "tf": _tf_cdr,
    "map": _map_cdr,
}


def decode_cdr(kind: str, data: bytes) -> Any:
    """Decode little-endian CDR ``data`` of a message ``kind``; None if it is not CDR_LE."""
    if data[:2] != b"\x00\x01":
        return None
    return _CDR[kind](data)


def _stamp_ns(header: Any) -> int:
    """Return a std_msgs/Header stamp as integer nanoseconds."""
    return int(header.stamp.sec) * 1_000_000_000 + int(header.stamp.nanosec)


def _pose7(p: Any) -> tuple[float, float, float, float, float, float, float]:
    """Return (x, y, z, qx, qy, qz, qw) of a decoded Pose or Transform."""
    pos = p.position if hasattr(p, "position") else p.translation
    q = p.orientation if hasattr(p, "orientation") else p.rotation
    return (
        float(pos.x), float(pos.y), float(pos.z), float(q.x), float(q.y), float(q.z), float(q.w)
    )  # fmt: skip


def from_object(kind: str, msg: Any) -> Any:
    """Convert a deserialized message object of ``kind`` to its record."""
    if kind == "scan":
        return ScanMsg(
            _stamp_ns(msg.header),
            _frame(msg.header.frame_id),
            float(msg.angle_min),
            float(msg.angle_max),
            float(msg.angle_increment),
            float(msg.range_min),
            float(msg.range_max),
            np.asarray(msg.ranges, dtype=np.float32),
        )
    if kind == "odom":
        pose = planar_pose(_pose7(msg.pose.pose))[0]
        header = msg.header
        return OdomMsg(_stamp_ns(header), _frame(header.frame_id), _frame(msg.child_frame_id), pose)
    if kind == "tf":
        out = []
        for tf in msg.transforms:
            pose, flipped = planar_pose(_pose7(tf.transform))
            parent, child = _frame(tf.header.frame_id), _frame(tf.child_frame_id)
            out.append(TfMsg(_stamp_ns(tf.header), parent, child, pose, flipped))
        return out
    info = msg.info
    data = np.frombuffer(bytes(np.asarray(msg.data, dtype=np.int8)), dtype=np.int8)
    origin = _pose7(info.origin)
    return MapMsg(float(info.resolution), int(info.width), int(info.height), origin, data)
