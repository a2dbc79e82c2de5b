"""CLI commands: simulate-landmarks, run-landmarks (the landmark scenario).

``mcl simulate-landmarks -o scenario.mcap`` writes the seed's 10 m x 10 m landmark scenario as a
ROS 2 MCAP (and optionally its landmark map file); ``mcl run-landmarks scenario.mcap`` localizes
it with every landmark setting as a flag (``mcl run scenario.mcap`` runs it with the defaults).
"""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from pipeline.cli.common import ProgressOption, guard
from pipeline.cli.defaults import FieldDefault, FlagDefault

__all__ = ["register", "run_landmarks_cmd", "simulate_landmarks_cmd"]

_SCENARIO = "mcl.sim.landmarks:LandmarkScenarioParams"
_CONFIG = "mcl.landmarks.filter:LandmarkConfig"
_RUN = "pipeline.landmark_run:LandmarkRunOptions"


def simulate_landmarks_cmd(
    *,
    output: Annotated[Path, typer.Option("-o", "--output", help="Output scenario .mcap.")],
    seed: Annotated[int, typer.Option("--seed", help="Random seed of the simulation.")] = 0,
    steps: Annotated[
        int,
        typer.Option(
            "--steps",
            help="Measurement steps.",
            default_factory=FieldDefault(f"{_SCENARIO}.n_steps"),
        ),
    ],
    landmarks: Annotated[
        int,
        typer.Option(
            "--landmarks",
            help="Number of landmarks (1..8).",
            default_factory=FieldDefault(f"{_SCENARIO}.n_landmarks"),
        ),
    ],
    sigma_range_m: Annotated[
        float,
        typer.Option(
            "--sigma-range-m",
            help="Range noise std (m).",
            default_factory=FieldDefault(f"{_SCENARIO}.sigma_range_m"),
        ),
    ],
    bearing: Annotated[
        bool,
        typer.Option(
            "--bearing/--no-bearing",
            help="Also measure bearings.",
            default_factory=FieldDefault(f"{_SCENARIO}.with_bearing"),
            show_default=FlagDefault(f"{_SCENARIO}.with_bearing", "bearing"),
        ),
    ],
    sigma_bearing_rad: Annotated[
        float,
        typer.Option(
            "--sigma-bearing-rad",
            help="Bearing noise std (rad).",
            default_factory=FieldDefault(f"{_SCENARIO}.sigma_bearing_rad"),
        ),
    ],
    step_m: Annotated[
        float,
        typer.Option(
            "--step-m",
            help="Commanded forward motion per step (m).",
            default_factory=FieldDefault(f"{_SCENARIO}.step_m"),
        ),
    ],
    max_range_m: Annotated[
        float | None,
        typer.Option(
            "--max-range-m",
            help="Landmarks beyond this are not seen (m).",
            default_factory=FieldDefault(f"{_SCENARIO}.max_range_m"),
        ),
    ],
    map_out: Annotated[
        Path | None,
        typer.Option("--map-out", help="Also write the landmark map file (text format)."),
    ] = None,
) -> None:
    """Simulate the seed's landmark scenario (10 m x 10 m, range noise) and write an MCAP."""

    def go() -> None:
        from converters.errors import InputError
        from mcl.sim.landmarks import LandmarkScenarioParams
        from pipeline.simulate import simulate_landmark_log

        try:
            params = LandmarkScenarioParams(
                n_landmarks=landmarks, n_steps=steps, sigma_range_m=sigma_range_m,
                with_bearing=bearing, sigma_bearing_rad=sigma_bearing_rad, step_m=step_m,
                max_range_m=max_range_m,
            )  # fmt: skip
        except ValueError as exc:
            raise InputError("simulate-landmarks", str(exc)) from None
        typer.echo(simulate_landmark_log(params, seed, output, map_out))

    guard(go)


