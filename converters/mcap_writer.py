"""Write course records and a map as a standard ROS 2 MCAP (CDR messages, zstd chunks).

Topics (log time = publish time = header stamp = the record's ``t_ns``):

- ``/scan`` ``sensor_msgs/msg/LaserScan`` per L record (frame ``laser``);
- ``/odom`` ``nav_msgs/msg/Odometry`` per O record (``odom`` -> ``base_link``);
- ``/tf`` ``tf2_msgs/msg/TFMessage``: ``odom`` -> ``base_link`` at every O record's stamp and
  at every scan's stamp (the L line's own interpolated robot pose), so a reader looking up the
  transform at the scan stamp gets exactly the pose the log states;
- ``/tf_static``: ``base_link`` -> ``laser`` once at the start when the laser offset is given
  (it is constant in the course logs); without one, a dynamic ``/tf`` ``base_link`` -> ``laser``
  at each scan stamp carries each L line's own offset;
- ``/map`` ``nav_msgs/msg/OccupancyGrid`` once at the first record's time (frame ``map``).
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from typing import IO

import numpy as np
from mcap.well_known import MessageEncoding, Profile, SchemaEncoding
from mcap.writer import CompressionType, Writer
from numpy.typing import NDArray

from converters import cdr
from converters import ros2_msgdefs as defs
from converters.course_log import (
    LASER_ANGLE_INCREMENT_RAD,
    LASER_ANGLE_MIN_RAD,
    N_BEAMS,
    LaserRecord,
    OdometryRecord,
)
from mcl.types import OccupancyGrid, OdometrySequence, ScanSequence

SCAN_TOPIC = "/scan"
ODOM_TOPIC = "/odom"
TF_TOPIC = "/tf"
TF_STATIC_TOPIC = "/tf_static"
MAP_TOPIC = "/map"
MAP_FRAME = "map"
ODOM_FRAME = "odom"
BASE_FRAME = "base_link"
LASER_FRAME = "laser"
LIBRARY = "wean-mcl converters.mcap_writer"


@dataclass(frozen=True)
class WriteStats:
    """What ``write_mcap`` wrote: message counts per kind and the log time span."""

    n_odometry: int
    n_scans: int
    n_tf: int
    n_messages: int
    start_ns: int
    end_ns: int


def map_cells(grid: OccupancyGrid) -> NDArray[np.int8]:
    """Return the grid as ROS OccupancyGrid cells, int8 (ny, nx): ``[iy, ix]``, -1 unknown."""
    cells = np.rint(np.clip(grid.occupancy, 0.0, 1.0) * 100.0).astype(np.int8)
    cells[grid.unknown] = -1
    return np.ascontiguousarray(cells.T)


def encode_map(grid: OccupancyGrid, t_ns: int) -> bytes:
    """Encode ``grid`` as a nav_msgs/msg/OccupancyGrid in frame ``map`` stamped ``t_ns``."""
    return cdr.encode_occupancy_grid(
        t_ns,
        MAP_FRAME,
        grid.resolution_m,
        (grid.origin_x_m, grid.origin_y_m, 0.0),
        map_cells(grid),
    )


class _Channels:
    """Register each topic's schema and channel on first use and count messages."""

    def __init__(self, writer: Writer) -> None:
        self._writer = writer
        self._schema_ids: dict[str, int] = {}
        self._channel_ids: dict[str, int] = {}
        self.n_messages = 0

    def write(self, topic: str, schema_name: str, data: bytes, t_ns: int) -> None:
        """Write CDR ``data`` on ``topic`` with log and publish time ``t_ns``."""
        channel_id = self._channel_ids.get(topic)
        if channel_id is None:
            schema_id = self._schema_ids.get(schema_name)
            if schema_id is None:
                text = defs.msgdef_text(schema_name).encode()
                schema_id = self._writer.register_schema(schema_name, SchemaEncoding.ROS2, text)
                self._schema_ids[schema_name] = schema_id
            channel_id = self._writer.register_channel(topic, MessageEncoding.CDR, schema_id)
            self._channel_ids[topic] = channel_id
        self._writer.add_message(channel_id, log_time=t_ns, data=data, publish_time=t_ns)
        self.n_messages += 1


