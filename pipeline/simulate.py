"""``mcl simulate`` and ``mcl simulate-landmarks``: write simulated logs with their ground truth.

- ``simulate_log``: a course log of a robot driving the map (``mcl.sim.simulate``) and its
  truth TUM (one map-frame pose per scan, header comments with the seed, noise, drift and the
  kidnapping), so that the whole pipeline runs on it and ``mcl evaluate --truth`` scores it.
- ``simulate_bag``: a robot profile (``mcl.sim.profiles``) driving the map resampled to the
  profile's cell size, written as a rosbag2 folder ``OUT/`` (sqlite3 or MCAP storage; see
  ``converters.bag_writer``) with its map_server map ``OUT.yaml`` + ``OUT.pgm`` (trinary, the
  profile's ``free_thresh``) and its truth ``OUT.tum`` (one map-frame base_link pose per scan,
  at the scan's header stamp), all staged and renamed into place together.
- ``simulate_landmark_log``: the seed's landmark scenario (``mcl.sim.landmarks``) as a ROS 2
  MCAP, and optionally its landmark map file.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from converters.atomic import StagedOutputs, check_output_paths
from converters.errors import InputError
from pipeline.progress import Progress

if TYPE_CHECKING:
    from converters.bag_writer import OdometrySeries, ScanSeries, StaticTransform
    from mcl.sim.landmarks import LandmarkScenarioParams
    from mcl.sim.profiles import RobotProfile
    from mcl.sim.simulate import SimulatedLog, SimulationParams

__all__ = [
    "BagOutcome",
    "SimulateOutcome",
    "bag_output_paths",
    "default_truth_path",
    "driven_length_m",
    "simulate_bag",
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
    *, duration_s: float | None, kidnap_at_s: float | None, dynamic: bool, sigma_m: float,
    p_short: float, p_max: float, p_rand: float, people_per_100m: float, odometry_noise: float,
    clearance_m: float,
) -> SimulationParams:  # fmt: skip
    """Return the defaults with the command's settings (None: the default duration); raise
    InputError for bad ones."""
    from mcl.sim.laser import LaserParams
    from mcl.sim.obstacles import ObstacleParams
    from mcl.sim.odometry import OdometryParams
    from mcl.sim.routes import RouteParams
    from mcl.sim.simulate import SimulationParams

    try:
        return SimulationParams(
            duration_s=SimulationParams().duration_s if duration_s is None else duration_s,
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


def bag_output_paths(output: Path, truth: Path | None = None) -> dict[str, Path]:
    """Return the outputs of ``simulate_bag``: the bag folder OUT, OUT.yaml, OUT.pgm, OUT.tum."""
    out = Path(output)
    return {
        "bag": out,
        "map": out.with_name(f"{out.name}.yaml"),
        "image": out.with_name(f"{out.name}.pgm"),
        "truth": truth if truth is not None else out.with_name(f"{out.name}.tum"),
    }


def _check_bag_target(path: Path) -> None:
    """Raise InputError unless ``path`` is free for a bag folder or is an earlier rosbag2 folder."""
    if path.name in ("", ".", ".."):
        raise InputError(path, "-o: not a folder name")
    if path.is_file():
        raise InputError(path, "-o: is a file; a bag is a folder (give a new name)")
    if path.is_dir() and any(path.iterdir()) and not (path / "metadata.yaml").is_file():
        raise InputError(path, "-o: a folder that is not a rosbag2 bag; refusing to replace it")


class _StagedTree:
    """Stage files and folders in hidden temporary folders beside their targets, all or nothing.

    ``temp(key)`` is a path with the target's own name inside the staging folder (so that a
    map YAML names its image by the final name); ``commit`` moves every staged entry onto its
    target (an earlier bag folder is replaced) with SIGINT and SIGTERM held; leaving the block
    removes the staging folders and what is left in them.
    """

    def __init__(self, targets: dict[str, Path]) -> None:
        import tempfile

        self.targets = {k: Path(v) for k, v in targets.items()}
        self._dirs: dict[Path, Path] = {}
        for target in self.targets.values():
            parent = target.resolve().parent
            if parent not in self._dirs:
                parent.mkdir(parents=True, exist_ok=True)
                self._dirs[parent] = Path(
                    tempfile.mkdtemp(prefix=f".{target.name}.", suffix=".tmp", dir=parent)
                )

    def temp(self, key: str) -> Path:
        """Return the staging path of output ``key`` (not created)."""
        target = self.targets[key]
        return self._dirs[target.resolve().parent] / target.name

    def commit(self) -> None:
        """Move every staged output onto its target (SIGINT/SIGTERM deferred meanwhile)."""
        import os

        from converters.atomic import signals_held

        with signals_held():
            for key, target in self.targets.items():
                staged = self.temp(key)
                if not staged.exists():
                    continue
                if staged.is_file():
                    os.chmod(staged, 0o644)
                if target.is_dir():
                    os.rename(target, staged.with_name(f".replaced.{target.name}"))
                os.replace(staged, target)

    def __enter__(self) -> _StagedTree:
        return self

    def __exit__(self, *exc: object) -> None:
        import shutil

        for d in self._dirs.values():
            shutil.rmtree(d, ignore_errors=True)


def bag_series(
    sim: SimulatedLog, profile: RobotProfile
) -> tuple[ScanSeries, OdometrySeries, tuple[StaticTransform, ...]]:
    """Return the bag's scans (+inf no-returns), odometry and static TF chain of ``sim``."""
    from converters.bag_writer import OdometrySeries, ScanSeries, StaticTransform

    lp = profile.laser
    t0 = round(profile.start_time_s * 1e9)
    ranges = np.array(sim.ranges_m, dtype=np.float32)
    if profile.no_return_inf:
        ranges[ranges >= np.float32(lp.range_max_m)] = np.inf
    scans = ScanSeries(
        topic="/scan", frame_id=profile.laser_frame, t_ns=sim.scan_t_ns + t0, ranges_m=ranges,
        angle_min_rad=lp.angle_min_rad, angle_increment_rad=lp.angle_increment_rad,
        range_min_m=lp.range_min_m, range_max_m=lp.range_max_m,
        scan_time_s=0.5 * (lp.period_min_s + lp.period_max_s),
    )  # fmt: skip
    odometry = OdometrySeries(
        topic=profile.odom_topic, frame=profile.odom_frame, child_frame=profile.base_frame,
        t_ns=sim.odom_t_ns + t0, pose=sim.odom_pose,
    )  # fmt: skip
    statics: list[StaticTransform] = []
    if profile.base_link_frame != profile.base_frame:
        statics.append(StaticTransform(profile.base_frame, profile.base_link_frame,
                                       z_m=profile.base_link_z_m))  # fmt: skip
    statics.append(
        StaticTransform(
            profile.base_link_frame,
            profile.mount_frame,
            x_m=lp.offset_x_m,
            y_m=lp.offset_y_m,
            z_m=profile.mount_z_m,
        )
    )
    statics.append(StaticTransform(
        profile.mount_frame, profile.laser_frame, z_m=profile.laser_z_m,
        roll_rad=math.pi if lp.upside_down else 0.0, yaw_rad=lp.offset_yaw_rad,
    ))  # fmt: skip
    return scans, odometry, tuple(statics)


