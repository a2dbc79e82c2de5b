"""``mcl simulate`` and ``mcl simulate-landmarks``: write simulated logs with their ground truth.

- ``simulate_log``: a course log of a robot driving the map (``mcl.sim.simulate``) and its
  truth TUM (one map-frame pose per scan, header comments with the seed, noise, drift and the
  kidnapping), so that the whole pipeline runs on it and ``mcl evaluate --truth`` scores it.
- ``simulate_landmark_log``: the seed's landmark scenario (``mcl.sim.landmarks``) as a ROS 2
  MCAP, and optionally its landmark map file.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from converters.atomic import StagedOutputs, check_output_paths
from converters.errors import InputError
from pipeline.progress import Progress

if TYPE_CHECKING:
    from mcl.sim.landmarks import LandmarkScenarioParams
    from mcl.sim.simulate import SimulatedLog, SimulationParams

__all__ = [
    "SimulateOutcome",
    "default_truth_path",
    "driven_length_m",
    "simulate_landmark_log",
    "simulate_log",
    "simulation_params",
]


def default_truth_path(log_path: Path) -> Path:
    """Return ``<log stem>.tum`` beside the log (``sim.log`` / ``sim.log.gz`` -> ``sim.tum``)."""
    name = log_path.name.removesuffix(".gz").removesuffix(".log")
    return log_path.with_name(f"{name}.tum")


def driven_length_m(sim: SimulatedLog) -> float:
    """Return the length of the truth path (m), without the teleport of a kidnapping."""
    steps = np.hypot(*np.diff(sim.truth_pose[:, :2], axis=0).T)
    if sim.kidnap_t_ns is not None:
        k = int(np.searchsorted(sim.scan_t_ns, sim.kidnap_t_ns))  # first scan at the new pose
        if 0 < k <= steps.shape[0]:
            steps[k - 1] = 0.0
    return float(steps.sum())


def simulation_params(
    *, duration_s: float, kidnap_at_s: float | None, dynamic: bool, sigma_m: float,
    p_short: float, p_max: float, p_rand: float, people_per_100m: float, odometry_noise: float,
    clearance_m: float,
) -> SimulationParams:  # fmt: skip
    """Return the defaults with the command's settings; raise InputError for bad ones."""
    from mcl.sim.laser import LaserParams
    from mcl.sim.obstacles import ObstacleParams
    from mcl.sim.odometry import OdometryParams
    from mcl.sim.routes import RouteParams
    from mcl.sim.simulate import SimulationParams

    try:
        return SimulationParams(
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


@dataclass(frozen=True)
class SimulateOutcome:
    """What ``simulate_log`` wrote: the log, the truth and the counts of the summary line."""

    output: Path
    truth: Path
    duration_s: float
    n_scans: int
    n_odometry: int
    driven_m: float
    n_people: int | None
    kidnap_at_s: float | None
    kidnap_jump_m: float

    def line(self) -> str:
        """Return the one-line human summary."""
        text = (
            f"{self.output.name}: {self.duration_s:g} s, {self.n_scans} scans + "
            f"{self.n_odometry} odometry, drove {self.driven_m:.1f} m"
        )
        if self.n_people is not None:
            text += f", {self.n_people} people"
        if self.kidnap_at_s is not None:
            text += f", kidnapped at {self.kidnap_at_s:.2f} s ({self.kidnap_jump_m:.1f} m)"
        return text + f" -> {self.output}, truth {self.truth}"


def simulate_log(
    params: SimulationParams, seed: int, output: Path, *, map_path: Path | None = None,
    truth: Path | None = None, progress: Progress | None = None,
) -> SimulateOutcome:  # fmt: skip
    """Simulate in the map (default: bundled Wean), write the course log and the truth TUM."""
    from converters.bundled import bundled_map_path
    from converters.course_log_writer import simulation_records, write_course_log
    from converters.maps import read_map
    from mcl.sim.simulate import simulate
    from pipeline.trajectory import write_tum

    report = progress if progress is not None else (lambda stage, done, total: None)
    map_file = map_path if map_path is not None else bundled_map_path()
    if not map_file.is_file():
        raise InputError(map_file, "no such map file")
    truth_path = truth if truth is not None else default_truth_path(output)
    if seed < 0:
        raise InputError("--seed", f"must be >= 0, got {seed}")
    check_output_paths({"-o": output, "--truth": truth_path}, (map_file,))
    grid = read_map(map_file)
    report("simulate", 0, 1)
    try:
        sim = simulate(grid, params, np.random.Generator(np.random.PCG64(seed)))
    except ValueError as exc:
        raise InputError(map_file, str(exc)) from None
    report("simulate", 1, 1)
    report("write_log", 0, 1)
    dynamic = params.obstacles.enabled
    o = sim.odom_origin_in_map
    comments = {
        "source": "mcl simulate (ground truth: robot pose in the map frame at each scan)",
        "map": str(map_file),
        "seed": str(seed),
        "duration_s": f"{params.duration_s:g}",
        "noise_sigma_m": f"{params.laser.sigma_hit_m:g}",
        "dynamic_obstacles": f"{sim.n_people} people" if dynamic else "no",
        "odometry_origin_in_map": f"{o[0]:.4f} {o[1]:.4f} {o[2]:.5f}",
        "odometry_scale_error": f"{sim.scale_error:.5f}",
        "odometry_heading_bias_rad_per_m": f"{sim.heading_bias_rad_per_m:.6f}",
    }
    if sim.kidnap_t_ns is not None:
        comments["kidnap_at_s"] = f"{sim.kidnap_t_ns / 1e9:.6f}"
        comments["kidnap_jump_m"] = f"{sim.kidnap_jump_m:.3f}"
    with StagedOutputs({"log": output, "truth": truth_path}) as staged:  # both, or neither
        stats = write_course_log(staged.temp("log"), simulation_records(sim))
        write_tum(staged.temp("truth"), sim.scan_t_ns, sim.truth_pose, comments)
        staged.commit()
    report("write_log", 1, 1)
    return SimulateOutcome(
        output=output, truth=truth_path, duration_s=params.duration_s, n_scans=stats.n_laser,
        n_odometry=stats.n_odometry, driven_m=driven_length_m(sim),
        n_people=sim.n_people if dynamic else None,
        kidnap_at_s=sim.kidnap_t_ns / 1e9 if sim.kidnap_t_ns is not None else None,
        kidnap_jump_m=sim.kidnap_jump_m,
    )  # fmt: skip


def simulate_landmark_log(
    params: LandmarkScenarioParams, seed: int, output: Path, map_out: Path | None = None
) -> str:
    """Simulate the landmark scenario, write its MCAP (and map file); return the summary line."""
    from converters.landmark_map import write_landmark_map
    from converters.landmark_mcap import write_landmark_mcap_file
    from mcl.sim.landmarks import simulate_landmarks

    sc = simulate_landmarks(params, np.random.Generator(np.random.PCG64(seed)))
    meta = {
        "generator": "mcl simulate-landmarks", "seed": str(seed), "steps": str(params.n_steps),
        "landmarks": str(params.n_landmarks), "sigma_range_m": str(params.sigma_range_m),
        "bearing": str(params.with_bearing), "sigma_bearing_rad": str(params.sigma_bearing_rad),
    }  # fmt: skip
    stats = write_landmark_mcap_file(output, sc.landmarks, sc.sequence, metadata=meta)
    text = f"wrote {output}: {stats.n_steps} steps, {stats.n_measurements} measurements"
    if map_out is not None:
        write_landmark_map(map_out, sc.landmarks, [f"mcl simulate-landmarks --seed {seed}"])
        text += f"; map {map_out}"
    return text
