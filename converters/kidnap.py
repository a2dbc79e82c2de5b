"""Kidnap a course log: remove the records with T0 <= t < T1 so that the robot jumps.

The seed project's method (and that of the hand-cut ``robotdata1_kidnapped_MiaoYu1``): the
lines stamped in the interval are deleted and every other line is copied byte for byte, in
one streaming pass. The odometry then jumps across the gap by however far the robot really
went during it; with ``odometry_unaware`` the records after the gap are moved instead by the
rigid transform that makes the odometry continue from the last pose before the gap, so the
odometry says the robot never moved while the laser sees it elsewhere (a true kidnapping).
"""

from __future__ import annotations

import gzip
import math
import os
from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path
from typing import IO, cast

from converters._open import open_binary
from converters.atomic import atomic_path
from converters.errors import InputError

_TOKENS = {b"O": 5, b"L": 188}
_CM_PER_M = 100.0


@dataclass(frozen=True)
class KidnapReport:
    """The outcome of a cut: lines kept and removed, the removed stamps, the odometry jump.

    ``jump_m`` is the odometry's jump across the gap (m) in the output: the distance between
    the last robot pose before the gap and the first after it (0 with ``odometry_unaware``).
    ``first_removed_s`` / ``last_removed_s`` are None if nothing was removed.
    """

    n_kept: int
    n_removed: int
    first_removed_s: float | None
    last_removed_s: float | None
    jump_m: float
    out_path: Path | None = None

    def summary(self) -> str:
        """Return a one-line human summary."""
        if self.n_removed == 0:
            return f"removed nothing ({self.n_kept} lines kept)"
        return (
            f"removed {self.n_removed} lines ({self.first_removed_s:.3f} s .. "
            f"{self.last_removed_s:.3f} s), kept {self.n_kept}; odometry jumps "
            f"{self.jump_m:.2f} m across the gap"
            + (f" -> {self.out_path}" if self.out_path else "")
        )


def parse_interval(text: str) -> tuple[float, float]:
    """Return (t0_s, t1_s) of ``T0:T1`` (seconds on the log's clock, T0 < T1)."""
    a, sep, b = text.partition(":")
    try:
        if not sep:
            raise ValueError
        t0, t1 = float(a), float(b)
    except ValueError:
        raise InputError("--remove", f"expected T0:T1 in seconds, got {text!r}") from None
    if not (math.isfinite(t0) and math.isfinite(t1) and t0 < t1):
        raise InputError("--remove", f"need finite T0 < T1, got {text!r}")
    return t0, t1


def _stamp_ns(path: object, tokens: list[bytes], line_no: int) -> int:
    """Return the record's timestamp (ns) after checking its type and token count."""
    expected = _TOKENS.get(tokens[0])
    if expected is None:
        kind = tokens[0].decode(errors="replace")[:20]
        raise InputError(path, f"unknown record type {kind!r} (expected 'O' or 'L')", line_no)
    if len(tokens) != expected:
        kind = tokens[0].decode()
        raise InputError(
            path, f"{kind} line has {len(tokens)} tokens, expected {expected}", line_no
        )
    try:
        ts = float(tokens[-1])
    except ValueError:
        raise InputError(path, "timestamp is not a number", line_no) from None
    if not math.isfinite(ts):
        raise InputError(path, "timestamp is not finite", line_no)
    return round(ts * 1e9)


def _pose(
    path: object, tokens: list[bytes], start: int, line_no: int
) -> tuple[float, float, float]:
    """Return (x_m, y_m, theta_rad) from tokens[start:start + 3] (cm, cm, rad)."""
    try:
        x, y, th = (float(t) for t in tokens[start : start + 3])
    except ValueError:
        raise InputError(path, "pose is not a number", line_no) from None
    return x / _CM_PER_M, y / _CM_PER_M, th


def _transform(
    t: tuple[float, float, float], p: tuple[float, float, float]
) -> tuple[float, float, float]:
    """Return the SE(2) composition t (+) p."""
    c, s = math.cos(t[2]), math.sin(t[2])
    th = (t[2] + p[2] + math.pi) % (2 * math.pi) - math.pi
    return (t[0] + c * p[0] - s * p[1], t[1] + s * p[0] + c * p[1], th)