@dataclass(frozen=True)
class BagOutcome:
    """What ``simulate_bag`` wrote and the counts of its summary line."""

    paths: dict[str, Path]
    profile: str
    storage: str
    duration_s: float
    n_scans: int
    n_beams: int
    n_odometry: int
    no_return_share: float
    invalid_share: float
    standing_s: float
    driven_m: float
    bag_bytes: int
    map_shape: tuple[int, int]
    map_resolution_m: float

    def line(self) -> str:
        """Return the one-line human summary."""
        p = self.paths
        return (
            f"{p['bag'].name}: {self.profile}, {self.duration_s:g} s, {self.n_scans} scans x "
            f"{self.n_beams} beams ({100 * self.no_return_share:.1f}% no-return, "
            f"{100 * self.invalid_share:.1f}% invalid) + {self.n_odometry} odometry, stands "
            f"still {self.standing_s:.1f} s, drove {self.driven_m:.1f} m -> {p['bag']} "
            f"({self.storage}, {self.bag_bytes / 1e6:.1f} MB), map {p['map']} "
            f"({self.map_shape[0]} x {self.map_shape[1]} at {self.map_resolution_m:g} m), "
            f"truth {p['truth']}"
        )


def _standing_s(sim: SimulatedLog) -> float:
    """Return how long the truth stays at its first pose (s, from the first scan)."""
    moved = np.flatnonzero(np.any(sim.truth_pose != sim.truth_pose[0], axis=1))
    k = int(moved[0]) if moved.size else sim.n_scans - 1
    return float(sim.scan_t_ns[k] - sim.scan_t_ns[0]) / 1e9 if sim.n_scans else 0.0


