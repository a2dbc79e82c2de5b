"""Build the filter's input (scans with odometry poses and laser offsets) from a bag's messages.

Per scan (stamped by its header): the robot pose in the odometry frame is the odometry
interpolated at the stamp (linear in x, y; shortest arc in yaw), or the odom -> base
transform on ``/tf`` at exactly that stamp where the bag has one (our converter writes it);
scans outside the odometry's time span are dropped. Odometry is a nav_msgs/Odometry topic,
or without one the ``/tf`` chain odom -> base frame. The laser pose in the base frame is the
TF chain from the base frame to the scan's ``frame_id`` (static edges of any depth, timed
edges at the scan stamp); an upside-down laser has its beams mirrored and a negative
``angle_increment`` is reversed, so beam angles always increase. Readings follow REP 117: +inf
or at / beyond the scan's ``range_max`` is no return (stored as the sequence's
``range_max_m``); NaN, a negative reading (-inf too) or one below ``range_min`` (0 whenever
``range_min`` > 0) is invalid (stored as NaN). A course log's 0 (range_min 0) stays a reading.
"""

from __future__ import annotations

import math
from collections import Counter
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from converters.bag_records import MapMsg, OdomMsg, ScanMsg
from converters.errors import InputError
from converters.limits import (
    MAX_ABS_POSITION_M,
    MAX_RESOLUTION_M,
    MIN_RESOLUTION_M,
    check_finite_in,
)
from converters.mcap_checks import check_poses, check_scan_geometry
from converters.tf_tree import Chain, TfTree, interpolate_poses, planar_pose
from mcl.types import OccupancyGrid, OdometrySequence, ScanSequence

__all__ = ["BagOptions", "Collected", "McapLog", "assemble", "occupancy_grid"]

BASE_FRAMES = ("base_footprint", "base_link")
"""The base frames looked for in ``/tf`` when the bag has no Odometry topic, in this order."""
ODOM_FRAME = "odom"
NO_RETURN_WARN_SHARE = 0.01
"""No-return readings are reported when at least this share of the readings are no return."""


@dataclass(frozen=True)
class BagOptions:
    """Which topics and frames of a bag to read; None: found on their own.

    ``scan_topic``: the LaserScan topic (needed when the bag has several); ``odom_topic``: the
    nav_msgs/Odometry topic (needed when it has several); ``odom_frame`` / ``base_frame``: read
    odometry from the ``/tf`` chain between these frames instead of an Odometry topic
    (default, when the bag has no Odometry topic: odom -> base_footprint or base_link);
    ``map_topic``: the nav_msgs/OccupancyGrid topic (None: read no map); ``require_map``: fail
    without one.
    """

    scan_topic: str | None = None
    odom_topic: str | None = None
    odom_frame: str | None = None
    base_frame: str | None = None
    map_topic: str | None = "/map"
    require_map: bool = False


@dataclass(frozen=True)
class McapLog:
    """A log read from a bag: the filter's scans and odometry, the map, and provenance.

    ``warnings`` are one line each (readings that are no return or invalid, dropped scans,
    odometry read from ``/tf``).
    """

    scans: ScanSequence
    odometry: OdometrySequence
    grid: OccupancyGrid | None
    source: str
    topics: tuple[str, ...]
    odom_frame: str
    base_frame: str
    laser_frame: str
    n_scan_poses_from_tf: int
    n_scan_poses_interpolated: int
    n_dropped_scans: int
    laser_offset_source: str  # "tf_static", "tf" (per scan), or "identity"
    warnings: tuple[str, ...] = ()
    scan_topic: str = ""
    odom_source: str = ""  # the Odometry topic, or "/tf odom -> base_link"


@dataclass
class Collected:
    """Everything one pass over a bag gathers from the chosen topics."""

    topics: set[str] = field(default_factory=set)
    scan_topic: str = ""
    odom_topic: str | None = None
    scans: list[tuple[ScanMsg, int]] = field(default_factory=list)  # with the log time
    odom: list[OdomMsg] = field(default_factory=list)
    tf: TfTree = field(default_factory=TfTree)
    grid: MapMsg | None = None


