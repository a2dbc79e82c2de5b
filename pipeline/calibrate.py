"""``mcl calibrate``: learn a log's beam model and odometry noise, write a config for ``mcl run``.

Steps (Probabilistic Robotics, Thrun, Burgard, Fox 2005):

1. A trajectory: a TUM file matched to the scans by time (``--trajectory``), or the estimate
   of ``mcl run`` with the base configuration (no recording), tried with ``tries`` seeds until
   one localizes; then only the scans on which that run was converged are used (all of them
   from its first convergence on, except during a dip of the convergence test).
2. Expected ranges z*: the exact ray caster (Amanatides & Woo 1987) from the laser pose of
   every used scan (the robot pose composed with the log's laser offset, 0.25 m forward on
   the Wean robot), for every ``beam_step``-th beam, capped at the log's range_max.
3. EM for the beam model's intrinsic parameters (Table 6.2, ``mcl.calibrate.fit_beam_model``)
   from the base configuration's values, and maximum likelihood of the odometry alphas
   (Table 5.6, ``mcl.calibrate.fit_motion_alphas``) over the filter's update segments.
4. The base configuration with the learned ``[beam]`` and ``[motion]`` values, written in full
   with ``pipeline.config.render_config`` (``mcl run --config`` reads it), plus optional PNG
   plots (``pipeline.calibrate_plots``) and a Rerun recording (``recordings.calibration``).
"""

from __future__ import annotations

import dataclasses
import math
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from converters.atomic import atomic_path
from converters.errors import InputError
from mcl.calibrate import AlphaFit, BeamEmResult, BeamIntrinsics, ModelSlice, model_slice
from mcl.filter import FilterConfig
from mcl.types import B1, F32, F64, I64, OccupancyGrid, ScanSequence
from pipeline.run import DEFAULT_LOG, Progress, RunOutcome
from recordings.calibration import CalibrationView

__all__ = [
    "DEFAULT_BEAM_STEP",
    "DEFAULT_MAX_READINGS",
    "DEFAULT_Z_STARS_M",
    "BeamReadings",
    "CalibrateOptions",
    "Calibration",
    "CalibrationOutcome",
    "ParamRow",
    "Trajectory",
    "calibrate",
    "calibrate_scans",
    "calibrated_config",
    "collect_readings",
    "config_text",
    "expected_ranges_m",
    "laser_poses",
    "match_trajectory",
    "model_slices",
    "parameter_rows",
    "parameter_table",
]

DEFAULT_Z_STARS_M = (1.0, 2.0, 5.0, 10.0, 20.0, 40.0)
GRID_STEP_M = 0.01  # the z grid of the drawn and recorded densities
DEFAULT_BEAM_STEP = 2
DEFAULT_MAX_READINGS = 400_000
TUM_MATCH_TOLERANCE_S = 1e-3  # a trajectory pose belongs to a scan within this time (s)


@dataclass(frozen=True)
class CalibrateOptions:
    """Everything ``mcl calibrate`` takes (paths None: do not write).

    - ``trajectory``: TUM poses of the scans; None: run ``mcl run`` with the base config.
    - ``config_path`` / ``config``: the base configuration (defaults when both are None);
      EM starts from its beam parameters and the written config is it with the learned ones.
    - ``seed``, ``tries``, ``particles``: the runs when no trajectory is given (seeds
      ``seed .. seed + tries - 1`` until one localizes).
    - ``beam_step``, ``scan_step``, ``max_readings``: subsampling of the readings.
    - ``fit_motion``: also fit the odometry alphas; ``motion_floor``: give the alpha fit a
      constant variance per residual for the trajectory's own noise (not written).
    - ``apply_motion``: write the fitted alphas into the config too. Off by default: they
      describe the residuals of one smoothed trajectory, which a particle filter with a
      finite cloud cannot follow (the base alphas are inflated on purpose); on robotdata3
      the fitted alphas cost 3 of 20 seeds that the calibrated beam model alone localized.
    - ``z_stars_m``: expected ranges of the plotted and recorded p(z | z*).
    """

    input: str = DEFAULT_LOG
    map_path: Path | None = None
    trajectory: Path | None = None
    output: Path | None = None
    config_path: Path | None = None
    config: FilterConfig | None = None
    seed: int = 0
    tries: int = 3
    particles: int | None = None
    scans: tuple[int, int | None] | None = None
    beam_step: int = DEFAULT_BEAM_STEP
    scan_step: int = 1
    max_readings: int = DEFAULT_MAX_READINGS
    fit_motion: bool = True
    motion_floor: bool = False
    apply_motion: bool = False
    plots_dir: Path | None = None
    recording: Path | None = None
    z_stars_m: tuple[float, ...] = DEFAULT_Z_STARS_M
    cache_dir: Path | None = None
    scan_topic: str = "/scan"
    odom_topic: str = "/odom"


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


