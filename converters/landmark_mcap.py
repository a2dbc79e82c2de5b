"""Landmark range (and bearing) measurements in a ROS 2 MCAP, with the landmark map and odometry.

Topics (log time = publish time = header stamp = the step's ``t_ns``; CDR, zstd chunks):

- ``/landmarks`` ``mcl_msgs/msg/LandmarkRanges`` per measurement step (frame ``base_link``);
- ``/landmark_map`` ``mcl_msgs/msg/LandmarkMap`` once at the first step (frame ``map``);
- ``/map`` ``nav_msgs/msg/OccupancyGrid`` once, when the landmark map has a grid;
- ``/odom`` ``nav_msgs/msg/Odometry`` (``odom`` -> ``base_link``) and ``/tf`` (the same
  transform) at every step stamp;
- ``/ground_truth`` ``nav_msgs/msg/Odometry`` (``map`` -> ``base_link``) at every step, for
  simulations (optional).

The two message types are ours (package ``mcl_msgs``); their full ``ros2msg`` definitions are
``LANDMARK_RANGES_MSGDEF`` and ``LANDMARK_MAP_MSGDEF`` below and are embedded in every file's
schemas, so any ROS 2 MCAP tool (mcap-ros2-support, rosbags, Foxglove) can decode them.
The reader takes the robot's odometry pose at each measurement stamp from the ``/odom``
message at exactly that stamp, else interpolates ``/odom`` (clamped at its ends).
"""

from __future__ import annotations

import math
import os
import struct
from collections.abc import Mapping
from contextlib import ExitStack
from dataclasses import dataclass
from typing import IO, Any

import numpy as np
from mcap.exceptions import McapError
from mcap.reader import make_reader
from mcap.well_known import MessageEncoding, Profile, SchemaEncoding
from mcap.writer import CompressionType, Writer
from mcap_ros2.decoder import DecoderFactory
from numpy.typing import NDArray

from converters import cdr
from converters import ros2_msgdefs as defs
from converters.atomic import atomic_path
from converters.errors import InputError
from converters.mcap_reader import interpolate_poses
from converters.mcap_writer import BASE_FRAME, MAP_FRAME, MAP_TOPIC, ODOM_FRAME, encode_map
from mcl.landmarks.map import LandmarkMap, LandmarkSequence
from mcl.types import F64, OccupancyGrid

LANDMARK_TOPIC = "/landmarks"
LANDMARK_MAP_TOPIC = "/landmark_map"
ODOM_TOPIC = "/odom"
TF_TOPIC = "/tf"
TRUTH_TOPIC = "/ground_truth"
LANDMARK_RANGES = "mcl_msgs/msg/LandmarkRanges"
LANDMARK_MAP = "mcl_msgs/msg/LandmarkMap"
LIBRARY = "wean-mcl converters.landmark_mcap"

_SEP = "=" * 80
_HEADER_DEPS = (
    f"{_SEP}\nMSG: std_msgs/Header\nbuiltin_interfaces/Time stamp\nstring frame_id\n"
    f"{_SEP}\nMSG: builtin_interfaces/Time\nint32 sec\nuint32 nanosec\n"
)
LANDMARK_RANGES_MSGDEF = (
    "# Ranges (and bearings) to known landmarks, measured at header.stamp in the robot frame\n"
    "# header.frame_id. Entry k: landmark ids[k] at range_m[k] metres and bearing_rad[k]\n"
    "# radians counter-clockwise from the robot's heading (NaN: no bearing). bearing_rad is\n"
    "# empty when the sensor measures ranges only; otherwise it has one entry per id.\n"
    "std_msgs/Header header\nuint32[] ids\nfloat32[] range_m\nfloat32[] bearing_rad\n"
) + _HEADER_DEPS
LANDMARK_MAP_MSGDEF = (
    "# Known landmarks: landmark ids[k] at (x_m[k], y_m[k]) metres in header.frame_id.\n"
    "std_msgs/Header header\nuint32[] ids\nfloat64[] x_m\nfloat64[] y_m\n"
) + _HEADER_DEPS
_MSGDEFS = {LANDMARK_RANGES: LANDMARK_RANGES_MSGDEF, LANDMARK_MAP: LANDMARK_MAP_MSGDEF}


# ---------------------------------------------------------------------------------------------
# Encoding
# ---------------------------------------------------------------------------------------------