def run_landmarks_cmd(
    *,
    input: Annotated[Path, typer.Argument(help="Landmark MCAP (mcl simulate-landmarks).")],
    map_path: Annotated[
        Path | None,
        typer.Option("--map", help="Landmark map file to use instead of the MCAP's."),
    ] = None,
    output: Annotated[
        Path | None, typer.Option("-o", "--output", help="Recording .rrd (runs/<name>.rrd).")
    ] = None,
    particles: Annotated[
        int,
        typer.Option(
            "--particles",
            help="Particle count N.",
            default_factory=FieldDefault(f"{_CONFIG}.n_particles"),
        ),
    ],
    seed: Annotated[
        int,
        typer.Option(
            "--seed",
            help="Random seed of the filter.",
            default_factory=FieldDefault(f"{_RUN}.seed"),
        ),
    ],
    roughening: Annotated[
        bool,
        typer.Option(
            "--roughening/--no-roughening",
            help="Jitter after resampling.",
            default_factory=FieldDefault(f"{_CONFIG}.roughening.enabled"),
            show_default=FlagDefault(f"{_CONFIG}.roughening.enabled", "roughening"),
        ),
    ],
    tempering_ess_ratio: Annotated[
        float,
        typer.Option(
            "--tempering-ess-ratio",
            help="Adaptive tempering: a step may shrink the ESS by at most this factor "
            "(0: off, plain Bayes; --tempering-ess-ratio 0 --no-roughening is the seed's "
            "plain filter).",
            default_factory=FieldDefault(f"{_CONFIG}.adaptive_tempering_ess_ratio"),
        ),
    ],
    roughening_k: Annotated[
        float,
        typer.Option(
            "--roughening-k",
            help="Gordon's K (dimensionless).",
            default_factory=FieldDefault(f"{_CONFIG}.roughening.k"),
        ),
    ],
    sigma_range_m: Annotated[
        float,
        typer.Option(
            "--sigma-range-m",
            help="Sensor model range std (m).",
            default_factory=FieldDefault(f"{_CONFIG}.sensor.sigma_range_m"),
        ),
    ],
    bearing: Annotated[
        bool,
        typer.Option(
            "--bearing/--no-bearing",
            help="Use measured bearings if any.",
            default_factory=FieldDefault(f"{_CONFIG}.sensor.use_bearing"),
            show_default=FlagDefault(f"{_CONFIG}.sensor.use_bearing", "bearing"),
        ),
    ],
    trajectory: Annotated[
        Path | None, typer.Option("--trajectory", help="Write the estimate as TUM.")
    ] = None,
    summary_json: Annotated[
        Path | None, typer.Option("--summary-json", help="Write the run summary as JSON.")
    ] = None,
    initial_pose: Annotated[
        str | None,
        typer.Option("--initial-pose", metavar="X,Y,THETA", help="Tracking mode start."),
    ] = None,
    max_recorded_particles: Annotated[
        int,
        typer.Option(
            "--max-recorded-particles",
            help="Particles kept per step.",
            default_factory=FieldDefault(f"{_RUN}.max_recorded_particles"),
        ),
    ],
    no_recording: Annotated[
        bool, typer.Option("--no-recording", help="Do not write the recording.")
    ] = False,
    progress: ProgressOption = True,
) -> None:
    """Localize a landmark MCAP and write a Rerun recording (and optionally TUM, JSON)."""

    def go() -> None:
        from converters.errors import InputError
        from mcl.landmarks.filter import LandmarkConfig
        from mcl.resampling.roughening import RougheningParams
        from pipeline.cli.parsing import parse_pose
        from pipeline.landmark_run import LandmarkRunOptions, run_landmarks
        from pipeline.progress import console_progress

        if not input.is_file():
            raise InputError(input, "no such file")
        try:
            rough = RougheningParams(enabled=roughening, k=roughening_k)
        except ValueError as exc:
            raise InputError("--roughening-k", str(exc)) from None
        try:
            cfg = LandmarkConfig(
                roughening=rough,
                adaptive_tempering_ess_ratio=tempering_ess_ratio or None,
            )
        except ValueError as exc:
            raise InputError("--tempering-ess-ratio", str(exc)) from None
        options = LandmarkRunOptions(
            input=input, map_path=map_path, output=output, record=not no_recording,
            particles=particles, seed=seed, trajectory=trajectory,
            summary_json=summary_json, max_recorded_particles=max_recorded_particles,
            initial_pose=parse_pose(initial_pose) if initial_pose is not None else None,
            config=cfg,
            sigma_range_m=sigma_range_m, use_bearing=bearing,
        )  # fmt: skip
        with console_progress(progress) as bar:
            outcome = run_landmarks(options, bar)
        typer.echo(outcome.summary.line())

    guard(go)


def register(app: typer.Typer) -> None:
    """Add this module's commands to ``app``."""
    app.command("simulate-landmarks")(simulate_landmarks_cmd)
    app.command("run-landmarks")(run_landmarks_cmd)
