"""Write a ROS 2 bag (rosbag2 folder, sqlite3 or MCAP storage) of laser scans, odometry and TF.

Built on rosbags' writer (``rosbags.rosbag2.Writer``) and its typestore's CDR serialization
(ROS 2 Humble message definitions), so the bag is encoded by a library that is not ours:
``sensor_msgs/msg/LaserScan`` on the scan topic, ``nav_msgs/msg/Odometry`` on the odometry
topic (when there is one) and the same poses as ``tf2_msgs/msg/TFMessage`` on ``/tf``, the
static transforms once on ``/tf_static`` (transient-local QoS, as robot_state_publisher offers
them). Messages are recorded in time order at their header stamp plus a delivery delay.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from mcl.types import F32, F64, I64

__all__ = [
    "BagStats",
    "OdometrySeries",
    "ScanSeries",
    "StaticTransform",
    "quaternion_xyzw",
    "write_rosbag2",
]

STORAGES = ("sqlite3", "mcap")
_TYPESTORE = "ROS2_HUMBLE"


def quaternion_xyzw(roll_rad: float, pitch_rad: float, yaw_rad: float) -> tuple[float, ...]:
    """Return the unit quaternion (x, y, z, w) of R = Rz(yaw) Ry(pitch) Rx(roll) (ROS RPY)."""
    cr, sr = math.cos(roll_rad / 2), math.sin(roll_rad / 2)
    cp, sp = math.cos(pitch_rad / 2), math.sin(pitch_rad / 2)
    cy, sy = math.cos(yaw_rad / 2), math.sin(yaw_rad / 2)
    return (
        sr * cp * cy - cr * sp * sy,
        cr * sp * cy + sr * cp * sy,
        cr * cp * sy - sr * sp * cy,
        cr * cp * cy + sr * sp * sy,
    )


@dataclass(frozen=True)
class StaticTransform:
    """One ``/tf_static`` edge: the child frame's pose in the parent (m; rotation as RPY, rad)."""

    parent: str
    child: str
    x_m: float = 0.0
    y_m: float = 0.0
    z_m: float = 0.0
    roll_rad: float = 0.0
    pitch_rad: float = 0.0
    yaw_rad: float = 0.0


@dataclass(frozen=True)
class ScanSeries:
    """LaserScan messages: stamps ``t_ns`` int64 (S,), ``ranges_m`` float32 (S, B) as written
    (+inf no-return, NaN invalid), and the scan geometry shared by every message."""

    topic: str
    frame_id: str
    t_ns: I64
    ranges_m: F32
    angle_min_rad: float
    angle_increment_rad: float
    range_min_m: float
    range_max_m: float
    scan_time_s: float


@dataclass(frozen=True)
class OdometrySeries:
    """Odometry poses ``pose`` float64 (M, 3) (x_m, y_m, yaw_rad of ``child_frame`` in
    ``frame``) at ``t_ns`` int64 (M,): on ``topic`` as nav_msgs/Odometry unless it is None,
    and always on ``/tf``."""

    topic: str | None
    frame: str
    child_frame: str
    t_ns: I64
    pose: F64


@dataclass(frozen=True)
class BagStats:
    """What ``write_rosbag2`` wrote: message counts per topic and the bag's size in bytes."""

    counts: dict[str, int]
    size_bytes: int


def _body_twist(t_ns: I64, pose: F64) -> F64:
    """Return float64 (M, 2) forward speed (m/s) and yaw rate (rad/s) by backward differences."""
    out = np.zeros((pose.shape[0], 2))
    if pose.shape[0] < 2:
        return out
    dt = np.diff(t_ns).astype(np.float64) / 1e9
    d = np.diff(pose, axis=0)
    heading = pose[:-1, 2]
    forward = d[:, 0] * np.cos(heading) + d[:, 1] * np.sin(heading)
    dyaw = (d[:, 2] + math.pi) % (2 * math.pi) - math.pi
    ok = dt > 0
    out[1:, 0] = np.where(ok, forward / np.where(ok, dt, 1.0), 0.0)
    out[1:, 1] = np.where(ok, dyaw / np.where(ok, dt, 1.0), 0.0)
    return out


