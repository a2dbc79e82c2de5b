"""Write one landmark localization run as a Rerun recording (.rrd) that opens ready to read.

Everything is sent after the run from whole-run arrays (``send_columns``) on two timelines,
``step`` (measurement index) and ``sensor_time`` (the log's clock, a duration or a timestamp).
Entities, in map coordinates (metres):

- ``world/map``: the free/obstacle grid as an image, scaled by a static transform (if any);
- ``world/landmarks``: the known landmarks, labelled with their ids (static);
- ``world/particles``: the particle cloud of each step (thinned), coloured by relative mass;
- ``world/ranges``: the measured range circles of each step, centred on the landmarks;
- ``world/bearings``: segments from the estimate along each measured bearing (if any);
- ``world/estimate`` (+ ``/heading``, ``/trajectory``) and ``world/truth`` (+ ``/heading``,
  ``/trajectory``, simulations only);
- ``metrics/*``: position error (with truth), ESS, particle count, spread, range agreement,
  compute ms per step;
- ``info``: a markdown panel with the source, seed, parameters and results.

The map view is Rerun's 2D view: +y points *down* the screen (image convention).
"""

from __future__ import annotations

import contextlib
import math
import os
import time
import uuid
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from converters.atomic import atomic_path
from mcl.landmarks.filter import LandmarkRunResult
from mcl.landmarks.map import LandmarkMap, LandmarkSequence
from mcl.types import F32, F64, I64
from recordings.layout import whole_run_axis
from recordings.particles import ParticleHistory
from recordings.rerun_recording import APPLICATION_ID, RecordingStats
from recordings.scene import log_map, log_world_frame
from recordings.style import weight_colors

STEP = "step"
SENSOR_TIME = "sensor_time"
_EPOCH_THRESHOLD_NS = 10**17
_CIRCLE_POINTS = 65
_MAX_PATH_ROWS = 1000
_MAX_PATH_POINTS = 2000

ENTITIES = (
    "world/landmarks",
    "world/particles",
    "world/ranges",
    "world/estimate",
    "world/estimate/heading",
    "world/estimate/trajectory",
    "metrics/ess",
    "metrics/n_particles",
    "metrics/spread_m",
    "metrics/range_agreement",
    "metrics/compute_ms",
    "info",
)
GRID_ENTITIES = ("world/map",)
TRUTH_ENTITIES = (
    "world/truth", "world/truth/heading", "world/truth/trajectory", "metrics/error_m",
)  # fmt: skip
BEARING_ENTITIES = ("world/bearings",)

# Tableau 10: one colour per landmark (cycled).
_PALETTE = np.array(
    [
        (78, 121, 167), (242, 142, 43), (225, 87, 89), (118, 183, 178), (89, 161, 79),
        (237, 201, 72), (176, 122, 161), (255, 157, 167), (156, 117, 95), (186, 176, 172),
    ],
    dtype=np.uint8,
)  # fmt: skip
ESTIMATE_COLOR = (255, 60, 200)
TRUTH_COLOR = (40, 200, 80)


@dataclass(frozen=True)
class LandmarkRecordingInfo:
    """What the text panel says: the source, the seed, the parameters and the results."""

    name: str
    source: str
    seed: int
    parameters: Mapping[str, Any]
    results: Mapping[str, Any]


def entity_paths(has_grid: bool, has_truth: bool, has_bearing: bool) -> tuple[str, ...]:
    """Return the entity paths a recording of such a run holds."""
    out = ENTITIES + (GRID_ENTITIES if has_grid else ())
    out += TRUTH_ENTITIES if has_truth else ()
    return out + (BEARING_ENTITIES if has_bearing else ())


def landmark_colors(index: I64) -> NDArray[np.uint8]:
    """Return uint8 (K, 3) colours of landmarks by their position in the map (K,)."""
    out: NDArray[np.uint8] = _PALETTE[np.asarray(index, dtype=np.int64) % len(_PALETTE)]
    return out


def range_circles(cx: F64, cy: F64, r: F64, n_points: int = _CIRCLE_POINTS) -> F32:
    """Return float32 (K, n_points, 2) closed circles of radius r (K,) about (cx, cy) (K,)."""
    t = np.linspace(0.0, 2.0 * math.pi, n_points)
    out = np.empty((cx.shape[0], n_points, 2), dtype=np.float32)
    out[:, :, 0] = cx[:, None] + r[:, None] * np.cos(t)[None, :]
    out[:, :, 1] = cy[:, None] + r[:, None] * np.sin(t)[None, :]
    return out