@dataclass(frozen=True)
class ParamRow:
    """One learned parameter before and after: name, unit, textbook name, values (SI)."""

    section: str
    name: str
    unit: str
    textbook: str
    before: float
    after: float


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


@dataclass
class CalibrationOutcome:
    """A whole ``mcl calibrate``: input, trajectory, calibration, outputs, warnings."""

    log_name: str
    source: Path
    trajectory: Trajectory
    calibration: Calibration
    grid: OccupancyGrid
    scans: ScanSequence
    outputs: dict[str, Path] = field(default_factory=dict)
    warnings: list[str] = field(default_factory=list)
    seconds: float = 0.0


# ---------------------------------------------------------------------------------------------
# Readings: trajectory, laser poses, expected ranges
# ---------------------------------------------------------------------------------------------


def laser_poses(pose: F64, offset: F64) -> F64:
    """Return float64 (S, 3) laser poses: robot poses (S, 3) composed with offsets (S, 3)."""
    p = np.asarray(pose, dtype=np.float64)
    o = np.broadcast_to(np.asarray(offset, dtype=np.float64), p.shape)
    c, s = np.cos(p[:, 2]), np.sin(p[:, 2])
    out: F64 = np.stack(
        [p[:, 0] + c * o[:, 0] - s * o[:, 1], p[:, 1] + s * o[:, 0] + c * o[:, 1],
         p[:, 2] + o[:, 2]], axis=1,
    )  # fmt: skip
    return out


def expected_ranges_m(
    grid: OccupancyGrid, lasers: F64, beam_angles_rad: F64, range_max_m: float,
    occupied_threshold: float,
) -> F32:  # fmt: skip
    """Return float32 (S, B) exact expected ranges (Amanatides & Woo 1987) from laser poses."""
    from mcl.raycast import make_caster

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


# ---------------------------------------------------------------------------------------------
# The fit
# ---------------------------------------------------------------------------------------------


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
    from mcl.calibrate import (
        fit_beam_model,
        fit_motion_alphas,
        motion_residuals,
        motion_segments,
    )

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
    max_it = 300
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


# ---------------------------------------------------------------------------------------------
# Reporting
# ---------------------------------------------------------------------------------------------


def parameter_rows(before: FilterConfig, after: FilterConfig) -> list[ParamRow]:
    """Return the learned parameters before and after (weights normalized)."""
    b = BeamIntrinsics.from_beam_params(before.beam)
    a = BeamIntrinsics.from_beam_params(after.beam)
    rows = [
        ParamRow("beam", "z_hit", "", "z_hit", b.z_hit, a.z_hit),
        ParamRow("beam", "z_short", "", "z_short", b.z_short, a.z_short),
        ParamRow("beam", "z_max", "", "z_max", b.z_max, a.z_max),
        ParamRow("beam", "z_rand", "", "z_rand", b.z_rand, a.z_rand),
        ParamRow("beam", "sigma_hit_m", "m", "sigma_hit", b.sigma_hit_m, a.sigma_hit_m),
        ParamRow(
            "beam", "lambda_short_per_m", "1/m", "lambda_short", b.lambda_short_per_m,
            a.lambda_short_per_m,
        ),
    ]  # fmt: skip
    units = {"alpha1": "rad²/rad²", "alpha2": "rad²/m²", "alpha3": "m²/m²", "alpha4": "m²/rad²"}
    for name, unit in units.items():
        rows.append(
            ParamRow(
                "motion", name, unit, name, getattr(before.motion, name),
                getattr(after.motion, name),
            )
        )
    return rows


def parameter_table(before: FilterConfig, after: FilterConfig) -> str:
    """Return a text table of the learned parameters, before and after."""
    lines = [f"{'parameter':<28} {'before':>12} {'after':>12}"]
    for r in parameter_rows(before, after):
        label = f"[{r.section}] {r.name}" + (f" ({r.unit})" if r.unit else "")
        lines.append(f"{label:<28} {r.before:>12.5g} {r.after:>12.5g}")
    return "\n".join(lines)


def config_text(outcome: CalibrationOutcome) -> str:
    """Return the TOML text of the calibrated config, with a title naming its provenance."""
    from pipeline.config import render_config

    cal = outcome.calibration
    title = (
        f"Calibrated by `mcl calibrate` from {outcome.log_name} ({outcome.trajectory.source}; "
        f"{len(cal.readings)} readings of {cal.n_scans_used} scans): [beam] z_hit, z_short, "
        "z_max, z_rand, sigma_hit_m, lambda_short_per_m by EM (Thrun et al. 2005, Table 6.2)"
        + (
            ", [motion] alpha1..alpha4 by maximum likelihood of the odometry residuals"
            if cal.motion_applied
            else ""
        )
        + "; every other value is the base configuration's."
    )
    return render_config(cal.after, title=title)