def simulate_bag(
    profile_name: str, seed: int, output: Path, *, storage: str = "sqlite3",
    duration_s: float | None = None, map_path: Path | None = None, truth: Path | None = None,
    resolution_m: float | None = None, progress: Progress | None = None,
) -> BagOutcome:  # fmt: skip
    """Simulate a robot profile in the map (default Wean); write its bag, map and truth.

    ``resolution_m``: the cell size of the map it drives and writes (default the profile's).
    """
    from converters.bag_writer import STORAGES, write_rosbag2
    from converters.bundled import bundled_map_path
    from converters.maps import read_map
    from converters.ros_map import write_ros_map
    from mcl.sim.profiles import PROFILES, simulation_params
    from mcl.sim.simulate import simulate
    from mcl.sim.world import resampled_world
    from pipeline.trajectory import write_tum

    report = progress if progress is not None else (lambda stage, done, total: None)
    if profile_name not in PROFILES:
        raise InputError("--profile", f"unknown profile {profile_name!r}; one of: "
                         f"{', '.join(PROFILES)}")  # fmt: skip
    if storage not in STORAGES:
        raise InputError("--storage", f"must be one of {', '.join(STORAGES)}, got {storage!r}")
    if seed < 0:
        raise InputError("--seed", f"must be >= 0, got {seed}")
    profile = PROFILES[profile_name]
    if resolution_m is not None:
        try:
            profile = dataclasses.replace(profile, map_resolution_m=float(resolution_m))
        except ValueError as exc:
            raise InputError("--resolution", str(exc)) from None
    map_file = map_path if map_path is not None else bundled_map_path()
    if not map_file.is_file():
        raise InputError(map_file, "no such map file")
    paths = bag_output_paths(output, truth)
    _check_bag_target(paths["bag"])
    files = {f"--output {k}": v for k, v in paths.items() if k != "bag"}
    check_output_paths(files, (map_file,))
    try:
        params = simulation_params(profile, duration_s)
    except ValueError as exc:
        raise InputError("--duration", str(exc)) from None
    report("simulate", 0, 1)
    grid = resampled_world(read_map(map_file), profile.map_resolution_m,
                           profile.laser.occupied_threshold)  # fmt: skip
    try:
        sim = simulate(grid, params, np.random.Generator(np.random.PCG64(seed)))
    except ValueError as exc:
        raise InputError(map_file, str(exc)) from None
    report("simulate", 1, 1)
    report("write_bag", 0, 1)
    scans, odometry, statics = bag_series(sim, profile)
    stamps = scans.t_ns
    comments = {
        "source": f"mcl simulate --profile {profile.name} (ground truth: {profile.base_frame} "
        "pose in the map frame at each scan's header stamp)",
        "map": str(map_file),
        "seed": str(seed),
        "duration_s": f"{params.duration_s:g}",
        "profile": profile.description,
    }
    with _StagedTree(paths) as staged:
        stats = write_rosbag2(staged.temp("bag"), scans, odometry, statics, storage=storage,
                              delay_ns=round(profile.delivery_delay_s * 1e9))  # fmt: skip
        write_ros_map(
            grid, staged.temp("map"), mode="trinary", free_thresh=profile.free_thresh,
            occupied_thresh=profile.occupied_thresh, image="pgm",
        )  # fmt: skip
        write_tum(staged.temp("truth"), stamps, sim.truth_pose, comments)
        staged.commit()
    report("write_bag", 1, 1)
    r = sim.ranges_m
    n = max(r.size, 1)
    return BagOutcome(
        paths=paths, profile=profile.name, storage=storage, duration_s=params.duration_s,
        n_scans=sim.n_scans, n_beams=int(r.shape[1]), n_odometry=int(sim.odom_t_ns.shape[0]),
        no_return_share=float(np.count_nonzero(r >= np.float32(profile.laser.range_max_m)) / n),
        invalid_share=float(np.count_nonzero(np.isnan(r)) / n), standing_s=_standing_s(sim),
        driven_m=driven_length_m(sim), bag_bytes=stats.size_bytes, map_shape=grid.shape,
        map_resolution_m=grid.resolution_m,
    )  # fmt: skip
