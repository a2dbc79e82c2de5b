"""The data of a calibration: robot poses per scan, and measured and expected ranges."""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from converters.errors import InputError
from mcl.geometry import laser_poses
from mcl.types import B1, F32, F64, I64, OccupancyGrid, ScanSequence

__all__ = [
    "DEFAULT_BEAM_STEP",
    "DEFAULT_MAX_READINGS",
    "BeamReadings",
    "Trajectory",
    "collect_readings",
    "expected_ranges_m",
    "match_trajectory",
]

DEFAULT_BEAM_STEP = 2
DEFAULT_MAX_READINGS = 400_000
TUM_MATCH_TOLERANCE_S = 1e-3  # a trajectory pose belongs to a scan within this time (s)


@dataclass(frozen=True)
class Trajectory:
    """Robot poses per scan for calibration.

    ``pose`` float64 (S, 3) x_m, y_m, theta_rad in the map frame (NaN where unknown);
    ``usable`` bool (S,): scans to learn from; ``source``: where the poses came from. From a
    run: its ``seed``, whether it ``localized``, its first converged scan ``converged_index``
    and the median scan agreement over its last 80% (``scan_agreement_median``).
    """

    pose: F64
    usable: B1
    source: str
    seed: int | None = None
    localized: bool | None = None
    converged_index: int | None = None
    scan_agreement_median: float | None = None

    @property
    def n_usable(self) -> int:
        """Return the number of usable scans."""
        return int(np.count_nonzero(self.usable))


@dataclass(frozen=True)
class BeamReadings:
    """Measured and expected ranges, float64 (n,) each (m), with their scan and beam indices.

    ``n_dropped``: readings left out because the laser pose was inside an obstacle (z* = 0).
    """

    z_m: F64
    zstar_m: F64
    scan_index: I64
    beam_index: I64
    range_max_m: float
    n_dropped: int = 0

    def __len__(self) -> int:
        return int(self.z_m.shape[0])


def expected_ranges_m(
    grid: OccupancyGrid, lasers: F64, beam_angles_rad: F64, range_max_m: float,
    occupied_threshold: float,
) -> F32:  # fmt: skip
    """Return float32 (S, B) exact expected ranges (Amanatides & Woo 1987) from laser poses."""
    from mcl.raycast.registry import make_caster

    caster = make_caster("exact", grid, occupied_threshold=occupied_threshold)
    return caster.cast_many(lasers, beam_angles_rad, range_max_m)


def collect_readings(
    scans: ScanSequence,
    grid: OccupancyGrid,
    traj: Trajectory,
    *,
    beam_step: int = DEFAULT_BEAM_STEP,
    scan_step: int = 1,
    max_readings: int = DEFAULT_MAX_READINGS,
    occupied_threshold: float = 0.35,
) -> BeamReadings:
    """Return the measured and ray-cast expected ranges of the usable scans' used beams.

    Every ``scan_step``-th usable scan (more if that exceeds ``max_readings``) and every
    ``beam_step``-th beam. Readings whose expected range is 0 (the laser inside an obstacle:
    the pose is wrong) are dropped.
    """
    if beam_step < 1 or scan_step < 1 or max_readings < 1:
        raise InputError("calibrate", "beam_step, scan_step and max_readings must be >= 1")
    rows = np.flatnonzero(traj.usable & np.all(np.isfinite(traj.pose), axis=1))
    beams = np.arange(0, scans.n_beams, beam_step, dtype=np.int64)
    step = max(scan_step, math.ceil(rows.size * beams.size / max_readings)) if beams.size else 1
    rows = rows[::step]
    lasers = laser_poses(traj.pose[rows], scans.laser_offset[rows])
    angles = scans.beam_angles_rad()[beams]
    zstar = expected_ranges_m(grid, lasers, angles, scans.range_max_m, occupied_threshold)
    z = np.asarray(scans.ranges_m[np.ix_(rows, beams)], dtype=np.float64)
    zs = np.asarray(zstar, dtype=np.float64)
    si = np.broadcast_to(rows[:, None], z.shape)
    bi = np.broadcast_to(beams[None, :], z.shape)
    keep = zs > 0.0
    return BeamReadings(
        z_m=np.minimum(z[keep], scans.range_max_m), zstar_m=zs[keep],
        scan_index=si[keep].astype(np.int64), beam_index=bi[keep].astype(np.int64),
        range_max_m=float(scans.range_max_m), n_dropped=int((~keep).sum()),
    )  # fmt: skip


def match_trajectory(path: Path, scans: ScanSequence) -> Trajectory:
    """Return the poses of a TUM file matched to the scans by time (within 1 ms)."""
    from pipeline.trajectory import read_tum

    path = Path(path)
    if not path.is_file():
        raise InputError(path, "no such trajectory file")
    try:
        t_s, pose = read_tum(path)
    except (ValueError, IndexError) as exc:
        raise InputError(path, f"not a TUM trajectory (t x y z qx qy qz qw): {exc}") from None
    s = len(scans)
    out = np.full((s, 3), np.nan)
    usable = np.zeros(s, dtype=bool)
    if t_s.size:
        order = np.argsort(t_s, kind="stable")
        t_sorted = t_s[order]
        scan_s = scans.t_ns.astype(np.float64) / 1e9
        k = np.clip(np.searchsorted(t_sorted, scan_s), 1, max(t_sorted.size - 1, 1))
        lo = np.clip(k - 1, 0, t_sorted.size - 1)
        hi = np.clip(k, 0, t_sorted.size - 1)
        pick = np.where(np.abs(t_sorted[lo] - scan_s) <= np.abs(t_sorted[hi] - scan_s), lo, hi)
        near = np.abs(t_sorted[pick] - scan_s) <= TUM_MATCH_TOLERANCE_S
        out[near] = pose[order[pick[near]]]
        usable = near & np.all(np.isfinite(out), axis=1)
    if not usable.any():
        raise InputError(path, "no trajectory pose matches a scan time (within 1 ms)")
    return Trajectory(out, usable, f"trajectory file {path}")
