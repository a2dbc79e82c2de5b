"""Write small ROS bags with rosbags' own writers and typestores (an encoder that is not ours).

A bag is a list of ``Msg`` (topic, type, log time, fields as plain Python values); ``write_bag``
builds the typestore's message objects and writes them as a rosbag2 folder (sqlite3 or mcap
storage, optionally compressed) or a ROS 1 bag.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from rosbags.rosbag1 import Writer as Writer1
from rosbags.rosbag2 import CompressionFormat, CompressionMode, StoragePlugin
from rosbags.rosbag2 import Writer as Writer2
from rosbags.typesys import Stores, get_types_from_msg, get_typestore

SCAN = "sensor_msgs/msg/LaserScan"
ODOM = "nav_msgs/msg/Odometry"
TF = "tf2_msgs/msg/TFMessage"
GRID = "nav_msgs/msg/OccupancyGrid"
STRING = "std_msgs/msg/String"

ROS2 = get_typestore(Stores.ROS2_HUMBLE)
ROS1 = get_typestore(Stores.ROS1_NOETIC)
ROS1.register(get_types_from_msg("geometry_msgs/TransformStamped[] transforms", TF))


@dataclass(frozen=True)
class Msg:
    """One message to write: topic, type, log time (ns) and its content."""

    topic: str
    msgtype: str
    t_ns: int
    content: dict[str, Any] = field(default_factory=dict)


def quat(yaw: float = 0.0, roll: float = 0.0) -> tuple[float, float, float, float]:
    """Return (x, y, z, w) of the rotation yaw about z after roll about x."""
    cy, sy, cr, sr = math.cos(yaw / 2), math.sin(yaw / 2), math.cos(roll / 2), math.sin(roll / 2)
    return (cy * sr, sy * sr, sy * cr, cy * cr)


def scan(
    topic: str,
    t_ns: int,
    frame: str,
    ranges: list[float] | np.ndarray,
    *,
    angle_min: float = -1.0,
    increment: float = 0.5,
    range_min: float = 0.1,
    range_max: float = 10.0,
    log_t_ns: int | None = None,
) -> Msg:
    """Return a LaserScan message."""
    n = len(ranges)
    return Msg(
        topic,
        SCAN,
        t_ns if log_t_ns is None else log_t_ns,
        {
            "stamp": t_ns,
            "frame": frame,
            "angle_min": angle_min,
            "angle_max": angle_min + (n - 1) * increment,
            "increment": increment,
            "range_min": range_min,
            "range_max": range_max,
            "ranges": np.asarray(ranges, dtype=np.float32),
        },
    )


def odom(topic: str, t_ns: int, frame: str, child: str, x: float, y: float, yaw: float) -> Msg:
    """Return an Odometry message."""
    return Msg(
        topic,
        ODOM,
        t_ns,
        {"stamp": t_ns, "frame": frame, "child": child, "pose": (x, y, 0.0, *quat(yaw))},
    )


def tf(topic: str, t_ns: int, edges: list[tuple[str, str, tuple[float, ...]]]) -> Msg:
    """Return a TFMessage; each edge is (parent, child, (x, y, z, qx, qy, qz, qw))."""
    return Msg(topic, TF, t_ns, {"stamp": t_ns, "edges": edges})


def grid(
    topic: str, t_ns: int, cells: np.ndarray, resolution: float, origin: tuple[float, float]
) -> Msg:
    """Return an OccupancyGrid; ``cells`` int8 (height, width)."""
    return Msg(
        topic,
        GRID,
        t_ns,
        {"stamp": t_ns, "cells": cells, "resolution": resolution, "origin": origin},
    )


def _time(ts: Any, t_ns: int) -> Any:
    return ts.types["builtin_interfaces/msg/Time"](sec=t_ns // 10**9, nanosec=t_ns % 10**9)


def _header(ts: Any, t_ns: int, frame: str) -> Any:
    cls = ts.types["std_msgs/msg/Header"]
    if ts is ROS1:
        return cls(seq=0, stamp=_time(ts, t_ns), frame_id=frame)
    return cls(stamp=_time(ts, t_ns), frame_id=frame)


def _pose(ts: Any, p: tuple[float, ...], transform: bool = False) -> Any:
    t = ts.types
    q = t["geometry_msgs/msg/Quaternion"](x=p[3], y=p[4], z=p[5], w=p[6])
    if transform:
        v = t["geometry_msgs/msg/Vector3"](x=p[0], y=p[1], z=p[2])
        return t["geometry_msgs/msg/Transform"](translation=v, rotation=q)
    return t["geometry_msgs/msg/Pose"](
        position=t["geometry_msgs/msg/Point"](x=p[0], y=p[1], z=p[2]), orientation=q
    )


def build(ts: Any, m: Msg) -> Any:
    """Return the typestore's message object for ``m``."""
    c, t = m.content, ts.types
    if m.msgtype == SCAN:
        return t[SCAN](
            header=_header(ts, c["stamp"], c["frame"]),
            angle_min=c["angle_min"],
            angle_max=c["angle_max"],
            angle_increment=c["increment"],
            time_increment=0.0,
            scan_time=0.0,
            range_min=c["range_min"],
            range_max=c["range_max"],
            ranges=c["ranges"],
            intensities=np.zeros(0, dtype=np.float32),
        )
    if m.msgtype == ODOM:
        cov = np.zeros(36)
        zero = t["geometry_msgs/msg/Vector3"](x=0.0, y=0.0, z=0.0)
        twist = t["geometry_msgs/msg/Twist"](linear=zero, angular=zero)
        return t[ODOM](
            header=_header(ts, c["stamp"], c["frame"]),
            child_frame_id=c["child"],
            pose=t["geometry_msgs/msg/PoseWithCovariance"](
                pose=_pose(ts, c["pose"]), covariance=cov
            ),
            twist=t["geometry_msgs/msg/TwistWithCovariance"](twist=twist, covariance=cov),
        )
    if m.msgtype == TF:
        stamped = t["geometry_msgs/msg/TransformStamped"]
        return t[TF](
            transforms=[
                stamped(
                    header=_header(ts, c["stamp"], parent),
                    child_frame_id=child,
                    transform=_pose(ts, p, transform=True),
                )
                for parent, child, p in c["edges"]
            ]
        )
    if m.msgtype == GRID:
        h, w = c["cells"].shape
        info = t["nav_msgs/msg/MapMetaData"](
            map_load_time=_time(ts, c["stamp"]),
            resolution=c["resolution"],
            width=w,
            height=h,
            origin=_pose(ts, (*c["origin"], 0.0, 0.0, 0.0, 0.0, 1.0)),
        )
        return t[GRID](
            header=_header(ts, c["stamp"], "map"),
            info=info,
            data=np.ascontiguousarray(c["cells"], dtype=np.int8).ravel(),
        )
    return t[STRING](data=str(c.get("data", "")))


