"""Scan agreement: exact scans agree fully, a displaced pose less, max-range beams do not count."""

from __future__ import annotations

import math

import numpy as np

from mcl.config import FilterConfig
from mcl.diagnostics.agreement import ScanAgreement, scan_agreement
from mcl.geometry import laser_pose
from mcl.localize import prepare_map
from mcl.raycast.registry import make_caster
from mcl.types import Scan
from tests.mcl.conftest import ROOM_GEOMETRY, ROOM_LASER_OFFSET, ROOM_TRUE_POSE, room_grid


def exact_scan() -> Scan:
    caster = make_caster("exact", room_grid())
    lp = np.array([laser_pose(*ROOM_TRUE_POSE, ROOM_LASER_OFFSET)])
    r = caster.cast_many(lp, ROOM_GEOMETRY.beam_angles_rad(), ROOM_GEOMETRY.range_max_m)[0]
    return Scan(r.astype(np.float64), ROOM_LASER_OFFSET.copy())


def test_the_true_pose_agrees_and_a_displaced_one_less() -> None:
    pm = prepare_map(room_grid(), FilterConfig())
    agree = ScanAgreement(
        pm.agreement, ROOM_GEOMETRY.beam_angles_rad(), ROOM_GEOMETRY.range_max_m, 0.2
    )
    scan = exact_scan()
    assert agree(ROOM_TRUE_POSE, scan) > 0.95
    off = ROOM_TRUE_POSE + np.array([0.6, -0.4, math.radians(25.0)])
    assert agree(off, scan) < 0.7
    same = scan_agreement(
        pm.agreement, ROOM_TRUE_POSE, scan, ROOM_GEOMETRY.beam_angles_rad(),
        ROOM_GEOMETRY.range_max_m, 0.2,
    )  # fmt: skip
    assert same == agree(ROOM_TRUE_POSE, scan)


def test_a_scan_of_max_range_readings_has_no_agreement() -> None:
    pm = prepare_map(room_grid(), FilterConfig())
    agree = ScanAgreement(
        pm.agreement, ROOM_GEOMETRY.beam_angles_rad(), ROOM_GEOMETRY.range_max_m, 0.2
    )
    scan = Scan(np.full(ROOM_GEOMETRY.n_beams, ROOM_GEOMETRY.range_max_m), ROOM_LASER_OFFSET)
    assert math.isnan(agree(ROOM_TRUE_POSE, scan))


def test_invalid_beams_count_as_removed() -> None:
    """NaN beams: the agreement of the scan with those beams removed, exactly."""
    pm = prepare_map(room_grid(), FilterConfig())
    angles = ROOM_GEOMETRY.beam_angles_rad()
    rmax = ROOM_GEOMETRY.range_max_m
    scan = exact_scan()
    off = ROOM_TRUE_POSE + np.array([0.3, -0.2, math.radians(8.0)])  # some beams agree
    bad = np.r_[0:20, 77, 100:140]
    keep = np.setdiff1d(np.arange(ROOM_GEOMETRY.n_beams), bad)
    r = scan.ranges_m.copy()
    r[bad] = np.nan
    for pose in (ROOM_TRUE_POSE, off):
        got = ScanAgreement(pm.agreement, angles, rmax, 0.2)(pose, Scan(r, scan.offset))
        want = ScanAgreement(pm.agreement, angles[keep], rmax, 0.2)(
            pose, Scan(scan.ranges_m[keep].copy(), scan.offset)
        )
        assert got == want and 0.0 < got <= 1.0
    all_nan = Scan(np.full(ROOM_GEOMETRY.n_beams, np.nan), scan.offset)
    assert math.isnan(ScanAgreement(pm.agreement, angles, rmax, 0.2)(ROOM_TRUE_POSE, all_nan))