def _array(buf: cdr.CdrBuffer, values: NDArray[Any], dtype: str, itemsize: int) -> None:
    """Append a sequence: uint32 count, then (aligned, when not empty) the packed values."""
    data = np.ascontiguousarray(values, dtype=dtype)
    buf.uint32(int(data.shape[0]))
    if data.shape[0]:
        buf.raw(itemsize, data.tobytes())


def encode_landmark_ranges(
    t_ns: int, frame_id: str, ids: NDArray[Any], range_m: F64, bearing_rad: F64 | None
) -> bytes:
    """Encode one mcl_msgs/msg/LandmarkRanges (``bearing_rad`` None or all NaN: empty)."""
    buf = cdr.CdrBuffer()
    buf.header(t_ns, frame_id)
    _array(buf, ids, "<u4", 4)
    _array(buf, range_m, "<f4", 4)
    if bearing_rad is None or not np.any(np.isfinite(bearing_rad)):
        _array(buf, np.zeros(0), "<f4", 4)
    else:
        _array(buf, bearing_rad, "<f4", 4)
    return buf.finish()


def encode_landmark_map(t_ns: int, frame_id: str, lmap: LandmarkMap) -> bytes:
    """Encode the landmarks of ``lmap`` as one mcl_msgs/msg/LandmarkMap."""
    buf = cdr.CdrBuffer()
    buf.header(t_ns, frame_id)
    _array(buf, lmap.ids, "<u4", 4)
    _array(buf, lmap.x_m, "<f8", 8)
    _array(buf, lmap.y_m, "<f8", 8)
    return buf.finish()


@dataclass(frozen=True)
class LandmarkWriteStats:
    """What ``write_landmark_mcap`` wrote: steps, measurements, messages, time span (ns)."""

    n_steps: int
    n_measurements: int
    n_messages: int
    start_ns: int
    end_ns: int


class _Channels:
    """Register each topic's schema and channel on first use and count messages."""

    def __init__(self, writer: Writer) -> None:
        self._writer = writer
        self._schemas: dict[str, int] = {}
        self._channels: dict[str, int] = {}
        self.n_messages = 0

    def write(self, topic: str, schema_name: str, data: bytes, t_ns: int) -> None:
        """Write CDR ``data`` on ``topic`` at log and publish time ``t_ns``."""
        cid = self._channels.get(topic)
        if cid is None:
            sid = self._schemas.get(schema_name)
            if sid is None:
                text = _MSGDEFS.get(schema_name) or defs.msgdef_text(schema_name)
                sid = self._writer.register_schema(schema_name, SchemaEncoding.ROS2, text.encode())
                self._schemas[schema_name] = sid
            cid = self._writer.register_channel(topic, MessageEncoding.CDR, sid)
            self._channels[topic] = cid
        self._writer.add_message(cid, log_time=t_ns, data=data, publish_time=t_ns)
        self.n_messages += 1


def write_landmark_mcap(
    out: IO[bytes],
    lmap: LandmarkMap,
    seq: LandmarkSequence,
    *,
    metadata: Mapping[str, str] | None = None,
    chunk_size: int = 1024 * 1024,
) -> LandmarkWriteStats:
    """Write the landmark map and every step of ``seq`` to ``out`` as a ROS 2 MCAP.

    Raise ValueError if the step times decrease or the sequence is empty.
    """
    if len(seq) == 0:
        raise ValueError("no steps to write")
    if np.any(np.diff(seq.t_ns) < 0):
        raise ValueError("step times decrease")
    writer = Writer(out, chunk_size=chunk_size, compression=CompressionType.ZSTD)
    writer.start(profile=Profile.ROS2, library=LIBRARY)
    ch = _Channels(writer)
    if metadata:
        writer.add_metadata("wean_mcl", dict(metadata))
    t0 = int(seq.t_ns[0])
    ch.write(LANDMARK_MAP_TOPIC, LANDMARK_MAP, encode_landmark_map(t0, MAP_FRAME, lmap), t0)
    if lmap.grid is not None:
        ch.write(MAP_TOPIC, defs.OCCUPANCY_GRID, encode_map(lmap.grid, t0), t0)
    odom_enc = cdr.OdometryEncoder(ODOM_FRAME, BASE_FRAME)
    truth_enc = cdr.OdometryEncoder(MAP_FRAME, BASE_FRAME)
    tf_enc = cdr.TfEncoder([(ODOM_FRAME, BASE_FRAME)])
    bearing = seq.has_bearing
    for i in range(len(seq)):
        t = int(seq.t_ns[i])
        o = seq.odom[i]
        pose = (float(o[0]), float(o[1]), float(o[2]))
        ch.write(ODOM_TOPIC, defs.ODOMETRY, odom_enc.encode(t, pose), t)
        ch.write(TF_TOPIC, defs.TF_MESSAGE, tf_enc.encode(t, [pose]), t)
        ids, r, b = seq.measurement(i)
        msg = encode_landmark_ranges(t, BASE_FRAME, ids, r, b if bearing else None)
        ch.write(LANDMARK_TOPIC, LANDMARK_RANGES, msg, t)
        if seq.truth is not None:
            g = seq.truth[i]
            truth = (float(g[0]), float(g[1]), float(g[2]))
            ch.write(TRUTH_TOPIC, defs.ODOMETRY, truth_enc.encode(t, truth), t)
    writer.finish()  # type: ignore[no-untyped-call]
    return LandmarkWriteStats(len(seq), int(seq.start[-1]), ch.n_messages, t0, int(seq.t_ns[-1]))


