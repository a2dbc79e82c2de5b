"""The offline estimate's path: the final hypotheses traced back and ranked on the whole log.

Each of the last update's heaviest clusters is followed back along the filter's genealogy
(mcl.offline.genealogy), optionally refined (mcl.offline.refine), and the path that explains
all the scans best is returned: the maximum of p(z_1:T | x_0:T) over the candidate paths.
"""

from __future__ import annotations

from dataclasses import replace
from typing import TYPE_CHECKING

import numpy as np

from mcl.diagnostics.agreement import AgreementMap
from mcl.evaluation.agreement import path_signals
from mcl.offline.genealogy import final_candidates, smoothed_poses
from mcl.offline.refine import path_energy, refine_paths
from mcl.offline.standing import hold_standing_start
from mcl.particles import Particles
from mcl.sensors.likelihood_field import LikelihoodFieldModel, LikelihoodFieldParams
from mcl.sensors.protocol import SensorModel
from mcl.sensors.scan_geometry import ScanGeometry
from mcl.types import F64, Scan, ScanSequence

if TYPE_CHECKING:
    from mcl.config import FilterConfig
    from mcl.filter import ParticleFilter
    from mcl.localize import PreparedMap
    from mcl.run import RunResult

__all__ = ["best_smoothed_path", "path_scorer", "smoothed_view"]


def path_scorer(pm: PreparedMap, config: FilterConfig, sensor: SensorModel,
                geometry: ScanGeometry) -> SensorModel:  # fmt: skip
    """Return the model that ranks candidate paths (``config.smoothing.score``)."""
    sp = config.smoothing
    if sp.score == "filter":
        return sensor
    params = LikelihoodFieldParams(
        z_hit=1.0 - sp.z_rand, z_rand=sp.z_rand, sigma_hit_m=sp.sigma_hit_m,
        max_distance_m=sp.max_distance_m, n_beams_used=sp.n_beams_used, tempering=1.0,
    )  # fmt: skip
    a = pm.agreement
    return LikelihoodFieldModel(
        params, geometry, pm.admissible, a.dist_m, a.resolution_m, a.origin_x_m, a.origin_y_m
    )


def best_smoothed_path(
    pf: ParticleFilter,
    scans: ScanSequence,
    ranges_m: F64,
    scorer: SensorModel | None = None,
    refine_map: AgreementMap | None = None,
) -> F64:
    """Return float64 (S, 3): the most likely ancestral path among the final hypotheses
    (``_best_path``), its standing start holding the pose at which the robot starts to move,
    or where the path settles within the estimator's converged spread of driving after that
    (mcl.offline.standing)."""
    path = _best_path(pf, scans, ranges_m, scorer, refine_map)
    odom = np.asarray(scans.odom, dtype=np.float64)
    carry_m = pf.config.estimator.converged_spread_m
    return hold_standing_start(path, odom, pf.config.motion, carry_m)


def _best_path(
    pf: ParticleFilter,
    scans: ScanSequence,
    ranges_m: F64,
    scorer: SensorModel | None = None,
    refine_map: AgreementMap | None = None,
) -> F64:
    """Return float64 (S, 3): the most likely ancestral path among the final hypotheses.

    Each of the last update's ``config.smoothing.candidates`` heaviest clusters is traced back
    along the genealogy (mcl.offline.genealogy.smoothed_poses), and the path whose poses
    explain all the scans best under ``scorer`` (default: the filter's own sensor model; the
    sum of its log-likelihoods) is returned: the maximum of p(z_1:T | x_0:T) over the
    candidate paths. This offline decision between aliased basins uses the whole log's
    evidence, which the online weights, tempered anew at every scan, keep close.
    With ``refine_map`` (its obstacle grid) and ``config.smoothing.refine``, every candidate is
    first refined (mcl.offline.refine.refine_paths) and the refined paths are scored: with the
    score "refined", by their energy (lowest wins) measured on the distance to the nearest
    obstacle cell (``path_energy(signed=False)``), else by ``scorer``. The refinement itself
    aligns on the signed distance, which ranks whole paths worse on a real map with imperfect
    walls.
    """
    s = len(scans)
    odom = np.asarray(scans.odom, dtype=np.float64)
    model = pf.sensor if scorer is None else scorer
    cands = final_candidates(pf.genealogy, pf.config.smoothing.candidates)
    if cands.shape[0] == 0:
        return smoothed_poses(pf.genealogy, odom, s)
    paths = np.stack([smoothed_poses(pf.genealogy, odom, s, int(c)) for c in cands])  # (C, S, 3)
    sp = pf.config.smoothing
    if sp.refine and refine_map is not None:
        a = refine_map
        paths, _ = refine_paths(
            paths, odom, scans.laser_offset, ranges_m, scans.beam_angles_rad(), scans.range_max_m,
            a.occupied, a.resolution_m, a.origin_x_m, a.origin_y_m, sp.refine_params(),
        )  # fmt: skip
        if sp.score == "refined":  # ranked on the plain distance: robust to the map's walls
            rank = path_energy(
                paths, odom, scans.laser_offset, ranges_m, scans.beam_angles_rad(),
                scans.range_max_m, a.occupied, a.resolution_m, a.origin_x_m, a.origin_y_m,
                sp.refine_params(), signed=False,
            )  # fmt: skip
            refined: F64 = paths[int(np.argmin(rank))]
            return refined
    score = np.zeros(cands.shape[0])
    for i in range(s):  # one sensor call per scan for all candidate paths
        p = Particles(
            np.ascontiguousarray(paths[:, i, 0]), np.ascontiguousarray(paths[:, i, 1]),
            np.ascontiguousarray(paths[:, i, 2]), np.zeros(cands.shape[0]),
        )  # fmt: skip
        ll = model.log_likelihood(p, Scan(ranges_m[i], scans.laser_offset[i]), True)
        score += np.where(np.isfinite(ll), ll, -1e6)
    best: F64 = paths[int(np.argmax(score))]
    return best


def smoothed_view(result: RunResult, scans: ScanSequence, agreement: AgreementMap,
                  tolerance_m: float) -> RunResult:  # fmt: skip
    """Return ``result`` with the smoothed path as its estimate (offline output).

    ``pose``, ``scan_agreement`` and ``odometry_jump_m`` become the smoothed path's (the
    agreement and the jumps recomputed as the filter computes them), ``online_pose`` keeps the
    filtered estimate; the convergence flags and every filter signal stay the filter's.
    """
    if result.smoothed_pose is None:
        return result
    pose = np.ascontiguousarray(result.smoothed_pose, dtype=np.float64)
    ag, jumps = path_signals(
        pose, scans, agreement.occupied, agreement.resolution_m, agreement.origin_x_m,
        agreement.origin_y_m, tolerance_m,
    )  # fmt: skip
    return replace(
        result, pose=pose, scan_agreement=ag, odometry_jump_m=jumps, online_pose=result.pose
    )
