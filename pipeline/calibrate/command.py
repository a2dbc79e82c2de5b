"""``mcl calibrate``: the trajectory (a file, or ``mcl run``), the fit, and the outputs."""

from __future__ import annotations

import math
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from converters.atomic import StagedOutputs, check_output_paths
from converters.bag_assembly import BagOptions
from converters.errors import InputError
from mcl.config import FilterConfig
from mcl.types import OccupancyGrid, ScanSequence
from pipeline.calibrate.fit import Calibration, calibrate_scans
from pipeline.calibrate.readings import (
    DEFAULT_BEAM_STEP,
    DEFAULT_MAX_READINGS,
    Trajectory,
    match_trajectory,
)
from pipeline.calibrate.report import DEFAULT_Z_STARS_M, config_text, outcome_view
from pipeline.progress import Progress
from pipeline.run import DEFAULT_LOG, RunOutcome

__all__ = ["CalibrateOptions", "CalibrationOutcome", "calibrate"]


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
      finite cloud cannot follow (the base alphas are inflated on purpose).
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
    topics: BagOptions = field(default_factory=BagOptions)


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
                input=options.input, map_path=options.map_path, topics=options.topics,
                record=False, config=base,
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
    from pipeline.inputs import load_input

    start = time.perf_counter()
    targets = {"config": options.output, "recording": options.recording}
    wanted = {k: p for k, p in targets.items() if p is not None}
    flags = {"config": "-o", "recording": "--recording"}
    if (
        options.plots_dir is not None
        and options.plots_dir.exists()
        and not options.plots_dir.is_dir()
    ):
        raise InputError(options.plots_dir, "--plots: is a file, not a folder")
    plot_keys: list[str] = []
    if options.plots_dir is not None:
        from pipeline.calibrate.plots import calibration_plot_files

        for key, name in calibration_plot_files(options.z_stars_m).items():
            wanted[key] = options.plots_dir / name
            flags[key] = f"--plots ({name})"
            plot_keys.append(key)
    inputs = (options.trajectory, options.map_path, Path(options.input))
    check_output_paths({flags[k]: p for k, p in wanted.items()}, inputs)
    base = options.config if options.config is not None else load_config(options.config_path)
    warnings: list[str] = []
    if options.trajectory is None:
        run_outcome, traj, warnings = _trajectory_from_runs(options, base, progress)
        run_input = run_outcome.input
        scans, grid = run_input.scans, run_input.grid
        name, source = run_input.name, run_input.source
    else:
        with tempfile.TemporaryDirectory(prefix="mcl-calibrate-") as tmp:
            loaded = load_input(options.input, options.map_path, Path(tmp), options.topics)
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
    with StagedOutputs(wanted) as staged:  # every output replaces its target last, all at once
        if options.output is not None:
            staged.temp("config").write_text(config_text(outcome), encoding="utf-8")
        if options.recording is not None:
            from recordings.calibration import write_calibration_recording

            view = outcome_view(outcome, options.z_stars_m)
            write_calibration_recording(staged.temp("recording"), view)
        if plot_keys:
            from pipeline.calibrate.plots import write_calibration_plots

            temps = {k: staged.temp(k) for k in plot_keys}
            write_calibration_plots(outcome, temps, options.z_stars_m)
        outcome.outputs.update(staged.commit())
    outcome.seconds = time.perf_counter() - start
    return outcome
