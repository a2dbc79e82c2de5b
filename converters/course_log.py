"""Stream the CMU 16-831 course log format (``robotdataN.log``) as typed records in SI units.

Lines (whitespace separated, lengths in cm, angles in rad, times in s):

- ``O x y theta ts``: odometry, the robot pose in the odometry frame (5 tokens);
- ``L x y theta xl yl thetal r1 .. r180 ts``: a laser scan with the robot pose and the laser
  pose in the odometry frame, both interpolated at the scan time (188 tokens).

The 180 ranges run from the robot's right to its left (counter-clockwise): beam k is at
``LASER_ANGLE_MIN_RAD + k * LASER_ANGLE_INCREMENT_RAD`` in the laser frame. Centimetres become
metres and seconds become integer nanoseconds (``round(ts * 1e9)``) here, at the boundary.

Values are checked against ``converters.limits``: timestamps in [0, 2^31) s, positions within
1000 km, headings within 1e6 rad. A range beyond ``MAX_RANGE_M`` (655 m) is no measurement
of any laser: it is read as a max reading (+inf, "no return") and never sizes anything.
"""

from __future__ import annotations

import math
import os
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from converters._open import iter_lines
from converters.errors import InputError
from converters.limits import MAX_ABS_ANGLE_RAD, MAX_ABS_POSITION_M, MAX_RANGE_M, MAX_TIME_S
from mcl.types import F32, F64

N_BEAMS = 180
LASER_ANGLE_MIN_RAD = -math.pi / 2
LASER_ANGLE_INCREMENT_RAD = math.pi / 180
_CM_PER_M = 100.0
_N_TOKENS = {"O": 5, "L": 8 + N_BEAMS}
_MAX_KEPT_ERRORS = 20
_POSITION_COLUMNS = {"O": (0, 1), "L": (0, 1, 3, 4)}
_ANGLE_COLUMNS = {"O": (2,), "L": (2, 5)}


@dataclass(frozen=True)
class OdometryRecord:
    """One ``O`` line: the robot (base_link) pose in the odometry frame at ``t_ns``."""

    t_ns: int
    x_m: float
    y_m: float
    theta_rad: float
    line: int = 0


@dataclass(frozen=True, eq=False)
class LaserRecord:
    """One ``L`` line: a 180-beam scan plus robot and laser poses (odometry frame) at ``t_ns``."""

    t_ns: int
    x_m: float
    y_m: float
    theta_rad: float
    laser_x_m: float
    laser_y_m: float
    laser_theta_rad: float
    ranges_m: F32
    line: int = 0

    def laser_offset(self) -> tuple[float, float, float]:
        """Return the laser pose in base_link (x_m, y_m, theta_rad), theta wrapped to [-pi, pi)."""
        return laser_offset_in_base(
            (self.x_m, self.y_m, self.theta_rad),
            (self.laser_x_m, self.laser_y_m, self.laser_theta_rad),
        )


Record = OdometryRecord | LaserRecord


@dataclass
class ReadStats:
    """Counts filled in while reading: records of each kind and the lines skipped (with why)."""

    n_odometry: int = 0
    n_laser: int = 0
    n_skipped: int = 0
    errors: list[str] = field(default_factory=list)

    def skip(self, error: InputError) -> None:
        """Count one skipped line, keeping the first few messages."""
        self.n_skipped += 1
        if len(self.errors) < _MAX_KEPT_ERRORS:
            self.errors.append(str(error))


def wrap_angle_rad(angle_rad: float) -> float:
    """Return ``angle_rad`` wrapped to [-pi, pi)."""
    return (angle_rad + math.pi) % (2 * math.pi) - math.pi


def laser_offset_in_base(
    robot: tuple[float, float, float], laser: tuple[float, float, float]
) -> tuple[float, float, float]:
    """Return the laser pose expressed in the robot frame, given both poses in the odom frame."""
    x, y, theta = robot
    dx, dy = laser[0] - x, laser[1] - y
    c, s = math.cos(theta), math.sin(theta)
    return (c * dx + s * dy, -s * dx + c * dy, wrap_angle_rad(laser[2] - theta))


