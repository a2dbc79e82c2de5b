"""The synthetic room's sensor checks shared by the beam and likelihood-field tests.

An exact scan (the exact caster) from the laser at the true pose is scored against displaced
poses (0.3 m, 10 deg) and against particles off the map or inside a wall.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from mcl.config import FilterConfig
from mcl.geometry import laser_poses
from mcl.localize import make_sensor, prepare_map
from mcl.particles import Particles
from mcl.raycast.registry import make_caster
from mcl.raycast.table import RangeTable
from mcl.sensors.beam import BeamModelParams
from mcl.sensors.likelihood_field import LikelihoodFieldParams
from mcl.sensors.scan_geometry import ScanGeometry
from mcl.types import OccupancyGrid, Scan
from tests.mcl.conftest import (
    ROOM_GEOMETRY,
    ROOM_LASER_OFFSET,
    ROOM_RANGE_MAX_M,
    ROOM_TRUE_POSE,
)

DISPLACEMENTS = [
    (0.3, 0.0, 0.0), (-0.3, 0.0, 0.0), (0.0, 0.3, 0.0), (0.0, -0.3, 0.0),
    (0.0, 0.0, math.radians(10)), (0.0, 0.0, -math.radians(10)),
    (0.3 / math.sqrt(2), 0.3 / math.sqrt(2), math.radians(10)),
    (-0.3 / math.sqrt(2), 0.3 / math.sqrt(2), -math.radians(10)),
]  # fmt: skip


def exact_scan(grid: OccupancyGrid, pose: np.ndarray, geometry: ScanGeometry) -> np.ndarray:
    """Return float64 (B,) exact ranges from the laser at robot ``pose`` (3,)."""
    lp = laser_poses(pose[None, :], ROOM_LASER_OFFSET)
    caster = make_caster("exact", grid)
    out = caster.cast_many(lp, geometry.beam_angles_rad(), geometry.range_max_m)
    return out[0].astype(np.float64)


def room_sensor(room: OccupancyGrid, table: RangeTable, model: str, caster: str, n_beams_used: int):  # type: ignore[no-untyped-def]
    """Return the configured sensor model bound to the room (make_sensor, as the filter does)."""
    cfg = FilterConfig(
        sensor_model=model, ray_caster=caster,
        beam=dataclasses.replace(BeamModelParams(), n_beams_used=n_beams_used),
        likelihood_field=dataclasses.replace(LikelihoodFieldParams(), n_beams_used=n_beams_used),
    )  # fmt: skip
    pm = prepare_map(room, cfg, table)
    return make_sensor(pm, cfg, ROOM_GEOMETRY)


def particles_at(poses: np.ndarray) -> Particles:
    """Return equally weighted particles at (N, 3) poses."""
    p = np.ascontiguousarray(poses, dtype=np.float64)
    n = p.shape[0]
    return Particles(p[:, 0].copy(), p[:, 1].copy(), p[:, 2].copy(), np.full(n, -math.log(n)))


def check_true_pose_scores_best(
    room: OccupancyGrid, room_table: RangeTable, model: str, caster: str, n_beams_used: int
) -> None:
    """Assert the true pose outscores every displaced one clearly."""
    sensor = room_sensor(room, room_table, model, caster, n_beams_used)
    z = exact_scan(room, ROOM_TRUE_POSE, ROOM_GEOMETRY)
    poses = np.vstack([ROOM_TRUE_POSE, ROOM_TRUE_POSE + np.array(DISPLACEMENTS)])
    ll = sensor.log_likelihood(particles_at(poses), Scan(z, ROOM_LASER_OFFSET.copy()))
    assert ll.shape == (poses.shape[0],) and np.isfinite(ll).all()
    assert ll[0] > ll[1:].max(), (ll[0], ll[1:])
    # Every displacement costs something clear, not a rounding-level difference.
    assert (ll[0] - ll[1:]).min() > 0.05 * abs(ll[0] - ll[1:].mean())


def check_off_map_and_in_wall_particles_score_the_floor(
    room: OccupancyGrid, room_table: RangeTable, model: str, caster: str
) -> None:
    """Assert particles off the map or inside a wall score the model's floor on every beam."""
    sensor = room_sensor(room, room_table, model, caster, 90)
    cfg = FilterConfig()
    z = exact_scan(room, ROOM_TRUE_POSE, ROOM_GEOMETRY)
    poses = np.array([[-1.0, 1.0, 0.0], [4.3, 2.7, 0.0], [0.02, 2.0, 1.0], ROOM_TRUE_POSE])
    ll = sensor.log_likelihood(particles_at(poses), Scan(z, ROOM_LASER_OFFSET.copy()))
    k = len(range(0, 180, 2))
    if model == "beam":
        zr = cfg.beam.weights()[3]
        temp = cfg.beam.tempering
    else:
        lf = cfg.likelihood_field
        zr, temp = lf.z_rand / (lf.z_hit + lf.z_rand), lf.tempering
    floor = temp * k * (math.log(zr / ROOM_RANGE_MAX_M) - 1.0)
    np.testing.assert_allclose(ll[:3], floor, rtol=1e-6)
    assert ll[3] > floor


INVALID_BEAMS = [0, 1, 2, 7, 50, 51, 52, 119, 179]  # NaN readings: at the ends and in runs


def check_invalid_beams_count_as_removed(
    room: OccupancyGrid, room_table: RangeTable, model: str, caster: str
) -> None:
    """Assert a scan with NaN beams scores, bit for bit, as the scan with those beams removed
    from the model's selection (on, off the map and in a wall), per valid beam as well."""
    sensor = room_sensor(room, room_table, model, caster, 0)  # every beam
    ref = room_sensor(room, room_table, model, caster, 0)
    keep = np.setdiff1d(np.arange(ROOM_GEOMETRY.n_beams), INVALID_BEAMS)
    ref.beam_idx = keep.astype(np.int64)
    ref.beam_angles = ROOM_GEOMETRY.beam_angles_rad()[keep]
    z = exact_scan(room, ROOM_TRUE_POSE, ROOM_GEOMETRY)
    z_nan = z.copy()
    z_nan[INVALID_BEAMS] = np.nan
    poses = np.vstack(
        [ROOM_TRUE_POSE, ROOM_TRUE_POSE + np.array(DISPLACEMENTS), [[-1.0, 1.0, 0.0]],
         [[4.3, 2.7, 0.0]], [[0.02, 2.0, 1.0]]]
    )  # fmt: skip
    p = particles_at(poses)
    off = ROOM_LASER_OFFSET.copy()
    got = sensor.log_likelihood(p, Scan(z_nan, off))
    want = ref.log_likelihood(p, Scan(z, off))
    assert np.isfinite(got).all()
    np.testing.assert_array_equal(got, want)
    assert got[0] > got[1:].max()  # the valid beams still tell the true pose
    assert sensor.nats_per_measurement(Scan(z_nan, off)) == ref.nats_per_measurement(Scan(z, off))
    # At 90 of the 180 beams (the even ones), NaN odd beams change nothing at all.
    every2 = room_sensor(room, room_table, model, caster, 90)
    z_odd = z.copy()
    z_odd[1::2] = np.nan
    np.testing.assert_array_equal(
        every2.log_likelihood(p, Scan(z_odd, off)), every2.log_likelihood(p, Scan(z, off))
    )
    # No valid beam: no evidence (0 nats), and no NaN anywhere.
    none = Scan(np.full_like(z, np.nan), off)
    np.testing.assert_array_equal(sensor.log_likelihood(p, none), np.zeros(len(p)))
    assert sensor.nats_per_measurement(none) == 0.0
