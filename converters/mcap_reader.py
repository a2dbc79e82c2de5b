"""Read a ROS 2 MCAP (ours or a robot's bag) into the filter's input containers.

For each scan the robot pose in the odometry frame is the ``odom`` -> ``base_link`` transform
on ``/tf`` at exactly the scan stamp when there is one (our converter writes it), else the
``/odom`` messages interpolated at the stamp (linear in x, y; shortest arc in yaw); scans
outside the ``/odom`` time span without such a transform are dropped and counted. The laser
pose in base_link comes from the transforms on ``/tf_static`` (any chain from the base frame to
the scan's ``frame_id``), or from a ``/tf`` transform at the scan stamp, else identity.
Frame names come from the data: the first ``/odom`` message's ``frame_id`` and
``child_frame_id`` and each scan's ``frame_id``.
"""

from __future__ import annotations

import contextlib
import io
import math
import os
import struct
from collections.abc import Callable, Iterator
from contextlib import ExitStack
from dataclasses import dataclass
from typing import IO, Any

import numpy as np
from mcap.exceptions import McapError
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
from numpy.typing import NDArray

from converters import cdr
from converters.course_log import LaserRecord, OdometryRecord, Record, wrap_angle_rad
from converters.errors import InputError
from converters.limits import (
    MAX_ABS_POSITION_M,
    MAX_RESOLUTION_M,
    MIN_RESOLUTION_M,
    check_finite_in,
)
from converters.mcap_checks import check_poses as _check_poses
from converters.mcap_checks import check_scan_geometry as _check_scan_geometry
from mcl.types import F64, I64, OccupancyGrid, OdometrySequence, ScanSequence

Pose2D = tuple[float, float, float]
_IDENTITY: Pose2D = (0.0, 0.0, 0.0)


@dataclass(frozen=True)
class McapLog:
    """A log read from an MCAP: the filter's scans and odometry, the map, and provenance."""

    scans: ScanSequence
    odometry: OdometrySequence
    grid: OccupancyGrid | None
    source: str
    topics: tuple[str, ...]
    odom_frame: str
    base_frame: str
    laser_frame: str
    n_scan_poses_from_tf: int
    n_scan_poses_interpolated: int
    n_dropped_scans: int
    laser_offset_source: str  # "tf_static", "tf" (per scan), or "identity"


def _frame(name: str) -> str:
    """Return a tf frame name without a leading slash."""
    return name.lstrip("/")


def _stamp_ns(header: Any) -> int:
    """Return a std_msgs/Header stamp as integer nanoseconds."""
    return int(header.stamp.sec) * 1_000_000_000 + int(header.stamp.nanosec)


def _yaw_rad(q: Any) -> float:
    """Return the yaw (rotation about z) of a geometry_msgs/Quaternion."""
    return math.atan2(2.0 * (q.w * q.z + q.x * q.y), 1.0 - 2.0 * (q.y * q.y + q.z * q.z))


def _is_upside_down(q: Any) -> bool:
    """Return whether a quaternion turns the z axis downwards (a laser mounted upside down)."""
    return bool(1.0 - 2.0 * (q.x * q.x + q.y * q.y) < 0.0)


def _compose(a: Pose2D, b: Pose2D) -> Pose2D:
    """Return the planar pose ``a * b`` (b expressed in a's frame)."""
    c, s = math.cos(a[2]), math.sin(a[2])
    return (a[0] + c * b[0] - s * b[1], a[1] + s * b[0] + c * b[1], wrap_angle_rad(a[2] + b[2]))


def _static_chain(
    edges: dict[str, tuple[str, Pose2D, bool]], base: str, child: str
) -> tuple[Pose2D, bool] | None:
    """Return the pose of ``child`` in ``base`` (and whether it is flipped) via static edges."""
    pose, flipped, frame = _IDENTITY, False, child
    for _ in range(len(edges) + 1):
        if frame == base:
            return pose, flipped
        edge = edges.get(frame)
        if edge is None:
            return None
        parent, step, step_flipped = edge
        pose, flipped, frame = _compose(step, pose), flipped != step_flipped, parent
    return None


