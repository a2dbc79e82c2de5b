"""Encode the few ROS 2 messages the converter writes as CDR (XCDR1, little endian), fast.

The generic encoder in ``mcap_ros2`` walks the schema per value in Python (about 1 s for the
Wean map alone); these hand-written encoders for the fixed message layouts produce the same
bytes (the tests check that against ``mcap_ros2`` and decode them with ``rosbags``).
"""

from __future__ import annotations

import math
import struct
from typing import Any

import numpy as np
from numpy.typing import NDArray

_ENCAPSULATION = b"\x00\x01\x00\x00"  # CDR_LE
_TIME = struct.Struct("<iI")
_F64x7 = struct.Struct("<7d")
_ZERO_F64x36 = bytes(36 * 8)
SCAN_FIELDS = struct.Struct("<7f")
MAP_INFO = struct.Struct("<fII")

Pose2D = tuple[float, float, float]


class CdrBuffer:
    """Append CDR fields to a growing buffer, aligning relative to the encapsulation header."""

    def __init__(self) -> None:
        self.data = bytearray(_ENCAPSULATION)

    def align(self, size: int) -> None:
        """Pad with zeros to a multiple of ``size`` bytes after the header."""
        pad = -(len(self.data) - 4) % size
        if pad:
            self.data += bytes(pad)

    def raw(self, size: int, payload: bytes) -> None:
        """Align to ``size`` and append already packed ``payload``."""
        self.align(size)
        self.data += payload

    def uint32(self, value: int) -> None:
        """Append a uint32."""
        self.raw(4, struct.pack("<I", value))

    def string(self, value: str) -> None:
        """Append a string: uint32 length including the NUL, the bytes, NUL."""
        encoded = value.encode()
        self.uint32(len(encoded) + 1)
        self.data += encoded + b"\x00"

    def header(self, t_ns: int, frame_id: str) -> None:
        """Append a std_msgs/Header with ``t_ns`` as its stamp."""
        self.time(t_ns)
        self.string(frame_id)

    def time(self, t_ns: int) -> None:
        """Append a builtin_interfaces/Time."""
        sec, nanosec = divmod(t_ns, 1_000_000_000)
        self.raw(4, _TIME.pack(sec, nanosec))

    def planar_pose(self, x_m: float, y_m: float, yaw_rad: float) -> None:
        """Append a Point/Vector3 (z = 0) followed by a yaw-only Quaternion (7 float64)."""
        half = yaw_rad / 2
        self.raw(8, _F64x7.pack(x_m, y_m, 0.0, 0.0, 0.0, math.sin(half), math.cos(half)))

    def finish(self) -> bytes:
        """Return the encoded message."""
        return bytes(self.data)


class _Template:
    """A message layout with fixed strings: a prebuilt byte template and the variable offsets."""

    def __init__(self, buf: CdrBuffer, offsets: list[int]) -> None:
        self.template = bytes(buf.data)
        self.offsets = offsets


def _time_offset(buf: CdrBuffer) -> int:
    """Align for a Time, reserve it and return its offset."""
    buf.align(4)
    offset = len(buf.data)
    buf.data += bytes(_TIME.size)
    return offset


def _pose_offset(buf: CdrBuffer) -> int:
    """Align for 7 float64, reserve them and return their offset."""
    buf.align(8)
    offset = len(buf.data)
    buf.data += bytes(_F64x7.size)
    return offset


def _pack_time(data: bytearray, offset: int, t_ns: int) -> None:
    """Write the Time of ``t_ns`` into ``data`` at ``offset``."""
    sec, nanosec = divmod(t_ns, 1_000_000_000)
    _TIME.pack_into(data, offset, sec, nanosec)


def _pack_pose(data: bytearray, offset: int, pose: Pose2D) -> None:
    """Write a planar pose (position, yaw quaternion) into ``data`` at ``offset``."""
    x_m, y_m, yaw_rad = pose
    half = yaw_rad / 2
    _F64x7.pack_into(data, offset, x_m, y_m, 0.0, 0.0, 0.0, math.sin(half), math.cos(half))


class TfEncoder:
    """Encode tf2_msgs/msg/TFMessage with a fixed list of (parent, child) frame pairs."""

    def __init__(self, frames: list[tuple[str, str]]) -> None:
        buf = CdrBuffer()
        buf.uint32(len(frames))
        offsets: list[int] = []
        for parent, child in frames:
            offsets.append(_time_offset(buf))
            buf.string(parent)
            buf.string(child)
            offsets.append(_pose_offset(buf))
        self._t = _Template(buf, offsets)

    def encode(self, t_ns: int, poses: list[Pose2D]) -> bytes:
        """Encode one message: every transform stamped ``t_ns``, with ``poses`` in order."""
        data = bytearray(self._t.template)
        offsets = self._t.offsets
        for k, pose in enumerate(poses):
            _pack_time(data, offsets[2 * k], t_ns)
            _pack_pose(data, offsets[2 * k + 1], pose)
        return bytes(data)


