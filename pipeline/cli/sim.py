"""CLI commands: simulate, kidnap, evaluate."""

from __future__ import annotations

import json
import math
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

__all__ = ["evaluate_cmd", "kidnap_cmd", "register", "simulate_cmd"]

_SIM = "mcl.sim.simulate:SimulationParams"
_BAG = "pipeline.simulate:simulate_bag"
# The names of mcl.sim.profiles.PROFILES (a test keeps them equal; importing it here would
# import numpy).
_PROFILE_NAMES = "turtlebot4, lidar270, flipped180"
# Options of the course-log simulation that a profile sets itself.
_COURSE_ONLY = (
    "kidnap_at", "dynamic_obstacles", "noise_sigma_m", "short_prob", "max_prob", "rand_prob",
    "people_per_100m", "odometry_noise", "clearance_m",
)  # fmt: skip
_EVALUATE = "pipeline.evaluate:evaluate_truth"


def _given(ctx: typer.Context, name: str) -> bool:
    """Return whether option ``name`` was given (on the command line or the environment)."""
    source = ctx.get_parameter_source(name)
    return source is not None and source.name not in ("DEFAULT", "DEFAULT_MAP")


def simulate_cmd(
    ctx: typer.Context,
    *,
    output: Annotated[
        Path,
        typer.Option(
            "-o",
            "--output",
            help="Course log to write (.log, or .log.gz); with --profile the rosbag2 folder "
            "OUT, beside it OUT.yaml + OUT.pgm (map) and OUT.tum (truth).",
        ),
    ],
    profile: Annotated[
        str | None,
        typer.Option(
            "--profile",
            metavar="NAME",
            help=f"Simulate a robot profile and write a ROS 2 bag: {_PROFILE_NAMES}.",
        ),
    ] = None,
    storage: Annotated[
        str,
        typer.Option(
            "--storage",
            help="With --profile: the bag's storage, sqlite3 or mcap.",
            default_factory=FieldDefault(f"{_BAG}(storage)"),
        ),
    ],
    map_path: Annotated[
        Path | None,
        typer.Option("--map", help="Map (bee-map .dat[.gz] or ROS map.yaml; default Wean)."),
    ] = None,
    resolution: Annotated[
        float | None,
        typer.Option(
            "--resolution",
            help="With --profile: the cell size (m) of the map it drives and writes.",
            default_factory=FieldDefault(
                "mcl.sim.profiles:RobotProfile.map_resolution_m",
                use=False,
                note="the profile's; e.g. ",
            ),
        ),
    ],
    seed: Annotated[int, typer.Option("--seed", help="Random seed (fixes the log).")] = 0,
    truth: Annotated[
        Path | None,
        typer.Option("--truth", help="Ground truth TUM (default: <output stem>.tum)."),
    ] = None,
    duration: Annotated[
        float | None,
        typer.Option(
            "--duration",
            help="Log length (s).",
            min=1.0,
            default_factory=FieldDefault(
                f"{_SIM}.duration_s", use=False, note="the profile's, else "
            ),
        ),
    ],
    kidnap_at: Annotated[
        float | None,
        typer.Option("--kidnap-at", help="Teleport the robot at this time (s), odometry unaware."),
    ] = None,
    dynamic_obstacles: Annotated[
        bool,
        typer.Option("--dynamic-obstacles", help="Person-sized blobs walking the route."),
    ] = False,
    noise_sigma_m: Annotated[
        float,
        typer.Option(
            "--noise-sigma-m",
            help="Laser hit noise std (m).",
            default_factory=FieldDefault(f"{_SIM}.laser.sigma_hit_m"),
        ),
    ],
    short_prob: Annotated[
        float,
        typer.Option(
            "--short-prob",
            help="Probability of a short reading per beam.",
            default_factory=FieldDefault(f"{_SIM}.laser.p_short"),
        ),
    ],
    max_prob: Annotated[
        float,
        typer.Option(
            "--max-prob",
            help="Probability of a max-range failure.",
            default_factory=FieldDefault(f"{_SIM}.laser.p_max"),
        ),
    ],
    rand_prob: Annotated[
        float,
        typer.Option(
            "--rand-prob",
            help="Probability of a uniform random reading.",
            default_factory=FieldDefault(f"{_SIM}.laser.p_rand"),
        ),
    ],
    people_per_100m: Annotated[
        float,
        typer.Option(
            "--people-per-100m",
            help="With --dynamic-obstacles: people density.",
            default_factory=FieldDefault(f"{_SIM}.obstacles.people_per_100m"),
        ),
    ],
    odometry_noise: Annotated[
        float,
        typer.Option(
            "--odometry-noise",
            help="Factor on every odometry noise and drift std (1 = the defaults).",
        ),
    ] = 1.0,
    clearance_m: Annotated[
        float,
        typer.Option(
            "--clearance-m",
            help="Route clearance from walls (m).",
            default_factory=FieldDefault(f"{_SIM}.route.clearance_m"),
        ),
    ],
    progress: ProgressOption = True,
) -> None:
    """Simulate a robot in the map: a course log (odometry + laser) and its ground truth.

    The robot drives planned routes through free space (0.2-0.5 m/s) with drifting
    odometry in an offset odometry frame and beam-model laser noise; the truth TUM holds
    one map-frame pose per scan, in the frame of `mcl run --trajectory`. With --profile, a
    robot unlike Wean's (its lidar, mount, odometry topics, stationary start) drives the map
    resampled to the profile's cell size and is written as a rosbag2 folder with a
    map_server map and the truth: `mcl run OUT --map OUT.yaml` runs on it.
    """

    def go() -> None:
        from pipeline.progress import console_progress

        if profile is not None:
            bag_go()
            return
        for name in ("storage", "resolution"):
            if _given(ctx, name):
                from converters.errors import InputError

                raise InputError(f"--{name}", "applies only with --profile (a bag)")
        from pipeline.simulate import simulate_log, simulation_params

        params = simulation_params(
            duration_s=duration, kidnap_at_s=kidnap_at, dynamic=dynamic_obstacles,
            sigma_m=noise_sigma_m, p_short=short_prob, p_max=max_prob, p_rand=rand_prob,
            people_per_100m=people_per_100m, odometry_noise=odometry_noise,
            clearance_m=clearance_m,
        )  # fmt: skip
        with console_progress(progress) as report:
            outcome = simulate_log(
                params, seed, output, map_path=map_path, truth=truth, progress=report
            )
        typer.echo(outcome.line())

    def bag_go() -> None:
        from converters.errors import InputError
        from pipeline.progress import console_progress
        from pipeline.simulate import simulate_bag

        for name in _COURSE_ONLY:
            if _given(ctx, name):
                flag = "--" + name.replace("_", "-")
                raise InputError("--profile", f"{flag} does not apply: the profile sets it")
        assert profile is not None
        with console_progress(progress) as report:
            outcome = simulate_bag(
                profile, seed, output, storage=storage, duration_s=duration, map_path=map_path,
                truth=truth, resolution_m=resolution, progress=report,
            )  # fmt: skip
        typer.echo(outcome.line())

    guard(go)