class _Messages:
    """The typestore's message classes and CDR serialization."""

    def __init__(self) -> None:
        from rosbags.typesys import Stores, get_typestore

        self.store = get_typestore(getattr(Stores, _TYPESTORE))
        t = self.store.types
        self.Time = t["builtin_interfaces/msg/Time"]
        self.Header = t["std_msgs/msg/Header"]
        self.Vector3 = t["geometry_msgs/msg/Vector3"]
        self.Quaternion = t["geometry_msgs/msg/Quaternion"]
        self.Transform = t["geometry_msgs/msg/Transform"]
        self.TransformStamped = t["geometry_msgs/msg/TransformStamped"]
        self.TFMessage = t["tf2_msgs/msg/TFMessage"]
        self.LaserScan = t["sensor_msgs/msg/LaserScan"]
        self.Odometry = t["nav_msgs/msg/Odometry"]
        self.Point = t["geometry_msgs/msg/Point"]
        self.Pose = t["geometry_msgs/msg/Pose"]
        self.PoseWithCovariance = t["geometry_msgs/msg/PoseWithCovariance"]
        self.Twist = t["geometry_msgs/msg/Twist"]
        self.TwistWithCovariance = t["geometry_msgs/msg/TwistWithCovariance"]

    def header(self, t_ns: int, frame: str) -> Any:
        return self.Header(stamp=self.Time(sec=t_ns // 10**9, nanosec=t_ns % 10**9), frame_id=frame)

    def transform(self, t_ns: int, parent: str, child: str, xyz: tuple[float, ...],
                  q: tuple[float, ...]) -> Any:  # fmt: skip
        return self.TransformStamped(
            header=self.header(t_ns, parent), child_frame_id=child,
            transform=self.Transform(
                translation=self.Vector3(x=xyz[0], y=xyz[1], z=xyz[2]),
                rotation=self.Quaternion(x=q[0], y=q[1], z=q[2], w=q[3]),
            ),
        )  # fmt: skip

    def cdr(self, msg: object, typename: str) -> bytes:
        return bytes(self.store.serialize_cdr(msg, typename))


def _scan_messages(m: _Messages, s: ScanSeries, delay_ns: int) -> list[tuple[int, str, bytes]]:
    """Return (record time, topic, CDR) of each scan."""
    n_beams = s.ranges_m.shape[1]
    angle_max = s.angle_min_rad + (n_beams - 1) * s.angle_increment_rad
    empty = np.zeros(0, dtype=np.float32)
    out = []
    for k in range(s.t_ns.shape[0]):
        t = int(s.t_ns[k])
        msg = m.LaserScan(
            header=m.header(t, s.frame_id), angle_min=s.angle_min_rad, angle_max=angle_max,
            angle_increment=s.angle_increment_rad,
            time_increment=s.scan_time_s / n_beams, scan_time=s.scan_time_s,
            range_min=s.range_min_m, range_max=s.range_max_m,
            ranges=np.ascontiguousarray(s.ranges_m[k], dtype=np.float32), intensities=empty,
        )  # fmt: skip
        out.append((t + delay_ns, s.topic, m.cdr(msg, "sensor_msgs/msg/LaserScan")))
    return out


def _odometry_messages(
    m: _Messages, o: OdometrySeries, delay_ns: int
) -> list[tuple[int, str, bytes]]:
    """Return (record time, topic, CDR) of each odometry pose: on the topic and on /tf."""
    twist = _body_twist(o.t_ns, o.pose)
    cov = np.zeros(36)
    out = []
    for k in range(o.t_ns.shape[0]):
        t = int(o.t_ns[k])
        x, y, yaw = (float(v) for v in o.pose[k])
        q = quaternion_xyzw(0.0, 0.0, yaw)
        tf = m.TFMessage(transforms=[m.transform(t, o.frame, o.child_frame, (x, y, 0.0), q)])
        out.append((t + delay_ns, "/tf", m.cdr(tf, "tf2_msgs/msg/TFMessage")))
        if o.topic is None:
            continue
        msg = m.Odometry(
            header=m.header(t, o.frame), child_frame_id=o.child_frame,
            pose=m.PoseWithCovariance(
                pose=m.Pose(position=m.Point(x=x, y=y, z=0.0),
                            orientation=m.Quaternion(x=q[0], y=q[1], z=q[2], w=q[3])),
                covariance=cov,
            ),
            twist=m.TwistWithCovariance(
                twist=m.Twist(linear=m.Vector3(x=float(twist[k, 0]), y=0.0, z=0.0),
                              angular=m.Vector3(x=0.0, y=0.0, z=float(twist[k, 1]))),
                covariance=cov,
            ),
        )  # fmt: skip
        out.append((t + delay_ns, o.topic, m.cdr(msg, "nav_msgs/msg/Odometry")))
    return out


def write_rosbag2(
    path: str | Path, scans: ScanSeries, odometry: OdometrySeries,
    statics: tuple[StaticTransform, ...], *, storage: str = "sqlite3", delay_ns: int = 0,
) -> BagStats:  # fmt: skip
    """Write a rosbag2 folder at ``path`` (it must not exist): scans, odometry, /tf_static.

    ``storage`` is ``sqlite3`` (the ROS 2 default) or ``mcap``. The static transforms are
    stamped and recorded with the first message.
    """
    from rosbags.interfaces import (
        Qos,
        QosDurability,
        QosHistory,
        QosLiveliness,
        QosReliability,
        QosTime,
    )
    from rosbags.rosbag2 import StoragePlugin, Writer

    if storage not in STORAGES:
        raise ValueError(f"storage must be one of {', '.join(STORAGES)}, got {storage!r}")
    m = _Messages()
    records = _scan_messages(m, scans, delay_ns) + _odometry_messages(m, odometry, delay_ns)
    firsts = [int(a[0]) for a in (scans.t_ns, odometry.t_ns) if a.size]
    t0 = min(firsts) if firsts else 0
    static_msg = m.TFMessage(transforms=[
        m.transform(t0, s.parent, s.child, (s.x_m, s.y_m, s.z_m),
                    quaternion_xyzw(s.roll_rad, s.pitch_rad, s.yaw_rad))
        for s in statics
    ])  # fmt: skip
    if statics:
        records.append((t0 + delay_ns, "/tf_static", m.cdr(static_msg, "tf2_msgs/msg/TFMessage")))
    records.sort(key=lambda r: r[0])  # stable: on ties, scans before odometry
    zero = QosTime(sec=0, nsec=0)
    latched = Qos(QosHistory.KEEP_LAST, 1, QosReliability.RELIABLE, QosDurability.TRANSIENT_LOCAL,
                  zero, zero, QosLiveliness.AUTOMATIC, zero, False)  # fmt: skip
    types = {scans.topic: "sensor_msgs/msg/LaserScan", "/tf": "tf2_msgs/msg/TFMessage",
             "/tf_static": "tf2_msgs/msg/TFMessage"}  # fmt: skip
    if odometry.topic is not None:
        types[odometry.topic] = "nav_msgs/msg/Odometry"
    plugin = StoragePlugin.MCAP if storage == "mcap" else StoragePlugin.SQLITE3
    counts: dict[str, int] = {}
    with Writer(Path(path), version=8, storage_plugin=plugin) as writer:
        conns = {}
        for topic, msgtype in types.items():
            if topic == "/tf_static" and not statics:
                continue
            qos = (latched,) if topic == "/tf_static" else ()
            conns[topic] = writer.add_connection(
                topic, msgtype, typestore=m.store, offered_qos_profiles=qos
            )
        for t, topic, data in records:
            writer.write(conns[topic], t, data)
            counts[topic] = counts.get(topic, 0) + 1
    size = sum(f.stat().st_size for f in Path(path).rglob("*") if f.is_file())
    return BagStats(counts=counts, size_bytes=size)