def summary_text(outcome: CalibrationOutcome) -> str:
    """Return the human report printed by ``mcl calibrate``: data, fit, before/after table."""
    cal = outcome.calibration
    em = cal.beam
    t = outcome.trajectory
    lines = [f"{outcome.log_name}: poses from {t.source}"]
    if t.seed is not None:
        med = t.scan_agreement_median
        verdict = "localized" if t.localized else "did NOT localize"
        agreement = f"{med:.3f}" if med is not None and math.isfinite(med) else "-"
        lines[-1] += (
            f" (seed {t.seed}, converged at scan {t.converged_index}, {verdict}, median scan "
            f"agreement {agreement})"
        )
    lines.append(
        f"readings: {len(cal.readings)} of {cal.n_scans_used} scans ({em.n_max_readings} at max "
        f"range, {cal.readings.n_dropped} dropped); EM: {em.iterations} iterations, "
        f"{'converged' if em.converged else 'NOT converged'}, log-likelihood per reading "
        f"{em.log_likelihood[0] / em.n_measurements:.4f} -> {em.mean_log_likelihood:.4f}"
    )
    if cal.motion is not None:
        m = cal.motion
        extra = ""
        if m.floor_rot_rad2 or m.floor_trans_m2:
            extra = (
                f", trajectory noise floor {math.sqrt(m.floor_rot_rad2):.4g} rad, "
                f"{math.sqrt(m.floor_trans_m2):.4g} m"
            )
        written = (
            "written" if cal.motion_applied
            else "not written: the config keeps the base alphas (--apply-motion writes them)"
        )  # fmt: skip
        lines.append(f"motion: {m.n_segments} update segments{extra}; fitted alphas {written}")
    else:
        lines.append("motion: not fitted")
    lines.append(parameter_table(cal.before, cal.learned))
    lines += [f"warning: {w}" for w in outcome.warnings]
    for name, path in outcome.outputs.items():
        lines.append(f"wrote {name}: {path}")
    return "\n".join(lines)


# ---------------------------------------------------------------------------------------------
# The command
# ---------------------------------------------------------------------------------------------


def _trajectory_from_runs(
    options: CalibrateOptions, base: FilterConfig, progress: Progress | None
) -> tuple[RunOutcome, Trajectory, list[str]]:
    """Return (run outcome, trajectory, warnings) of the first of ``tries`` seeds that localizes.

    Without one that localizes: the run that ended converged, else the one with the most
    converged scans, then the highest median scan agreement. The usable scans are those on
    which the run was converged (from its first convergence on; a short dip of the cluster
    weight or spread drops only the scans of the dip).
    """
    from pipeline.run import RunOptions
    from pipeline.run import run as run_mcl

    best = None
    best_key = (-1.0, -1.0, -math.inf)
    warnings: list[str] = []
    for k in range(max(options.tries, 1)):
        seed = options.seed + k
        outcome = run_mcl(
            RunOptions(
                input=options.input, map_path=options.map_path, scan_topic=options.scan_topic,
                odom_topic=options.odom_topic, record=False, config=base,
                particles=options.particles, seed=seed, scans=options.scans,
                cache_dir=options.cache_dir,
            ),
            progress,
        )  # fmt: skip
        s = outcome.summary
        med = s["scan_agreement_median_last80"]
        key = (
            float(s["localized"]) + float(s["converged"]),
            float(np.count_nonzero(outcome.result.converged)),
            float(med) if med is not None and math.isfinite(med) else -math.inf,
        )
        if key > best_key:
            best, best_key = (outcome, seed), key
        if s["localized"]:
            break
    assert best is not None
    outcome, seed = best
    result = outcome.result
    usable = np.asarray(result.converged, dtype=bool).copy()
    if not usable.any():
        raise InputError(
            outcome.input.source,
            f"mcl run did not converge with {options.tries} seed(s); give --trajectory or more "
            "--tries",
        )
    if not outcome.summary["localized"]:
        warnings.append(
            f"no run localized in {options.tries} seed(s); using seed {seed}, whose scan "
            "agreement is below the localized threshold or which did not stay converged"
        )
    traj = Trajectory(
        pose=np.asarray(result.pose, dtype=np.float64), usable=usable,
        source="mcl run (base config)", seed=seed, localized=bool(outcome.summary["localized"]),
        converged_index=int(np.flatnonzero(usable)[0]),
        scan_agreement_median=outcome.summary["scan_agreement_median_last80"],
    )  # fmt: skip
    return outcome, traj, warnings


