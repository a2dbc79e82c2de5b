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


def write_tum(path: str | os.PathLike[str], t_ns: I64, pose: F64) -> Path:
    """Write poses (S, 3) stamped ``t_ns`` (S,) as a TUM file (temp file + rename)."""
    out = Path(path)
    lines = tum_lines(t_ns, pose)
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