class OdometryEncoder:
    """Encode nav_msgs/msg/Odometry: planar pose, zero twist, zero covariances."""

    def __init__(self, frame_id: str, child_frame_id: str) -> None:
        buf = CdrBuffer()
        offsets = [_time_offset(buf)]
        buf.string(frame_id)
        buf.string(child_frame_id)
        offsets.append(_pose_offset(buf))
        buf.data += _ZERO_F64x36 + bytes(6 * 8) + _ZERO_F64x36
        self._t = _Template(buf, offsets)

    def encode(self, t_ns: int, pose: Pose2D) -> bytes:
        """Encode one message stamped ``t_ns``."""
        data = bytearray(self._t.template)
        _pack_time(data, self._t.offsets[0], t_ns)
        _pack_pose(data, self._t.offsets[1], pose)
        return bytes(data)


class LaserScanEncoder:
    """Encode sensor_msgs/msg/LaserScan with fixed geometry and limits, no intensities."""

    def __init__(
        self,
        frame_id: str,
        angles_rad: tuple[float, float, float],
        range_limits_m: tuple[float, float],
    ) -> None:
        buf = CdrBuffer()
        self._time_offset = _time_offset(buf)
        buf.string(frame_id)
        angle_min, angle_max, increment = angles_rad
        buf.raw(4, SCAN_FIELDS.pack(angle_min, angle_max, increment, 0.0, 0.0, *range_limits_m))
        self._prefix = bytes(buf.data)

    def encode(self, t_ns: int, ranges_m: NDArray[np.float32]) -> bytes:
        """Encode one scan stamped ``t_ns``."""
        data = bytearray(self._prefix)
        _pack_time(data, self._time_offset, t_ns)
        data += struct.pack("<I", ranges_m.shape[0])
        data += np.ascontiguousarray(ranges_m, dtype="<f4").tobytes()
        data += b"\x00\x00\x00\x00"
        return bytes(data)


def encode_laser_scan(
    t_ns: int,
    frame_id: str,
    angles_rad: tuple[float, float, float],
    range_limits_m: tuple[float, float],
    ranges_m: NDArray[np.float32],
) -> bytes:
    """Encode one sensor_msgs/msg/LaserScan (angle_min, angle_max, increment; no intensities)."""
    return LaserScanEncoder(frame_id, angles_rad, range_limits_m).encode(t_ns, ranges_m)


def encode_odometry(t_ns: int, frame_id: str, child_frame_id: str, pose: Pose2D) -> bytes:
    """Encode one nav_msgs/msg/Odometry with a planar pose, zero twist and covariances."""
    return OdometryEncoder(frame_id, child_frame_id).encode(t_ns, pose)


def encode_tf_message(transforms: list[tuple[int, str, str, Pose2D]]) -> bytes:
    """Encode one tf2_msgs/msg/TFMessage of planar (t_ns, parent, child, pose) transforms."""
    buf = CdrBuffer()
    buf.uint32(len(transforms))
    for t_ns, parent, child, pose in transforms:
        buf.header(t_ns, parent)
        buf.string(child)
        buf.planar_pose(*pose)
    return buf.finish()


def encode_occupancy_grid(
    t_ns: int,
    frame_id: str,
    resolution_m: float,
    origin: Pose2D,
    cells: NDArray[np.int8],
) -> bytes:
    """Encode a nav_msgs/msg/OccupancyGrid; ``cells`` is (height, width) row-major, int8."""
    height, width = (int(n) for n in cells.shape)
    buf = CdrBuffer()
    buf.header(t_ns, frame_id)
    buf.time(t_ns)
    buf.raw(4, MAP_INFO.pack(resolution_m, width, height))
    buf.planar_pose(*origin)
    buf.uint32(width * height)
    buf.data += np.ascontiguousarray(cells, dtype=np.int8).tobytes()
    return buf.finish()


class CdrReader:
    """Read little-endian CDR fields from an encoded message, aligning like the encoder."""

    def __init__(self, data: bytes) -> None:
        if data[:2] != b"\x00\x01":
            raise ValueError("not little-endian plain CDR")
        self.data = data
        self.offset = 4

    def unpack(self, fmt: struct.Struct, size: int) -> tuple[Any, ...]:
        """Align to ``size`` and unpack ``fmt``."""
        self.offset += -(self.offset - 4) % size
        values = fmt.unpack_from(self.data, self.offset)
        self.offset += fmt.size
        return values

    def uint32(self) -> int:
        """Read a uint32."""
        return int(self.unpack(_U32, 4)[0])

    def string(self) -> str:
        """Read a NUL-terminated, length-prefixed string."""
        n = self.uint32()
        text = self.data[self.offset : self.offset + max(n - 1, 0)].decode()
        self.offset += n
        return text

    def time_ns(self) -> int:
        """Read a builtin_interfaces/Time as nanoseconds."""
        sec, nanosec = self.unpack(_TIME, 4)
        return int(sec) * 1_000_000_000 + int(nanosec)

    def array(self, dtype: str, itemsize: int) -> NDArray[Any]:
        """Read a length-prefixed array of a numpy ``dtype``."""
        n = self.uint32()
        self.offset += -(self.offset - 4) % itemsize if n else 0
        out = np.frombuffer(self.data, dtype=dtype, count=n, offset=self.offset)
        self.offset += n * itemsize
        return out

    def pose(self) -> tuple[float, float, float, float, float, float, float]:
        """Read 7 float64: a Point/Vector3 followed by a Quaternion."""
        x, y, z, qx, qy, qz, qw = self.unpack(_F64x7, 8)
        return (x, y, z, qx, qy, qz, qw)


_U32 = struct.Struct("<I")
