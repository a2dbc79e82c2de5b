"""Write one localization run as a Rerun recording (.rrd) that opens ready to read.

Everything is sent after the run from whole-run arrays (``send_columns``), on two timelines:
``step`` (scan index) and ``scan_time`` (the log's clock: a duration from the log's zero, or a
timestamp when the log is stamped in Unix time). Entities, in map coordinates (metres):

- ``world/map``: the occupancy map as an image, scaled by a static transform (static);
- ``world/particles``: the particle cloud of each step, thinned, coloured by relative mass
  (random poses injected into it by augmented MCL's "mix" mode in orange);
  ``world/challenger``: augmented MCL's challenger cloud, while there is one (cyan);
- ``world/estimate``: the pose (``/heading`` arrow, ``/covariance`` 2-sigma ellipse) and
  ``/trajectory`` (the path so far): the run's estimate, by default the smoothed (offline)
  one; ``world/online_estimate``: the filter's heaviest cluster at each step, when the
  estimate is the smoothed one (where they differ, the filter was between basins);
- ``world/scan/end_points``: the scan drawn from the estimate, class ids hit / short / max /
  unexplained (``world/scan`` holds the annotation context); ``world/scan/expected``: the
  ray-cast expected end points (optional);
- ``world/dead_reckoning``: odometry alone, aligned at the first converged pose;
- ``metrics/*``: ESS, particle count, position spread, scan agreement, compute ms per step;
  augmented MCL's w_slow and w_fast, injected poses, challenger poses and challenger score;
- ``info``: a markdown panel with the log, seed, parameters and results.

Rerun's 2D view draws +y *down* the screen (image convention); ``log_world_frame`` flips
``world`` so that the map's +y points up and counter-clockwise headings turn counter-clockwise
on screen.
"""

from __future__ import annotations

import contextlib
import math
import os
import time
import uuid
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from converters.atomic import atomic_path
from mcl.run import RunResult
from mcl.types import F32, F64, OccupancyGrid, ScanSequence
from recordings.beams import CLASS_NAMES, HIT, MAX, SHORT, UNEXPLAINED, BeamClasses
from recordings.particles import ParticleHistory
from recordings.scene import (
    covariance_ellipses,
    dead_reckoning,
    log_map,
    log_world_frame,
    mass_colors,
    world_bounds,
)

APPLICATION_ID = "wean-mcl"
STEP = "step"
SCAN_TIME = "scan_time"
# Unix-time stamps (ns) are beyond ~3 years; a course log's clock starts near zero.
_EPOCH_THRESHOLD_NS = 10**17

ENTITIES = (
    "world/map",
    "world/particles",
    "world/challenger",
    "world/estimate",
    "world/estimate/heading",
    "world/estimate/covariance",
    "world/estimate/trajectory",
    "world/scan/end_points",
    "world/dead_reckoning",
    "metrics/ess",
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
    "info",
)
INJECTED_COLOR = (255, 70, 0)
CHALLENGER_COLOR = (0, 230, 230)  # augmented MCL's challenger cloud

CLASS_COLORS: dict[int, tuple[int, int, int]] = {
    HIT: (40, 200, 80),
    SHORT: (255, 160, 0),
    MAX: (120, 140, 255),
    UNEXPLAINED: (235, 40, 40),
}

_MAX_TRAJECTORY_POINTS = 2000  # per drawn path; longer paths are decimated
_MAX_TRAJECTORY_ROWS = 1000  # path snapshots; longer runs update the path every few steps


@dataclass(frozen=True)
class RecordingInfo:
    """What the text panel says: the log, the seed, the parameters and the results."""

    log_name: str
    source: str
    seed: int
    config_toml: str
    results: Mapping[str, Any]


@dataclass(frozen=True)
class RecordingStats:
    """What ``write_recording`` wrote."""

    path: Path
    size_bytes: int
    seconds: float
    n_steps: int
    n_particle_points: int


