"""The filter's MCAP written from sequences already read (any scan geometry) reads back the same."""

from __future__ import annotations

import dataclasses
import io

import numpy as np

from converters.mcap_reader import read_mcap
from converters.mcap_writer import write_sequences_mcap
from mcl.types import OccupancyGrid, OdometrySequence, ScanSequence


def _log(n_scans: int = 7, n_beams: int = 720) -> tuple[ScanSequence, OdometrySequence]:
    rng = np.random.default_rng(4)
    odom_t = np.arange(0, 20 * n_scans, 10, dtype=np.int64) * 10_000_000
    odom_pose = np.cumsum(rng.normal(0.0, 0.05, (len(odom_t), 3)), axis=0)
    odom_pose[:, 2] = (odom_pose[:, 2] + np.pi) % (2 * np.pi) - np.pi
    t = odom_t[1::2][:n_scans] + 3_000_000
    ranges = rng.uniform(0.2, 12.0, (n_scans, n_beams)).astype(np.float32)
    ranges[:, ::7] = 12.0  # no-returns
    ranges[1, 5:40] = np.nan  # invalid readings stay invalid
    scans = ScanSequence(
        t_ns=t,
        odom=rng.normal(0.0, 1.0, (n_scans, 3)),
        laser_offset=np.tile([0.1, -0.02, np.pi / 2], (n_scans, 1)),
        ranges_m=ranges,
        angle_min_rad=-np.pi,
        angle_increment_rad=2 * np.pi / n_beams,
        range_max_m=12.0,
        range_min_m=0.15,
    )
    return scans, OdometrySequence(t_ns=odom_t, pose=odom_pose)


def test_sequences_round_trip_through_bytes() -> None:
    scans, odometry = _log()
    grid = OccupancyGrid(
        occupancy=np.zeros((30, 20)), unknown=np.zeros((30, 20), dtype=bool), resolution_m=0.05
    )
    buf = io.BytesIO()
    stats = write_sequences_mcap(buf, scans, odometry, grid)
    assert (stats.n_scans, stats.n_odometry) == (7, len(odometry.t_ns))
    buf.seek(0)
    back = read_mcap(buf, require_map=True)
    got = back.scans
    np.testing.assert_array_equal(got.t_ns, scans.t_ns)
    np.testing.assert_allclose(got.odom, scans.odom, atol=1e-12)
    np.testing.assert_allclose(got.laser_offset, scans.laser_offset, atol=1e-12)
    np.testing.assert_array_equal(np.isnan(got.ranges_m), np.isnan(scans.ranges_m))
    np.testing.assert_array_equal(got.ranges_m[~np.isnan(got.ranges_m)],
                                  scans.ranges_m[~np.isnan(scans.ranges_m)])  # fmt: skip
    assert got.n_beams == 720
    assert np.isclose(got.angle_min_rad, scans.angle_min_rad)
    assert np.isclose(got.angle_increment_rad, scans.angle_increment_rad)
    assert (got.range_max_m, got.range_min_m) == (12.0, np.float32(0.15))
    np.testing.assert_array_equal(back.odometry.t_ns, odometry.t_ns)
    assert back.grid is not None and back.grid.occupancy.shape == (30, 20)


def test_unsorted_equal_stamps_keep_odometry_first() -> None:
    scans, odometry = _log(n_scans=3)
    same = dataclasses.replace(scans, t_ns=odometry.t_ns[1:4].copy())
    buf = io.BytesIO()
    write_sequences_mcap(buf, same, odometry, None)
    buf.seek(0)
    np.testing.assert_array_equal(read_mcap(buf).scans.t_ns, same.t_ns)
