"""Write a run's results as ROS 2 messages next to the input's topics, the way AMCL publishes.

The output MCAP holds every schema, channel, message, metadata record and attachment of the
input MCAP unchanged, plus, on every scan where the filter ran an update (AMCL publishes only
then):

- ``/amcl_pose`` ``geometry_msgs/msg/PoseWithCovarianceStamped`` in frame ``map``: the
  estimate, covariance over (x, y, z, rot x, rot y, rot z) with the planar (x, y, yaw) block
  filled in (m^2, m rad, rad^2);
- ``/particle_cloud`` ``geometry_msgs/msg/PoseArray`` in frame ``map``: the (thinned) cloud;
- ``/tf`` ``map`` -> odometry frame, so that the scans and the robot show in the map frame
  (skipped when the input already has an ``/amcl_pose`` topic, i.e. AMCL ran on the robot).

When the input already has ``/amcl_pose`` or ``/particle_cloud``, ours go to ``/mcl/amcl_pose``
and ``/mcl/particle_cloud`` so both can be compared. Messages are written in log-time order;
ours are stamped (header and log time) with the scan's time.
"""

from __future__ import annotations

import contextlib
import dataclasses
import math
import os
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Protocol

import numpy as np
from mcap.exceptions import McapError
from mcap.reader import make_reader
from mcap.well_known import MessageEncoding, Profile, SchemaEncoding
from mcap.writer import CompressionType, Writer

from converters import cdr
from converters.atomic import atomic_path
from converters.ros2_msgdefs import msgdef_text
from mcl.types import B1, F32, F64, I64

POSE_WITH_COVARIANCE_STAMPED = "geometry_msgs/msg/PoseWithCovarianceStamped"
POSE_ARRAY = "geometry_msgs/msg/PoseArray"
TF_MESSAGE = "tf2_msgs/msg/TFMessage"
AMCL_POSE_TOPIC = "/amcl_pose"
PARTICLE_CLOUD_TOPIC = "/particle_cloud"
TF_TOPIC = "/tf"
MAP_FRAME = "map"
LIBRARY = "wean-mcl converters.results_mcap"


class PoseTrack(Protocol):
    """The per-scan estimate of a run (``mcl`` RunResult has these fields).

    ``t_ns`` int64 (S,), ``pose`` float64 (S, 3) x_m, y_m, theta_rad, ``cov`` float64
    (S, 3, 3) its covariance, ``updated`` bool (S,) whether the filter ran an update.
    """

    @property
    def t_ns(self) -> I64: ...
    @property
    def pose(self) -> F64: ...
    @property
    def cov(self) -> F64: ...
    @property
    def updated(self) -> B1: ...


class ParticleClouds(Protocol):
    """Thinned particle clouds per step (``recordings.particles.ParticleHistory``)."""

    def __len__(self) -> int: ...
    def step(self, i: int) -> tuple[F32, F32, F32, F32]:
        """Return (x, y, theta, mass) of step ``i``, float32 (n,) each."""
        ...


def planar_covariance_6x6(cov3: F64) -> F64:
    """Return the row-major 36 covariance of (x, y, z, rx, ry, rz) from a (x, y, yaw) 3x3."""
    out = np.zeros((6, 6))
    k = [0, 1, 5]
    out[np.ix_(k, k)] = np.asarray(cov3, dtype=np.float64)
    return out.reshape(36)


def _quat_rows(x: F32 | F64, y: F32 | F64, theta: F32 | F64) -> F64:
    """Return float64 (N, 7) rows (x, y, 0, 0, 0, sin(yaw/2), cos(yaw/2))."""
    n = np.asarray(x).shape[0]
    out = np.zeros((n, 7))
    out[:, 0] = x
    out[:, 1] = y
    half = np.asarray(theta, dtype=np.float64) / 2.0
    out[:, 5] = np.sin(half)
    out[:, 6] = np.cos(half)
    return out


def encode_pose_with_covariance_stamped(
    t_ns: int, frame_id: str, pose: tuple[float, float, float], cov3: F64
) -> bytes:
    """Encode one geometry_msgs/msg/PoseWithCovarianceStamped (planar pose, 3x3 covariance)."""
    buf = cdr.CdrBuffer()
    buf.header(t_ns, frame_id)
    buf.planar_pose(*pose)
    buf.raw(8, np.ascontiguousarray(planar_covariance_6x6(cov3), dtype="<f8").tobytes())
    return buf.finish()