def _time_columns(t_ns: NDArray[np.int64], steps: NDArray[np.int64]) -> list[Any]:
    import rerun as rr

    if t_ns.size and int(t_ns.min()) > _EPOCH_THRESHOLD_NS:
        when = rr.TimeColumn(SCAN_TIME, timestamp=t_ns.astype("datetime64[ns]"))
    else:
        when = rr.TimeColumn(SCAN_TIME, duration=t_ns.astype("timedelta64[ns]"))
    return [rr.TimeColumn(STEP, sequence=steps), when]


def _growing_paths(xy: F64, first: int, n_steps: int) -> tuple[NDArray[np.int64], list[F32]]:
    """Return (steps, paths): at each listed step the path xy[first:step + 1], decimated."""
    stride = max(1, math.ceil((n_steps - first) / _MAX_TRAJECTORY_ROWS))
    rows = np.arange(first, n_steps, stride, dtype=np.int64)
    if rows.size and rows[-1] != n_steps - 1:
        rows = np.append(rows, n_steps - 1)
    xy32 = xy[:, :2].astype(np.float32)
    paths = []
    for r in rows.tolist():
        seg = xy32[first : r + 1]
        d = max(1, math.ceil(seg.shape[0] / _MAX_TRAJECTORY_POINTS))
        if d > 1:
            seg = np.concatenate([seg[::d], seg[-1:]])
        if seg.shape[0] == 1:
            seg = np.concatenate([seg, seg])
        paths.append(seg)
    return rows, paths


def _markdown(info: RecordingInfo, result: RunResult, counts: Mapping[str, int]) -> str:
    lines = [f"# {info.log_name}", "", f"- source: `{info.source}`", f"- seed: {info.seed}"]
    lines += [f"- scans: {len(result.t_ns)}", "", "## Results", ""]
    lines += ["| | |", "|---|---|"]
    for key, value in info.results.items():
        text = f"{value:.4g}" if isinstance(value, float) else str(value)
        lines.append(f"| {key} | {text} |")
    total = max(sum(counts.values()), 1)
    lines += ["", "## Beams (from the estimate)", "", "| class | beams | share |", "|---|---|---|"]
    for name, n in counts.items():
        lines.append(f"| {name} | {n} | {n / total:.3f} |")
    lines += ["", "## Parameters", "", "```toml", info.config_toml.rstrip(), "```", ""]
    return "\n".join(lines)


def make_blueprint(grid: OccupancyGrid) -> Any:
    """Return the layout: the map view on the left, the time series and the text on the right."""
    import rerun.blueprint as rrb

    return rrb.Blueprint(
        rrb.Horizontal(
            rrb.Spatial2DView(
                name="Map", origin="/", contents="/world/**", visual_bounds=world_bounds(grid)
            ),
            rrb.Vertical(
                rrb.TimeSeriesView(
                    name="Scan agreement",
                    origin="/metrics/scan_agreement",
                    axis_y=rrb.ScalarAxis(range=(0.0, 1.0)),
                ),
                rrb.TimeSeriesView(
                    name="ESS and particle count",
                    contents=["/metrics/ess", "/metrics/n_particles"],
                ),
                rrb.TimeSeriesView(name="Position spread (m)", origin="/metrics/spread_m"),
                rrb.TimeSeriesView(
                    name="Augmented MCL: w_slow, w_fast, challenger score (nats per beam)",
                    contents=["/metrics/w_slow", "/metrics/w_fast", "/metrics/challenger_score"],
                ),
                rrb.TimeSeriesView(
                    name="Injected particles, challenger poses, kept hypotheses",
                    contents=[
                        "/metrics/injected",
                        "/metrics/challenger",
                        "/metrics/kept_hypotheses",
                    ],
                ),
                rrb.TimeSeriesView(name="Compute per step (ms)", origin="/metrics/compute_ms"),
                rrb.TextDocumentView(name="Run", origin="/info"),
                row_shares=[1, 1, 1, 1, 1, 1, 1.6],
            ),
            column_shares=[3, 2],
        ),
        rrb.TimePanel(timeline=SCAN_TIME),
        rrb.SelectionPanel(state="collapsed"),
        collapse_panels=False,
    )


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
            rec.save(str(tmp), default_blueprint=make_blueprint(grid))
            rec.send_recording_name(f"{info.log_name} seed {info.seed}")
            n_points = _log_all(rec, scans, result, grid, beams, info, particles, expected_ranges)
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


