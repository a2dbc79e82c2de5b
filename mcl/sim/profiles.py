"""Robot profiles: simulated robots unlike the Wean one, as a ROS 2 bag would record them.

A ``RobotProfile`` fixes the lidar (field of view, beam count, mount pose in ``base_link``
including yaw and an upside-down mount, range_min / range_max, noise, scan rate), how
odometry is published (``nav_msgs/Odometry`` on a topic plus ``/tf``, or only ``/tf``), the TF
frames (``odom`` -> base frame on ``/tf``; base frame -> ``base_link`` -> mount -> laser on
``/tf_static``), a stationary start, and the map written for the filter (cell size and the
map_server YAML's ``free_thresh``). ``PROFILES`` holds the named ones; ``simulation_params``
turns a profile into the simulator's settings.

The lidar's mount is split over two static transforms: ``base_link`` -> mount frame carries
the translation (x, y, mount height), mount frame -> laser frame the rotation (yaw, then a
roll of pi when upside down) and the sensor's own height, so a reader must compose a chain.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

from mcl.params import param
from mcl.sim.drive import DriveParams
from mcl.sim.laser import LaserParams
from mcl.sim.odometry import OdometryParams
from mcl.sim.simulate import SimulationParams

__all__ = ["PROFILES", "RobotProfile", "profile_names", "simulation_params"]


@dataclass(frozen=True)
class RobotProfile:
    """A simulated robot and how its bag records it (SI units; frames as ROS names them)."""

    name: str = param(doc="Profile name (``mcl simulate --profile NAME``).")
    description: str = param(doc="One line: the robot and lidar this profile imitates.")
    duration_s: float = param(60.0, "Default length of the simulated bag.", unit="s")
    laser: LaserParams = param(
        doc="The lidar: geometry, planar mount, range limits, noise and scan period.",
        factory=LaserParams,
    )
    drive: DriveParams = param(
        doc="The robot's motion, including the stationary start.", factory=DriveParams
    )
    odometry: OdometryParams = param(
        doc="Odometry timing (the publishing period), noise and drift.", factory=OdometryParams
    )
    odom_topic: str | None = param(
        "/odom",
        "Topic of the nav_msgs/Odometry messages (also on /tf); None: odometry only on /tf.",
    )
    odom_frame: str = param("odom", "The odometry frame (parent of the dynamic /tf edge).")
    base_frame: str = param(
        "base_footprint", "The robot frame odometry reports (child of the dynamic /tf edge)."
    )
    base_link_frame: str = param(
        "base_link",
        "The robot body frame, a static edge above the base frame (the same name as the base "
        "frame: no such edge, odometry reports base_link itself).",
    )
    base_link_z_m: float = param(0.01, "Height of base_link above the base frame.", unit="m")
    mount_frame: str = param("laser_mount", "Frame between base_link and the laser.")
    mount_z_m: float = param(0.2, "Height of the mount frame above base_link.", unit="m")
    laser_frame: str = param("laser", "The scans' frame_id.")
    laser_z_m: float = param(0.03, "Height of the laser frame above the mount frame.", unit="m")
    no_return_inf: bool = param(
        True,
        "Write a no-return (a reading at range_max) as +inf, as REP 117 drivers do; False: "
        "as range_max.",
        unit="bool",
    )
    start_time_s: float = param(
        1_765_000_000.0,
        "Clock time of the first simulated step (the bag's stamps are this plus the "
        "simulated time).",
        unit="s since the Unix epoch",
    )
    delivery_delay_s: float = param(
        0.004,
        "Delay from a message's header stamp to its recording time in the bag.",
        unit="s",
    )
    map_resolution_m: float = param(0.05, "Cell size of the map the robot drives in.", unit="m")
    free_thresh: float = param(
        0.196,
        "free_thresh of the map_server YAML written with the map (map_saver's default 0.196 "
        "keeps its unknown pixel 205 unknown; above it map_server reads 205 as free).",
        unit="probability 0..1",
    )
    occupied_thresh: float = param(
        0.65, "occupied_thresh of the map_server YAML.", unit="probability 0..1"
    )

    def __post_init__(self) -> None:
        if not (0.0 <= self.free_thresh < self.occupied_thresh <= 1.0):
            raise ValueError("need 0 <= free_thresh < occupied_thresh <= 1")
        if not (0.005 <= self.map_resolution_m <= 1.0):
            raise ValueError(
                f"map_resolution_m must be in [0.005, 1] m, got {self.map_resolution_m}"
            )
        if self.duration_s < 1.0 or self.delivery_delay_s < 0 or self.start_time_s < 0:
            raise ValueError("need duration_s >= 1 and delivery_delay_s, start_time_s >= 0")
        frames: tuple[str, ...] = (
            self.odom_frame,
            self.base_frame,
            self.mount_frame,
            self.laser_frame,
        )
        if self.base_link_frame != self.base_frame:
            frames += (self.base_link_frame,)
        if len(set(frames)) != len(frames) or not all(frames):
            raise ValueError(f"frame names must be distinct and non-empty, got {frames}")

    @property
    def n_beams(self) -> int:
        """Return the number of beams per scan."""
        return self.laser.n_beams

    @property
    def fov_deg(self) -> float:
        """Return the field of view covered by the beams, n_beams * angle_increment (degrees)."""
        return math.degrees(self.laser.n_beams * self.laser.angle_increment_rad)


def simulation_params(profile: RobotProfile, duration_s: float | None = None) -> SimulationParams:
    """Return the simulator's settings for ``profile`` (its duration unless ``duration_s``)."""
    return SimulationParams(
        duration_s=profile.duration_s if duration_s is None else duration_s,
        laser=profile.laser, drive=profile.drive, odometry=profile.odometry,
    )  # fmt: skip


