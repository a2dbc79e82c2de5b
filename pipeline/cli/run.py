"""CLI commands: convert, run."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from pipeline.cli.common import (
    EXIT_NOT_LOCALIZED,
    BaseFrameOption,
    OdomFrameOption,
    OdomTopicOption,
    ProgressOption,
    ScanTopicOption,
    fail,
    guard,
)
from pipeline.cli.defaults import FieldDefault

__all__ = ["convert", "register", "run"]

_RUN = "pipeline.run:RunOptions"


def convert(
    log: Annotated[
        str,
        typer.Argument(
            help="Course log (.log or .log.gz), bundled log name, or ROS bag (rosbag2 folder, "
            ".db3, .mcap, ROS 1 .bag)."
        ),
    ],
    map_path: Annotated[
        Path | None,
        typer.Option(
            "--map",
            help="Map: bee-map .dat[.gz] or ROS map.yaml (default: a bag's /map, or the "
            "bundled Wean map for course logs).",
        ),
    ] = None,
    output: Annotated[
        Path | None, typer.Option("-o", "--output", help="Output .mcap (default: runs/<log>.mcap).")
    ] = None,
    skip_bad_lines: Annotated[
        bool,
        typer.Option("--skip-bad-lines", help="Course logs: skip malformed lines and count them."),
    ] = False,
    scan_topic: ScanTopicOption = None,
    odom_topic: OdomTopicOption = None,
    odom_frame: OdomFrameOption = None,
    base_frame: BaseFrameOption = None,
) -> None:
    """Convert a course log or a ROS bag, and its map, to the filter's ROS 2 MCAP.

    The MCAP holds LaserScan, Odometry, TF and OccupancyGrid messages. Exit status: 0 done,
    1 bad input.
    """

    def go() -> None:
        from converters.bag_assembly import BagOptions
        from converters.convert import convert_bag, convert_log
        from converters.errors import InputError
        from pipeline.inputs import (
            check_no_bag_options,
            default_output,
            input_kind,
            resolve_log_and_map,
        )

        path = Path(log)
        if path.exists() and input_kind(path) != "course_log":
            if map_path is not None and not map_path.is_file():
                raise InputError(map_path, "no such map file")
            if skip_bad_lines:
                raise InputError("--skip-bad-lines", "applies to course logs only, not to bags")
            out = output if output is not None else default_output(path, ".mcap")
            topics = BagOptions(scan_topic, odom_topic, odom_frame, base_frame)
            report = convert_bag(path, map_path, out, topics)
            for line in report.warnings:
                typer.echo(f"warning: {line}", err=True)
            typer.echo(report.summary())
            return
        check_no_bag_options(BagOptions(scan_topic, odom_topic, odom_frame, base_frame))
        log_path, map_file = resolve_log_and_map(log, map_path)
        out = output if output is not None else default_output(log_path, ".mcap")
        report = convert_log(log_path, map_file, out, skip_bad_lines=skip_bad_lines)
        typer.echo(report.summary())

    guard(go)


def run(
    *,
    log: Annotated[
        str,
        typer.Argument(
            help="ROS bag (rosbag2 folder, .db3, .mcap, ROS 1 .bag; or a landmark MCAP), "
            "bundled log name (robotdata1..5) or course log (.log/.log.gz).",
            default_factory=FieldDefault(f"{_RUN}.input"),
        ),
    ],
    map_path: Annotated[
        Path | None,
        typer.Option(
            "--map",
            help="Map (ROS map.yaml or bee-map .dat[.gz]); default: the bag's /map, or the "
            "bundled Wean map for course logs.",
        ),
    ] = None,
    output: Annotated[
        Path | None,
        typer.Option("-o", "--output", help="Recording .rrd (default: runs/<log>.rrd)."),
    ] = None,
    particles: Annotated[
        int | None,
        typer.Option(
            "--particles",
            help="Particle count (overrides the config's n_particles).",
            default_factory=FieldDefault(
                "mcl.config:FilterConfig.n_particles", use=False, note="the config's; shipped: "
            ),
        ),
    ],
    seed: Annotated[
        int,
        typer.Option(
            "--seed",
            help="Random seed (fully determines the run).",
            default_factory=FieldDefault(f"{_RUN}.seed"),
        ),
    ],
    config: Annotated[
        Path | None,
        typer.Option(
            "--config",
            help="Filter parameters: a TOML file or a preset name (kidnap); see `mcl config "
            "show` for every key.",
        ),
    ] = None,
    trajectory: Annotated[
        Path | None,
        typer.Option(
            "--trajectory", help="Write the estimate per scan as TUM (t x y z qx qy qz qw)."
        ),
    ] = None,
    mcap_out: Annotated[
        Path | None,
        typer.Option(
            "--mcap-out",
            help="Write the input topics plus /amcl_pose and /particle_cloud (AMCL-style) as MCAP.",
        ),
    ] = None,
    summary_json: Annotated[
        Path | None,
        typer.Option("--summary-json", help="Write the run summary (incl. `localized`) as JSON."),
    ] = None,
    max_recorded_particles: Annotated[
        int,
        typer.Option(
            "--max-recorded-particles",
            help="Particles kept per step in the recording and /particle_cloud (the estimate "
            "always uses all).",
            default_factory=FieldDefault(f"{_RUN}.max_recorded_particles"),
        ),
    ],
    no_recording: Annotated[
        bool, typer.Option("--no-recording", help="Do not write the Rerun recording.")
    ] = False,
    expected_ranges: Annotated[
        bool,
        typer.Option("--expected-ranges", help="Also record the ray-cast expected end points."),
    ] = False,
    initial_pose: Annotated[
        str | None,
        typer.Option(
            "--initial-pose",
            metavar="X,Y,THETA",
            help="Tracking mode: start from this pose (m, m, rad in the map frame) instead of "
            "global initialization.",
        ),
    ] = None,
    scans: Annotated[
        str | None,
        typer.Option("--scans", metavar="START:STOP", help="Run on a slice of the scans only."),
    ] = None,
    scan_topic: ScanTopicOption = None,
    odom_topic: OdomTopicOption = None,
    odom_frame: OdomFrameOption = None,
    base_frame: BaseFrameOption = None,
    estimate: Annotated[
        str,
        typer.Option(
            "--estimate",
            metavar="smoothed|online",
            help="The estimate the outputs and the verdict use: 'smoothed' (offline: the most "
            "likely ancestral path of a final hypothesis, no basin flips) or 'online' (the "
            "filter's heaviest cluster at each scan).",
            default_factory=FieldDefault(f"{_RUN}.estimate"),
        ),
    ],
    spawn: Annotated[
        bool,
        typer.Option(
            "--spawn",
            help="Open a Rerun viewer and stream the run to it while it is processed (the "
            "offline path is added when the run ends; the .rrd is still written).",
        ),
    ] = False,
    connect: Annotated[
        str | None,
        typer.Option(
            "--connect",
            metavar="URL",
            help="Stream the run to a running Rerun viewer, e.g. "
            "rerun+http://127.0.0.1:9876/proxy (as --spawn).",
        ),
    ] = None,
    require_localized: Annotated[
        bool,
        typer.Option(
            "--require-localized",
            help="Exit with status 3 if the run did not localize (for CI).",
        ),
    ] = False,
    progress: ProgressOption = True,
) -> None:
    """Localize a log with MCL and write a Rerun recording (and optionally TUM, MCAP, JSON).

    Exit status: 0 done, 1 bad input (one line on stderr), 3 not localized (--require-localized).
    """

    def go() -> bool:
        from pipeline.cli.parsing import parse_estimate, parse_pose, parse_scan_range
        from pipeline.landmark_run import is_landmark_input
        from pipeline.progress import console_progress

        pose = parse_pose(initial_pose) if initial_pose is not None else None
        live = _live_target(spawn, connect, record=not no_recording)
        if is_landmark_input(log):  # a landmark MCAP (mcl simulate-landmarks)
            _refuse_laser_only_flags(
                {
                    "--mcap-out": mcap_out is not None, "--scans": scans is not None,
                    "--expected-ranges": expected_ranges, "--spawn/--connect": live is not None,
                    "--estimate": estimate != FieldDefault(f"{_RUN}.estimate")(),
                    "--scan-topic": scan_topic is not None,
                    "--odom-topic": odom_topic is not None,
                    "--odom-frame": odom_frame is not None,
                    "--base-frame": base_frame is not None,
                }
            )  # fmt: skip
            return _run_landmarks(
                Path(log), map_path=map_path, config=config, output=output, particles=particles,
                seed=seed, trajectory=trajectory, summary_json=summary_json,
                record=not no_recording, max_recorded_particles=max_recorded_particles,
                initial_pose=pose, progress=progress,
            )  # fmt: skip
        from converters.bag_assembly import BagOptions
        from pipeline.run import RunOptions
        from pipeline.run import run as run_mcl

        options = RunOptions(
            input=log,
            map_path=map_path,
            topics=BagOptions(scan_topic, odom_topic, odom_frame, base_frame),
            output=output,
            record=not no_recording,
            config_path=config,
            particles=particles,
            seed=seed,
            trajectory=trajectory,
            mcap_out=mcap_out,
            summary_json=summary_json,
            max_recorded_particles=max_recorded_particles,
            expected_ranges=expected_ranges,
            initial_pose=pose,
            scans=parse_scan_range(scans) if scans is not None else None,
            estimate=parse_estimate(estimate),
            live=live,
        )
        with console_progress(progress) as report:
            outcome = run_mcl(options, report)
        for line in outcome.summary["warnings"]:
            typer.echo(f"warning: {line}", err=True)
        typer.echo(outcome.summary_line())
        return bool(outcome.summary["localized"])

    localized = guard(go)
    if require_localized and not localized:
        fail("the run did not localize", EXIT_NOT_LOCALIZED)


_LIVE_SCHEMES = ("rerun://", "rerun+http://", "rerun+https://")


def _live_target(spawn: bool, connect: str | None, *, record: bool) -> str | None:
    """Return the live stream's target ("spawn", a viewer URL or None); refuse bad usage."""
    from converters.errors import InputError

    if spawn and connect is not None:
        raise InputError("--spawn/--connect", "give one of them, not both")
    if connect is not None and not connect.startswith(_LIVE_SCHEMES):
        raise InputError(
            "--connect", f"{connect!r} is not a viewer URL (e.g. rerun+http://127.0.0.1:9876/proxy)"
        )
    live = "spawn" if spawn else connect
    if live is not None and not record:
        raise InputError("--spawn/--connect", "streams the run's recording: drop --no-recording")
    return live


