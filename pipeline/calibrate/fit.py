"""Fit the beam model (EM, Thrun Table 6.2) and the odometry alphas (Table 5.6) to readings."""

from __future__ import annotations

import dataclasses
import time
from dataclasses import dataclass

import numpy as np

from converters.errors import InputError
from mcl.calibration.beam_em import BeamEmResult
from mcl.calibration.beam_mixture import BeamIntrinsics
from mcl.calibration.motion_alphas import AlphaFit
from mcl.config import FilterConfig
from mcl.types import OccupancyGrid, ScanSequence
from pipeline.calibrate.readings import (
    DEFAULT_BEAM_STEP,
    DEFAULT_MAX_READINGS,
    BeamReadings,
    Trajectory,
    collect_readings,
)
from pipeline.progress import Progress

__all__ = ["Calibration", "calibrate_scans", "calibrated_config"]

EM_MAX_ITERATIONS = 300


@dataclass(frozen=True)
class Calibration:
    """What was learned: the readings, the EM result, the alpha fit and the configs.

    ``before`` is the base config, ``learned`` it with every learned value (beam model and
    fitted alphas), ``after`` the config written (``learned`` without the alphas unless
    ``motion_applied``).
    """

    readings: BeamReadings
    beam: BeamEmResult
    motion: AlphaFit | None
    before: FilterConfig
    after: FilterConfig
    n_scans_used: int
    seconds: float
    learned: FilterConfig
    motion_applied: bool


def calibrated_config(
    base: FilterConfig, beam: BeamIntrinsics, motion: AlphaFit | None
) -> FilterConfig:
    """Return ``base`` with the learned beam intrinsics and (if given) odometry alphas."""
    cfg = dataclasses.replace(base, beam=beam.to_beam_params(base.beam))
    if motion is not None:
        cfg = dataclasses.replace(cfg, motion=motion.params)
    return cfg


def calibrate_scans(
    scans: ScanSequence,
    grid: OccupancyGrid,
    traj: Trajectory,
    base: FilterConfig,
    *,
    beam_step: int = DEFAULT_BEAM_STEP,
    scan_step: int = 1,
    max_readings: int = DEFAULT_MAX_READINGS,
    fit_motion: bool = True,
    motion_floor: bool = False,
    apply_motion: bool = False,
    progress: Progress | None = None,
) -> Calibration:
    """Return the beam model and alphas learned from scans at the trajectory's poses."""
    from mcl.calibration.beam_em import fit_beam_model
    from mcl.calibration.motion_alphas import fit_motion_alphas, motion_residuals, motion_segments

    start = time.perf_counter()
    report = progress if progress is not None else (lambda stage, done, total: None)
    report("ray casting", 0, 1)
    readings = collect_readings(
        scans, grid, traj, beam_step=beam_step, scan_step=scan_step,
        max_readings=max_readings, occupied_threshold=base.occupied_threshold,
    )  # fmt: skip
    report("ray casting", 1, 1)
    if len(readings) == 0:
        raise InputError("calibrate", "no readings to learn from (no usable scans)")
    max_it = EM_MAX_ITERATIONS
    report("EM (beam model)", 0, max_it)
    beam = fit_beam_model(
        readings.z_m, readings.zstar_m, readings.range_max_m,
        BeamIntrinsics.from_beam_params(base.beam), max_iterations=max_it,
        on_iteration=lambda k, ll: report("EM (beam model)", k, max_it),
    )  # fmt: skip
    report("EM (beam model)", max_it, max_it)
    motion = None
    if fit_motion:
        valid = traj.usable & np.all(np.isfinite(traj.pose), axis=1)
        a, b = motion_segments(scans.odom, valid, base.motion)
        if a.size >= 10:
            res = motion_residuals(scans.odom, np.where(valid[:, None], traj.pose, 0.0), a, b)
            motion = fit_motion_alphas(res, base.motion, fit_floor=motion_floor)
    learned = calibrated_config(base, beam.params, motion)
    applied = apply_motion and motion is not None
    after = learned if applied else calibrated_config(base, beam.params, None)
    n_scans = int(np.unique(readings.scan_index).size)
    return Calibration(
        readings, beam, motion, base, after, n_scans, time.perf_counter() - start, learned,
        applied,
    )  # fmt: skip