def occupancy_grid(m: MapMsg) -> OccupancyGrid:
    """Convert a nav_msgs/OccupancyGrid to an OccupancyGrid indexed [ix, iy]; ValueError if bad."""
    if m.width * m.height == 0:
        raise ValueError(f"map is empty ({m.width} x {m.height} cells)")
    if m.data.size != m.width * m.height:
        raise ValueError(f"map has {m.data.size} cells, expected {m.width} x {m.height}")
    if not check_finite_in(m.resolution_m, MIN_RESOLUTION_M, MAX_RESOLUTION_M):
        raise ValueError(
            f"resolution {m.resolution_m:g} m is outside [{MIN_RESOLUTION_M:g}, "
            f"{MAX_RESOLUTION_M:g}] m"
        )
    if not all(math.isfinite(v) for v in m.origin) or max(map(abs, m.origin[:2])) > (
        MAX_ABS_POSITION_M
    ):
        raise ValueError(f"origin {m.origin[:2]} is not finite or beyond {MAX_ABS_POSITION_M:g} m")
    (ox, oy, oyaw), _ = planar_pose(m.origin)
    if abs(oyaw) > 1e-9:
        raise ValueError("rotated map origins are not supported")
    cells = m.data.reshape(m.height, m.width).T
    unknown = cells < 0
    occupancy = np.where(unknown, 1.0, np.clip(cells, 0, 100) / 100.0)
    return OccupancyGrid(
        occupancy=occupancy,
        unknown=np.ascontiguousarray(unknown),
        resolution_m=float(m.resolution_m),
        origin_x_m=ox,
        origin_y_m=oy,
    )


@dataclass(frozen=True)
class _Odometry:
    """The odometry the scans are placed with."""

    t_ns: np.ndarray
    pose: np.ndarray
    odom_frame: str
    base_frame: str
    source: str
    exact: dict[int, tuple[float, float, float]]  # odom -> base on /tf at exact stamps
    at: Callable[[np.ndarray], np.ndarray] | None = None  # the poses at stamps, where not
    # interpolated in the samples (a /tf chain: each edge at the stamp, then composed)


def _topic_odometry(name: str, got: Collected) -> _Odometry:
    """Return the odometry of the Odometry topic (frames from its first message)."""
    odom_frame, base_frame = got.odom[0].frame, got.odom[0].child
    if not base_frame:
        base_frame = next((f for f in BASE_FRAMES if f in got.tf.frames()), BASE_FRAMES[1])
    t = np.array([o.t_ns for o in got.odom], dtype=np.int64)
    pose = np.array([o.pose for o in got.odom], dtype=np.float64).reshape(-1, 3)
    order = np.argsort(t, kind="stable")
    edge = got.tf.timed.get((odom_frame, base_frame))
    exact = edge.samples if edge is not None else {}
    src = got.odom_topic or ""
    return _Odometry(t[order], pose[order], odom_frame, base_frame, src, exact)


def _tf_odometry(name: str, got: Collected, options: BagOptions) -> _Odometry:
    """Return the odometry of the ``/tf`` chain odom -> base frame."""
    odom_frame = options.odom_frame or ODOM_FRAME
    bases = (options.base_frame,) if options.base_frame else BASE_FRAMES
    for base in bases:
        found = got.tf.odometry(odom_frame, base)
        chain = got.tf.chain(odom_frame, base)
        if found is not None and chain is not None:
            t, pose = found
            src = f"/tf {odom_frame} -> {base}"

            def at(stamps: np.ndarray, chain: Chain = chain) -> np.ndarray:
                return got.tf.compose_chain(chain, stamps)[0]

            return _Odometry(t, pose, odom_frame, base, src, {}, at)
    wanted = f"{odom_frame} -> {' or '.join(bases)}"
    listing = ", ".join(sorted(got.topics)) or "none"
    if got.tf.is_empty():
        raise InputError(
            name, f"no odometry: no nav_msgs/Odometry topic and no /tf (topics present: {listing})"
        )
    raise InputError(
        name, f"no odometry: no nav_msgs/Odometry topic and no /tf transform {wanted} "
        f"(transforms: {got.tf.describe()}); name the frames with --odom-frame / --base-frame",
    )  # fmt: skip