def write_landmark_mcap_file(
    path: str | os.PathLike[str],
    lmap: LandmarkMap,
    seq: LandmarkSequence,
    *,
    metadata: Mapping[str, str] | None = None,
) -> LandmarkWriteStats:
    """Write ``write_landmark_mcap`` to ``path`` atomically (temp file + rename)."""
    with atomic_path(path) as tmp, open(tmp, "wb") as f:
        return write_landmark_mcap(f, lmap, seq, metadata=metadata)


# ---------------------------------------------------------------------------------------------
# Decoding
# ---------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class _Ranges:
    t_ns: int
    ids: NDArray[np.int64]
    range_m: F64
    bearing_rad: F64  # (K,), NaN where absent


@dataclass(frozen=True)
class _Pose:
    t_ns: int
    pose: tuple[float, float, float]


def _yaw(qx: float, qy: float, qz: float, qw: float) -> float:
    return math.atan2(2.0 * (qw * qz + qx * qy), 1.0 - 2.0 * (qy * qy + qz * qz))


def _ranges(t_ns: int, ids: Any, range_m: Any, bearing: Any) -> _Ranges:
    i = np.asarray(ids, dtype=np.int64)
    r = np.asarray(range_m, dtype=np.float64)
    b = np.asarray(bearing, dtype=np.float64)
    if r.shape != i.shape:
        raise ValueError(f"{i.shape[0]} ids but {r.shape[0]} ranges")
    if b.shape[0] == 0:
        b = np.full(i.shape[0], np.nan)
    elif b.shape != i.shape:
        raise ValueError(f"{i.shape[0]} ids but {b.shape[0]} bearings")
    return _Ranges(t_ns, i, r, b)


def decode_landmark_ranges(data: bytes) -> tuple[int, str, NDArray[np.int64], F64, F64]:
    """Return (t_ns, frame_id, ids (K,), range_m (K,), bearing_rad (K,) NaN if absent)."""
    r = cdr.CdrReader(data)
    t_ns, frame = r.time_ns(), r.string()
    got = _ranges(t_ns, r.array("<u4", 4), r.array("<f4", 4), r.array("<f4", 4))
    return got.t_ns, frame, got.ids, got.range_m, got.bearing_rad


def decode_landmark_map(data: bytes) -> tuple[int, str, NDArray[np.int64], F64, F64]:
    """Return (t_ns, frame_id, ids (L,), x_m (L,), y_m (L,)) of a LandmarkMap message."""
    r = cdr.CdrReader(data)
    t_ns, frame = r.time_ns(), r.string()
    ids = r.array("<u4", 4).astype(np.int64)
    x = r.array("<f8", 8).astype(np.float64)
    y = r.array("<f8", 8).astype(np.float64)
    if not ids.shape == x.shape == y.shape:
        raise ValueError("LandmarkMap ids, x_m and y_m differ in length")
    return t_ns, frame, ids, x, y


def _odometry(data: bytes) -> _Pose:
    r = cdr.CdrReader(data)
    t_ns = r.time_ns()
    r.string()
    r.string()
    x, y, _z, qx, qy, qz, qw = r.pose()
    return _Pose(t_ns, (x, y, _yaw(qx, qy, qz, qw)))