def write_mcap(
    out: IO[bytes],
    records: Iterable[OdometryRecord | LaserRecord],
    grid: OccupancyGrid | None,
    *,
    range_max_m: float,
    laser_offset: tuple[float, float, float] | None = None,
    metadata: Mapping[str, str] | None = None,
    chunk_size: int = 1024 * 1024,
) -> WriteStats:
    """Write ``records`` (non-decreasing ``t_ns``) and ``grid`` to ``out`` as a ROS 2 MCAP.

    ``laser_offset`` (x_m, y_m, theta_rad of the laser in base_link) goes on ``/tf_static``;
    when it is None each scan's own offset goes on ``/tf`` at the scan stamp instead.
    Raise ValueError if the records' times decrease.
    """
    writer = Writer(out, chunk_size=chunk_size, compression=CompressionType.ZSTD)
    writer.start(profile=Profile.ROS2, library=LIBRARY)
    channels = _Channels(writer)
    if metadata:
        writer.add_metadata("wean_mcl", dict(metadata))
    angles = (
        LASER_ANGLE_MIN_RAD,
        LASER_ANGLE_MIN_RAD + (N_BEAMS - 1) * LASER_ANGLE_INCREMENT_RAD,
        LASER_ANGLE_INCREMENT_RAD,
    )
    scan_encoder = cdr.LaserScanEncoder(LASER_FRAME, angles, (0.0, range_max_m))
    odom_encoder = cdr.OdometryEncoder(ODOM_FRAME, BASE_FRAME)
    tf_base = cdr.TfEncoder([(ODOM_FRAME, BASE_FRAME)])
    tf_base_laser = cdr.TfEncoder([(ODOM_FRAME, BASE_FRAME), (BASE_FRAME, LASER_FRAME)])
    n_odom = n_scans = n_tf = 0
    start_ns: int | None = None
    last_ns = 0
    for rec in records:
        t = rec.t_ns
        if start_ns is None:
            start_ns = last_ns = t
            if grid is not None:
                channels.write(MAP_TOPIC, defs.OCCUPANCY_GRID, encode_map(grid, t), t)
            if laser_offset is not None:
                static = cdr.TfEncoder([(BASE_FRAME, LASER_FRAME)]).encode(t, [laser_offset])
                channels.write(TF_STATIC_TOPIC, defs.TF_MESSAGE, static, t)
        if t < last_ns:
            raise ValueError(f"record times decrease: {t} ns after {last_ns} ns (line {rec.line})")
        last_ns = t
        pose = (rec.x_m, rec.y_m, rec.theta_rad)
        if isinstance(rec, OdometryRecord):
            channels.write(ODOM_TOPIC, defs.ODOMETRY, odom_encoder.encode(t, pose), t)
            channels.write(TF_TOPIC, defs.TF_MESSAGE, tf_base.encode(t, [pose]), t)
            n_odom += 1
            n_tf += 1
            continue
        if rec.ranges_m.shape != (N_BEAMS,):
            raise ValueError(
                f"scan at line {rec.line} has shape {rec.ranges_m.shape}, not ({N_BEAMS},)"
            )
        if laser_offset is None:
            tf = tf_base_laser.encode(t, [pose, rec.laser_offset()])
        else:
            tf = tf_base.encode(t, [pose])
        channels.write(TF_TOPIC, defs.TF_MESSAGE, tf, t)
        channels.write(SCAN_TOPIC, defs.LASER_SCAN, scan_encoder.encode(t, rec.ranges_m), t)
        n_tf += 1
        n_scans += 1
    if start_ns is None:
        start_ns = 0
        if grid is not None:
            channels.write(MAP_TOPIC, defs.OCCUPANCY_GRID, encode_map(grid, 0), 0)
    writer.finish()  # type: ignore[no-untyped-call]
    return WriteStats(
        n_odometry=n_odom,
        n_scans=n_scans,
        n_tf=n_tf,
        n_messages=channels.n_messages,
        start_ns=start_ns,
        end_ns=last_ns,
    )