def growing_paths(xy: F64, n_steps: int) -> tuple[I64, list[F32]]:
    """Return (steps, paths): at each listed step the path xy[:step + 1] (S, 2+), decimated."""
    stride = max(1, math.ceil(n_steps / _MAX_PATH_ROWS))
    rows = np.arange(0, n_steps, stride, dtype=np.int64)
    if rows.size and rows[-1] != n_steps - 1:
        rows = np.append(rows, n_steps - 1)
    xy32 = xy[:, :2].astype(np.float32)
    paths = []
    for r in rows.tolist():
        seg = xy32[: r + 1]
        d = max(1, math.ceil(seg.shape[0] / _MAX_PATH_POINTS))
        if d > 1:
            seg = np.concatenate([seg[::d], seg[-1:]])
        if seg.shape[0] == 1:
            seg = np.concatenate([seg, seg])
        paths.append(seg)
    return rows, paths


def _times(t_ns: I64, steps: I64) -> list[Any]:
    import rerun as rr

    if t_ns.size and int(t_ns.min()) > _EPOCH_THRESHOLD_NS:
        when = rr.TimeColumn(SENSOR_TIME, timestamp=t_ns.astype("datetime64[ns]"))
    else:
        when = rr.TimeColumn(SENSOR_TIME, duration=t_ns.astype("timedelta64[ns]"))
    return [rr.TimeColumn(STEP, sequence=steps), when]


def blueprint(lmap: LandmarkMap, has_truth: bool) -> Any:
    """Return the layout: the map view on the left; the "Run" panel and grouped plots, each
    over the whole run with the cursor, on the right."""
    import rerun.blueprint as rrb

    x0, y0, x1, y1 = lmap.bounds_m()
    axis = whole_run_axis()

    def plot(name: str, contents: list[str], y: tuple[float, float] | None = None) -> Any:
        return rrb.TimeSeriesView(
            name=name, contents=contents, axis_x=axis,
            axis_y=rrb.ScalarAxis(range=y, zoom_lock=True) if y else None,
            plot_legend=rrb.PlotLegend(corner="RightTop", visible=True),
        )  # fmt: skip

    error = ["/metrics/error_m", "/metrics/spread_m"] if has_truth else ["/metrics/spread_m"]
    series: list[Any] = [
        rrb.TextDocumentView(name="Run", origin="/info"),
        plot("Position error and spread (m)" if has_truth else "Position spread (m)", error),
        plot("Range agreement (0-1)", ["/metrics/range_agreement"], (0.0, 1.3)),
        rrb.Tabs(
            plot("ESS and particle count", ["/metrics/ess", "/metrics/n_particles"]),
            plot("Compute per step (ms)", ["/metrics/compute_ms"]),
        ),
    ]
    return rrb.Blueprint(
        rrb.Horizontal(
            rrb.Spatial2DView(
                name="Map",
                origin="/",
                contents="/world/**",
                # the y-flip of log_world_frame: map +y points up on screen
                visual_bounds=rrb.VisualBounds2D(x_range=[x0, x1], y_range=[-y1, -y0]),
            ),
            rrb.Vertical(*series, row_shares=[1.3, 1, 1, 1]),
            column_shares=[3, 2],
        ),
        rrb.TimePanel(timeline=SENSOR_TIME, state="collapsed"),
        rrb.BlueprintPanel(state="collapsed"),
        rrb.SelectionPanel(state="collapsed"),
    )


def _markdown(info: LandmarkRecordingInfo, n_steps: int, n_landmarks: int) -> str:
    """Return the "Run" panel: one title line, then results beside parameters (one table)."""
    lines = [f"**{info.name}** · seed {info.seed} · {n_steps} steps · {n_landmarks} landmarks"
             f" · `{Path(info.source).name}`", "",
             "| result | value | parameter | value |", "|:--|--:|:--|:--|"]  # fmt: skip
    left = [(k, f"{v:.4g}" if isinstance(v, float) else str(v)) for k, v in info.results.items()]
    right = [(k, str(v)) for k, v in info.parameters.items()]
    for i in range(max(len(left), len(right))):
        a = left[i] if i < len(left) else ("", "")
        b = right[i] if i < len(right) else ("", "")
        lines.append(f"| {a[0]} | {a[1]} | {b[0]} | {b[1]} |")
    return "\n".join(lines) + "\n"


