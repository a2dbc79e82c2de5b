"""Write the CMU 16-831 course log format, exactly as ``converters.course_log`` reads it.

The inverse of ``converters.course_log.iter_records``: SI records in, text lines out, lengths
in centimetres and times in seconds (see that module for the line layout)::

    O x y theta ts
    L x y theta xl yl thetal r1 .. r180 ts

Poses are written as the real logs write them (``%.6f`` cm and rad), ranges as whole
centimetres when they are whole (as in the real logs) and otherwise with 9 significant
digits, so that reading a written log gives back the same float32 ranges. Timestamps keep
every nanosecond: ``%.6f`` s when the stamp is a whole microsecond, 9 decimals otherwise.
"""

from __future__ import annotations

import gzip
import io
import os
from collections.abc import Iterable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import IO

import numpy as np

from converters.atomic import atomic_path
from converters.course_log import LaserRecord, OdometryRecord, Record
from converters.limits import MAX_RANGE_M
from mcl.geometry import compose
from mcl.sim.simulate import SimulatedLog

_CM_PER_M = 100.0
_NO_RETURN_M = 1000.0  # written for a max reading beyond MAX_RANGE_M; read back as +inf


@dataclass(frozen=True)
class WriteStats:
    """What a write produced: record counts and the output path (None for a stream)."""

    n_odometry: int
    n_laser: int
    path: Path | None = None


def format_time(t_ns: int) -> str:
    """Return seconds text for ``t_ns`` that parses back to exactly ``t_ns`` (>= 0)."""
    if t_ns < 0:
        raise ValueError(f"course log timestamps must be >= 0, got {t_ns} ns")
    sec, ns = divmod(int(t_ns), 1_000_000_000)
    if ns % 1000 == 0:
        return f"{sec}.{ns // 1000:06d}"
    return f"{sec}.{ns:09d}"


def _pose_text(x_m: float, y_m: float, theta_rad: float) -> str:
    """Return ``x y theta`` in cm, cm, rad with 6 decimals (the real logs' precision)."""
    return f"{x_m * _CM_PER_M:.6f} {y_m * _CM_PER_M:.6f} {theta_rad:.6f}"


def format_ranges(ranges_m: np.ndarray) -> str:
    """Return the ranges (B,) (m) as space-separated centimetres (whole cm as integers)."""
    r = np.asarray(ranges_m, dtype=np.float32).astype(np.float64)
    if np.any(np.isnan(r)) or np.any(r < 0):
        raise ValueError("ranges must be >= 0")
    r = np.where(r > MAX_RANGE_M, _NO_RETURN_M, r)  # a max reading (+inf) reads back as one
    cm = r * _CM_PER_M
    whole = np.round(cm)
    if np.all(np.abs(cm - whole) <= 1e-6 * np.maximum(whole, 1.0)):
        return " ".join(map(str, whole.astype(np.int64).tolist()))
    return " ".join(f"{v:.9g}" for v in cm.tolist())


def format_odometry(rec: OdometryRecord) -> str:
    """Return one ``O`` line (no newline)."""
    return f"O {_pose_text(rec.x_m, rec.y_m, rec.theta_rad)} {format_time(rec.t_ns)}"


def format_laser(rec: LaserRecord) -> str:
    """Return one ``L`` line (no newline): robot pose, laser pose, ranges, time."""
    robot = _pose_text(rec.x_m, rec.y_m, rec.theta_rad)
    laser = _pose_text(rec.laser_x_m, rec.laser_y_m, rec.laser_theta_rad)
    return f"L {robot} {laser} {format_ranges(rec.ranges_m)} {format_time(rec.t_ns)}"


def format_record(rec: Record) -> str:
    """Return the line of one record (no newline)."""
    return format_odometry(rec) if isinstance(rec, OdometryRecord) else format_laser(rec)


def write_records(out: IO[str], records: Iterable[Record]) -> WriteStats:
    """Write records, one line each, to a text stream; return the counts."""
    n_o = n_l = 0
    for rec in records:
        out.write(format_record(rec))
        out.write("\n")
        if isinstance(rec, OdometryRecord):
            n_o += 1
        else:
            n_l += 1
    return WriteStats(n_o, n_l)


def write_course_log(path: str | os.PathLike[str], records: Iterable[Record]) -> WriteStats:
    """Write a course log file atomically; gzip-compressed when the name ends in ``.gz``."""
    out = Path(path)
    with atomic_path(out) as tmp:
        if out.suffix == ".gz":
            with gzip.open(tmp, "wt", encoding="ascii", newline="\n") as f:
                stats = write_records(f, records)
        else:
            with open(tmp, "w", encoding="ascii", newline="\n") as f:
                stats = write_records(f, records)
    return WriteStats(stats.n_odometry, stats.n_laser, out)


def course_log_text(records: Iterable[Record]) -> str:
    """Return the whole log as one string (small logs and tests)."""
    buf = io.StringIO()
    write_records(buf, records)
    return buf.getvalue()


def simulation_records(sim: SimulatedLog) -> Iterator[Record]:
    """Yield a simulated log's odometry and laser records in time order (O first on ties).

    The L lines carry the odometry pose at the scan and the laser pose composed with the
    simulator's laser offset, as the real logs do.
    """
    laser = compose(sim.scan_odom, np.broadcast_to(sim.laser_offset, sim.scan_odom.shape))
    i = j = 0
    n_o, n_s = sim.odom_t_ns.shape[0], sim.scan_t_ns.shape[0]
    while i < n_o or j < n_s:
        if j >= n_s or (i < n_o and sim.odom_t_ns[i] <= sim.scan_t_ns[j]):
            p = sim.odom_pose[i]
            yield OdometryRecord(int(sim.odom_t_ns[i]), float(p[0]), float(p[1]), float(p[2]))
            i += 1
        else:
            p, q = sim.scan_odom[j], laser[j]
            yield LaserRecord(
                t_ns=int(sim.scan_t_ns[j]),
                x_m=float(p[0]),
                y_m=float(p[1]),
                theta_rad=float(p[2]),
                laser_x_m=float(q[0]),
                laser_y_m=float(q[1]),
                laser_theta_rad=float(q[2]),
                ranges_m=sim.ranges_m[j],
            )
            j += 1
