"""CLI commands: simulate, kidnap, evaluate (issue 5).

- ``mcl simulate``: a simulated course log with ground truth (``mcl.simulate``), so that the
  whole pipeline runs on it and ``mcl evaluate --truth`` can score the result.
- ``mcl kidnap``: cut a log's records in T0 <= t < T1 (``converters.kidnap``).
- ``mcl evaluate``: score a TUM trajectory against truth or, without truth, on its log
  (``pipeline.evaluate``).
"""

from __future__ import annotations

import json
import math
from collections.abc import Callable
from pathlib import Path
from typing import Annotated, Any

import typer


def default_truth_path(log_path: Path) -> Path:
    """Return ``<log stem>.tum`` beside the log (``sim.log`` / ``sim.log.gz`` -> ``sim.tum``)."""
    name = log_path.name.removesuffix(".gz").removesuffix(".log")
    return log_path.with_name(f"{name}.tum")


def _simulate(
    map_path: Path | None, seed: int, output: Path, truth: Path | None, duration_s: float,
    kidnap_at_s: float | None, dynamic: bool, sigma_m: float, p_short: float, p_max: float,
    p_rand: float, people_per_100m: float, odometry_noise: float, clearance_m: float,
    progress: bool,
) -> str:  # fmt: skip
    """Simulate, write the log and the truth; return the summary line."""
    import dataclasses

    import numpy as np

    from converters.bundled import bundled_map_path
    from converters.course_log_writer import simulation_records, write_course_log
    from converters.errors import InputError
    from converters.maps import read_map
    from mcl.simulate import (
        LaserParams,
        ObstacleParams,
        OdometryParams,
        RouteParams,
        SimulationParams,
        simulate,
    )
    from pipeline.run import console_progress
    from pipeline.trajectory import write_tum

    map_file = map_path if map_path is not None else bundled_map_path()
    if not map_file.is_file():
        raise InputError(map_file, "no such map file")
    truth_path = truth if truth is not None else default_truth_path(output)
    try:
        params = SimulationParams(
            duration_s=duration_s,
            kidnap_at_s=kidnap_at_s,
            route=dataclasses.replace(RouteParams(), clearance_m=clearance_m),
            odometry=OdometryParams().scaled(odometry_noise),
            laser=dataclasses.replace(
                LaserParams(), sigma_hit_m=sigma_m, p_short=p_short, p_max=p_max, p_rand=p_rand
            ),
            obstacles=dataclasses.replace(
                ObstacleParams(), enabled=dynamic, people_per_100m=people_per_100m
            ),
        )
    except ValueError as exc:
        raise InputError("options", str(exc)) from None
    grid = read_map(map_file)
    with console_progress(progress) as report:
        report("simulate", 0, 1)
        try:
            sim = simulate(grid, params, np.random.Generator(np.random.PCG64(seed)))
        except ValueError as exc:
            raise InputError(map_file, str(exc)) from None
        report("simulate", 1, 1)
        report("write", 0, 1)
        stats = write_course_log(output, simulation_records(sim))
        o = sim.odom_origin_in_map
        comments = {
            "source": "mcl simulate (ground truth: robot pose in the map frame at each scan)",
            "map": str(map_file),
            "seed": str(seed),
            "duration_s": f"{duration_s:g}",
            "noise_sigma_m": f"{sigma_m:g}",
            "dynamic_obstacles": f"{sim.n_people} people" if dynamic else "no",
            "odometry_origin_in_map": f"{o[0]:.4f} {o[1]:.4f} {o[2]:.5f}",
            "odometry_scale_error": f"{sim.scale_error:.5f}",
            "odometry_heading_bias_rad_per_m": f"{sim.heading_bias_rad_per_m:.6f}",
        }
        if sim.kidnap_t_ns is not None:
            comments["kidnap_at_s"] = f"{sim.kidnap_t_ns / 1e9:.6f}"
            comments["kidnap_jump_m"] = f"{sim.kidnap_jump_m:.3f}"
        write_tum(truth_path, sim.scan_t_ns, sim.truth_pose, comments)
        report("write", 1, 1)
    text = (
        f"{output.name}: {duration_s:g} s, {stats.n_laser} scans + {stats.n_odometry} odometry, "
        f"route {sim.route_length_m:.0f} m"
    )
    if dynamic:
        text += f", {sim.n_people} people"
    if sim.kidnap_t_ns is not None:
        text += f", kidnapped at {sim.kidnap_t_ns / 1e9:.2f} s ({sim.kidnap_jump_m:.1f} m)"
    return text + f" -> {output}, truth {truth_path}"