def interpolate_poses(t_ns: I64, odom_t_ns: I64, odom_pose: F64) -> F64:
    """Return poses (N, 3) at ``t_ns`` interpolated in sorted odometry samples (clamped at ends).

    x and y are linear in time, yaw follows the shorter arc; the result's yaw is in [-pi, pi).
    """
    t = np.asarray(t_ns, dtype=np.int64)
    if len(odom_t_ns) == 1:
        return np.tile(odom_pose[0], (len(t), 1))
    i = np.clip(np.searchsorted(odom_t_ns, t, side="right"), 1, len(odom_t_ns) - 1)
    t0, t1 = odom_t_ns[i - 1], odom_t_ns[i]
    span = (t1 - t0).astype(np.float64)
    a = np.clip(np.where(span > 0, (t - t0) / np.where(span > 0, span, 1.0), 0.0), 0.0, 1.0)
    p0, p1 = odom_pose[i - 1], odom_pose[i]
    dyaw = (p1[:, 2] - p0[:, 2] + math.pi) % (2 * math.pi) - math.pi
    out = np.empty((len(t), 3))
    out[:, :2] = p0[:, :2] + a[:, None] * (p1[:, :2] - p0[:, :2])
    out[:, 2] = (p0[:, 2] + a * dyaw + math.pi) % (2 * math.pi) - math.pi
    return out


@dataclass(frozen=True)
class _Scan:
    t_ns: int
    frame: str
    angle_min_rad: float
    angle_max_rad: float
    angle_increment_rad: float
    range_min_m: float
    range_max_m: float
    ranges_m: NDArray[np.float32]


@dataclass(frozen=True)
class _Tf:
    t_ns: int
    parent: str
    child: str
    pose: Pose2D
    upside_down: bool


@dataclass(frozen=True)
class _Odom:
    t_ns: int
    frame: str
    child: str
    pose: Pose2D


@dataclass(frozen=True)
class _Map:
    resolution_m: float
    width: int
    height: int
    origin: tuple[float, float, float, float, float, float, float]
    data: NDArray[np.int8]


class _Quat:
    """A quaternion's components as attributes, for the shared yaw helpers."""

    def __init__(self, x: float, y: float, z: float, w: float) -> None:
        self.x, self.y, self.z, self.w = x, y, z, w


def _pose7(p: tuple[float, ...]) -> tuple[Pose2D, bool]:
    """Return the planar pose of (x, y, z, qx, qy, qz, qw) and whether it is upside down."""
    q = _Quat(p[3], p[4], p[5], p[6])
    return (float(p[0]), float(p[1]), _yaw_rad(q)), _is_upside_down(q)


def _fast_scan(data: bytes) -> _Scan:
    r = cdr.CdrReader(data)
    t_ns, frame = r.time_ns(), r.string()
    amin, amax, inc, _ti, _st, rmin, rmax = r.unpack(cdr.SCAN_FIELDS, 4)
    return _Scan(t_ns, _frame(frame), amin, amax, inc, rmin, rmax, r.array("<f4", 4))


def _fast_odom(data: bytes) -> _Odom:
    r = cdr.CdrReader(data)
    t_ns, frame, child = r.time_ns(), r.string(), r.string()
    return _Odom(t_ns, _frame(frame), _frame(child), _pose7(r.pose())[0])


def _fast_tf(data: bytes) -> list[_Tf]:
    r = cdr.CdrReader(data)
    out = []
    for _ in range(r.uint32()):
        t_ns, parent, child = r.time_ns(), r.string(), r.string()
        pose, flipped = _pose7(r.pose())
        out.append(_Tf(t_ns, _frame(parent), _frame(child), pose, flipped))
    return out


def _fast_map(data: bytes) -> _Map:
    r = cdr.CdrReader(data)
    r.time_ns()
    r.string()
    r.time_ns()
    resolution, width, height = r.unpack(cdr.MAP_INFO, 4)
    origin = r.pose()
    return _Map(resolution, width, height, origin, r.array("i1", 1))


def _generic_pose7(p: Any) -> tuple[float, float, float, float, float, float, float]:
    """Return (x, y, z, qx, qy, qz, qw) of a decoded Pose or Transform."""
    pos = p.position if hasattr(p, "position") else p.translation
    q = p.orientation if hasattr(p, "orientation") else p.rotation
    return (pos.x, pos.y, pos.z, q.x, q.y, q.z, q.w)


