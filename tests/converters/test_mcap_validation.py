"""The MCAP reader checks each LaserScan's geometry, the poses and the map at the boundary."""

from __future__ import annotations

import io
import math

import numpy as np
import pytest
from mcap.well_known import MessageEncoding, Profile, SchemaEncoding
from mcap.writer import CompressionType, Writer

from converters import cdr
from converters import ros2_msgdefs as defs
from converters.errors import InputError
from converters.mcap_reader import read_mcap

INC = math.pi / 180


def bag(
    angles: tuple[float, float, float] = (-0.5, -0.5 + 9 * INC, INC),
    limits: tuple[float, float] = (0.0, 30.0),
    n_ranges: int = 10,
    odom_x: float = 0.0,
    map_resolution: float | None = None,
) -> io.BytesIO:
    """Return an MCAP with two scans and odometry (and a 4 x 4 map if a resolution is given)."""
    buf = io.BytesIO()
    w = Writer(buf, compression=CompressionType.NONE)
    w.start(profile=Profile.ROS2, library="test")
    ids = {}
    for topic, schema in (("/scan", defs.LASER_SCAN), ("/odom", defs.ODOMETRY),
                          ("/map", defs.OCCUPANCY_GRID)):  # fmt: skip
        sid = w.register_schema(schema, SchemaEncoding.ROS2, defs.msgdef_text(schema).encode())
        ids[topic] = w.register_channel(topic, MessageEncoding.CDR, sid)
    ranges = np.full(n_ranges, 5.0, dtype=np.float32)
    for k, t in enumerate((10**9, 2 * 10**9)):
        odom = cdr.encode_odometry(t, "odom", "base_link", (odom_x + k, 0.0, 0.0))
        w.add_message(ids["/odom"], log_time=t, data=odom, publish_time=t)
        scan = cdr.encode_laser_scan(t, "base_link", angles, limits, ranges)
        w.add_message(ids["/scan"], log_time=t, data=scan, publish_time=t)
    if map_resolution is not None:
        cells = np.zeros((4, 4), dtype=np.int8)
        m = cdr.encode_occupancy_grid(10**9, "map", map_resolution, (0.0, 0.0, 0.0), cells)
        w.add_message(ids["/map"], log_time=10**9, data=m, publish_time=10**9)
    w.finish()  # type: ignore[no-untyped-call]
    buf.seek(0)
    return buf


def test_a_consistent_scan_reads() -> None:
    log = read_mcap(bag(map_resolution=0.05), require_map=True)
    assert log.scans.n_beams == 10 and log.scans.range_max_m == pytest.approx(30.0)


@pytest.mark.parametrize(
    ("kwargs", "problem"),
    [
        ({"n_ranges": 0}, "has no ranges"),
        ({"angles": (-0.5, 0.0, 0.0)}, "angles are not usable"),
        ({"angles": (-0.5, 0.0, math.nan)}, "angles are not usable"),
        ({"n_ranges": 7}, "has 7 ranges but its angles give 10"),
        ({"limits": (0.0, math.nan)}, "range_max nan m is outside"),
        ({"limits": (0.0, math.inf)}, "range_max inf m is outside"),
        ({"limits": (0.0, 1e6)}, "range_max 1e[+]06 m is outside"),
        ({"limits": (40.0, 30.0)}, "range_min 40 m is outside"),
        ({"odom_x": math.nan}, "odometry: pose"),
        ({"map_resolution": 1e-30}, "resolution"),
    ],
)
def test_inconsistent_messages_are_input_errors(kwargs: dict[str, object], problem: str) -> None:
    with pytest.raises(InputError, match=problem):
        read_mcap(bag(**kwargs), require_map="map_resolution" in kwargs)  # type: ignore[arg-type]


def test_cut_and_corrupt_files_are_input_errors() -> None:
    data = bag().getvalue()
    for broken in (data[:8], data[: len(data) // 2], data[:100] + bytes(200) + data[300:]):
        with pytest.raises(InputError, match=r"not a readable MCAP|no messages"):
            read_mcap(io.BytesIO(broken))
