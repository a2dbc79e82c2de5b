"""Assemble a filter for a map and run it over a whole scan sequence (arrays in, arrays out)."""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, replace

import numpy as np

from mcl.distance import distance_transform_m
from mcl.estimate import Estimate
from mcl.filter import (
    AgreementMap,
    Control,
    FilterConfig,
    FreeSpace,
    ParticleFilter,
    Particles,
    Scan,
    SensorLike,
    init_gaussian,
)
from mcl.models import Admissible, BeamModel, LikelihoodFieldModel
from mcl.raycast import RangeTable, make_caster, prepare_ray_map
from mcl.refine import path_energy, refine_paths
from mcl.sensor import LikelihoodFieldParams, ScanGeometry
from mcl.smooth import final_candidates, smoothed_poses
from mcl.types import B1, F64, I64, OccupancyGrid, ScanSequence


@dataclass(frozen=True)
class PreparedMap:
    """Map-derived arrays a filter needs, computed once per map and threshold."""

    grid: OccupancyGrid
    free: FreeSpace
    agreement: AgreementMap
    admissible: Admissible
    range_table: RangeTable | None


def prepare_map(
    grid: OccupancyGrid, config: FilterConfig, range_table: RangeTable | None = None
) -> PreparedMap:
    """Return the free space, obstacle distance map and (given) range table for ``grid``."""
    ray_map = prepare_ray_map(grid, config.occupied_threshold)
    dist = distance_transform_m(ray_map.occupied, grid.resolution_m)
    agreement = AgreementMap(
        np.ascontiguousarray(dist, dtype=np.float64), ray_map.occupied, grid.resolution_m,
        grid.origin_x_m, grid.origin_y_m,
    )  # fmt: skip
    max_occ = min(config.init_max_occupancy, config.occupied_threshold)
    free = FreeSpace.from_grid(grid, max_occ)
    admissible = Admissible(
        np.ascontiguousarray(grid.free_mask(max_occ), dtype=np.uint8), grid.resolution_m,
        grid.origin_x_m, grid.origin_y_m,
    )  # fmt: skip
    return PreparedMap(grid, free, agreement, admissible, range_table)


def make_sensor(pm: PreparedMap, config: FilterConfig, geometry: ScanGeometry) -> SensorLike:
    """Return the configured sensor model bound to the map."""
    if config.sensor_model == "beam":
        if config.ray_caster == "table":
            if pm.range_table is None:
                raise ValueError("the table ray caster needs a range table (see pipeline.cache)")
            return BeamModel(config.beam, geometry, pm.admissible, range_table=pm.range_table)
        caster = make_caster(
            config.ray_caster, pm.grid, occupied_threshold=config.occupied_threshold
        )
        return BeamModel(config.beam, geometry, pm.admissible, caster=caster)
    if config.sensor_model == "likelihood_field":
        a = pm.agreement
        return LikelihoodFieldModel(
            config.likelihood_field, geometry, pm.admissible, a.dist_m, a.resolution_m,
            a.origin_x_m, a.origin_y_m,
        )  # fmt: skip
    raise ValueError(
        f"unknown sensor model {config.sensor_model!r}; use 'beam' or 'likelihood_field'"
    )


def geometry_of(scans: ScanSequence) -> ScanGeometry:
    """Return the beam layout of a scan sequence."""
    return ScanGeometry(
        scans.angle_min_rad, scans.angle_increment_rad, scans.n_beams, scans.range_max_m
    )


@dataclass(frozen=True)
class RecoverySeries:
    """Per-scan signals of the robustness parts, over S scans.

    ``n_injected`` int64 (S,) random particles injected by augmented MCL; ``log_w_slow``,
    ``log_w_fast`` float64 (S,) its long- and short-term average likelihood per measurement
    (nats, NaN before the first update); ``n_kept`` int64 (S,) clusters topped up to keep
    their hypothesis; ``tempering_scale`` float64 (S,) the adaptive tempering factor;
    ``n_challenger`` int64 (S,) poses in augmented MCL's challenger cloud, ``challenger_score``
    float64 (S,) its per-measurement log-likelihood less the tracker's (nats per beam, NaN
    without one), ``switched`` bool (S,) where it replaced the tracked cloud,
    ``challenger_agreement`` float64 (S,) the scan agreement of its heaviest cluster (NaN
    without one).
    """

    n_injected: I64
    log_w_slow: F64
    log_w_fast: F64
    n_kept: I64
    tempering_scale: F64
    n_challenger: I64
    challenger_score: F64
    switched: B1
    challenger_agreement: F64


