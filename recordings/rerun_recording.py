"""Write one localization run as a Rerun recording (.rrd) that opens ready to review.

Everything is sent after the run from whole-run arrays (``send_columns``), on two timelines:
``step`` (scan index) and ``scan_time`` (the log's clock: a duration from the log's zero, or a
timestamp when the log is stamped in Unix time). Entities, in map coordinates (metres):

- ``world/map``: the occupancy map as an image, scaled by a static transform (static);
  ``world/legend``: labelled swatches of every colour on the map (static);
- ``world/particles``: the thinned particle cloud of each step on a blue weight ramp (random
  poses injected by augmented MCL's "mix" mode in orange); ``world/challenger``: augmented
  MCL's challenger cloud while there is one (gold);
- ``world/scan/rays``: the current scan as line segments from the laser, class ids hit /
  short / max / random (``world/scan`` holds the annotation context), max-range readings
  clipped to ``style.MAX_RAY_DRAWN_M`` and drawn thin; ``world/scan/end_points``: the end
  points of the other readings; ``world/scan/expected``: ray-cast expected end points
  (optional);
- ``world/estimate``: the reported pose (a ringed marker, ``/heading`` arrow, ``/covariance``
  2-sigma ellipse once converged); ``world/reported_path``: the reported path (by default the
  smoothed one) up to the cursor, from the first scan, broken where it jumps, the stretch
  before convergence in ``/early`` (faint); ``world/online_estimate``: the filter's own
  estimate at each step and ``/path`` from convergence; ``world/dead_reckoning``: odometry
  alone, aligned at the first converged pose;
- ``metrics/*``: scan agreement, ESS share, particle counts (thousands), position spread,
  compute ms, augmented MCL's weights, challenger score and counts; ``metrics/moments/*``
  and ``moments``: the verdict's moments (convergence, jumps, take-overs);
- ``info``: the "Run" panel (verdict, key results, key settings); ``parameters``: the beam
  class totals and the whole configuration.

Rerun's 2D view draws +y *down* the screen (image convention); ``log_world_frame`` flips
``world`` so that the map's +y points up and counter-clockwise headings turn counter-clockwise
on screen.
"""

from __future__ import annotations

import contextlib
import os
import time
import uuid
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from converters.atomic import atomic_path
from mcl.run import RunResult
from mcl.types import OccupancyGrid, ScanSequence
from recordings import style
from recordings.beams import MAX, BeamClasses
from recordings.layout import make_blueprint, path_bounds
from recordings.metrics import log_metrics
from recordings.panel import JUMP_M, moments, run_panel, settings_markdown
from recordings.particles import ParticleHistory
from recordings.scene import covariance_ellipses, dead_reckoning, log_map, log_world_frame
from recordings.strips import growing_strips, jump_breaks

APPLICATION_ID = "wean-mcl"
STEP = "step"
SCAN_TIME = "scan_time"
# Unix-time stamps (ns) are beyond ~3 years; a course log's clock starts near zero.
_EPOCH_THRESHOLD_NS = 10**17

ENTITIES = (
    "world/map",
    "world/legend",
    "world/particles",
    "world/challenger",
    "world/estimate",
    "world/estimate/halo",
    "world/estimate/heading",
    "world/estimate/covariance",
    "world/reported_path",
    "world/reported_path/early",
    "world/online_estimate",
    "world/online_estimate/path",
    "world/scan/rays",
    "world/scan/end_points",
    "world/dead_reckoning",
    "metrics/ess_share",
    "metrics/n_particles",
    "metrics/spread_m",
    "metrics/scan_agreement",
    "metrics/compute_ms",
    "metrics/injected",
    "metrics/kept_hypotheses",
    "metrics/w_slow",
    "metrics/w_fast",
    "metrics/challenger",
    "metrics/challenger_score",
    "moments",
    "info",
    "parameters",
)
# Kept for callers that colour by these names.
INJECTED_COLOR = style.INJECTED
CHALLENGER_COLOR = style.CHALLENGER
CLASS_COLORS = style.CLASS_COLORS