def _grid(data: bytes) -> OccupancyGrid:
    r = cdr.CdrReader(data)
    r.time_ns()
    r.string()
    r.time_ns()
    res, width, height = r.unpack(cdr.MAP_INFO, 4)
    ox, oy, _z, qx, qy, qz, qw = r.pose()
    cells = r.array("i1", 1)
    if cells.size != width * height:
        raise ValueError(f"map has {cells.size} cells, expected {width} x {height}")
    if abs(_yaw(qx, qy, qz, qw)) > 1e-9:
        raise ValueError("rotated map origins are not supported")
    c = cells.reshape(height, width).T
    unknown = c < 0
    occ = np.where(unknown, 1.0, np.clip(c, 0, 100) / 100.0)
    # The message's float32 resolution, as the shortest decimal that rounds to it (0.1, not
    # 0.10000000149): the value the writer was given when that was a short decimal.
    resolution_m = float(str(np.float32(res)))
    return OccupancyGrid(occ, np.ascontiguousarray(unknown), resolution_m, ox, oy)


def _generic(kind: str, msg: Any, log_time: int) -> Any:
    """Convert a message decoded by mcap_ros2 (any CDR flavour) to the internal record."""
    stamp = msg.header.stamp
    t_ns = int(stamp.sec) * 1_000_000_000 + int(stamp.nanosec)
    if kind == "ranges":
        return _ranges(t_ns, msg.ids, msg.range_m, msg.bearing_rad)
    if kind == "landmark_map":
        ids = np.asarray(msg.ids, dtype=np.int64)
        return (
            t_ns,
            msg.header.frame_id,
            ids,
            np.asarray(msg.x_m, float),
            np.asarray(msg.y_m, float),
        )
    if kind in ("odom", "truth"):
        p, q = msg.pose.pose.position, msg.pose.pose.orientation
        return _Pose(t_ns or log_time, (p.x, p.y, _yaw(q.x, q.y, q.z, q.w)))
    raise ValueError(f"no generic decoder for {kind}")


def _fast(kind: str, data: bytes, log_time: int) -> Any:
    if kind == "ranges":
        t, _f, ids, r, b = decode_landmark_ranges(data)
        return _Ranges(t, ids, r, b)
    if kind == "landmark_map":
        return decode_landmark_map(data)
    if kind == "map":
        return _grid(data)
    p = _odometry(data)
    return p if p.t_ns else _Pose(log_time, p.pose)


@dataclass(frozen=True)
class LandmarkLog:
    """A landmark run read from an MCAP: the map, the measurement steps and the provenance."""

    landmarks: LandmarkMap
    sequence: LandmarkSequence
    source: str
    topics: tuple[str, ...]
    n_unknown_ids: int


def has_landmark_topic(path: str | os.PathLike[str], topic: str = LANDMARK_TOPIC) -> bool:
    """Return whether the MCAP at ``path`` has a channel on ``topic`` (False if unreadable)."""
    try:
        with open(path, "rb") as f:
            if f.read(5) != b"\x89MCAP":
                return False
            f.seek(0)
            reader = make_reader(f)
            summary = reader.get_summary()
            if summary is not None:
                return any(c.topic == topic for c in summary.channels.values())
            f.seek(0)
            for _s, channel, _m in make_reader(f).iter_messages(topics=[topic]):
                return channel.topic == topic
    except (OSError, McapError, EOFError, ValueError, struct.error):
        return False
    return False


def read_landmark_mcap(
    source: str | os.PathLike[str] | IO[bytes],
    *,
    landmark_topic: str = LANDMARK_TOPIC,
    odom_topic: str = ODOM_TOPIC,
) -> LandmarkLog:
    """Read the landmark map, the measurements and their odometry poses from an MCAP.

    Raise InputError (one line) for an unreadable file or a missing topic.
    """
    with ExitStack() as stack:
        if isinstance(source, (str, os.PathLike)):
            name = str(source)
            try:
                stream: IO[bytes] = stack.enter_context(open(source, "rb"))
            except FileNotFoundError:
                raise InputError(name, "no such file") from None
        else:
            stream, name = source, str(getattr(source, "name", "<stream>"))
        try:
            got = _collect(stream, landmark_topic, odom_topic)
        except (McapError, EOFError, ValueError, KeyError, IndexError, struct.error) as exc:
            raise InputError(name, f"not a readable landmark MCAP: {exc}") from None
    topics, ranges, odom, truth, lm, grid = got
    for topic, items in ((landmark_topic, ranges), (odom_topic, odom)):
        if not items:
            listing = ", ".join(sorted(topics)) or "none"
            raise InputError(name, f"no messages on topic {topic} (topics present: {listing})")
    if lm is None:
        raise InputError(name, f"no messages on topic {LANDMARK_MAP_TOPIC}")
    _t, _frame, ids, x, y = lm
    try:
        lmap = LandmarkMap(x, y, ids, grid)
    except ValueError as exc:
        raise InputError(name, f"topic {LANDMARK_MAP_TOPIC}: {exc}") from None
    if len(lmap) == 0 and grid is None:
        raise InputError(name, f"topic {LANDMARK_MAP_TOPIC}: no landmarks and no {MAP_TOPIC}")
    seq = _sequence(ranges, odom, truth)
    unknown = int((lmap.index_of(seq.ids) < 0).sum())
    return LandmarkLog(lmap, seq, name, tuple(sorted(topics)), unknown)


