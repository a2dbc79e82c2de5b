"""The beam model bound to a map: expected ranges from any ray caster (Thrun Table 6.1).

Also the cells a robot centre may occupy (:class:`Admissible`): a particle outside them scores
the sensor model's floor.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from mcl.geometry import laser_poses
from mcl.particles import Particles
from mcl.raycast.registry import PreparedCaster
from mcl.raycast.table import RangeTable
from mcl.sensors.beam import (
    BeamModelParams,
    BeamTable,
    beam_loglik_expected,
    beam_loglik_range_table,
    build_beam_table,
)
from mcl.sensors.scan_geometry import ScanGeometry, beam_selection, valid_beams
from mcl.types import F64, Scan

__all__ = ["Admissible", "BeamModel"]

_CHUNK = 65_536  # particles per chunk when expected ranges are materialized (N, K) float32


@dataclass(frozen=True)
class Admissible:
    """Cells a robot centre may occupy: uint8 ``mask`` (nx, ny) (1 = known free) and geometry."""

    mask: np.ndarray
    resolution_m: float
    origin_x_m: float
    origin_y_m: float

    def contains(self, x: F64, y: F64) -> np.ndarray:
        """Return bool (N,): whether each position (x_m, y_m) lies in an admissible cell."""
        ix = np.floor((x - self.origin_x_m) / self.resolution_m).astype(np.int64)
        iy = np.floor((y - self.origin_y_m) / self.resolution_m).astype(np.int64)
        nx, ny = self.mask.shape
        ok = (ix >= 0) & (ix < nx) & (iy >= 0) & (iy < ny)
        out = np.zeros(x.shape[0], dtype=np.bool_)
        out[ok] = self.mask[ix[ok], iy[ok]] != 0
        return out


@dataclass
class BeamModel:
    """Beam model (Thrun Table 6.1) on the expected ranges of a ray caster.

    With the "table" caster the ray lookup and the tabulated log p(z | z*) are fused in one
    kernel; other casters (exact, the CDDTs, ...) materialize expected ranges in chunks of
    65,536 particles (float32, 23 MB at 90 beams). A particle whose laser is not
    in free space scores the uniform floor log(z_rand / z_max) on every beam, minus one nat.
    """

    params: BeamModelParams
    geometry: ScanGeometry
    admissible: Admissible
    caster: PreparedCaster | None = None
    range_table: RangeTable | None = None
    name: str = "beam"

    def __post_init__(self) -> None:
        if self.caster is None and self.range_table is None:
            raise ValueError("BeamModel needs a caster or a range table")
        self.table: BeamTable = build_beam_table(self.params, self.geometry.range_max_m)
        self.global_table: BeamTable = self.table
        if self.params.sigma_hit_global_m != self.params.sigma_hit_m:
            broad = replace(self.params, sigma_hit_m=self.params.sigma_hit_global_m)
            self.global_table = build_beam_table(broad, self.geometry.range_max_m)
        k = beam_selection(self.geometry.n_beams, self.params.n_beams_used)
        self.beam_idx = k
        self.beam_angles = self.geometry.beam_angles_rad()[k]
        zr = self.params.weights()[3]
        self.off_map_log_p = float(np.log(zr / self.geometry.range_max_m)) - 1.0

    def log_likelihood(self, particles: Particles, scan: Scan, converged: bool = True) -> F64:
        """Return tempering x sum_k log p(z_k | z*_k) for N particles, float64 (N,).

        Uses the broad (sigma_hit_global_m) table until the filter has ``converged``. The sum
        runs over the used beams whose reading is valid (not NaN); none valid: 0.
        """
        p = particles
        table = self.table if converged else self.global_table
        beam_idx = valid_beams(scan.ranges_m, self.beam_idx)
        if beam_idx.shape[0] == 0:
            return np.zeros(len(p))
        angles = self.beam_angles
        if beam_idx is not self.beam_idx:
            angles = self.geometry.beam_angles_rad()[beam_idx]
        z_bins = table.z_bins(scan.ranges_m[beam_idx])
        offset = np.ascontiguousarray(scan.offset, dtype=np.float64)
        t = self.range_table
        if t is not None:
            ll = beam_loglik_range_table(
                p.x, p.y, p.theta, offset,
                self.geometry.angle_min_rad, self.geometry.angle_increment_rad,
                beam_idx, z_bins, t.cell_index, t.ranges_cm, t.n_angles,
                t.resolution_m, t.origin_x_m, t.origin_y_m,
                table.log_p, table.resolution_m, self.off_map_log_p, self.admissible.mask,
            )  # fmt: skip
        else:
            assert self.caster is not None
            ll = np.empty(len(p))
            for s in range(0, len(p), _CHUNK):
                e = min(s + _CHUNK, len(p))
                robot = np.stack((p.x[s:e], p.y[s:e], p.theta[s:e]), axis=1)
                poses = laser_poses(robot, offset)
                exp = self.caster.cast_many(poses, angles, self.geometry.range_max_m)
                ll[s:e] = beam_loglik_expected(exp, z_bins, table.log_p, table.resolution_m)
            ll[~self.admissible.contains(p.x, p.y)] = self.off_map_log_p * beam_idx.shape[0]
        out: F64 = self.params.tempering * ll
        return out

    def nats_per_measurement(self, scan: Scan) -> float:
        """Return 1 / (tempering x valid beams used): tempered log-likelihood -> nats per beam.

        0 when no used beam of ``scan`` is valid (its log-likelihood is 0: no evidence).
        """
        n = valid_beams(scan.ranges_m, self.beam_idx).shape[0]
        return 1.0 / (self.params.tempering * n) if n else 0.0