def kidnap_cmd(
    log: Annotated[str, typer.Argument(help="Course log (.log/.log.gz) or bundled log name.")],
    remove: Annotated[
        str,
        typer.Option("--remove", metavar="T0:T1", help="Remove records with T0 <= t < T1 (s)."),
    ],
    output: Annotated[Path, typer.Option("-o", "--output", help="Course log to write.")],
    odometry_unaware: Annotated[
        bool,
        typer.Option(
            "--odometry-unaware",
            help="Also move the odometry after the gap so that it does not jump.",
        ),
    ] = False,
) -> None:
    """Kidnap the robot of a course log: remove the records in an interval (it jumps)."""

    def go() -> None:
        from converters.bundled import resolve_log
        from converters.kidnap import kidnap_log, parse_interval

        t0, t1 = parse_interval(remove)
        report = kidnap_log(resolve_log(log), output, t0, t1, odometry_unaware=odometry_unaware)
        typer.echo(report.summary())

    guard(go)


def evaluate_cmd(
    *,
    estimate: Annotated[Path, typer.Argument(help="Estimated trajectory (TUM).")],
    truth: Annotated[
        Path | None, typer.Option("--truth", help="Ground truth trajectory (TUM).")
    ] = None,
    log: Annotated[
        str | None,
        typer.Option("--log", help="Without truth: the log (name, course log or ROS bag)."),
    ] = None,
    map_path: Annotated[
        Path | None, typer.Option("--map", help="With --log: the map (default as mcl run).")
    ] = None,
    config: Annotated[
        Path | None,
        typer.Option("--config", help="With --log: config for the agreement tolerance."),
    ] = None,
    kidnap_at: Annotated[
        float | None,
        typer.Option(
            "--kidnap-at",
            help="Kidnap time (s, the TUM clock); default: the truth file's comment.",
        ),
    ] = None,
    pos_tol_m: Annotated[
        float,
        typer.Option(
            "--pos-tol-m",
            help="Position tolerance (m).",
            default_factory=FieldDefault(f"{_EVALUATE}(pos_tol_m)"),
        ),
    ],
    heading_tol_deg: Annotated[
        float,
        typer.Option(
            "--heading-tol-deg",
            help="Heading tolerance (deg).",
            default_factory=FieldDefault(f"{_EVALUATE}(heading_tol_deg)"),
        ),
    ],
    share: Annotated[
        float,
        typer.Option(
            "--share",
            help="Share of later poses within tolerance.",
            default_factory=FieldDefault(f"{_EVALUATE}(share)"),
        ),
    ],
    scan_topic: ScanTopicOption = None,
    odom_topic: OdomTopicOption = None,
    odom_frame: OdomFrameOption = None,
    base_frame: BaseFrameOption = None,
    as_json: Annotated[bool, typer.Option("--json", help="Print JSON instead.")] = False,
    require_success: Annotated[
        bool,
        typer.Option(
            "--require-success",
            help="Exit 3 unless the run succeeded (--truth) or localized (--log).",
        ),
    ] = False,
) -> None:
    """Score a trajectory: against truth (errors, convergence, ATE, recovery) or on its log.

    Exit status: 0 done, 1 bad input, 3 not successful (with --require-success).
    """

    def go() -> bool:
        from converters.errors import InputError
        from pipeline import evaluate as ev

        if (truth is None) == (log is None):
            raise InputError("mcl evaluate", "give exactly one of --truth and --log")
        if kidnap_at is not None and not math.isfinite(kidnap_at):
            raise InputError("--kidnap-at", "must be finite")
        if truth is not None:
            t = ev.evaluate_truth(
                estimate, truth, kidnap_at_s=kidnap_at, pos_tol_m=pos_tol_m,
                heading_tol_deg=heading_tol_deg, share=share,
            )  # fmt: skip
            typer.echo(json.dumps(ev.truth_json(t)) if as_json else ev.truth_report(t))
            return t.metrics.success
        assert log is not None
        from converters.bag_assembly import BagOptions

        r = ev.evaluate_log(
            estimate, log, map_path=map_path, config_path=config, kidnap_at_s=kidnap_at,
            topics=BagOptions(scan_topic, odom_topic, odom_frame, base_frame),
        )  # fmt: skip
        typer.echo(json.dumps(ev.log_json(r)) if as_json else ev.log_report(r))
        return bool(r.metrics.localized and (r.metrics.relocalized is not False))

    ok = guard(go)
    if require_success and not ok:
        typer.echo("error: the run did not succeed", err=True)
        raise typer.Exit(code=3)


def register(app: typer.Typer) -> None:
    """Add this module's commands to ``app``."""
    app.command("simulate")(simulate_cmd)
    app.command("kidnap")(kidnap_cmd)
    app.command("evaluate")(evaluate_cmd)