def encode_pose_array(
    t_ns: int, frame_id: str, x: F32 | F64, y: F32 | F64, theta: F32 | F64
) -> bytes:
    """Encode one geometry_msgs/msg/PoseArray of planar poses (N,) each."""
    buf = cdr.CdrBuffer()
    buf.header(t_ns, frame_id)
    rows = _quat_rows(x, y, theta)
    buf.uint32(rows.shape[0])
    if rows.shape[0]:
        buf.raw(8, np.ascontiguousarray(rows, dtype="<f8").tobytes())
    return buf.finish()


def map_to_odom(pose: F64, odom: F64) -> F64:
    """Return (S, 3) map -> odom transforms: estimate (+) inverse(odometry pose) per scan."""
    c, s = np.cos(odom[:, 2]), np.sin(odom[:, 2])
    inv = np.stack(
        [-c * odom[:, 0] - s * odom[:, 1], s * odom[:, 0] - c * odom[:, 1], -odom[:, 2]], 1
    )
    ca, sa = np.cos(pose[:, 2]), np.sin(pose[:, 2])
    out = np.empty_like(pose)
    out[:, 0] = pose[:, 0] + ca * inv[:, 0] - sa * inv[:, 1]
    out[:, 1] = pose[:, 1] + sa * inv[:, 0] + ca * inv[:, 1]
    out[:, 2] = (pose[:, 2] + inv[:, 2] + math.pi) % (2.0 * math.pi) - math.pi
    return out


@dataclass(frozen=True)
class ResultsMcapStats:
    """What ``write_results_mcap`` wrote."""

    path: Path
    n_copied: int
    n_poses: int
    n_clouds: int
    n_tf: int
    pose_topic: str
    cloud_topic: str
    size_bytes: int


@dataclass(frozen=True)
class _Out:
    t_ns: int
    topic: str
    data: bytes


def _result_messages(
    result: PoseTrack,
    odom: F64,
    particles: ParticleClouds | None,
    odom_frame: str,
    pose_topic: str,
    cloud_topic: str,
    with_tf: bool,
) -> Iterator[_Out]:
    """Yield our messages in time order (pose, cloud, tf per updated scan)."""
    steps = np.flatnonzero(result.updated)
    tf = map_to_odom(result.pose, odom) if with_tf else None
    tf_encoder = cdr.TfEncoder([(MAP_FRAME, odom_frame)])
    for i in steps.tolist():
        t = int(result.t_ns[i])
        p = result.pose[i]
        pose = (float(p[0]), float(p[1]), float(p[2]))
        yield _Out(
            t, pose_topic, encode_pose_with_covariance_stamped(t, MAP_FRAME, pose, result.cov[i])
        )
        if particles is not None and i < len(particles):
            x, y, th, _ = particles.step(i)
            yield _Out(t, cloud_topic, encode_pose_array(t, MAP_FRAME, x, y, th))
        if tf is not None:
            q = tf[i]
            yield _Out(t, TF_TOPIC, tf_encoder.encode(t, [(float(q[0]), float(q[1]), float(q[2]))]))


def write_results_mcap(
    input_mcap: str | os.PathLike[str],
    out_path: str | os.PathLike[str],
    result: PoseTrack,
    odom: F64,
    *,
    odom_frame: str = "odom",
    particles: ParticleClouds | None = None,
) -> ResultsMcapStats:
    """Copy ``input_mcap`` to ``out_path`` adding /amcl_pose, /particle_cloud and map -> odom.

    ``odom`` (S, 3) are the odometry poses of the run's scans (``ScanSequence.odom``). The
    output is written to a temporary file and renamed into place.
    """
    out_path = Path(out_path)
    with atomic_path(out_path) as tmp, open(input_mcap, "rb") as src, tmp.open("wb") as dst:
        stats = _copy_and_add(src, dst, result, odom, odom_frame, particles)
    return dataclasses.replace(stats, path=out_path, size_bytes=out_path.stat().st_size)