def _pick_geometry(name: str, scans: list[ScanMsg]) -> tuple[list[ScanMsg], int]:
    """Return the scans sharing the most common beam count, angles and frame; and how many not."""
    keys = [(len(m.ranges_m), m.angle_min_rad, m.angle_increment_rad, m.frame) for m in scans]
    key, _ = Counter(keys).most_common(1)[0]
    kept = [m for m, k in zip(scans, keys, strict=True) if k == key]
    return kept, len(scans) - len(kept)


def _laser_offsets(
    name: str, got: Collected, base: str, laser: str, stamps: np.ndarray
) -> tuple[np.ndarray, bool, str]:
    """Return the laser poses (S, 3) in the base frame, whether upside down, and the source."""
    if laser == base:
        return np.zeros((len(stamps), 3)), False, "identity"
    found = got.tf.relative(base, laser, stamps)
    if found is None:
        raise InputError(
            name, f"broken TF chain: no transform from the base frame {base!r} to the scan "
            f"frame {laser!r} (transforms: {got.tf.describe()})",
        )  # fmt: skip
    offsets, flipped, static = found
    return offsets, flipped, "tf_static" if static else "tf"


def _ranges(scans: list[ScanMsg], n_beams: int) -> tuple[np.ndarray, float, float, int, int]:
    """Return REP 117 ranges (S, B), range_max and range_min, no-return and invalid counts."""
    ranges = np.array([m.ranges_m for m in scans], dtype=np.float32).reshape(-1, n_beams)
    rmax = np.array([m.range_max_m for m in scans], dtype=np.float32)[:, None]
    rmin = np.array([m.range_min_m for m in scans], dtype=np.float32)[:, None]
    range_max = max(m.range_max_m for m in scans)
    range_min = scans[0].range_min_m
    no_return = (ranges >= rmax) | (ranges == np.inf)
    invalid = np.isnan(ranges) | (ranges < 0) | (ranges < rmin)
    ranges[no_return] = np.float32(range_max)
    ranges[invalid] = np.nan
    return ranges, range_max, range_min, int(no_return.sum()), int(invalid.sum())