def _generic(kind: str, msg: Any) -> Any:
    """Convert a message decoded by mcap_ros2 to the reader's internal record."""
    if kind == "scan":
        ranges = np.asarray(msg.ranges, dtype=np.float32)
        return _Scan(
            _stamp_ns(msg.header),
            _frame(msg.header.frame_id),
            float(msg.angle_min),
            float(msg.angle_max),
            float(msg.angle_increment),
            float(msg.range_min),
            float(msg.range_max),
            ranges,
        )
    if kind == "odom":
        pose = _pose7(_generic_pose7(msg.pose.pose))[0]
        return _Odom(
            _stamp_ns(msg.header), _frame(msg.header.frame_id), _frame(msg.child_frame_id), pose
        )
    if kind == "tf":
        out = []
        for tf in msg.transforms:
            pose, flipped = _pose7(_generic_pose7(tf.transform))
            parent, child = _frame(tf.header.frame_id), _frame(tf.child_frame_id)
            out.append(_Tf(_stamp_ns(tf.header), parent, child, pose, flipped))
        return out
    info = msg.info
    data = np.frombuffer(bytes(np.asarray(msg.data, dtype=np.int8)), dtype=np.int8)
    origin = _generic_pose7(info.origin)
    return _Map(float(info.resolution), int(info.width), int(info.height), origin, data)


_FAST: dict[str, tuple[str, Callable[[bytes], Any]]] = {
    "scan": ("sensor_msgs/msg/LaserScan", _fast_scan),
    "odom": ("nav_msgs/msg/Odometry", _fast_odom),
    "tf": ("tf2_msgs/msg/TFMessage", _fast_tf),
    "map": ("nav_msgs/msg/OccupancyGrid", _fast_map),
}


class _Collected:
    """Everything one pass over the MCAP gathers."""

    def __init__(self) -> None:
        self.topics: set[str] = set()
        self.scans: list[_Scan] = []
        self.odom: list[_Odom] = []
        self.tf_dynamic: dict[tuple[str, str], dict[int, Pose2D]] = {}
        self.tf_static: dict[str, tuple[str, Pose2D, bool]] = {}
        self.grid: _Map | None = None


def _decoder(
    name: str, kind: str, channel: Any, schema: Any, factory: DecoderFactory
) -> Callable[[bytes], Any]:
    """Return a function decoding one channel's raw messages to internal records.

    Standard message types in little-endian CDR take a direct numpy decoder (the generic
    mcap_ros2 decoder takes seconds per log); anything else goes through mcap_ros2.
    """
    schema_name = schema.name.replace("/msg/", "/") if schema is not None else ""
    with contextlib.redirect_stderr(io.StringIO()):  # the schema parser prints its errors
        generic = factory.decoder_for(channel.message_encoding, schema)
    standard, fast = _FAST[kind]
    if channel.message_encoding == "cdr" and schema_name == standard.replace("/msg/", "/"):

        def decode(data: bytes) -> Any:
            if data[:2] == b"\x00\x01" or generic is None:
                return fast(data)
            return _generic(kind, generic(data))

        return decode
    if generic is None:
        raise InputError(
            name,
            f"topic {channel.topic}: cannot decode {channel.message_encoding!r} messages with "
            f"schema {schema_name!r} (need CDR with a ros2msg schema)",
        )
    return lambda data: _generic(kind, generic(data))


def _collect(
    name: str, stream: IO[bytes], scan_topic: str, odom_topic: str, map_topic: str
) -> _Collected:
    """Read every message once, decoding only the topics of interest."""
    got = _Collected()
    kinds = {scan_topic: "scan", odom_topic: "odom", map_topic: "map", "/tf": "tf"}
    kinds["/tf_static"] = "tf"
    factory = DecoderFactory()
    decoders: dict[int, Callable[[bytes], Any]] = {}
    reader = make_reader(stream)
    for schema, channel, message in reader.iter_messages(log_time_order=False):
        got.topics.add(channel.topic)
        kind = kinds.get(channel.topic)
        if kind is None:
            continue
        decode = decoders.get(channel.id)
        if decode is None:
            decode = decoders[channel.id] = _decoder(name, kind, channel, schema, factory)
        msg = decode(message.data)
        if channel.topic == scan_topic:
            got.scans.append(msg)
        elif channel.topic == odom_topic:
            if msg.t_ns == 0:
                msg = _Odom(message.log_time, msg.frame, msg.child, msg.pose)
            got.odom.append(msg)
        elif channel.topic == map_topic:
            got.grid = msg
        elif channel.topic == "/tf_static":
            for tf in msg:
                got.tf_static[tf.child] = (tf.parent, tf.pose, tf.upside_down)
        else:
            for tf in msg:
                got.tf_dynamic.setdefault((tf.parent, tf.child), {})[tf.t_ns] = tf.pose
    return got


def _one_line(exc: BaseException) -> str:
    """Return an exception's message on one line, at most 200 characters."""
    text = " ".join(str(exc).split()) or type(exc).__name__
    return text[:200]