@dataclass(frozen=True)
class RunResult:
    """Per-scan results of a run, struct of arrays over S scans.

    ``pose`` (S, 3) the estimate x_m, y_m, theta_rad (the filter's heaviest cluster; the
    smoothed path after ``smoothed_view``), ``cov`` (S, 3, 3) the heaviest cluster's;
    ``converged``, ``updated``, ``resampled``, ``zero_likelihood`` bool (S,); ``ess``,
    ``n_particles``, ``spread_m``, ``scan_agreement``, ``odometry_jump_m``, ``cluster_weight``,
    ``compute_ms`` float64 (S,). ``converged_index`` is the first scan from which the filter
    stays converged to the end (-1 if never). ``smoothed_pose`` (S, 3): the offline
    path-space estimate, the most likely ancestral path of a final cluster (mcl.smooth; None
    from ``run_filter(..., smooth=False)``).
    ``online_pose`` (S, 3) is set by ``smoothed_view`` (the filtered estimate it replaced).
    """

    t_ns: I64
    pose: F64
    cov: F64
    converged: B1
    updated: B1
    resampled: B1
    zero_likelihood: B1
    ess: F64
    n_particles: I64
    spread_m: F64
    scan_agreement: F64
    odometry_jump_m: F64
    cluster_weight: F64
    compute_ms: F64
    seed: int
    filter_seconds: float
    recovery: RecoverySeries | None = None
    smoothed_pose: F64 | None = None
    online_pose: F64 | None = None

    @property
    def converged_index(self) -> int:
        """Return the first scan index from which ``converged`` holds to the end, or -1."""
        c = self.converged
        if c.size == 0 or not c[-1]:
            return -1
        bad = np.nonzero(~c)[0]
        return int(bad[-1] + 1) if bad.size else 0


StepCallback = Callable[[int, ParticleFilter, Estimate], None]


def path_scorer(pm: PreparedMap, config: FilterConfig, sensor: SensorLike,
                geometry: ScanGeometry) -> SensorLike:  # fmt: skip
    """Return the model that ranks candidate paths (``config.smoothing.score``)."""
    sp = config.smoothing
    if sp.score == "filter":
        return sensor
    params = LikelihoodFieldParams(
        z_hit=1.0 - sp.z_rand, z_rand=sp.z_rand, sigma_hit_m=sp.sigma_hit_m,
        max_distance_m=sp.max_distance_m, beam_step=sp.beam_step, tempering=1.0,
    )  # fmt: skip
    a = pm.agreement
    return LikelihoodFieldModel(
        params, geometry, pm.admissible, a.dist_m, a.resolution_m, a.origin_x_m, a.origin_y_m
    )