def assemble(name: str, got: Collected, options: BagOptions) -> McapLog:
    """Build the sequences from the collected messages; InputError names what is missing."""
    grid = None
    warnings: list[str] = []
    if got.grid is not None:
        try:
            grid = occupancy_grid(got.grid)
        except ValueError as exc:
            if options.require_map:
                raise InputError(name, f"topic {options.map_topic}: {exc}") from None
            warnings.append(f"the map on {options.map_topic} is not used: {exc}")
    if options.require_map and grid is None:
        listing = ", ".join(sorted(got.topics)) or "none"
        raise InputError(
            name, f"no messages on topic {options.map_topic} (topics present: {listing})"
        )
    use_topic = got.odom and not (options.odom_topic is None and (
        options.odom_frame or options.base_frame))  # fmt: skip
    odo = _topic_odometry(name, got) if use_topic else _tf_odometry(name, got, options)
    if not use_topic:
        warnings.append(f"odometry from {odo.source} (no nav_msgs/Odometry topic used)")
    check_poses(name, "odometry", odo.pose)

    scans = [m if m.t_ns != 0 else _restamp(m, log_t) for m, log_t in got.scans]
    scans.sort(key=lambda m: m.t_ns)
    scans, n_other = _pick_geometry(name, scans)
    if n_other:
        warnings.append(
            f"dropped {n_other} scan{'s' if n_other != 1 else ''} whose beam count, angles or "
            "frame differ from the others"
        )
    first = scans[0]
    check_scan_geometry(name, first)
    for m in scans:
        if m.range_max_m != first.range_max_m or m.range_min_m != first.range_min_m:
            check_scan_geometry(name, m)
    laser_frame, n_beams = first.frame, len(first.ranges_m)
    angle_min, increment = first.angle_min_rad, first.angle_increment_rad

    for edge in got.tf.timed.values():
        check_poses(name, "/tf", np.array(list(edge.samples.values()), dtype=np.float64))
    check_poses(name, "/tf_static", np.array([p for _, p, _ in got.tf.static.values()]))
    stamps = np.array([m.t_ns for m in scans], dtype=np.int64)
    if not laser_frame:
        laser_frame = odo.base_frame
        warnings.append(f"the scans have no frame_id: the laser is taken to be at {laser_frame}")
    offsets, flipped, offset_source = _laser_offsets(name, got, odo.base_frame, laser_frame, stamps)
    has_tf = np.array([int(t) in odo.exact for t in stamps], dtype=bool)
    in_span = (stamps >= odo.t_ns[0]) & (stamps <= odo.t_ns[-1])
    keep = has_tf | in_span
    poses = np.zeros((len(stamps), 3))
    if in_span.any():
        if odo.at is not None:
            poses[in_span] = odo.at(stamps[in_span])
        else:
            poses[in_span] = interpolate_poses(stamps[in_span], odo.t_ns, odo.pose)
    for k in np.flatnonzero(has_tf):
        poses[k] = odo.exact[int(stamps[k])]
    n_dropped = int((~keep).sum())
    if n_dropped:
        warnings.append(
            f"dropped {n_dropped} of {len(stamps)} scans outside the odometry's time span"
        )

    ranges, range_max, range_min, n_no_return, n_invalid = _ranges(scans, n_beams)
    if increment < 0:  # beams in decreasing angle: reverse them so the increment is positive
        ranges = ranges[:, ::-1]
        angle_min, increment = angle_min + (n_beams - 1) * increment, -increment
    if flipped:  # an upside-down laser sweeps clockwise in the base frame: mirror the beams
        ranges = ranges[:, ::-1]
        angle_min = -(angle_min + (n_beams - 1) * increment)
    n_readings = max(ranges.size, 1)
    if n_invalid or n_no_return >= NO_RETURN_WARN_SHARE * n_readings:
        warnings.append(
            f"{_share(n_no_return, n_readings)} of the readings are no return (+inf or at "
            f"range_max: read as {range_max:g} m), {_share(n_invalid, n_readings)} invalid "
            "(NaN, negative or below range_min: skipped)"
        )
    scan_seq = ScanSequence(
        t_ns=stamps[keep],
        odom=poses[keep],
        laser_offset=np.ascontiguousarray(offsets[keep]),
        ranges_m=np.ascontiguousarray(ranges[keep]),
        angle_min_rad=angle_min,
        angle_increment_rad=increment,
        range_max_m=range_max,
        range_min_m=range_min,
    )
    return McapLog(
        scans=scan_seq,
        odometry=OdometrySequence(t_ns=odo.t_ns, pose=odo.pose),
        grid=grid,
        source=name,
        topics=tuple(sorted(got.topics)),
        odom_frame=odo.odom_frame,
        base_frame=odo.base_frame,
        laser_frame=laser_frame,
        n_scan_poses_from_tf=int(has_tf.sum()),
        n_scan_poses_interpolated=int((keep & ~has_tf).sum()),
        n_dropped_scans=n_dropped + n_other,
        laser_offset_source=offset_source,
        warnings=tuple(warnings),
        scan_topic=got.scan_topic,
        odom_source=odo.source,
    )


def _share(n: int, total: int) -> str:
    """Return ``n / total`` as a percentage: one decimal, two significant digits below 1%."""
    pct = 100.0 * n / total
    return f"{pct:.1f}%" if pct >= 1.0 or n == 0 else f"{pct:.2g}%"


def _restamp(m: ScanMsg, t_ns: int) -> ScanMsg:
    """Return the scan stamped ``t_ns`` (for a header without a stamp)."""
    return ScanMsg(
        t_ns, m.frame, m.angle_min_rad, m.angle_max_rad, m.angle_increment_rad,
        m.range_min_m, m.range_max_m, m.ranges_m,
    )  # fmt: skip