def _parse_line(path: Path, text: str, line: int) -> tuple[str, F64, str]:
    """Split and validate one non-blank line; return its type, numbers (raw units), ts text."""
    tokens = text.split()
    kind = tokens[0]
    expected = _N_TOKENS.get(kind)
    if expected is None:
        raise InputError(path, f"unknown record type {kind[:20]!r} (expected 'O' or 'L')", line)
    if len(tokens) != expected:
        raise InputError(path, f"{kind} line has {len(tokens)} tokens, expected {expected}", line)
    try:
        values = np.array(tokens[1:], dtype=np.float64)
    except ValueError:
        bad = next((tok for tok in tokens[1:] if not _is_number(tok)), "?")
        raise InputError(path, f"not a number: {bad[:30]!r}", line) from None
    finite = np.isfinite(values)
    if not finite.all():
        bad = tokens[1 + int(np.argmin(finite))]
        raise InputError(path, f"non-finite value {bad[:30]!r} (NaN or inf)", line)
    ts = float(values[-1])
    if not 0.0 <= ts <= MAX_TIME_S:
        raise InputError(
            path, f"timestamp {tokens[-1][:30]} s is outside [0, {MAX_TIME_S:.0f}] s", line
        )
    for k in _POSITION_COLUMNS[kind]:
        if abs(values[k]) > MAX_ABS_POSITION_M * _CM_PER_M:
            raise InputError(
                path, f"position {tokens[1 + k][:30]} cm is beyond {MAX_ABS_POSITION_M:g} m", line
            )
    for k in _ANGLE_COLUMNS[kind]:
        if abs(values[k]) > MAX_ABS_ANGLE_RAD:
            raise InputError(
                path, f"angle {tokens[1 + k][:30]} rad is beyond {MAX_ABS_ANGLE_RAD:g} rad", line
            )
    if kind == "L":
        negative = values[6 : 6 + N_BEAMS] < 0
        if negative.any():
            k = int(np.argmax(negative))
            raise InputError(path, f"negative range {tokens[7 + k]} cm (beam {k + 1})", line)
    return kind, values, tokens[-1]


def _ranges_m(ranges_cm: F64) -> F32:
    """Return float32 ranges (B,) in metres; readings beyond ``MAX_RANGE_M`` become +inf."""
    r = ranges_cm / _CM_PER_M
    out: F32 = np.where(r > MAX_RANGE_M, np.inf, r).astype(np.float32)
    return out


def finite_max_m(ranges_m: F32) -> float:
    """Return the largest finite range (m) of a scan (B,), 0.0 if it has none."""
    finite = ranges_m[np.isfinite(ranges_m)]
    return float(finite.max()) if finite.size else 0.0


def _is_number(token: str) -> bool:
    """Return whether ``token`` parses as a float."""
    try:
        float(token)
    except ValueError:
        return False
    return True


def iter_records(
    path: str | os.PathLike[str],
    *,
    skip_bad_lines: bool = False,
    stats: ReadStats | None = None,
) -> Iterator[Record]:
    """Yield the records of a course log (plain or gzip) one line at a time, in SI units.

    Raise InputError at the first bad line, or with ``skip_bad_lines`` skip it and count it
    in ``stats``. Blank lines are skipped silently.
    """
    path = Path(path)
    stats = stats if stats is not None else ReadStats()
    last_t_ns: int | None = None
    last_ts_text = ""
    for line_no, raw in enumerate(iter_lines(path), start=1):
        try:
            text = raw.decode("ascii")
        except UnicodeDecodeError:
            err = InputError(path, "line is not ASCII text", line_no)
            if not skip_bad_lines:
                raise err from None
            stats.skip(err)
            continue
        if not text.strip():
            continue
        try:
            kind, v, ts_text = _parse_line(path, text, line_no)
            t_ns = round(float(v[-1]) * 1e9)
            if last_t_ns is not None and t_ns < last_t_ns:
                raise InputError(
                    path,
                    f"timestamp goes backwards: {ts_text} s after {last_ts_text} s",
                    line_no,
                )
        except InputError as err:
            if not skip_bad_lines:
                raise
            stats.skip(err)
            continue
        last_t_ns = t_ns
        last_ts_text = ts_text
        x_m, y_m, theta_rad = v[0] / _CM_PER_M, v[1] / _CM_PER_M, float(v[2])
        if kind == "O":
            stats.n_odometry += 1
            yield OdometryRecord(t_ns, float(x_m), float(y_m), theta_rad, line_no)
        else:
            stats.n_laser += 1
            yield LaserRecord(
                t_ns=t_ns,
                x_m=float(x_m),
                y_m=float(y_m),
                theta_rad=theta_rad,
                laser_x_m=float(v[3] / _CM_PER_M),
                laser_y_m=float(v[4] / _CM_PER_M),
                laser_theta_rad=float(v[5]),
                ranges_m=_ranges_m(v[6 : 6 + N_BEAMS]),
                line=line_no,
            )