def write_landmark_recording(
    path: str | os.PathLike[str],
    *,
    lmap: LandmarkMap,
    seq: LandmarkSequence,
    result: LandmarkRunResult,
    info: LandmarkRecordingInfo,
    particles: ParticleHistory | None = None,
    recording_id: str | None = None,
) -> RecordingStats:
    """Write the recording of one landmark run to ``path`` (temp file + rename)."""
    import rerun as rr

    start = time.perf_counter()
    out = Path(path)
    has_truth = result.truth is not None
    rec = rr.RecordingStream(
        APPLICATION_ID, recording_id=recording_id or uuid.uuid4().hex, send_properties=True
    )
    try:
        with atomic_path(out) as tmp:
            rec.save(str(tmp), default_blueprint=blueprint(lmap, has_truth))
            rec.send_recording_name(f"{info.name} seed {info.seed}")
            n_points = _log_all(rec, lmap, seq, result, info, particles)
            rec.flush()
            rec.disconnect()
    except BaseException:
        with contextlib.suppress(Exception):
            rec.disconnect()
        raise
    return RecordingStats(
        path=out, size_bytes=out.stat().st_size, seconds=time.perf_counter() - start,
        n_steps=len(seq), n_particle_points=n_points,
    )  # fmt: skip


def _log_static(rec: Any, lmap: LandmarkMap, has_truth: bool) -> None:
    """Log the map, the landmarks and every entity's styling once."""
    import rerun as rr

    g = lmap.grid
    log_world_frame(rec)
    if g is not None:
        log_map(rec, "world/map", g)
    rec.log(
        "world/landmarks",
        rr.Points2D(
            np.stack([lmap.x_m, lmap.y_m], axis=1),
            radii=-7.0, colors=landmark_colors(np.arange(len(lmap))),
            labels=[f"L{i}" for i in lmap.ids.tolist()], show_labels=True, draw_order=40.0,
        ),
        static=True,
    )  # fmt: skip
    styles: list[tuple[str, Any]] = [
        ("world/particles", rr.Points2D.from_fields(radii=-1.5, draw_order=20.0)),
        ("world/ranges", rr.LineStrips2D.from_fields(radii=-1.0, draw_order=18.0)),
        ("world/bearings", rr.LineStrips2D.from_fields(radii=-1.0, draw_order=19.0)),
        ("world/estimate", rr.Points2D.from_fields(radii=-5.0, draw_order=31.0,
                                                    colors=[ESTIMATE_COLOR])),
        ("world/estimate/heading", rr.Arrows2D.from_fields(radii=-1.5, draw_order=32.0,
                                                            colors=[ESTIMATE_COLOR])),
        ("world/estimate/trajectory", rr.LineStrips2D.from_fields(radii=-1.5, draw_order=16.0,
                                                                   colors=[ESTIMATE_COLOR])),
    ]  # fmt: skip
    if has_truth:
        styles += [
            ("world/truth", rr.Points2D.from_fields(radii=-4.0, draw_order=30.0,
                                                     colors=[TRUTH_COLOR])),
            ("world/truth/heading", rr.Arrows2D.from_fields(radii=-1.5, draw_order=30.5,
                                                             colors=[TRUTH_COLOR])),
            ("world/truth/trajectory", rr.LineStrips2D.from_fields(radii=-1.5, draw_order=15.0,
                                                                    colors=[TRUTH_COLOR])),
        ]  # fmt: skip
    for entity, archetype in styles:
        rec.log(entity, archetype, static=True)
    series = {
        "error_m": ("position error (m)", (235, 40, 40)),
        "ess": ("ESS", (230, 120, 20)),
        "n_particles": ("particles", (120, 120, 120)),
        "spread_m": ("position spread (m)", (60, 160, 240)),
        "range_agreement": ("range agreement", (40, 200, 80)),
        "compute_ms": ("compute (ms)", (200, 80, 200)),
    }
    for key, (name, color) in series.items():
        if key == "error_m" and not has_truth:
            continue
        rec.log(
            f"metrics/{key}", rr.SeriesLines(names=name, colors=[color], widths=1.5), static=True
        )


