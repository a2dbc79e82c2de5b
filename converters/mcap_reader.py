"""Read a ROS 2 MCAP (ours or a robot's bag) into the filter's input containers.

A file path or a binary stream (spilled to a temporary file) is read by
``converters.bag_reader`` like any other bag: topics and frames found on their own unless
named, the laser pose from the TF tree, odometry interpolated at each scan's stamp (see
``converters.bag_assembly``). Our own conversions carry the odom -> base_link transform on
``/tf`` at every scan stamp, so their scans take exactly the pose the course log states.
"""

from __future__ import annotations

import os
import shutil
import tempfile
from collections.abc import Iterator
from pathlib import Path
from typing import IO

from converters.bag_assembly import BagOptions, McapLog
from converters.bag_reader import read_kind
from converters.course_log import LaserRecord, OdometryRecord, Record
from converters.errors import InputError
from converters.tf_tree import compose, interpolate_poses

__all__ = ["McapLog", "interpolate_poses", "read_mcap", "read_records"]

_MCAP_MAGIC = b"\x89MCAP"


def read_mcap(
    source: str | os.PathLike[str] | IO[bytes],
    *,
    scan_topic: str | None = None,
    odom_topic: str | None = None,
    map_topic: str = "/map",
    require_map: bool = False,
) -> McapLog:
    """Read scans (with their odometry pose and laser offset), odometry and the map from an MCAP.

    ``scan_topic`` / ``odom_topic`` None: the bag's one LaserScan / Odometry topic.
    """
    options = BagOptions(
        scan_topic=scan_topic, odom_topic=odom_topic, map_topic=map_topic, require_map=require_map
    )
    if isinstance(source, (str, os.PathLike)):
        path = Path(source)
        if not path.is_file():
            raise InputError(path, "no such file")
        with path.open("rb") as f:
            _check_magic(str(path), f.read(len(_MCAP_MAGIC)))
        return read_kind(path, "mcap", options)
    name = str(getattr(source, "name", "<stream>"))
    with tempfile.TemporaryDirectory(prefix="mcl-mcap-") as tmp:
        path = Path(tmp) / "stream.mcap"
        with path.open("wb") as out:
            shutil.copyfileobj(source, out)
        with path.open("rb") as f:
            _check_magic(name, f.read(len(_MCAP_MAGIC)))
        return read_kind(path, "mcap", options, name=name)


def _check_magic(name: str, head: bytes) -> None:
    """Raise InputError unless ``head`` is the MCAP magic."""
    if head != _MCAP_MAGIC:
        raise InputError(name, "not a readable MCAP file: it does not start with the MCAP magic")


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
        lx, ly, lth = compose(pose, offset)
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