@dataclass(frozen=True)
class LogSummary:
    """Facts about a whole log that the MCAP needs up front (found in a first streaming pass)."""

    n_odometry: int
    n_laser: int
    n_skipped: int
    range_max_m: float
    laser_offset_mean: tuple[float, float, float]
    laser_offset_spread_m: float
    laser_offset_spread_rad: float

    def constant_laser_offset(
        self, tolerance_m: float = 1e-4, tolerance_rad: float = 1e-4
    ) -> tuple[float, float, float] | None:
        """Return the laser offset (rounded to 1 um, 1 urad) if it is constant, else None."""
        if self.n_laser == 0:
            return None
        if self.laser_offset_spread_m > tolerance_m or self.laser_offset_spread_rad > tolerance_rad:
            return None
        x, y, theta = (round(v, 6) + 0.0 for v in self.laser_offset_mean)
        return (x, y, theta)


def summarize_log(path: str | os.PathLike[str], *, skip_bad_lines: bool = False) -> LogSummary:
    """Stream the log once: counts, the largest range reading and the laser offset's spread.

    The largest reading is the log's max range (the course logs declare none); max readings
    beyond ``MAX_RANGE_M`` (read as +inf) do not count.
    """
    stats = ReadStats()
    range_max_m = 0.0
    offsets: list[tuple[float, float, float]] = []
    for rec in iter_records(path, skip_bad_lines=skip_bad_lines, stats=stats):
        if isinstance(rec, LaserRecord):
            range_max_m = max(range_max_m, finite_max_m(rec.ranges_m))
            offsets.append(rec.laser_offset())
    arr = np.array(offsets, dtype=np.float64).reshape(-1, 3)
    if len(arr):
        mean = arr.mean(axis=0)
        mean[2] = math.atan2(np.sin(arr[:, 2]).mean(), np.cos(arr[:, 2]).mean())
        dev = arr - mean
        dev[:, 2] = (dev[:, 2] + math.pi) % (2 * math.pi) - math.pi
        spread_m = float(np.hypot(dev[:, 0], dev[:, 1]).max())
        spread_rad = float(np.abs(dev[:, 2]).max())
    else:
        mean, spread_m, spread_rad = np.zeros(3), 0.0, 0.0
    return LogSummary(
        n_odometry=stats.n_odometry,
        n_laser=stats.n_laser,
        n_skipped=stats.n_skipped,
        range_max_m=range_max_m,
        laser_offset_mean=(float(mean[0]), float(mean[1]), float(mean[2])),
        laser_offset_spread_m=spread_m,
        laser_offset_spread_rad=spread_rad,
    )


def max_range_reading_m(path: str | os.PathLike[str], *, skip_bad_lines: bool = False) -> float:
    """Return the largest finite range reading in the log, in metres (0.0 if it has no scans)."""
    best = 0.0
    for rec in iter_records(path, skip_bad_lines=skip_bad_lines):
        if isinstance(rec, LaserRecord):
            best = max(best, finite_max_m(rec.ranges_m))
    return best