def _refuse_laser_only_flags(given: dict[str, bool]) -> None:
    """Raise InputError naming the first laser-only flag given for a landmark MCAP."""
    from converters.errors import InputError

    for flag, used in given.items():
        if used:
            raise InputError(
                flag, "does not apply to a landmark MCAP (see mcl run-landmarks --help)"
            )


def _run_landmarks(
    path: Path, *, map_path: Path | None, config: Path | None, output: Path | None,
    particles: int | None, seed: int, trajectory: Path | None, summary_json: Path | None,
    record: bool, max_recorded_particles: int, initial_pose: tuple[float, float, float] | None,
    progress: bool,
) -> bool:  # fmt: skip
    """Run ``mcl run`` on a landmark MCAP: print the summary line, return ``localized``."""
    from converters.errors import InputError
    from pipeline.landmark_run import LandmarkRunOptions, run_landmarks
    from pipeline.progress import console_progress

    if config is not None:
        raise InputError("--config", "laser filter settings do not apply to a landmark MCAP "
                         "(see mcl run-landmarks --help)")  # fmt: skip
    options = LandmarkRunOptions(
        input=path, map_path=map_path, output=output, record=record, particles=particles,
        seed=seed, trajectory=trajectory, summary_json=summary_json,
        max_recorded_particles=max_recorded_particles, initial_pose=initial_pose,
    )  # fmt: skip
    with console_progress(progress) as report:
        outcome = run_landmarks(options, report)
    typer.echo(outcome.summary.line())
    return outcome.summary.localized


def register(app: typer.Typer) -> None:
    """Add this module's commands to ``app``."""
    app.command()(convert)
    app.command()(run)