_Collected = tuple[
    set[str], list[_Ranges], list[_Pose], list[_Pose],
    tuple[int, str, NDArray[np.int64], F64, F64] | None, OccupancyGrid | None,
]  # fmt: skip


def _collect(stream: IO[bytes], landmark_topic: str, odom_topic: str) -> _Collected:
    """Read every message once, decoding the topics of interest."""
    kinds = {
        landmark_topic: "ranges", LANDMARK_MAP_TOPIC: "landmark_map", MAP_TOPIC: "map",
        odom_topic: "odom", TRUTH_TOPIC: "truth",
    }  # fmt: skip
    topics: set[str] = set()
    ranges: list[_Ranges] = []
    odom: list[_Pose] = []
    truth: list[_Pose] = []
    lm = None
    grid = None
    factory = DecoderFactory()
    generic: dict[int, Any] = {}
    for schema, channel, message in make_reader(stream).iter_messages(log_time_order=False):
        topics.add(channel.topic)
        kind = kinds.get(channel.topic)
        if kind is None:
            continue
        data = message.data
        if channel.message_encoding == "cdr" and data[:2] == b"\x00\x01":
            rec = _fast(kind, data, message.log_time)
        else:
            dec = generic.get(channel.id)
            if dec is None:
                dec = generic[channel.id] = factory.decoder_for(channel.message_encoding, schema)
            if dec is None or kind == "map":
                raise ValueError(f"topic {channel.topic}: cannot decode this encoding")
            rec = _generic(kind, dec(data), message.log_time)
        if kind == "ranges":
            ranges.append(rec)
        elif kind == "odom":
            odom.append(rec)
        elif kind == "truth":
            truth.append(rec)
        elif kind == "landmark_map":
            lm = rec
        else:
            grid = rec
    return topics, ranges, odom, truth, lm, grid


def _poses_at(t_ns: NDArray[np.int64], poses: list[_Pose]) -> F64:
    """Return (S, 3) poses at ``t_ns``: the sample at each exact stamp, else interpolated."""
    pt = np.array([p.t_ns for p in poses], dtype=np.int64)
    pp = np.array([p.pose for p in poses], dtype=np.float64).reshape(-1, 3)
    order = np.argsort(pt, kind="stable")
    pt, pp = pt[order], pp[order]
    out = interpolate_poses(t_ns, pt, pp)
    exact = {int(t): k for k, t in enumerate(pt.tolist())}
    for j, t in enumerate(t_ns.tolist()):
        k = exact.get(int(t))
        if k is not None:
            out[j] = pp[k]
    return out


def _sequence(ranges: list[_Ranges], odom: list[_Pose], truth: list[_Pose]) -> LandmarkSequence:
    """Assemble the steps in time order with their odometry (and true) poses."""
    ranges = sorted(ranges, key=lambda m: m.t_ns)
    t_ns = np.array([m.t_ns for m in ranges], dtype=np.int64)
    counts = np.array([m.ids.shape[0] for m in ranges], dtype=np.int64)
    start = np.concatenate([[0], np.cumsum(counts)]).astype(np.int64)

    def cat(parts: list[NDArray[Any]], dtype: type) -> NDArray[Any]:
        return np.concatenate(parts).astype(dtype) if parts else np.zeros(0, dtype=dtype)

    truth_pose = None
    if truth:
        stamps = {p.t_ns for p in truth}
        if all(int(t) in stamps for t in t_ns.tolist()):
            truth_pose = _poses_at(t_ns, truth)
    return LandmarkSequence(
        t_ns=t_ns,
        odom=_poses_at(t_ns, odom),
        start=start,
        ids=cat([m.ids for m in ranges], np.int64),
        range_m=cat([m.range_m for m in ranges], np.float64),
        bearing_rad=cat([m.bearing_rad for m in ranges], np.float64),
        truth=truth_pose,
    )
