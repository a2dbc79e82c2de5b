"""CLI commands: calibrate, plot-sensor-model."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from pipeline.cli.common import (
    BaseFrameOption,
    OdomFrameOption,
    OdomTopicOption,
    ProgressOption,
    ScanTopicOption,
    guard,
)
from pipeline.cli.defaults import FieldDefault

__all__ = ["calibrate", "plot_sensor_model", "register"]

_CAL = "pipeline.calibrate.command:CalibrateOptions"
DEFAULT_PLOT_RANGE_MAX_M = 81.91  # the Wean logs' laser (robotdata2..5)


def calibrate(
    *,
    log: Annotated[
        str,
        typer.Argument(
            help="ROS bag (rosbag2 folder, .db3, .mcap, ROS 1 .bag), bundled log name "
            "(robotdata1..5) or course log (.log/.log.gz)."
        ),
    ],
    output: Annotated[
        Path,
        typer.Option(
            "-o",
            "--output",
            help="Write the calibrated configuration here (TOML for `mcl run --config`).",
        ),
    ],
    trajectory: Annotated[
        Path | None,
        typer.Option(
            "--trajectory",
            help="Robot poses of the scans (TUM, matched by time; every matched pose is "
            "used, so cut a filter's unconverged start with --scans); default: run `mcl "
            "run` with the base config first and use its estimate on the converged scans.",
        ),
    ] = None,
    map_path: Annotated[
        Path | None,
        typer.Option(
            "--map",
            help="Map (bee-map .dat[.gz] or ROS map.yaml); default: the MCAP's /map or "
            "the bundled Wean map.",
        ),
    ] = None,
    config: Annotated[
        Path | None,
        typer.Option(
            "--config",
            help="Base configuration (TOML): EM starts from its beam model and the output "
            "is it with the learned values (default: the shipped defaults).",
        ),
    ] = None,
    plots: Annotated[
        Path | None,
        typer.Option(
            "--plots", help="Write PNG plots (p(z | z*) per z*, parameters) into this folder."
        ),
    ] = None,
    recording: Annotated[
        Path | None,
        typer.Option("--recording", help="Write the curves and histograms as a Rerun .rrd."),
    ] = None,
    z_star: Annotated[
        list[float] | None,
        typer.Option(
            "--z-star",
            help="Expected ranges (m) to plot/record (repeatable; default 1, 2, 5, 10, 20, 40).",
        ),
    ] = None,
    seed: Annotated[
        int,
        typer.Option(
            "--seed",
            help="First seed of the `mcl run` without --trajectory.",
            default_factory=FieldDefault(f"{_CAL}.seed"),
        ),
    ],
    tries: Annotated[
        int,
        typer.Option(
            "--tries",
            help="Seeds to try until a run localizes (no --trajectory).",
            default_factory=FieldDefault(f"{_CAL}.tries"),
        ),
    ],
    particles: Annotated[
        int | None, typer.Option("--particles", help="Particle count of those runs.")
    ] = None,
    scans: Annotated[
        str | None,
        typer.Option("--scans", metavar="START:STOP", help="Use a slice of the scans only."),
    ] = None,
    beam_step: Annotated[
        int,
        typer.Option(
            "--beam-step",
            help="Use every n-th beam of a scan.",
            default_factory=FieldDefault(f"{_CAL}.beam_step"),
        ),
    ],
    max_readings: Annotated[
        int,
        typer.Option(
            "--max-readings",
            help="Thin the scans so that at most this many readings are fit.",
            default_factory=FieldDefault(f"{_CAL}.max_readings"),
        ),
    ],
    no_motion: Annotated[
        bool, typer.Option("--no-motion", help="Do not fit the odometry alphas.")
    ] = False,
    apply_motion: Annotated[
        bool,
        typer.Option(
            "--apply-motion",
            help="Write the fitted odometry alphas into the config too (default: report "
            "them and keep the base config's, which a finite particle cloud needs).",
        ),
    ] = False,
    motion_floor: Annotated[
        bool,
        typer.Option(
            "--motion-floor",
            help="Let the alpha fit attribute a constant variance to the trajectory's own "
            "noise (reported, not written).",
        ),
    ] = False,
    scan_topic: ScanTopicOption = None,
    odom_topic: OdomTopicOption = None,
    odom_frame: OdomFrameOption = None,
    base_frame: BaseFrameOption = None,
    progress: ProgressOption = True,
) -> None:
    """Learn the beam model (EM, Thrun Table 6.2) and odometry alphas; write a config.

    Prints the parameters before and after. Exit status: 0 done, 1 bad input.
    """

    def go() -> None:
        from converters.bag_assembly import BagOptions
        from pipeline.calibrate.command import CalibrateOptions
        from pipeline.calibrate.command import calibrate as run_calibration
        from pipeline.calibrate.report import DEFAULT_Z_STARS_M, summary_text
        from pipeline.cli.parsing import parse_scan_range
        from pipeline.progress import console_progress

        options = CalibrateOptions(
            input=log, map_path=map_path, trajectory=trajectory, output=output,
            config_path=config, seed=seed, tries=tries, particles=particles,
            scans=parse_scan_range(scans) if scans is not None else None,
            beam_step=beam_step, max_readings=max_readings, fit_motion=not no_motion,
            motion_floor=motion_floor, apply_motion=apply_motion, plots_dir=plots,
            recording=recording,
            z_stars_m=tuple(z_star) if z_star else DEFAULT_Z_STARS_M,
            topics=BagOptions(scan_topic, odom_topic, odom_frame, base_frame),
        )  # fmt: skip
        with console_progress(progress) as bar:
            outcome = run_calibration(options, bar)
        typer.echo(summary_text(outcome))

    guard(go)


def plot_sensor_model(
    output: Annotated[Path, typer.Option("-o", "--output", help="PNG file to write.")],
    config: Annotated[
        Path | None,
        typer.Option("--config", help="Configuration (TOML) whose [beam] model to draw."),
    ] = None,
    z_star: Annotated[float, typer.Option("--z-star", help="Expected range z* (m).")] = 40.0,
    range_max: Annotated[
        float,
        typer.Option("--range-max", help="The laser's maximum range z_max (m)."),
    ] = DEFAULT_PLOT_RANGE_MAX_M,
    compare_defaults: Annotated[
        bool,
        typer.Option(
            "--compare-defaults/--no-compare-defaults",
            help="Also draw the shipped default model (dashed).",
        ),
    ] = True,
) -> None:
    """Draw p(z | z*) of a config's beam model and its four components (PNG)."""

    def go() -> None:
        from pipeline.calibrate.plots import plot_config_sensor_model

        plot_config_sensor_model(config, output, z_star, range_max, compare_defaults)
        typer.echo(f"wrote {output}")

    guard(go)


def register(app: typer.Typer) -> None:
    """Add this module's commands to ``app``."""
    app.command()(calibrate)
    app.command("plot-sensor-model")(plot_sensor_model)