def _log_all(
    rec: Any,
    lmap: LandmarkMap,
    seq: LandmarkSequence,
    result: LandmarkRunResult,
    info: LandmarkRecordingInfo,
    particles: ParticleHistory | None,
) -> int:
    """Log every entity; return the number of particle points written."""
    import rerun as rr

    run = result.run
    s = len(seq)
    steps = np.arange(s, dtype=np.int64)
    times = _times(seq.t_ns, steps)
    _log_static(rec, lmap, result.truth is not None)
    rec.log(
        "info", rr.TextDocument(_markdown(info, s, len(lmap)), media_type="text/markdown"),
        static=True,
    )  # fmt: skip
    if s == 0:
        return 0

    n_points = 0
    if particles is not None and len(particles) == s:
        xy = np.stack([particles.x, particles.y], axis=1)
        n_points = int(xy.shape[0])
        rec.send_columns(
            "world/particles",
            indexes=times,
            columns=rr.Points2D.columns(
                positions=xy, colors=weight_colors(particles.mass)
            ).partition(particles.lengths),
        )

    # --- measured ranges (circles about the landmarks) and bearings ----------------------------
    index = lmap.index_of(seq.ids)
    known = index >= 0
    step_of = np.repeat(steps, np.diff(seq.start))[known]
    counts = np.bincount(step_of, minlength=s)
    ki = index[known]
    circles = range_circles(lmap.x_m[ki], lmap.y_m[ki], seq.range_m[known])
    rec.send_columns(
        "world/ranges",
        indexes=times,
        columns=rr.LineStrips2D.columns(strips=list(circles), colors=landmark_colors(ki)).partition(
            counts
        ),
    )
    if seq.has_bearing:
        b = seq.bearing_rad[known]
        ok = np.isfinite(b)
        p = run.pose[step_of]
        ang = p[:, 2] + np.where(ok, b, 0.0)
        r = np.where(ok, seq.range_m[known], 0.0)
        seg = np.empty((ki.shape[0], 2, 2), dtype=np.float32)
        seg[:, 0] = p[:, :2]
        seg[:, 1, 0] = p[:, 0] + r * np.cos(ang)
        seg[:, 1, 1] = p[:, 1] + r * np.sin(ang)
        rec.send_columns(
            "world/bearings",
            indexes=times,
            columns=rr.LineStrips2D.columns(strips=list(seg), colors=landmark_colors(ki)).partition(
                counts
            ),
        )

    # --- estimate and truth -------------------------------------------------------------------
    tracks: list[tuple[str, F64]] = [("world/estimate", run.pose)]
    if result.truth is not None:
        tracks.append(("world/truth", result.truth))
    for entity, pose in tracks:
        rec.send_columns(entity, indexes=times, columns=rr.Points2D.columns(positions=pose[:, :2]))
        heading = 0.4 * np.stack([np.cos(pose[:, 2]), np.sin(pose[:, 2])], axis=1)
        rec.send_columns(
            f"{entity}/heading",
            indexes=times,
            columns=rr.Arrows2D.columns(origins=pose[:, :2], vectors=heading),
        )
        rows, paths = growing_paths(pose, s)
        rec.send_columns(
            f"{entity}/trajectory",
            indexes=_times(seq.t_ns[rows], rows),
            columns=rr.LineStrips2D.columns(strips=paths),
        )

    # --- time series --------------------------------------------------------------------------
    metrics: dict[str, F64] = {
        "ess": run.ess,
        "n_particles": run.n_particles.astype(np.float64),
        "spread_m": run.spread_m,
        "range_agreement": run.scan_agreement,
        "compute_ms": run.compute_ms,
    }
    err = result.position_error_m
    if err is not None:
        metrics["error_m"] = err
    for key, values in metrics.items():
        ok = np.isfinite(values)
        if ok.any():
            rec.send_columns(
                f"metrics/{key}",
                indexes=_times(seq.t_ns[ok], steps[ok]),
                columns=rr.Scalars.columns(scalars=values[ok]),
            )
    return n_points
