"""Local refinement of whole candidate paths: the MAP path near a traced one, map + odometry.

An ancestral path (mcl.offline.genealogy) is made of cluster means: each carries the motion
noise its particles drew and, early on, the spread of a wide cluster, so two runs that hold the
same basin trace copies of it that differ by centimetres, and a sharp end-point score (sigma
10 cm) ranks those copies far apart. ``refine_paths`` moves every pose of a path, a little, to
the minimum of the energy E of mcl.offline.energy: the end-point (likelihood-field, Thrun Table
6.3) energy of every scan plus the odometry motion prior between consecutive scans, the
negative log path posterior, up to a constant, of a smoother (Thrun section 11.4 writes the
same sum of measurement and motion terms for GraphSLAM; here the map is given, as in
scan-to-map matching, Kohlbrecher et al. 2011). The end point's distance is its *signed*
distance to the obstacles' surface (mcl.raycast.distance.signed_distance_m), interpolated
bilinearly, so that the energy varies below the cell size and an end point that sinks into a
wall is penalized as one that falls short of it.

Where the traced path jumps, the jump is first moved to where the scans switch
(mcl.offline.jumps). The minimizer is Levenberg-Marquardt (Marquardt 1963) on the Gauss-Newton
normal equations, solved exactly in O(S) by the block Thomas algorithm
(mcl.offline.gauss_newton), so a correction anchored at a corridor's end reaches its whole
length in one step. Every per-scan term is computed in parallel and summed in scan order, so
the result is bit-identical whatever the thread count.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from mcl.geometry import wrap_angles
from mcl.offline.energy import Problem, build_problem, energy_terms, sum_ordered
from mcl.offline.gauss_newton import normal_blocks, solve_block_tridiagonal
from mcl.offline.jumps import move_breaks, unlink_jumps
from mcl.offline.smoothing import RefineParams
from mcl.types import F64

__all__ = ["RefineParams", "path_energy", "refine_paths"]


def _check(paths: F64, odom: F64) -> F64:
    arr = np.ascontiguousarray(paths, dtype=np.float64)
    if arr.ndim != 3 or arr.shape[2] != 3 or arr.shape[1] != np.asarray(odom).shape[0]:
        raise ValueError(f"paths must be (C, S, 3) with S = {np.asarray(odom).shape[0]} scans")
    if not np.all(np.isfinite(arr)):
        raise ValueError("paths must be finite")
    return arr


def _lm_refine(path: F64, pr: Problem, p: RefineParams, range_max_m: float) -> tuple[F64, float]:
    """Return (the Levenberg-Marquardt minimum of E from path (S, 3), its energy)."""
    cur = path.copy()
    if p.move_breaks:
        cur = move_breaks(cur, pr.odom, pr.off, pr.bx, pr.by, pr.nb, pr.dist, pr.res, pr.ox,
                           pr.oy, pr.table, pr.dmax, p.break_m, p.break_rad,
                           p.move_across)  # fmt: skip
    pr = replace(pr, sig=unlink_jumps(cur, pr.odom, pr.sig, p.break_m, p.break_rad))
    e_cur = float(sum_ordered(energy_terms(cur, *pr.args())))
    damping = 1e-3
    for _ in range(p.iterations):
        diag, lower, grad = normal_blocks(
            cur, pr.odom, pr.sig, pr.off, pr.bx, pr.by, pr.nb, pr.dist, pr.res, pr.ox, pr.oy,
            p.sigma_hit_m, p.z_rand, range_max_m,
        )  # fmt: skip
        improved = False
        while damping < 1e6:
            step = solve_block_tridiagonal(diag, lower, -grad, damping)
            trial = cur + step
            trial[:, 2] = wrap_angles(trial[:, 2])
            e_trial = float(sum_ordered(energy_terms(trial, *pr.args())))
            if e_trial < e_cur:
                improved = True
                break
            damping *= 10.0
        if not improved:
            break
        gain = e_cur - e_trial
        cur, e_cur = trial, e_trial
        damping = max(damping / 10.0, 1e-6)
        if gain < p.tolerance_nats:
            break
    return cur, e_cur


def refine_paths(
    paths: F64, odom: F64, laser_offset: F64, ranges_m: F64, beam_angles_rad: F64,
    range_max_m: float, occupied: np.ndarray, resolution_m: float, origin_x_m: float,
    origin_y_m: float, params: RefineParams,
) -> tuple[F64, F64]:  # fmt: skip
    """Return (refined paths (C, S, 3), their energies E (C,) in nats); inputs are not changed.

    ``paths`` (C, S, 3) x_m, y_m, theta_rad per scan; ``odom`` (S, 3) the scans' odometry
    poses, ``laser_offset`` (S, 3), ``ranges_m`` (S, B) with ``beam_angles_rad`` (B,);
    ``occupied`` uint8 (nx, ny) the obstacle cells, on the grid of ``resolution_m`` and
    origin; an end point's distance is to the obstacles' surface, signed
    (mcl.raycast.distance.signed_distance_m). Max-range and invalid (NaN) readings are skipped.
    """
    arr = _check(paths, odom)
    pr = build_problem(odom, laser_offset, ranges_m, beam_angles_rad, range_max_m, occupied,
                  resolution_m, origin_x_m, origin_y_m, params)  # fmt: skip
    out = np.empty_like(arr)
    energy = np.empty(arr.shape[0])
    for c in range(arr.shape[0]):
        out[c], energy[c] = _lm_refine(arr[c], pr, params, float(range_max_m))
    return out, energy


def path_energy(
    paths: F64, odom: F64, laser_offset: F64, ranges_m: F64, beam_angles_rad: F64,
    range_max_m: float, occupied: np.ndarray, resolution_m: float, origin_x_m: float,
    origin_y_m: float, params: RefineParams, *, signed: bool = True,
) -> F64:  # fmt: skip
    """Return float64 (C,): the energy E (nats) of each path (C, S, 3), as ``refine_paths``.

    ``signed=False`` measures each end point's distance to the nearest obstacle cell instead
    (0 anywhere inside an obstacle, as the filter's likelihood field and the scan agreement
    count it): the robust choice for ranking whole paths on a real map, where beams pass
    into walls drawn thicker than they are, through glass and open doors drawn shut.
    """
    arr = _check(paths, odom)
    pr = build_problem(odom, laser_offset, ranges_m, beam_angles_rad, range_max_m, occupied,
                  resolution_m, origin_x_m, origin_y_m, params, signed=signed)  # fmt: skip
    out = np.empty(arr.shape[0])
    for c in range(arr.shape[0]):
        sig = unlink_jumps(arr[c], pr.odom, pr.sig, params.break_m, params.break_rad)
        out[c] = sum_ordered(energy_terms(arr[c], *replace(pr, sig=sig).args()))
    return out
