"""CLI commands: landmark scenario commands (issue 8).

- ``mcl simulate-landmarks -o scenario.mcap``: the seed's 10 m x 10 m landmark scenario as a
  ROS 2 MCAP (and optionally its landmark map file);
- ``mcl run-landmarks scenario.mcap``: localize it with every landmark setting as a flag
  (``mcl run scenario.mcap`` runs it with the defaults).
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Annotated, Any

import typer


def register(app: typer.Typer, guard: Callable[[Callable[[], Any]], Any]) -> None:
    """Add this module's commands to ``app``; ``guard`` turns known errors into one line."""

    @app.command("simulate-landmarks")
    def simulate_landmarks(
        output: Annotated[Path, typer.Option("-o", "--output", help="Output scenario .mcap.")],
        seed: Annotated[int, typer.Option("--seed", help="Random seed of the simulation.")] = 0,
        steps: Annotated[int, typer.Option("--steps", help="Measurement steps.")] = 200,
        landmarks: Annotated[
            int, typer.Option("--landmarks", help="Number of landmarks (1..8).")
        ] = 6,
        sigma_range_m: Annotated[
            float, typer.Option("--sigma-range-m", help="Range noise std (m).")
        ] = 0.1,
        bearing: Annotated[
            bool, typer.Option("--bearing/--no-bearing", help="Also measure bearings.")
        ] = False,
        sigma_bearing_rad: Annotated[
            float, typer.Option("--sigma-bearing-rad", help="Bearing noise std (rad).")
        ] = 0.05,
        step_m: Annotated[
            float, typer.Option("--step-m", help="Commanded forward motion per step (m).")
        ] = 0.15,
        max_range_m: Annotated[
            float | None,
            typer.Option("--max-range-m", help="Landmarks beyond this are not seen (m)."),
        ] = None,
        map_out: Annotated[
            Path | None,
            typer.Option("--map-out", help="Also write the landmark map file (text format)."),
        ] = None,
    ) -> None:
        """Simulate the seed's landmark scenario (10 m x 10 m, range noise) and write an MCAP."""

        def go() -> None:
            import numpy as np

            from converters.errors import InputError
            from converters.landmark_map import write_landmark_map
            from converters.landmark_mcap import write_landmark_mcap_file
            from mcl.landmark_sim import LandmarkScenarioParams, simulate_landmarks

            try:
                params = LandmarkScenarioParams(
                    n_landmarks=landmarks, n_steps=steps, sigma_range_m=sigma_range_m,
                    with_bearing=bearing, sigma_bearing_rad=sigma_bearing_rad, step_m=step_m,
                    max_range_m=max_range_m,
                )  # fmt: skip
            except ValueError as exc:
                raise InputError("simulate-landmarks", str(exc)) from None
            sc = simulate_landmarks(params, np.random.Generator(np.random.PCG64(seed)))
            meta = {
                "generator": "mcl simulate-landmarks", "seed": str(seed), "steps": str(steps),
                "landmarks": str(landmarks), "sigma_range_m": str(sigma_range_m),
                "bearing": str(bearing), "sigma_bearing_rad": str(sigma_bearing_rad),
            }  # fmt: skip
            stats = write_landmark_mcap_file(output, sc.landmarks, sc.sequence, metadata=meta)
            text = f"wrote {output}: {stats.n_steps} steps, {stats.n_measurements} measurements"
            if map_out is not None:
                write_landmark_map(map_out, sc.landmarks, [f"mcl simulate-landmarks --seed {seed}"])
                text += f"; map {map_out}"
            typer.echo(text)

        guard(go)

    @app.command("run-landmarks")
    def run_landmarks_cmd(
        input: Annotated[Path, typer.Argument(help="Landmark MCAP (mcl simulate-landmarks).")],
        map_path: Annotated[
            Path | None,
            typer.Option("--map", help="Landmark map file to use instead of the MCAP's."),
        ] = None,
        output: Annotated[
            Path | None, typer.Option("-o", "--output", help="Recording .rrd (runs/<name>.rrd).")
        ] = None,
        particles: Annotated[int, typer.Option("--particles", help="Particle count N.")] = 2000,
        seed: Annotated[int, typer.Option("--seed", help="Random seed of the filter.")] = 0,
        roughening: Annotated[
            bool,
            typer.Option("--roughening/--no-roughening", help="Jitter after resampling."),
        ] = True,
        tempering_ess_ratio: Annotated[
            float,
            typer.Option(
                "--tempering-ess-ratio",
                help="Adaptive tempering: a step may shrink the ESS by at most this factor "
                "(0: off, plain Bayes; --tempering-ess-ratio 0 --no-roughening is the seed's "
                "plain filter).",
            ),
        ] = 0.5,
        roughening_k: Annotated[
            float, typer.Option("--roughening-k", help="Gordon's K (dimensionless).")
        ] = 0.2,
        sigma_range_m: Annotated[
            float, typer.Option("--sigma-range-m", help="Sensor model range std (m).")
        ] = 0.1,
        bearing: Annotated[
            bool, typer.Option("--bearing/--no-bearing", help="Use measured bearings if any.")
        ] = True,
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
            int, typer.Option("--max-recorded-particles", help="Particles kept per step.")
        ] = 2000,
        no_recording: Annotated[
            bool, typer.Option("--no-recording", help="Do not write the recording.")
        ] = False,
        progress: Annotated[
            bool, typer.Option("--progress/--no-progress", help="Progress bar on stderr.")
        ] = True,
    ) -> None:
        """Localize a landmark MCAP and write a Rerun recording (and optionally TUM, JSON)."""

        def go() -> None:
            from converters.errors import InputError
            from mcl.landmarks import LandmarkConfig, RougheningParams
            from pipeline.landmark_run import LandmarkRunOptions, run_landmarks
            from pipeline.run import console_progress, parse_pose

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
            with console_progress(progress) as report:
                outcome = run_landmarks(options, report)
            typer.echo(outcome.summary.line())

        guard(go)
