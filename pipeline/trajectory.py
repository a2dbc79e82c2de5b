"""Trajectories in TUM format (Sturm et al. 2012), as read by evo: ``t x y z qx qy qz qw``.

One line per pose, space separated: time in seconds, position in metres, orientation as a unit
quaternion (here a rotation about z by the heading). Poses are in the map frame: origin at the
corner of map cell (0, 0), x along the map's first index, y along its second, heading
counter-clockwise from +x.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from converters.atomic import atomic_path
from converters.errors import InputError
from mcl.types import F64, I64


def tum_lines(t_ns: I64, pose: F64) -> list[str]:
    """Return one TUM line per pose (S, 3) stamped ``t_ns`` (S,)."""
    t_ns = np.asarray(t_ns, dtype=np.int64)
    half = np.asarray(pose[:, 2], dtype=np.float64) / 2.0
    qz, qw = np.sin(half), np.cos(half)
    lines = []
    for k in range(t_ns.shape[0]):
        sec, ns = divmod(int(t_ns[k]), 1_000_000_000)
        lines.append(
            f"{sec}.{ns:09d} {pose[k, 0]:.9g} {pose[k, 1]:.9g} 0 0 0 {qz[k]:.9g} {qw[k]:.9g}"
        )
    return lines


def write_tum(
    path: str | os.PathLike[str], t_ns: I64, pose: F64, comments: dict[str, str] | None = None
) -> Path:
    """Write poses (S, 3) stamped ``t_ns`` (S,) as a TUM file (temp file + rename).

    ``comments`` become ``# key: value`` header lines (TUM readers such as evo skip them).
    """
    out = Path(path)
    header = [f"# {k}: {v}" for k, v in (comments or {}).items()]
    if any("\n" in line for line in header):
        raise ValueError("TUM comments must be single lines")
    lines = header + tum_lines(t_ns, pose)
    with atomic_path(out) as tmp:
        tmp.write_text("\n".join(lines) + ("\n" if lines else ""), encoding="ascii")
    return out


def read_tum(path: str | os.PathLike[str]) -> tuple[F64, F64]:
    """Return (t_s (S,), pose (S, 3) x, y, yaw) of a planar TUM file (comments with #)."""
    data = np.loadtxt(path, comments="#", ndmin=2)
    if data.size == 0:
        return np.zeros(0), np.zeros((0, 3))
    qx, qy, qz, qw = data[:, 4], data[:, 5], data[:, 6], data[:, 7]
    yaw = np.arctan2(2.0 * (qw * qz + qx * qy), 1.0 - 2.0 * (qy * qy + qz * qz))
    return data[:, 0], np.stack([data[:, 1], data[:, 2], yaw], axis=1)


def _parse_stamp_ns(text: str) -> int:
    """Return integer nanoseconds of a decimal seconds text (exact, no float rounding)."""
    neg = text.startswith("-")
    body = text[1:] if neg or text.startswith("+") else text
    if "e" in body.lower() or not body:
        return round(float(text) * 1e9)
    whole, _, frac = body.partition(".")
    if not (whole or frac) or not (whole + frac).isdigit():
        raise ValueError(text)
    ns = int(whole or "0") * 1_000_000_000 + int((frac + "000000000")[:9])
    if len(frac) > 9 and int(frac[9]) >= 5:
        ns += 1
    return -ns if neg else ns


def read_tum_ns(path: str | os.PathLike[str]) -> tuple[I64, F64]:
    """Return (t_ns int64 (S,), pose (S, 3) x_m, y_m, yaw_rad) of a planar TUM file.

    Stamps are parsed exactly (``mcl run --trajectory`` writes whole nanoseconds); lines
    starting with ``#`` and blank lines are skipped. Raise InputError naming the bad line.
    """
    p = Path(path)
    stamps: list[int] = []
    rows: list[list[float]] = []
    with open(p, encoding="utf-8", errors="replace") as f:
        for line_no, line in enumerate(f, start=1):
            text = line.strip()
            if not text or text.startswith("#"):
                continue
            tokens = text.replace(",", " ").split()
            if len(tokens) != 8:
                raise InputError(p, f"TUM line has {len(tokens)} fields, expected 8", line_no)
            try:
                stamp = _parse_stamp_ns(tokens[0])
                values = [float(v) for v in tokens[1:]]
            except ValueError:
                raise InputError(p, "TUM line has a field that is not a number", line_no) from None
            if not all(np.isfinite(values)):
                raise InputError(p, "TUM line has a non-finite value", line_no)
            if stamps and stamp < stamps[-1]:
                raise InputError(p, "TUM timestamps go backwards", line_no)
            stamps.append(stamp)
            rows.append(values)
    data = np.array(rows, dtype=np.float64).reshape(-1, 7)
    qx, qy, qz, qw = data[:, 3], data[:, 4], data[:, 5], data[:, 6]
    yaw = np.arctan2(2.0 * (qw * qz + qx * qy), 1.0 - 2.0 * (qy * qy + qz * qz))
    pose = np.stack([data[:, 0], data[:, 1], yaw], axis=1)
    return np.array(stamps, dtype=np.int64), pose


def read_tum_comments(path: str | os.PathLike[str]) -> dict[str, str]:
    """Return the ``# key: value`` comment lines of a TUM file (as ``write_tum`` writes them)."""
    out: dict[str, str] = {}
    with open(path, encoding="utf-8", errors="replace") as f:
        for line in f:
            text = line.strip()
            if not text.startswith("#"):
                if text:
                    break
                continue
            key, sep, value = text[1:].partition(":")
            if sep and key.strip():
                out[key.strip()] = value.strip()
    return out
