"""The thin typer CLI `mcl`: parse flags, import lazily, print known errors as one line."""

from __future__ import annotations

import os
from collections.abc import Callable
from pathlib import Path
from typing import Annotated, TypeVar

import typer

app = typer.Typer(
    name="mcl",
    help="Monte Carlo localization for course logs and ROS 2 MCAP: convert, run, inspect.",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
)

T = TypeVar("T")


def _fail(message: str) -> None:
    """Print one error line to stderr and exit 1."""
    typer.echo(f"error: {message}", err=True)
    raise typer.Exit(code=1)


def _guard(fn: Callable[[], T]) -> T:
    """Run ``fn``; turn known input errors into one line on stderr and exit status 1."""
    from converters.errors import InputError

    try:
        return fn()
    except InputError as exc:
        _fail(str(exc))
    except FileNotFoundError as exc:
        _fail(f"{exc.filename}: no such file")
    except KeyboardInterrupt:
        _fail("interrupted")
    raise AssertionError("unreachable")


@app.command()
def convert(
    log: Annotated[
        str, typer.Argument(help="Course log file (.log or .log.gz) or bundled log name.")
    ],
    map_path: Annotated[
        Path | None,
        typer.Option(
            "--map", help="Map: bee-map .dat[.gz] or ROS map.yaml (default: bundled Wean)."
        ),
    ] = None,
    output: Annotated[
        Path | None, typer.Option("-o", "--output", help="Output .mcap (default: runs/<log>.mcap).")
    ] = None,
    skip_bad_lines: Annotated[
        bool, typer.Option("--skip-bad-lines", help="Skip malformed lines and count them.")
    ] = False,
) -> None:
    """Convert a course log and its map to a ROS 2 MCAP (LaserScan, Odometry, TF, OccupancyGrid)."""

    def go() -> None:
        from converters.convert import convert_log
        from pipeline.inputs import default_output, resolve_log_and_map

        log_path, map_file = resolve_log_and_map(log, map_path)
        out = output if output is not None else default_output(log_path, ".mcap")
        report = convert_log(log_path, map_file, out, skip_bad_lines=skip_bad_lines)
        typer.echo(report.summary())

    _guard(go)