def _grid(m: _Map) -> OccupancyGrid:
    """Convert a nav_msgs/OccupancyGrid to an OccupancyGrid indexed [ix, iy]."""
    if m.width * m.height == 0:
        raise ValueError(f"map is empty ({m.width} x {m.height} cells)")
    if m.data.size != m.width * m.height:
        raise ValueError(f"map has {m.data.size} cells, expected {m.width} x {m.height}")
    if not check_finite_in(m.resolution_m, MIN_RESOLUTION_M, MAX_RESOLUTION_M):
        raise ValueError(
            f"resolution {m.resolution_m:g} m is outside [{MIN_RESOLUTION_M:g}, "
            f"{MAX_RESOLUTION_M:g}] m"
        )
    if not all(math.isfinite(v) for v in m.origin) or max(map(abs, m.origin[:2])) > (
        MAX_ABS_POSITION_M
    ):
        raise ValueError(f"origin {m.origin[:2]} is not finite or beyond {MAX_ABS_POSITION_M:g} m")
    (ox, oy, oyaw), _ = _pose7(m.origin)
    if abs(oyaw) > 1e-9:
        raise ValueError("rotated map origins are not supported")
    cells = m.data.reshape(m.height, m.width).T
    unknown = cells < 0
    occupancy = np.where(unknown, 1.0, np.clip(cells, 0, 100) / 100.0)
    return OccupancyGrid(
        occupancy=occupancy,
        unknown=np.ascontiguousarray(unknown),
        resolution_m=float(m.resolution_m),
        origin_x_m=ox,
        origin_y_m=oy,
    )


def _missing(source: str, topic: str, present: set[str]) -> InputError:
    """Return the error for a topic the file lacks, listing the topics it has."""
    listing = ", ".join(sorted(present)) or "none"
    return InputError(source, f"no messages on topic {topic} (topics present: {listing})")


def read_mcap(
    source: str | os.PathLike[str] | IO[bytes],
    *,
    scan_topic: str = "/scan",
    odom_topic: str = "/odom",
    map_topic: str = "/map",
    require_map: bool = False,
) -> McapLog:
    """Read scans (with their odometry pose and laser offset), odometry and the map from an MCAP."""
    with ExitStack() as stack:
        if isinstance(source, (str, os.PathLike)):
            name = str(source)
            try:
                stream: IO[bytes] = stack.enter_context(open(source, "rb"))
            except FileNotFoundError:
                raise InputError(name, "no such file") from None
        else:
            stream = source
            name = str(getattr(source, "name", "<stream>"))
        try:
            got = _collect(name, stream, scan_topic, odom_topic, map_topic)
        except (InputError, MemoryError):
            raise
        except (McapError, EOFError, ValueError, KeyError, IndexError, struct.error) as exc:
            raise InputError(name, f"not a readable MCAP: {_one_line(exc)}") from None
        except Exception as exc:  # any decoder failure (zstd, lz4, CDR) is a damaged file
            raise InputError(
                name, f"not a readable MCAP: {type(exc).__name__}: {_one_line(exc)}"
            ) from None
    if not got.scans:
        raise _missing(name, scan_topic, got.topics)
    if not got.odom:
        raise _missing(name, odom_topic, got.topics)
    if require_map and got.grid is None:
        raise _missing(name, map_topic, got.topics)
    try:
        grid = _grid(got.grid) if got.grid is not None else None
    except ValueError as exc:
        raise InputError(name, f"topic {map_topic}: {exc}") from None
    return _assemble(name, got, grid)