def write_bag(
    path: Path,
    messages: list[Msg],
    *,
    kind: str = "sqlite3",
    compression: str | None = None,
    big_endian: bool = False,
) -> Path:
    """Write ``messages`` as a bag at ``path``; ``kind``: "sqlite3", "mcap" or "rosbag1".

    ``compression``: rosbag2 "file" or "message" (zstd); ROS 1 "lz4" or "bz2".
    ``big_endian``: rosbag2 messages in big-endian CDR.
    """
    if kind == "rosbag1":
        w1 = Writer1(path)
        if compression:
            w1.set_compression(Writer1.CompressionFormat[compression.upper()])
        with w1:
            conns1: dict[str, Any] = {}
            for m in messages:
                if m.topic not in conns1:
                    conns1[m.topic] = w1.add_connection(m.topic, m.msgtype, typestore=ROS1)
                w1.write(conns1[m.topic], m.t_ns, ROS1.serialize_ros1(build(ROS1, m), m.msgtype))
        return path
    plugin = StoragePlugin.MCAP if kind == "mcap" else StoragePlugin.SQLITE3
    w2 = Writer2(path, version=9, storage_plugin=plugin)
    if compression:
        w2.set_compression(CompressionMode[compression.upper()], CompressionFormat.ZSTD)
    with w2:
        conns2: dict[str, Any] = {}
        for m in messages:
            if m.topic not in conns2:
                conns2[m.topic] = w2.add_connection(m.topic, m.msgtype, typestore=ROS2)
            data = ROS2.serialize_cdr(build(ROS2, m), m.msgtype, little_endian=not big_endian)
            w2.write(conns2[m.topic], m.t_ns, data)
    return path


def storage_file(folder: Path) -> Path:
    """Return the one storage file (.db3 or .mcap) of a rosbag2 folder."""
    (found,) = [p for p in folder.iterdir() if p.suffix in (".db3", ".mcap")]
    return found