def _between(
    a: tuple[float, float, float], b: tuple[float, float, float]
) -> tuple[float, float, float]:
    """Return the rigid transform T with T (+) b == a."""
    dth = a[2] - b[2]
    c, s = math.cos(dth), math.sin(dth)
    return (a[0] - (c * b[0] - s * b[1]), a[1] - (s * b[0] + c * b[1]), dth)


def _fmt(p: tuple[float, float, float]) -> bytes:
    return f"{p[0] * _CM_PER_M:.6f} {p[1] * _CM_PER_M:.6f} {p[2]:.6f}".encode()


def remove_interval(
    lines: Iterable[bytes],
    out: IO[bytes],
    t0_s: float,
    t1_s: float,
    *,
    odometry_unaware: bool = False,
    source: object = "<log>",
) -> KidnapReport:
    """Copy log lines to ``out`` without the records stamped in [t0_s, t1_s); stream.

    ``source`` names the input in error messages. Lines outside the interval are copied byte
    for byte (unless ``odometry_unaware`` moves the poses after the gap).
    """
    t0_ns, t1_ns = round(t0_s * 1e9), round(t1_s * 1e9)
    n_kept = n_removed = 0
    first: int | None = None
    last: int | None = None
    before: tuple[float, float, float] | None = None  # last robot pose before the gap
    after: tuple[float, float, float] | None = None  # first robot pose after it (input)
    shift: tuple[float, float, float] | None = None
    for line_no, raw in enumerate(lines, start=1):
        tokens = raw.split()
        if not tokens:
            out.write(raw)
            continue
        t_ns = _stamp_ns(source, tokens, line_no)
        if t0_ns <= t_ns < t1_ns:
            n_removed += 1
            first = t_ns if first is None else first
            last = t_ns
            continue
        n_kept += 1
        robot = _pose(source, tokens, 1, line_no)
        if t_ns < t0_ns:
            before = robot
            out.write(raw)
            continue
        if after is None:
            after = robot
            if odometry_unaware and before is not None and n_removed:
                shift = _between(before, robot)
        if shift is None:
            out.write(raw)
            continue
        parts = [tokens[0], _fmt(_transform(shift, robot))]
        if tokens[0] == b"L":
            laser = _pose(source, tokens, 4, line_no)
            parts.append(_fmt(_transform(shift, laser)))
            parts.extend(tokens[7:])
        else:
            parts.append(tokens[4])
        out.write(b" ".join(parts) + b"\n")
    jump = 0.0
    if before is not None and after is not None and n_removed:
        moved = _transform(shift, after) if shift is not None else after
        jump = math.hypot(moved[0] - before[0], moved[1] - before[1])
    return KidnapReport(
        n_kept=n_kept,
        n_removed=n_removed,
        first_removed_s=None if first is None else first / 1e9,
        last_removed_s=None if last is None else last / 1e9,
        jump_m=jump,
    )


def kidnap_log(
    log_path: str | os.PathLike[str],
    out_path: str | os.PathLike[str],
    t0_s: float,
    t1_s: float,
    *,
    odometry_unaware: bool = False,
) -> KidnapReport:
    """Write ``log_path`` without its records in [t0_s, t1_s) to ``out_path`` (atomically;
    gzip when it ends in ``.gz``); raise InputError on a bad line or an empty cut."""
    src, dst = Path(log_path), Path(out_path)
    if src.resolve() == dst.resolve():
        raise InputError(dst, "the output would overwrite the input")
    with atomic_path(dst) as tmp, open_binary(src) as f:
        if dst.suffix == ".gz":
            with cast(IO[bytes], gzip.open(tmp, "wb")) as out:
                report = remove_interval(
                    f, out, t0_s, t1_s, odometry_unaware=odometry_unaware, source=src
                )
        else:
            with open(tmp, "wb") as out:
                report = remove_interval(
                    f, out, t0_s, t1_s, odometry_unaware=odometry_unaware, source=src
                )
        if report.n_removed == 0:
            raise InputError(src, f"no record lies in [{t0_s}, {t1_s}) s: nothing to remove")
    return KidnapReport(
        report.n_kept, report.n_removed, report.first_removed_s, report.last_removed_s,
        report.jump_m, dst,
    )  # fmt: skip