def _full_circle(n_beams: int) -> tuple[float, float]:
    """Return (angle_min, angle_increment) of n beams over [-pi, pi), the last not doubled."""
    return -math.pi, 2.0 * math.pi / n_beams


def _span(fov_deg: float, n_beams: int) -> tuple[float, float]:
    """Return (angle_min, angle_increment) of n beams from -fov/2 to +fov/2, both ends included."""
    fov = math.radians(fov_deg)
    return -fov / 2.0, fov / (n_beams - 1)


def _profiles() -> dict[str, RobotProfile]:
    """Return the named profiles."""
    tb_min, tb_inc = _full_circle(720)
    utm_min, utm_inc = _span(270.0, 1081)
    sick_min, sick_inc = _span(180.0, 361)
    bag_odometry = dataclasses.replace(OdometryParams(), frame_offset_max_m=0.0)
    turtlebot = RobotProfile(
        name="turtlebot4",
        description="TurtleBot 4: RPLIDAR, 360 deg, 720 beams, yawed +90 deg, 0.15-12 m, "
        "7.8 Hz, 15% dropouts (no return); /odom + /tf; stands still 10 s; 0.03 m map, "
        "free_thresh 0.25",
        duration_s=46.0,
        laser=LaserParams(
            period_min_s=0.127,
            period_max_s=0.131,
            n_beams=720,
            angle_min_rad=tb_min,
            angle_increment_rad=tb_inc,
            range_max_m=12.0,
            range_min_m=0.15,
            offset_x_m=-0.04,
            offset_y_m=0.0,
            offset_yaw_rad=math.pi / 2,
            sigma_hit_m=0.02,
            p_short=0.01,
            p_max=0.15,
            p_rand=0.005,
            range_resolution_m=0.001,
        ),
        drive=dataclasses.replace(
            DriveParams(),
            speed_min_mps=0.2,
            speed_max_mps=0.3,
            start_pause_min_s=10.0,
            start_pause_max_s=10.0,
            dt_s=0.002,
        ),
        odometry=dataclasses.replace(bag_odometry, period_min_s=0.05, period_max_s=0.05),
        odom_topic="/odom",
        base_frame="base_footprint",
        mount_frame="shell_link",
        mount_z_m=0.1,
        laser_frame="rplidar_link",
        laser_z_m=0.09,
        map_resolution_m=0.03,
        free_thresh=0.25,
    )
    utm = RobotProfile(
        name="lidar270",
        description="270 deg, 1081 beams (0.25 deg), 0.05-30 m, 20 Hz, 0.5% NaN readings; "
        "odometry only on /tf; 0.05 m map",
        duration_s=60.0,
        laser=LaserParams(
            period_min_s=0.05,
            period_max_s=0.05,
            n_beams=1081,
            angle_min_rad=utm_min,
            angle_increment_rad=utm_inc,
            range_max_m=30.0,
            range_min_m=0.05,
            offset_x_m=0.2,
            sigma_hit_m=0.03,
            p_short=0.01,
            p_max=0.01,
            p_rand=0.005,
            range_resolution_m=0.001,
            p_invalid=0.005,
        ),
        drive=dataclasses.replace(DriveParams(), start_pause_min_s=2.0, start_pause_max_s=4.0),
        odometry=dataclasses.replace(bag_odometry, period_min_s=0.02, period_max_s=0.02),
        odom_topic=None,
        base_frame="base_link",
        map_resolution_m=0.05,
    )
    sick = RobotProfile(
        name="flipped180",
        description="180 deg, 361 beams (0.5 deg), mounted upside down, 0.05-20 m, 15 Hz; "
        "/odom + /tf; 0.05 m map",
        duration_s=60.0,
        laser=LaserParams(
            period_min_s=0.06,
            period_max_s=0.075,
            n_beams=361,
            angle_min_rad=sick_min,
            angle_increment_rad=sick_inc,
            range_max_m=20.0,
            range_min_m=0.05,
            offset_x_m=0.15,
            upside_down=True,
            sigma_hit_m=0.02,
            p_short=0.01,
            p_max=0.01,
            p_rand=0.005,
            range_resolution_m=0.001,
        ),
        drive=dataclasses.replace(DriveParams(), start_pause_min_s=1.0, start_pause_max_s=3.0),
        odometry=dataclasses.replace(bag_odometry, period_min_s=0.03, period_max_s=0.04),
        odom_topic="/odom",
        base_frame="base_footprint",
        mount_frame="laser_bracket",
        mount_z_m=0.35,
        laser_frame="laser",
        map_resolution_m=0.05,
    )
    return {p.name: p for p in (turtlebot, utm, sick)}


PROFILES: dict[str, RobotProfile] = _profiles()


def profile_names() -> tuple[str, ...]:
    """Return the names of the profiles, in definition order."""
    return tuple(PROFILES)