def write_sequences_mcap(
    out: IO[bytes],
    scans: ScanSequence,
    odometry: OdometrySequence,
    grid: OccupancyGrid | None,
    *,
    metadata: Mapping[str, str] | None = None,
    chunk_size: int = 1024 * 1024,
) -> WriteStats:
    """Write a log already read (any scan geometry) to ``out`` as a ROS 2 MCAP.

    ``scans`` (S scans of B beams) go on ``/scan`` with their geometry; NaN (invalid) readings
    stay NaN and no-returns are written as ``range_max_m``. The odometry (M poses) goes on
    ``/odom`` and ``/tf``; each scan's odometry pose and laser offset go on ``/tf`` at its
    stamp, so that the MCAP reads back to the same sequences.
    """
    writer = Writer(out, chunk_size=chunk_size, compression=CompressionType.ZSTD)
    writer.start(profile=Profile.ROS2, library=LIBRARY)
    channels = _Channels(writer)
    if metadata:
        writer.add_metadata("wean_mcl", dict(metadata))
    n, inc = scans.n_beams, float(scans.angle_increment_rad)
    angles = (float(scans.angle_min_rad), float(scans.angle_min_rad) + (n - 1) * inc, inc)
    limits = (float(scans.range_min_m), float(scans.range_max_m))
    scan_encoder = cdr.LaserScanEncoder(LASER_FRAME, angles, limits)
    odom_encoder = cdr.OdometryEncoder(ODOM_FRAME, BASE_FRAME)
    tf_base = cdr.TfEncoder([(ODOM_FRAME, BASE_FRAME)])
    tf_base_laser = cdr.TfEncoder([(ODOM_FRAME, BASE_FRAME), (BASE_FRAME, LASER_FRAME)])
    o_t = np.asarray(odometry.t_ns, dtype=np.int64)
    s_t = np.asarray(scans.t_ns, dtype=np.int64)
    # one stream in time order: odometry first at equal stamps, as write_mcap does
    order = np.argsort(np.concatenate([o_t, s_t]), kind="stable")
    start_ns = int(min(o_t[:1].tolist() + s_t[:1].tolist(), default=0))
    if grid is not None:
        channels.write(MAP_TOPIC, defs.OCCUPANCY_GRID, encode_map(grid, start_ns), start_ns)
    n_o = len(o_t)
    for k in order.tolist():
        if k < n_o:
            t, pose = int(o_t[k]), _pose(odometry.pose[k])
            channels.write(ODOM_TOPIC, defs.ODOMETRY, odom_encoder.encode(t, pose), t)
            channels.write(TF_TOPIC, defs.TF_MESSAGE, tf_base.encode(t, [pose]), t)
            continue
        j = k - n_o
        t = int(s_t[j])
        tf = tf_base_laser.encode(t, [_pose(scans.odom[j]), _pose(scans.laser_offset[j])])
        channels.write(TF_TOPIC, defs.TF_MESSAGE, tf, t)
        channels.write(SCAN_TOPIC, defs.LASER_SCAN, scan_encoder.encode(t, scans.ranges_m[j]), t)
    writer.finish()  # type: ignore[no-untyped-call]
    return WriteStats(
        n_odometry=n_o,
        n_scans=len(s_t),
        n_tf=n_o + len(s_t),
        n_messages=channels.n_messages,
        start_ns=start_ns,
        end_ns=int(max(o_t[-1:].tolist() + s_t[-1:].tolist(), default=0)),
    )


def _pose(row: NDArray[np.float64]) -> tuple[float, float, float]:
    """Return a (3,) pose row as a tuple of floats."""
    return (float(row[0]), float(row[1]), float(row[2]))