_ELLIPSE_MAX_M = 3.0  # covariance ellipses wider than this (2 sigma, semi-major) are not drawn
_RAY_ALPHA = 120  # rays are translucent: the map and the cloud show through


@dataclass(frozen=True)
class RecordingInfo:
    """What the panels say: the log, the seed, the configuration, results and key settings."""

    log_name: str
    source: str
    seed: int
    config_toml: str
    results: Mapping[str, Any]
    settings: Mapping[str, Any] = field(default_factory=dict)


@dataclass(frozen=True)
class RecordingStats:
    """What ``write_recording`` wrote."""

    path: Path
    size_bytes: int
    seconds: float
    n_steps: int
    n_particle_points: int


def time_columns(t_ns: NDArray[np.int64], steps: NDArray[np.int64]) -> list[Any]:
    import rerun as rr

    if t_ns.size and int(t_ns.min()) > _EPOCH_THRESHOLD_NS:
        when = rr.TimeColumn(SCAN_TIME, timestamp=t_ns.astype("datetime64[ns]"))
    else:
        when = rr.TimeColumn(SCAN_TIME, duration=t_ns.astype("timedelta64[ns]"))
    return [rr.TimeColumn(STEP, sequence=steps), when]


def view_bounds(grid: OccupancyGrid, result: RunResult) -> tuple[float, float, float, float]:
    """Return the map view's (x0, x1, y0, y1): the converged paths' extent, padded."""
    ci = max(result.converged_index, 0)
    return path_bounds(grid, result.pose[ci:, :2] if len(result.pose) else None)