def register(app: typer.Typer, guard: Callable[[Callable[[], Any]], Any]) -> None:
    """Add this module's commands to ``app``; ``guard`` turns known errors into one line."""

    @app.command("simulate")
    def simulate_cmd(
        output: Annotated[
            Path, typer.Option("-o", "--output", help="Course log to write (.log, or .log.gz).")
        ],
        map_path: Annotated[
            Path | None,
            typer.Option("--map", help="Map (bee-map .dat[.gz] or ROS map.yaml; default Wean)."),
        ] = None,
        seed: Annotated[int, typer.Option("--seed", help="Random seed (fixes the log).")] = 0,
        truth: Annotated[
            Path | None,
            typer.Option("--truth", help="Ground truth TUM (default: <output stem>.tum)."),
        ] = None,
        duration: Annotated[
            float, typer.Option("--duration", help="Log length (s).", min=1.0)
        ] = 120.0,
        kidnap_at: Annotated[
            float | None,
            typer.Option(
                "--kidnap-at", help="Teleport the robot at this time (s), odometry unaware."
            ),
        ] = None,
        dynamic_obstacles: Annotated[
            bool,
            typer.Option("--dynamic-obstacles", help="Person-sized blobs walking the route."),
        ] = False,
        noise_sigma_m: Annotated[
            float, typer.Option("--noise-sigma-m", help="Laser hit noise std (m).")
        ] = 0.10,
        short_prob: Annotated[
            float, typer.Option("--short-prob", help="Probability of a short reading per beam.")
        ] = 0.05,
        max_prob: Annotated[
            float, typer.Option("--max-prob", help="Probability of a max-range failure.")
        ] = 0.02,
        rand_prob: Annotated[
            float, typer.Option("--rand-prob", help="Probability of a uniform random reading.")
        ] = 0.02,
        people_per_100m: Annotated[
            float,
            typer.Option("--people-per-100m", help="With --dynamic-obstacles: people density."),
        ] = 6.0,
        odometry_noise: Annotated[
            float,
            typer.Option(
                "--odometry-noise",
                help="Factor on every odometry noise and drift std (1 = default).",
            ),
        ] = 1.0,
        clearance_m: Annotated[
            float, typer.Option("--clearance-m", help="Route clearance from walls (m).")
        ] = 0.4,
        progress: Annotated[
            bool, typer.Option("--progress/--no-progress", help="Progress bar on stderr.")
        ] = True,
    ) -> None:
        """Simulate a robot in the map: a course log (odometry + laser) and its ground truth.

        The robot drives planned routes through free space (0.2-0.5 m/s) with drifting
        odometry in an offset odometry frame and beam-model laser noise; the truth TUM holds
        one map-frame pose per scan, in the frame of `mcl run --trajectory`.
        """

        def go() -> None:
            line = _simulate(
                map_path, seed, output, truth, duration, kidnap_at, dynamic_obstacles,
                noise_sigma_m, short_prob, max_prob, rand_prob, people_per_100m, odometry_noise,
                clearance_m, progress,
            )  # fmt: skip
            typer.echo(line)

        guard(go)

    @app.command("kidnap")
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

    @app.command("evaluate")
    def evaluate_cmd(
        estimate: Annotated[Path, typer.Argument(help="Estimated trajectory (TUM).")],
        truth: Annotated[
            Path | None, typer.Option("--truth", help="Ground truth trajectory (TUM).")
        ] = None,
        log: Annotated[
            str | None,
            typer.Option("--log", help="Without truth: the log (name, course log or MCAP)."),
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
            float, typer.Option("--pos-tol-m", help="Position tolerance (m).")
        ] = 0.5,
        heading_tol_deg: Annotated[
            float, typer.Option("--heading-tol-deg", help="Heading tolerance (deg).")
        ] = 10.0,
        share: Annotated[
            float, typer.Option("--share", help="Share of later poses within tolerance.")
        ] = 0.9,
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
            r = ev.evaluate_log(
                estimate, log, map_path=map_path, config_path=config, kidnap_at_s=kidnap_at
            )
            typer.echo(json.dumps(ev.log_json(r)) if as_json else ev.log_report(r))
            ok = r.metrics.localized and (r.metrics.relocalized is not False)
            return bool(ok)

        ok = guard(go)
        if require_success and not ok:
            typer.echo("error: the run did not succeed", err=True)
            raise typer.Exit(code=3)