def _assemble(name: str, got: _Collected, grid: OccupancyGrid | None) -> McapLog:
    """Build the sequences from the collected messages."""
    odom_frame, base_frame = got.odom[0].frame, got.odom[0].child
    odom_t = np.array([o.t_ns for o in got.odom], dtype=np.int64)
    odom_pose = np.array([o.pose for o in got.odom], dtype=np.float64).reshape(-1, 3)
    order = np.argsort(odom_t, kind="stable")
    odom_t, odom_pose = odom_t[order], odom_pose[order]

    _check_poses(name, "odometry", odom_pose)
    got.scans.sort(key=lambda m: m.t_ns)
    first = got.scans[0]
    _check_scan_geometry(name, first)
    laser_frame = first.frame
    n_beams = len(first.ranges_m)
    angle_min, increment = first.angle_min_rad, first.angle_increment_rad
    range_min, range_max = first.range_min_m, first.range_max_m
    for m in got.scans:
        if len(m.ranges_m) != n_beams or m.angle_min_rad != angle_min:
            raise InputError(name, "scans differ in beam count or angle_min; not supported")
        if m.frame != laser_frame:
            raise InputError(name, "scans come from more than one frame; not supported")
        if m.range_max_m != range_max:
            _check_scan_geometry(name, m)
        range_max = max(range_max, m.range_max_m)

    base_tf = got.tf_dynamic.get((odom_frame, base_frame), {})
    laser_tf = got.tf_dynamic.get((base_frame, laser_frame), {})
    chain = _static_chain(got.tf_static, base_frame, laser_frame)
    flipped = False
    if chain is not None:
        static_offset, flipped = chain
        offset_source = "tf_static"
    elif laser_tf:
        static_offset, offset_source = _IDENTITY, "tf"
    else:
        static_offset, offset_source = _IDENTITY, "identity"

    for tf_poses in got.tf_dynamic.values():
        _check_poses(name, "/tf", np.array(list(tf_poses.values()), dtype=np.float64))
    _check_poses(name, "/tf_static", np.array([p for _, p, _ in got.tf_static.values()]))
    stamps = np.array([m.t_ns for m in got.scans], dtype=np.int64)
    ranges = np.array([m.ranges_m for m in got.scans], dtype=np.float32).reshape(-1, n_beams)
    has_tf = np.array([int(t) in base_tf for t in stamps], dtype=bool)
    in_span = (stamps >= odom_t[0]) & (stamps <= odom_t[-1])
    keep = has_tf | in_span
    poses = np.zeros((len(stamps), 3))
    if in_span.any():
        poses[in_span] = interpolate_poses(stamps[in_span], odom_t, odom_pose)
    for k in np.flatnonzero(has_tf):
        poses[k] = base_tf[int(stamps[k])]
    offsets = np.tile(np.array(static_offset, dtype=np.float64), (len(stamps), 1))
    if chain is None and laser_tf:
        for j in range(len(stamps)):
            offsets[j] = laser_tf.get(int(stamps[j]), _IDENTITY)

    bad = ~np.isfinite(ranges) | (ranges > range_max) | (ranges < range_min)
    ranges[bad] = np.float32(range_max)
    if flipped:  # an upside-down laser sweeps clockwise in base_link: mirror the beams
        ranges = ranges[:, ::-1]
        angle_min = -(angle_min + (n_beams - 1) * increment)
    scans = ScanSequence(
        t_ns=stamps[keep],
        odom=poses[keep],
        laser_offset=offsets[keep],
        ranges_m=np.ascontiguousarray(ranges[keep]),
        angle_min_rad=angle_min,
        angle_increment_rad=increment,
        range_max_m=range_max,
        range_min_m=range_min,
    )
    return McapLog(
        scans=scans,
        odometry=OdometrySequence(t_ns=odom_t, pose=odom_pose),
        grid=grid,
        source=name,
        topics=tuple(sorted(got.topics)),
        odom_frame=odom_frame,
        base_frame=base_frame,
        laser_frame=laser_frame,
        n_scan_poses_from_tf=int(has_tf.sum()),
        n_scan_poses_interpolated=int((keep & ~has_tf).sum()),
        n_dropped_scans=int((~keep).sum()),
        laser_offset_source=offset_source,
    )


def read_records(source: str | os.PathLike[str] | IO[bytes]) -> list[Record]:
    """Return the course records an MCAP holds (O from /odom, L from /scan and its poses)."""
    log = read_mcap(source)
    return list(_merge(log))


def _merge(log: McapLog) -> Iterator[Record]:
    """Yield odometry and laser records in time order (odometry first on equal stamps)."""
    odo, scans = log.odometry, log.scans
    i = j = 0
    while i < len(odo.t_ns) or j < len(scans):
        if j >= len(scans) or (i < len(odo.t_ns) and odo.t_ns[i] <= scans.t_ns[j]):
            x, y, th = (float(v) for v in odo.pose[i])
            yield OdometryRecord(int(odo.t_ns[i]), x, y, th)
            i += 1
            continue
        pose = (float(scans.odom[j, 0]), float(scans.odom[j, 1]), float(scans.odom[j, 2]))
        offset = (
            float(scans.laser_offset[j, 0]),
            float(scans.laser_offset[j, 1]),
            float(scans.laser_offset[j, 2]),
        )
        lx, ly, lth = _compose(pose, offset)
        yield LaserRecord(
            t_ns=int(scans.t_ns[j]),
            x_m=pose[0],
            y_m=pose[1],
            theta_rad=pose[2],
            laser_x_m=lx,
            laser_y_m=ly,
            laser_theta_rad=lth,
            ranges_m=scans.ranges_m[j].copy(),
        )
        j += 1
