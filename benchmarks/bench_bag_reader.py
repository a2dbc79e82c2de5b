"""Time reading bags: ``read_bag`` (rosbags' AnyReader) on a converted Wean log and a robot bag.

The robot bag is written with rosbags' writer like a TurtleBot 4 recording: 46 s, 357 scans of
720 beams over 360 degrees, /odom at 20 Hz, /tf odom -> base_footprint at 50 Hz, a static
chain to the laser, and a 903 x 1706 map on /map; as a rosbag2 folder with mcap and with
sqlite3 storage, and as a ROS 1 bag. Usage: ``python benchmarks/bench_bag_reader.py [OUT_DIR]``
(best of 5 per input).
"""

from __future__ import annotations

import functools
import math
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np

from converters.bag_reader import read_bag
from tests.converters import bag_factory as bf


def robot_messages() -> list[bf.Msg]:
    """Return the messages of a 46 s TurtleBot-like recording."""
    rng = np.random.default_rng(0)
    msgs = [bf.tf("/tf_static", 0, [
        ("base_footprint", "base_link", (0.0, 0.0, 0.01, *bf.quat())),
        ("base_link", "rplidar_link", (-0.04, 0.0, 0.2, *bf.quat(math.pi / 2))),
    ])]  # fmt: skip
    cells = np.full((1706, 903), -1, dtype=np.int8)
    cells[400:1300, 200:700] = 0
    msgs.append(bf.grid("/map", 0, cells, 0.03, (-10.0, -20.0)))
    for k in range(46 * 50):
        t = 1_000_000 + k * 20_000_000
        x, yaw = 0.01 * k, 0.002 * k
        msgs.append(bf.tf("/tf", t, [("odom", "base_footprint", (x, 0.0, 0.0, *bf.quat(yaw)))]))
        if k % 5 == 0:
            msgs.append(bf.odom("/odom", t, "odom", "base_footprint", x, 0.0, yaw))
    inc = 2 * math.pi / 720
    for k in range(357):
        ranges = rng.uniform(0.2, 12.0, 720).astype(np.float32)
        ranges[rng.random(720) < 0.23] = np.inf
        msgs.append(
            bf.scan(
                "/scan",
                50_000_000 + k * 128_000_000,
                "rplidar_link",
                ranges,
                angle_min=-math.pi,
                increment=inc,
                range_min=0.15,
                range_max=12.0,
            )
        )
    return sorted(msgs, key=lambda m: m.t_ns)


def best_of(fn: Callable[[], object], n: int = 5) -> float:
    """Return the fastest of ``n`` calls, in seconds."""
    times = []
    for _ in range(n):
        start = time.perf_counter()
        fn()
        times.append(time.perf_counter() - start)
    return min(times)


def main(out: Path) -> None:
    """Write the inputs under ``out`` and print one line per input."""
    wean = out / "robotdata2.mcap"
    if not wean.exists():
        from converters.bundled import bundled_log_path, bundled_map_path
        from converters.convert import convert_log

        convert_log(bundled_log_path("robotdata2"), bundled_map_path(), wean)
    msgs = robot_messages()
    inputs = {"converted robotdata2 (.mcap, 2251 scans of 180 beams)": wean}
    for kind in ("mcap", "sqlite3", "rosbag1"):
        path = out / ("robot.bag" if kind == "rosbag1" else f"robot_{kind}")
        if not path.exists():
            bf.write_bag(path, msgs, kind=kind)
        label = {"mcap": "rosbag2 mcap", "sqlite3": "rosbag2 sqlite3", "rosbag1": "ROS 1"}[kind]
        inputs[f"robot bag, {label} (357 scans of 720 beams)"] = path
    for label, path in inputs.items():
        seconds = best_of(functools.partial(read_bag, path))
        print(f"{label}: read_bag {seconds:.3f} s")


if __name__ == "__main__":
    if len(sys.argv) > 1:
        main(Path(sys.argv[1]))
    else:
        with tempfile.TemporaryDirectory() as tmp:
            main(Path(tmp))