def _log_all(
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
    times = _time_columns(result.t_ns, steps)

    # --- static: map, styles, annotation context --------------------------------------------
    log_world_frame(rec)
    log_map(rec, "world/map", grid)
    rec.log(
        "world/scan",
        rr.AnnotationContext(
            [
                rr.AnnotationInfo(id=k, label=CLASS_NAMES[k], color=CLASS_COLORS[k])
                for k in sorted(CLASS_NAMES)
            ]
        ),
        static=True,
    )
    rec.log("world/particles", rr.Points2D.from_fields(radii=-1.5, draw_order=20.0), static=True)
    rec.log(
        "world/challenger",
        rr.Points2D.from_fields(radii=-1.5, draw_order=19.0, colors=[CHALLENGER_COLOR]),
        static=True,
    )
    rec.log(
        "world/scan/end_points", rr.Points2D.from_fields(radii=-2.0, draw_order=25.0), static=True
    )
    rec.log(
        "world/estimate",
        rr.Points2D.from_fields(radii=-5.0, draw_order=31.0),
        static=True,
    )
    rec.log(
        "world/estimate/heading",
        rr.Arrows2D.from_fields(radii=-1.5, draw_order=32.0, colors=[(255, 255, 255)]),
        static=True,
    )
    rec.log(
        "world/estimate/covariance",
        rr.LineStrips2D.from_fields(radii=-1.5, draw_order=30.0, colors=[(255, 60, 200)]),
        static=True,
    )
    rec.log(
        "world/estimate/trajectory",
        rr.LineStrips2D.from_fields(radii=-1.5, draw_order=16.0, colors=[(255, 60, 200)]),
        static=True,
    )
    rec.log(
        "world/online_estimate",
        rr.Points2D.from_fields(radii=-3.0, draw_order=29.0, colors=[(235, 235, 235)]),
        static=True,
    )
    rec.log(
        "world/dead_reckoning",
        rr.LineStrips2D.from_fields(radii=-1.5, draw_order=15.0, colors=[(0, 190, 255)]),
        static=True,
    )
    series = {
        "ess": ("ESS", (230, 120, 20)),
        "n_particles": ("particles", (120, 120, 120)),
        "spread_m": ("position spread (m)", (60, 160, 240)),
        "scan_agreement": ("scan agreement", (40, 200, 80)),
        "compute_ms": ("compute (ms)", (200, 80, 200)),
        "injected": ("injected particles", INJECTED_COLOR),
        "kept_hypotheses": ("kept hypotheses", (150, 90, 220)),
        "w_slow": ("log w_slow", (90, 90, 200)),
        "w_fast": ("log w_fast", (240, 90, 90)),
        "challenger": ("challenger poses", CHALLENGER_COLOR),
        "challenger_score": ("challenger score (nats per beam)", CHALLENGER_COLOR),
    }
    for key, (name, color) in series.items():
        rec.log(
            f"metrics/{key}", rr.SeriesLines(names=name, colors=[color], widths=1.5), static=True
        )

    # --- particles ----------------------------------------------------------------------------
    n_points = 0
    if particles is not None and len(particles) == s and s:
        lengths = particles.lengths
        xy = np.stack([particles.x, particles.y], axis=1)
        n_points = int(xy.shape[0])
        colors = mass_colors(particles.mass)
        colors[particles.injected] = INJECTED_COLOR
        rec.send_columns(
            "world/particles",
            indexes=times,
            columns=rr.Points2D.columns(positions=xy, colors=colors).partition(lengths),
        )
        c_lengths = particles.challenger_lengths
        if c_lengths.any():
            rec.send_columns(
                "world/challenger",
                indexes=times,
                columns=rr.Points2D.columns(positions=particles.challenger_xy).partition(c_lengths),
            )

    if s:
        # --- estimate: pose, heading, covariance ellipse, growing trajectory ------------------
        pose = result.pose
        conv_color = np.where(
            result.converged[:, None], np.array([[255, 60, 200]]), np.array([[255, 200, 0]])
        ).astype(np.uint8)
        rec.send_columns(
            "world/estimate",
            indexes=times,
            columns=rr.Points2D.columns(positions=pose[:, :2], colors=conv_color),
        )
        heading = 0.8 * np.stack([np.cos(pose[:, 2]), np.sin(pose[:, 2])], axis=1)
        rec.send_columns(
            "world/estimate/heading",
            indexes=times,
            columns=rr.Arrows2D.columns(origins=pose[:, :2], vectors=heading),
        )
        ellipses = covariance_ellipses(pose, result.cov)
        rec.send_columns(
            "world/estimate/covariance",
            indexes=times,
            columns=rr.LineStrips2D.columns(strips=ellipses),
        )
        rows, paths = _growing_paths(pose, 0, s)
        rec.send_columns(
            "world/estimate/trajectory",
            indexes=_time_columns(result.t_ns[rows], rows),
            columns=rr.LineStrips2D.columns(strips=paths),
        )
        if result.online_pose is not None:
            rec.send_columns(
                "world/online_estimate",
                indexes=times,
                columns=rr.Points2D.columns(positions=result.online_pose[:, :2]),
            )

        # --- dead reckoning -----------------------------------------------------------------
        first, dr = dead_reckoning(scans.odom, pose, result.converged)
        if first >= 0:
            rows, paths = _growing_paths(dr, first, s)
            rec.send_columns(
                "world/dead_reckoning",
                indexes=_time_columns(result.t_ns[rows], rows),
                columns=rr.LineStrips2D.columns(strips=paths),
            )

        # --- scan end points ------------------------------------------------------------------
        b = beams.end_points.shape[1]
        rec.send_columns(
            "world/scan/end_points",
            indexes=times,
            columns=rr.Points2D.columns(
                positions=beams.end_points.reshape(-1, 2),
                class_ids=beams.classes.reshape(-1).astype(np.uint16),
            ).partition(np.full(s, b)),
        )
        if expected_ranges:
            rec.log(
                "world/scan/expected",
                rr.Points2D.from_fields(radii=-1.5, draw_order=24.0, colors=[(200, 200, 200)]),
                static=True,
            )
            rec.send_columns(
                "world/scan/expected",
                indexes=times,
                columns=rr.Points2D.columns(positions=beams.expected_points.reshape(-1, 2))
                .partition(np.full(s, b)),
            )  # fmt: skip

        # --- time series ----------------------------------------------------------------------
        metrics: dict[str, F64] = {
            "ess": result.ess,
            "n_particles": result.n_particles.astype(np.float64),
            "spread_m": result.spread_m,
            "scan_agreement": result.scan_agreement,
            "compute_ms": result.compute_ms,
        }
        rs = result.recovery
        if rs is not None:
            metrics["injected"] = rs.n_injected.astype(np.float64)
            metrics["kept_hypotheses"] = rs.n_kept.astype(np.float64)
            metrics["w_slow"] = rs.log_w_slow
            metrics["w_fast"] = rs.log_w_fast
            metrics["challenger"] = rs.n_challenger.astype(np.float64)
            metrics["challenger_score"] = rs.challenger_score
        for key, values in metrics.items():
            ok = np.isfinite(values)
            if not ok.any():
                continue
            rec.send_columns(
                f"metrics/{key}",
                indexes=_time_columns(result.t_ns[ok], steps[ok]),
                columns=rr.Scalars.columns(scalars=values[ok]),
            )

    rec.log(
        "info",
        rr.TextDocument(_markdown(info, result, beams.counts()), media_type="text/markdown"),
        static=True,
    )
    return n_points


def entity_paths(expected_ranges: bool = False) -> Sequence[str]:
    """Return the entity paths a recording holds (``world/scan/expected`` if asked for)."""
    return (*ENTITIES, "world/scan/expected") if expected_ranges else ENTITIES