def counts_top(result: RunResult) -> float | None:
    """Return the particle plot's top (thousands) when the initial count dwarfs the rest."""
    s = len(result.t_ns)
    if s < 10:
        return None
    later = max(result.converged_index, s // 20)
    n = result.n_particles.astype(np.float64) / 1e3
    top = float(n[later:].max())
    rs = result.recovery
    if rs is not None:
        top = max(top, float(rs.n_challenger[later:].max()) / 1e3,
                  float(rs.n_injected[later:].max()) / 1e3)  # fmt: skip
    if top <= 0.0 or float(n.max()) < 3.0 * top:
        return None
    return 1.3 * top


def blueprint_for(grid: OccupancyGrid, result: RunResult) -> Any:
    """Return the recording's default blueprint for ``result`` on ``grid``."""
    return make_blueprint(view_bounds(grid, result), SCAN_TIME, counts_top(result))


def write_recording(
    path: str | os.PathLike[str],
    *,
    scans: ScanSequence,
    result: RunResult,
    grid: OccupancyGrid,
    beams: BeamClasses,
    info: RecordingInfo,
    particles: ParticleHistory | None = None,
    expected_ranges: bool = False,
    recording_id: str | None = None,
) -> RecordingStats:
    """Write the recording of one run to ``path`` (temp file + rename: no partial output)."""
    import rerun as rr

    start = time.perf_counter()
    out = Path(path)
    rec = rr.RecordingStream(
        APPLICATION_ID, recording_id=recording_id or uuid.uuid4().hex, send_properties=True
    )
    with atomic_path(out) as tmp:
        try:
            rec.save(str(tmp), default_blueprint=blueprint_for(grid, result))
            rec.send_recording_name(f"{info.log_name} seed {info.seed}")
            n_points = log_all(rec, scans, result, grid, beams, info, particles, expected_ranges)
            rec.flush()
        except BaseException:
            with contextlib.suppress(Exception):
                rec.disconnect()
            raise
        rec.disconnect()
    return RecordingStats(
        path=out,
        size_bytes=out.stat().st_size,
        seconds=time.perf_counter() - start,
        n_steps=len(result.t_ns),
        n_particle_points=n_points,
    )


def log_styles(rec: Any, bounds: tuple[float, float, float, float]) -> None:
    """Log the static styles of every map entity, the annotation context and the legend."""
    import rerun as rr

    d = style.DRAW
    rec.log(
        "world/scan",
        rr.AnnotationContext(
            [
                rr.AnnotationInfo(id=k, label=style.CLASS_LABELS[k], color=c)
                for k, c in style.CLASS_COLORS.items()
            ]
        ),
        static=True,
    )
    static: dict[str, Any] = {
        "world/particles": rr.Points2D.from_fields(radii=-1.6, draw_order=d["particles"]),
        "world/challenger": rr.Points2D.from_fields(
            radii=-1.8, draw_order=d["challenger"], colors=[style.CHALLENGER]
        ),
        "world/scan/rays": rr.LineStrips2D.from_fields(radii=-0.5, draw_order=d["rays"]),
        "world/scan/end_points": rr.Points2D.from_fields(radii=-2.2, draw_order=d["end_points"]),
        "world/estimate": rr.Points2D.from_fields(radii=-8.0, draw_order=d["estimate"]),
        "world/estimate/halo": rr.Points2D.from_fields(radii=-11.0, draw_order=d["halo"]),
        "world/estimate/heading": rr.Arrows2D.from_fields(
            radii=-3.0, draw_order=d["heading"], colors=[style.HALO]
        ),
        "world/estimate/covariance": rr.LineStrips2D.from_fields(
            radii=-1.5, draw_order=d["covariance"], colors=[style.ESTIMATE]
        ),
        "world/reported_path": rr.LineStrips2D.from_fields(
            radii=-2.0, draw_order=d["reported"], colors=[style.REPORTED]
        ),
        "world/reported_path/early": rr.LineStrips2D.from_fields(
            radii=-1.2,
            draw_order=d["reported"] - 0.5,
            colors=[(*style.REPORTED, style.EARLY_ALPHA)],
        ),
        "world/online_estimate": rr.Points2D.from_fields(
            radii=-4.0, draw_order=d["online"], colors=[style.ONLINE]
        ),
        "world/online_estimate/path": rr.LineStrips2D.from_fields(
            radii=-1.5, draw_order=d["online"], colors=[style.ONLINE]
        ),
        "world/dead_reckoning": rr.LineStrips2D.from_fields(
            radii=-1.5, draw_order=d["dead_reckoning"], colors=[style.DEAD_RECKONING]
        ),
    }
    for entity, archetype in static.items():
        rec.log(entity, archetype, static=True)
    log_legend(rec, bounds)


def log_legend(rec: Any, bounds: tuple[float, float, float, float]) -> None:
    """Log ``world/legend``: a labelled swatch per colour, in the view's top-left corner."""
    import rerun as rr

    entries: list[tuple[str, tuple[int, ...]]] = [
        ("reported path / estimate", style.REPORTED),
        ("online estimate", style.ONLINE),
        ("dead reckoning", style.DEAD_RECKONING),
        ("particles: light .. heavy", tuple(style.weight_colors(np.array([1.0]))[0])),
        ("challenger", style.CHALLENGER),
        ("injected particles", style.INJECTED),
    ] + [(f"scan: {style.CLASS_LABELS[k]}", c) for k, c in style.CLASS_COLORS.items()]
    x0, _, y0, y1 = bounds
    dy = (y1 - y0) / 30.0
    xy = np.array([[x0 + 4.0 * dy, y1 - dy * (1.0 + i)] for i in range(len(entries))])
    light = [tuple(int(v + 0.45 * (255 - v)) for v in c[:3]) for _, c in entries]
    rec.log(
        "world/legend",
        rr.Points2D(
            xy, colors=light, labels=[n for n, _ in entries], radii=-5.0,
            show_labels=True, draw_order=style.DRAW["legend"],
        ),
        static=True,
    )  # fmt: skip


def _log_paths(rec: Any, scans: ScanSequence, result: RunResult) -> None:
    """Log the reported path, the online estimate and the dead reckoning (growing strips)."""
    import rerun as rr

    s = len(result.t_ns)
    pose = result.pose
    ci = result.converged_index
    breaks = jump_breaks(result.odometry_jump_m, JUMP_M)
    split = ci if ci > 0 else (s if ci < 0 else 0)
    for entity, lo, hi in (("world/reported_path/early", 0, split),
                           ("world/reported_path", max(split - 1, 0), s)):  # fmt: skip
        if hi - lo < 2:
            continue
        rows, strips, counts = growing_strips(pose[:, :2], lo, hi, breaks)
        rec.send_columns(
            entity,
            indexes=time_columns(result.t_ns[rows], rows),
            columns=rr.LineStrips2D.columns(strips=strips).partition(counts),
        )
    if result.online_pose is not None:
        rec.send_columns(
            "world/online_estimate",
            indexes=time_columns(result.t_ns, np.arange(s, dtype=np.int64)),
            columns=rr.Points2D.columns(positions=result.online_pose[:, :2]),
        )
        if ci >= 0 and s - ci >= 2:
            on = result.online_pose
            jump = np.zeros(s)
            jump[1:] = np.abs(
                np.linalg.norm(np.diff(on[:, :2], axis=0), axis=1)
                - np.linalg.norm(np.diff(scans.odom[:, :2], axis=0), axis=1)
            )
            rows, strips, counts = growing_strips(on[:, :2], ci, s, jump_breaks(jump, JUMP_M))
            rec.send_columns(
                "world/online_estimate/path",
                indexes=time_columns(result.t_ns[rows], rows),
                columns=rr.LineStrips2D.columns(strips=strips).partition(counts),
            )
    first, dr = dead_reckoning(scans.odom, pose, result.converged)
    if first >= 0 and s - first >= 2:
        rows, strips, counts = growing_strips(dr[:, :2], first, s, np.zeros(s, dtype=np.bool_))
        rec.send_columns(
            "world/dead_reckoning",
            indexes=time_columns(result.t_ns[rows], rows),
            columns=rr.LineStrips2D.columns(strips=strips).partition(counts),
        )


def _log_estimate(rec: Any, result: RunResult, times: list[Any]) -> None:
    """Log the reported pose marker, its halo, heading and (converged) covariance ellipse."""
    import rerun as rr

    pose = result.pose
    # Before convergence the marker is faint: the estimate does not mean much yet.
    alpha = np.where(result.converged, 255, style.EARLY_ALPHA).astype(np.uint8)[:, None]
    for entity, rgb in (("world/estimate", style.ESTIMATE), ("world/estimate/halo", (255,) * 3)):
        colors = np.concatenate([np.tile(np.array(rgb, np.uint8), (len(pose), 1)), alpha], 1)
        rec.send_columns(
            entity,
            indexes=times,
            columns=rr.Points2D.columns(positions=pose[:, :2], colors=colors),
        )
    heading = 1.5 * np.stack([np.cos(pose[:, 2]), np.sin(pose[:, 2])], axis=1)
    rec.send_columns(
        "world/estimate/heading",
        indexes=times,
        columns=rr.Arrows2D.columns(origins=pose[:, :2], vectors=heading),
    )
    ellipses = covariance_ellipses(pose, result.cov)
    extent = np.max(np.linalg.norm(ellipses - pose[:, None, :2], axis=2), axis=1)
    show = result.converged & (extent <= _ELLIPSE_MAX_M)
    rec.send_columns(
        "world/estimate/covariance",
        indexes=times,
        columns=rr.LineStrips2D.columns(strips=list(ellipses[show]))
        .partition(show.astype(np.int64)),
    )  # fmt: skip


def _log_scan(rec: Any, beams: BeamClasses, times: list[Any], expected_ranges: bool) -> None:
    """Log the scan as rays from the laser (max readings clipped) and its end points.

    Invalid readings (NaN) are not drawn: no ray, no end point, no expected point.
    """
    import rerun as rr

    s = beams.classes.shape[0]
    if s == 0:
        return
    origin = beams.laser_pose[:, None, :2].astype(np.float32)
    ends = beams.end_points.copy()
    is_max = beams.classes == MAX
    drawn = beams.drawn()
    n_drawn = drawn.sum(axis=1)
    d = ends - origin
    length = np.linalg.norm(d, axis=2, keepdims=True)
    clipped = origin + d * (style.MAX_RAY_DRAWN_M / np.maximum(length, 1e-9))
    ends[is_max] = clipped[is_max]
    segs = np.stack([np.broadcast_to(origin, ends.shape), ends], axis=2)[drawn]
    ids = beams.classes[drawn].astype(np.uint16)
    lut = np.array([(*style.CLASS_COLORS[k], _RAY_ALPHA) for k in sorted(style.CLASS_COLORS)])
    rec.send_columns(
        "world/scan/rays",
        indexes=times,
        columns=rr.LineStrips2D.columns(
            strips=segs, class_ids=ids, colors=lut[ids].astype(np.uint8)
        ).partition(n_drawn),
    )
    keep = ~is_max & drawn
    rec.send_columns(
        "world/scan/end_points",
        indexes=times,
        columns=rr.Points2D.columns(
            positions=beams.end_points[keep], class_ids=beams.classes[keep].astype(np.uint16)
        ).partition(keep.sum(axis=1)),
    )
    if expected_ranges:
        rec.log(
            "world/scan/expected",
            rr.Points2D.from_fields(
                radii=-1.5, draw_order=style.DRAW["expected"], colors=[(120, 120, 120)]
            ),
            static=True,
        )
        rec.send_columns(
            "world/scan/expected",
            indexes=times,
            columns=rr.Points2D.columns(positions=beams.expected_points[drawn])
            .partition(n_drawn),
        )  # fmt: skip


def log_all(
    rec: Any,
    scans: ScanSequence,
    result: RunResult,
    grid: OccupancyGrid,
    beams: BeamClasses,
    info: RecordingInfo,
    particles: ParticleHistory | None,
    expected_ranges: bool,
) -> int:
    """Log every entity; return the number of particle points written."""
    import rerun as rr

    s = len(result.t_ns)
    steps = np.arange(s, dtype=np.int64)
    times = time_columns(result.t_ns, steps)
    log_world_frame(rec)
    log_map(rec, "world/map", grid)
    log_styles(rec, view_bounds(grid, result))

    n_points = 0
    if particles is not None and len(particles) == s and s:
        xy = np.stack([particles.x, particles.y], axis=1)
        n_points = int(xy.shape[0])
        colors = style.weight_colors(particles.mass)
        colors[particles.injected] = style.INJECTED
        rec.send_columns(
            "world/particles",
            indexes=times,
            columns=rr.Points2D.columns(positions=xy, colors=colors).partition(particles.lengths),
        )
        c_lengths = particles.challenger_lengths
        if c_lengths.any():
            rec.send_columns(
                "world/challenger",
                indexes=times,
                columns=rr.Points2D.columns(positions=particles.challenger_xy).partition(c_lengths),
            )
    if s:
        _log_estimate(rec, result, times)
        _log_paths(rec, scans, result)
        _log_scan(rec, beams, times, expected_ranges)
        log_metrics(rec, result, time_columns, _EPOCH_THRESHOLD_NS)
    found = moments(result) if s else []
    title = info.log_name
    panel = run_panel(title, info.source, info.seed, info.results, info.settings, found)
    rec.log("info", rr.TextDocument(panel, media_type="text/markdown"), static=True)
    params = settings_markdown(info.config_toml, beams.counts())
    rec.log("parameters", rr.TextDocument(params, media_type="text/markdown"), static=True)
    return n_points


def entity_paths(expected_ranges: bool = False) -> Sequence[str]:
    """Return the entity paths a recording holds (``world/scan/expected`` if asked for)."""
    return (*ENTITIES, "world/scan/expected") if expected_ranges else ENTITIES


__all__ = [
    "APPLICATION_ID",
    "ENTITIES",
    "SCAN_TIME",
    "STEP",
    "RecordingInfo",
    "RecordingStats",
    "blueprint_for",
    "entity_paths",
    "log_all",
    "log_styles",
    "time_columns",
    "write_recording",
]