def calibrate(options: CalibrateOptions, progress: Progress | None = None) -> CalibrationOutcome:
    """Run ``mcl calibrate``: trajectory, readings, fit; write the config, plots, recording."""
    from pipeline.config import load_config
    from pipeline.run import load_input

    start = time.perf_counter()
    base = options.config if options.config is not None else load_config(options.config_path)
    warnings: list[str] = []
    if options.trajectory is None:
        run_outcome, traj, warnings = _trajectory_from_runs(options, base, progress)
        run_input = run_outcome.input
        scans, grid = run_input.scans, run_input.grid
        name, source = run_input.name, run_input.source
    else:
        with tempfile.TemporaryDirectory(prefix="mcl-calibrate-") as tmp:
            loaded = load_input(
                options.input, options.map_path, Path(tmp), options.scan_topic,
                options.odom_topic,
            )  # fmt: skip
        scans = loaded.scans
        if options.scans is not None:
            a, b = options.scans
            scans = scans.slice(max(a, 0), len(scans) if b is None else b)
        if len(scans) == 0:
            raise InputError(loaded.source, "no scans to calibrate on")
        grid, name, source = loaded.grid, loaded.name, loaded.source
        traj = match_trajectory(options.trajectory, scans)
    cal = calibrate_scans(
        scans, grid, traj, base, beam_step=options.beam_step, scan_step=options.scan_step,
        max_readings=options.max_readings, fit_motion=options.fit_motion,
        motion_floor=options.motion_floor, apply_motion=options.apply_motion, progress=progress,
    )  # fmt: skip
    if not cal.beam.converged:
        warnings.append(f"EM stopped after {cal.beam.iterations} iterations without converging")
    if options.fit_motion and cal.motion is None:
        warnings.append("too few motion segments (< 10) to fit the odometry alphas")
    outcome = CalibrationOutcome(name, source, traj, cal, grid, scans, warnings=warnings)
    if options.output is not None:
        with atomic_path(options.output) as tmp_path:
            tmp_path.write_text(config_text(outcome), encoding="utf-8")
        outcome.outputs["config"] = options.output
    if options.plots_dir is not None:
        from pipeline.calibrate_plots import write_calibration_plots

        for key, path in write_calibration_plots(outcome, options.plots_dir, options.z_stars_m):
            outcome.outputs[key] = path
    if options.recording is not None:
        from recordings.calibration import write_calibration_recording

        write_calibration_recording(options.recording, outcome_view(outcome, options.z_stars_m))
        outcome.outputs["recording"] = options.recording
    outcome.seconds = time.perf_counter() - start
    return outcome


def model_slices(
    params: BeamIntrinsics, readings: BeamReadings | None, z_stars_m: tuple[float, ...],
    range_max_m: float | None = None,
) -> list[ModelSlice]:  # fmt: skip
    """Return p(z | z*) of ``params`` for each z* with the readings near it (none: the model)."""
    zmax = readings.range_max_m if readings is not None else range_max_m
    if zmax is None:
        raise ValueError("range_max_m is needed without readings")
    grid = np.arange(0.0, zmax, GRID_STEP_M)
    return [
        model_slice(
            params, zmax, z, grid, readings.z_m if readings is not None else None,
            readings.zstar_m if readings is not None else None, max_average=100,
        )
        for z in z_stars_m
    ]


def outcome_view(outcome: CalibrationOutcome, z_stars_m: tuple[float, ...]) -> CalibrationView:
    """Return what the calibration recording shows for an outcome."""
    cal = outcome.calibration
    before = BeamIntrinsics.from_beam_params(cal.before.beam)
    return CalibrationView(
        title=f"mcl calibrate {outcome.log_name}",
        learned=model_slices(cal.beam.params, cal.readings, z_stars_m),
        before=model_slices(before, cal.readings, z_stars_m),
        log_likelihood_per_reading=cal.beam.log_likelihood / max(cal.beam.n_measurements, 1),
        markdown=summary_markdown(outcome),
    )


def summary_markdown(outcome: CalibrationOutcome) -> str:
    """Return the calibration summary as markdown (the recording's text panel)."""
    cal = outcome.calibration
    lines = [
        f"# Calibration of {outcome.log_name}",
        "",
        f"Poses: {outcome.trajectory.source}. Readings: {len(cal.readings)} of "
        f"{cal.n_scans_used} scans ({cal.beam.n_max_readings} at max range). EM: "
        f"{cal.beam.iterations} iterations (Thrun et al. 2005, Table 6.2).",
        "",
        "| parameter | unit | before | after |",
        "| --- | --- | ---: | ---: |",
    ]
    for r in parameter_rows(cal.before, cal.learned):
        lines.append(f"| [{r.section}] {r.name} | {r.unit} | {r.before:.5g} | {r.after:.5g} |")
    return "\n".join(lines) + "\n"