def _copy_and_add(
    src: object,
    dst: object,
    result: PoseTrack,
    odom: F64,
    odom_frame: str,
    particles: ParticleClouds | None,
) -> ResultsMcapStats:
    """Copy every record of ``src`` to ``dst`` and merge our messages in by log time."""
    reader = make_reader(src)  # type: ignore[arg-type]
    summary = reader.get_summary()
    writer = Writer(dst, chunk_size=1024 * 1024, compression=CompressionType.ZSTD)  # type: ignore[arg-type]
    writer.start(profile=reader.get_header().profile or Profile.ROS2, library=LIBRARY)
    schema_ids: dict[int, int] = {}  # input schema id -> output id
    channel_ids: dict[int, int] = {}  # input channel id -> output id
    # topic -> (output channel id, schema name, message encoding) of the input's channels
    topics: dict[str, tuple[int, str, str]] = {}

    def copy_schema(schema: Any) -> int:
        if schema is None:
            return 0
        if schema.id not in schema_ids:
            schema_ids[schema.id] = writer.register_schema(
                schema.name, schema.encoding, schema.data
            )
        return schema_ids[schema.id]

    def copy_channel(ch: Any, schema: Any) -> int:
        if ch.id not in channel_ids:
            cid = writer.register_channel(
                ch.topic, ch.message_encoding, copy_schema(schema), ch.metadata
            )
            channel_ids[ch.id] = cid
            name = schema.name if schema is not None else ""
            topics.setdefault(ch.topic, (cid, name, ch.message_encoding))
        return channel_ids[ch.id]

    if summary is not None:
        for ch in summary.channels.values():
            copy_channel(ch, summary.schemas.get(ch.schema_id))
    has_amcl = AMCL_POSE_TOPIC in topics or PARTICLE_CLOUD_TOPIC in topics
    pose_topic = "/mcl" + AMCL_POSE_TOPIC if has_amcl else AMCL_POSE_TOPIC
    cloud_topic = "/mcl" + PARTICLE_CLOUD_TOPIC if has_amcl else PARTICLE_CLOUD_TOPIC
    new_schemas: dict[str, int] = {}

    def our_channel(topic: str, schema_name: str) -> int:
        """Return the channel for our messages on ``topic`` (-1: the input's has another type)."""
        if topic in topics:
            cid, name, encoding = topics[topic]
            same = name.replace("/msg/", "/") == schema_name.replace("/msg/", "/")
            return cid if same and encoding == MessageEncoding.CDR else -1
        if schema_name not in new_schemas:
            text = msgdef_text(schema_name).encode()
            new_schemas[schema_name] = writer.register_schema(
                schema_name, SchemaEncoding.ROS2, text
            )
        cid = writer.register_channel(topic, MessageEncoding.CDR, new_schemas[schema_name])
        topics[topic] = (cid, schema_name, MessageEncoding.CDR)
        return cid

    ids = {pose_topic: our_channel(pose_topic, POSE_WITH_COVARIANCE_STAMPED)}
    if particles is not None:
        ids[cloud_topic] = our_channel(cloud_topic, POSE_ARRAY)
    if not has_amcl:
        ids[TF_TOPIC] = our_channel(TF_TOPIC, TF_MESSAGE)
    ids = {topic: cid for topic, cid in ids.items() if cid >= 0}
    ours = _result_messages(
        result, odom, particles if cloud_topic in ids else None, odom_frame, pose_topic,
        cloud_topic, with_tf=TF_TOPIC in ids,
    )  # fmt: skip
    counts = dict.fromkeys(ids, 0)
    n_copied = 0
    pending = next(ours, None)
    for schema, ch, message in reader.iter_messages(log_time_order=True):
        while pending is not None and pending.t_ns < message.log_time:
            writer.add_message(
                ids[pending.topic], log_time=pending.t_ns, data=pending.data,
                publish_time=pending.t_ns,
            )  # fmt: skip
            counts[pending.topic] += 1
            pending = next(ours, None)
        writer.add_message(
            copy_channel(ch, schema), log_time=message.log_time, data=message.data,
            publish_time=message.publish_time, sequence=message.sequence,
        )  # fmt: skip
        n_copied += 1
    while pending is not None:
        writer.add_message(
            ids[pending.topic], log_time=pending.t_ns, data=pending.data, publish_time=pending.t_ns
        )
        counts[pending.topic] += 1
        pending = next(ours, None)
    with contextlib.suppress(McapError):
        for record in reader.iter_metadata():
            writer.add_metadata(record.name, dict(record.metadata))
    with contextlib.suppress(McapError):
        for att in reader.iter_attachments():
            writer.add_attachment(att.create_time, att.log_time, att.name, att.media_type, att.data)
    writer.finish()  # type: ignore[no-untyped-call]
    return ResultsMcapStats(
        path=Path(),
        n_copied=n_copied,
        n_poses=counts.get(pose_topic, 0),
        n_clouds=counts.get(cloud_topic, 0),
        n_tf=counts.get(TF_TOPIC, 0),
        pose_topic=pose_topic,
        cloud_topic=cloud_topic,
        size_bytes=0,
    )