def best_smoothed_path(
    pf: ParticleFilter,
    scans: ScanSequence,
    ranges_m: F64,
    scorer: SensorLike | None = None,
    refine_map: AgreementMap | None = None,
) -> F64:
    """Return float64 (S, 3): the most likely ancestral path among the final hypotheses.

    Each of the last update's ``config.smoothing.candidates`` heaviest clusters is traced back
    along the genealogy (mcl.smooth.smoothed_poses), and the path whose poses explain all the
    scans best under ``scorer`` (default: the filter's own sensor model; the sum of its
    log-likelihoods) is returned: the maximum of p(z_1:T | x_0:T) over the candidate paths.
    This offline decision between aliased basins uses the whole log's evidence, which the
    online weights, tempered anew at every scan, keep close (on robotdata1 the heaviest final
    cluster can be the path that explains the log 40-340 nats worse than a kept rival).
    With ``refine_map`` (its obstacle grid) and ``config.smoothing.refine``, every candidate is
    first refined (mcl.refine.refine_paths) and the refined paths are scored: with the score
    "refined", by their energy (lowest wins) measured on the distance to the nearest obstacle
    cell (``path_energy(signed=False)``), else by ``scorer``. The refinement itself aligns on
    the signed distance, which ranks whole paths worse on the real map: on robotdata1 seed 10
    and robotdata3 seeds 0, 5 and 11 it preferred a path 12-18 m away whose scan agreement is
    lower (0.894-0.955 against 0.899-0.967).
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
    from mcl.metrics import path_signals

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


def run_filter(
    scans: ScanSequence,
    pm: PreparedMap,
    config: FilterConfig,
    seed: int,
    *,
    initial_pose: F64 | None = None,
    initial_cov: F64 | None = None,
    on_step: StepCallback | None = None,
    smooth: bool = True,
) -> RunResult:
    """Run MCL over every scan; global initialization unless ``initial_pose`` (3,) is given.

    ``on_step(i, filter, estimate)`` is called after each scan (for recordings and progress).
    ``smooth``: also compute the smoothed path (``smoothed_pose``; None without).
    The seed fully determines the result, whatever the Numba thread count.
    """
    rng = np.random.Generator(np.random.PCG64(seed))
    geometry = geometry_of(scans)
    sensor = make_sensor(pm, config, geometry)
    particles: Particles | None = None
    if initial_pose is not None:
        cov = initial_cov if initial_cov is not None else np.diag([0.25, 0.25, 0.07])
        particles = init_gaussian(np.asarray(initial_pose, float), cov, config.n_particles, rng)
    pf = ParticleFilter(
        config, sensor, pm.free, pm.agreement, geometry.beam_angles_rad(), scans.range_max_m, rng,
        particles,
    )  # fmt: skip
    s = len(scans)
    pose = np.zeros((s, 3))
    cov = np.zeros((s, 3, 3))
    flags = np.zeros((4, s), dtype=np.bool_)
    vals = np.zeros((7, s))
    n_part = np.zeros(s, dtype=np.int64)
    counts = np.zeros((3, s), dtype=np.int64)  # injected, kept, challenger poses
    rec = np.zeros((5, s))  # log_w_slow, log_w_fast, tempering, challenger score, agreement
    switched = np.zeros(s, dtype=np.bool_)
    ranges = scans.ranges_m.astype(np.float64)
    t_start = time.perf_counter()
    prev = scans.odom[0]
    for i in range(s):
        t0 = time.perf_counter()
        est = pf.update(Control(prev, scans.odom[i]), Scan(ranges[i], scans.laser_offset[i]))
        prev = scans.odom[i]
        h = pf.last_health
        assert h is not None
        pose[i] = est.pose
        cov[i] = est.cov
        flags[:, i] = (est.converged, h.updated, h.resampled, h.zero_likelihood)
        n_part[i] = h.n_particles
        counts[:, i] = (h.n_injected, h.n_kept, h.n_challenger)
        rec[:, i] = (
            h.log_w_slow, h.log_w_fast, h.tempering_scale, h.challenger_score,
            h.challenger_agreement,
        )  # fmt: skip
        switched[i] = h.switched
        vals[:6, i] = (
            h.ess, h.spread_m, h.scan_agreement, h.odometry_jump_m, est.cluster_weight, 0.0
        )
        vals[6, i] = (time.perf_counter() - t0) * 1e3
        if on_step is not None:
            on_step(i, pf, est)
    smoothed = None
    if smooth:
        scorer = path_scorer(pm, config, sensor, geometry)
        smoothed = best_smoothed_path(pf, scans, ranges, scorer, pm.agreement)
    total = time.perf_counter() - t_start  # the updates and the smoothing
    return RunResult(
        t_ns=scans.t_ns.copy(), pose=pose, cov=cov, converged=flags[0], updated=flags[1],
        resampled=flags[2], zero_likelihood=flags[3], ess=vals[0], n_particles=n_part,
        spread_m=vals[1], scan_agreement=vals[2], odometry_jump_m=vals[3],
        cluster_weight=vals[4], compute_ms=vals[6], seed=int(seed), filter_seconds=total,
        recovery=RecoverySeries(
            counts[0], rec[0], rec[1], counts[1], rec[2], counts[2], rec[3], switched, rec[4]
        ),
        smoothed_pose=smoothed,
    )  # fmt: skip