@app.command()
def run(
    log: Annotated[
        str,
        typer.Argument(
            help="Bundled log name (robotdata1..5), course log (.log/.log.gz, converted to MCAP "
            "on the way) or ROS 2 MCAP.",
        ),
    ] = "robotdata1",
    map_path: Annotated[
        Path | None,
        typer.Option(
            "--map",
            help="Map (bee-map .dat[.gz] or ROS map.yaml); default: the MCAP's /map, or the "
            "bundled Wean map for course logs.",
        ),
    ] = None,
    output: Annotated[
        Path | None,
        typer.Option("-o", "--output", help="Recording .rrd (default: runs/<log>.rrd)."),
    ] = None,
    particles: Annotated[
        int | None, typer.Option("--particles", help="Particle count (overrides the config).")
    ] = None,
    seed: Annotated[
        int, typer.Option("--seed", help="Random seed (fully determines the run).")
    ] = 0,
    config: Annotated[
        Path | None,
        typer.Option(
            "--config", help="Filter parameters (TOML; see `mcl config show` for every key)."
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
        ),
    ] = 2000,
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
    scan_topic: Annotated[
        str, typer.Option("--scan-topic", help="LaserScan topic of an input MCAP.")
    ] = "/scan",
    odom_topic: Annotated[
        str, typer.Option("--odom-topic", help="Odometry topic of an input MCAP.")
    ] = "/odom",
    estimate: Annotated[
        str,
        typer.Option(
            "--estimate",
            metavar="smoothed|online",
            help="The estimate the outputs and the verdict use: 'smoothed' (offline: the most "
            "likely ancestral path of a final hypothesis, no basin flips) or 'online' (the "
            "filter's heaviest cluster at each scan).",
        ),
    ] = "smoothed",
    require_localized: Annotated[
        bool,
        typer.Option(
            "--require-localized",
            help="Exit with status 3 if the run did not localize (for CI).",
        ),
    ] = False,
    progress: Annotated[
        bool, typer.Option("--progress/--no-progress", help="Progress bar on stderr.")
    ] = True,
) -> None:
    """Localize a log with MCL and write a Rerun recording (and optionally TUM, MCAP, JSON).

    Exit status: 0 done, 1 bad input (one line on stderr), 3 not localized (--require-localized).
    """

    def go() -> bool:
        from pipeline.landmark_run import is_landmark_input, run_from_cli

        if is_landmark_input(log):  # a landmark MCAP (mcl simulate-landmarks): issue 8
            return run_from_cli(
                log, map_path=map_path, config=config, output=output, particles=particles,
                seed=seed, trajectory=trajectory, summary_json=summary_json,
                record=not no_recording, max_recorded_particles=max_recorded_particles,
                initial_pose=initial_pose, progress=progress,
            )  # fmt: skip
        from pipeline.run import (
            RunOptions,
            console_progress,
            parse_estimate,
            parse_pose,
            parse_scan_range,
        )
        from pipeline.run import run as run_mcl

        options = RunOptions(
            input=log,
            map_path=map_path,
            scan_topic=scan_topic,
            odom_topic=odom_topic,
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
            initial_pose=parse_pose(initial_pose) if initial_pose is not None else None,
            scans=parse_scan_range(scans) if scans is not None else None,
            estimate=parse_estimate(estimate),
        )
        with console_progress(progress) as report:
            outcome = run_mcl(options, report)
        typer.echo(outcome.summary_line())
        return bool(outcome.summary["localized"])

    localized = _guard(go)
    if require_localized and not localized:
        typer.echo("error: the run did not localize", err=True)
        raise typer.Exit(code=3)


config_app = typer.Typer(
    help="Filter configuration files: show or regenerate the shipped defaults.",
    no_args_is_help=True,
)
app.add_typer(config_app, name="config")


@config_app.command("show")
def config_show(
    config: Annotated[
        Path | None,
        typer.Option("--config", help="Show this file's effective configuration instead."),
    ] = None,
) -> None:
    """Print the shipped default configuration (every parameter, documented, with units)."""

    def go() -> None:
        from pipeline.config import DEFAULT_CONFIG_PATH, load_config, render_config

        if config is None:
            typer.echo(DEFAULT_CONFIG_PATH.read_text(encoding="utf-8"), nl=False)
        else:
            title = f"The effective configuration of {config} (defaults where it is silent)."
            typer.echo(render_config(load_config(config), title=title), nl=False)

    _guard(go)


@config_app.command("write-defaults")
def config_write_defaults(
    output: Annotated[
        Path | None,
        typer.Argument(help="Where to write (default: the shipped pipeline/default_config.toml)."),
    ] = None,
) -> None:
    """Regenerate the defaults file from the FilterConfig dataclass defaults."""

    def go() -> None:
        from pipeline.config import write_defaults

        typer.echo(f"wrote {write_defaults(output)}")

    _guard(go)


def _register_command_modules() -> None:
    """Add the commands that live in their own modules (each imports its work lazily)."""
    from pipeline import cli_batch, cli_calibrate, cli_landmarks, cli_sim

    for module in (cli_sim, cli_batch, cli_calibrate, cli_landmarks):
        module.register(app, guard=_guard)


_register_command_modules()


def main() -> None:
    """Entry point of the console script."""
    use_fast_threading_layer()
    app(prog_name="mcl")


def use_fast_threading_layer() -> None:
    """Prefer Numba's workqueue threading layer unless the user chose one.

    On 2 shared cores the OpenMP layer's spinning threads made whole runs 1.8x slower (see
    benchmarks/bench_filter.py --layer); results are bit-identical across layers.
    """
    os.environ.setdefault("NUMBA_THREADING_LAYER", "workqueue")


if __name__ == "__main__":  # pragma: no cover
    main()
