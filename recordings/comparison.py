"""One Rerun recording comparing the runs of a batch: every seed's trajectory on the map.

Entities, in map coordinates (metres), one subtree per log:

- ``<log>/map``: the occupancy map image scaled into map coordinates (static), logged exactly
  as in a run's recording (``recordings.scene.log_map``), y-flipped to point up;
- ``<log>/<config>/seed-<n>``: the whole estimated trajectory as line strips (static), in
  the seed's colour, broken where it jumps (more than ``_JUMP_M`` between scans), each seed
  a little thinner than the one before so that overlapping paths all show; thin and faded
  when the run did not succeed; ``/early``: the stretch before convergence, faint;
- ``<log>/<config>/seed-<n>/pose``: the estimate at each scan on the ``scan_time`` timeline
  (the log's clock from its first scan), so scrubbing shows where the seeds go and converge.

- ``seeds``: a markdown table of the runs (colour, success, convergence time).

The blueprint opens one 2D map view per log (tabs), zoomed to the converged paths, beside the
table.
"""

from __future__ import annotations

import math
import os
import uuid
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from converters.atomic import atomic_path
from mcl.types import F64, I64, OccupancyGrid
from recordings.layout import path_bounds
from recordings.rerun_recording import APPLICATION_ID, SCAN_TIME
from recordings.scene import log_map, log_world_frame

__all__ = ["ComparisonLog", "ComparisonTrack", "blueprint", "seed_color", "write_comparison"]

_MAX_POINTS = 2000  # per static trajectory line; longer ones are decimated
# Tableau-10 (sRGB): seed k gets colour k mod 10.
_TAB10 = (
    (31, 119, 180), (255, 127, 14), (44, 160, 44), (214, 39, 40), (148, 103, 189),
    (140, 86, 75), (227, 119, 194), (127, 127, 127), (188, 189, 34), (23, 190, 207),
)  # fmt: skip
_TAB10_NAMES = ("blue", "orange", "green", "red", "purple", "brown", "pink", "grey", "olive",
                "cyan")  # fmt: skip
_FAILED_ALPHA = 110
_EARLY_ALPHA = 90
_JUMP_M = 1.0  # a step longer than this between consecutive scans breaks the drawn path


@dataclass(frozen=True)
class ComparisonTrack:
    """One run's trajectory: t_ns int64 (S,), pose float64 (S, 3) x_m, y_m, theta_rad."""

    config: str
    seed: int
    t_ns: I64
    pose: F64
    success: bool
    converged_index: int = -1


@dataclass(frozen=True)
class ComparisonLog:
    """The runs of one log: its map (None: draw no map) and its tracks."""

    name: str
    grid: OccupancyGrid | None
    tracks: Sequence[ComparisonTrack]


def seed_color(seed: int, success: bool = True) -> tuple[int, int, int, int]:
    """Return the RGBA colour of a seed (faded when the run did not succeed)."""
    r, g, b = _TAB10[seed % len(_TAB10)]
    return (r, g, b, 255 if success else _FAILED_ALPHA)


def _part(name: str) -> str:
    import rerun as rr

    return str(rr.escape_entity_path_part(name))


def blueprint(logs: Sequence[ComparisonLog]) -> Any:
    """Return the layout: one 2D map view per log (tabs), the time panel on ``scan_time``."""
    import rerun.blueprint as rrb

    views = []
    for log in logs:
        bounds = _bounds(log)
        views.append(
            rrb.Spatial2DView(
                name=log.name,
                origin="/",
                contents=f"/{_part(log.name)}/**",
                visual_bounds=bounds,
            )
        )
    root = views[0] if len(views) == 1 else rrb.Tabs(*views)
    return rrb.Blueprint(
        rrb.Horizontal(
            root, rrb.TextDocumentView(name="Seeds", origin="/seeds"), column_shares=[3, 1]
        ),
        rrb.TimePanel(timeline=SCAN_TIME, state="collapsed"),
        rrb.BlueprintPanel(state="collapsed"),
        rrb.SelectionPanel(state="collapsed"),
    )


def _bounds(log: ComparisonLog) -> Any:
    """Return the view bounds of a log: its converged paths' extent (the map without)."""
    import rerun.blueprint as rrb

    if log.grid is None:
        return None
    parts = [t.pose[max(t.converged_index, 0) :, :2] for t in log.tracks if len(t.pose)]
    xy = np.concatenate(parts) if parts else None
    x0, x1, y0, y1 = path_bounds(log.grid, xy)
    return rrb.VisualBounds2D(x_range=[x0, x1], y_range=[-y1, -y0])


def seeds_markdown(logs: Sequence[ComparisonLog]) -> str:
    """Return the "Seeds" table: per run its colour, success and convergence time."""
    lines = ["| log | config | seed | colour | success | converged at t (s) |",
             "|:--|:--|--:|:--|:--|--:|"]  # fmt: skip
    for log in logs:
        for t in log.tracks:
            ci = t.converged_index
            conv = (
                f"{(int(t.t_ns[ci]) - int(t.t_ns[0])) / 1e9:.1f}" if 0 <= ci < len(t.t_ns) else "-"
            )
            name = _TAB10_NAMES[t.seed % len(_TAB10_NAMES)]
            ok = "yes" if t.success else "**no**"
            lines.append(f"| {log.name} | {t.config} | {t.seed} | {name} | {ok} | {conv} |")
    return "\n".join(lines) + "\n"


def _pieces(xy: F64) -> list[NDArray[np.float32]]:
    """Return the runs of a (S, 2) path between jumps, decimated, as float32 strips."""
    if xy.shape[0] == 0:
        return []
    step = np.linalg.norm(np.diff(xy, axis=0), axis=1)
    out = []
    for seg in np.split(xy, np.flatnonzero(step > _JUMP_M) + 1):
        if seg.shape[0] >= 2:
            out.append(_decimate(seg).astype(np.float32))
    return out


def _decimate(xy: F64) -> F64:
    """Return at most about _MAX_POINTS points of a (S, 2) path, keeping its last point."""
    d = max(1, math.ceil(xy.shape[0] / _MAX_POINTS))
    return xy if d == 1 else np.concatenate([xy[::d], xy[-1:]])


def _log_track(rec: Any, base: str, track: ComparisonTrack, rank: int, n: int) -> None:
    """Log one track: static strips (early, converged) and the per-scan pose on ``scan_time``.

    ``rank`` of ``n`` tracks: earlier tracks are drawn wider, so later ones show on top.
    """
    import rerun as rr

    color = seed_color(track.seed, track.success)
    label = f"{track.config} seed {track.seed}" + ("" if track.success else " (failed)")
    xy = np.asarray(track.pose[:, :2], dtype=np.float64)
    if xy.shape[0] == 0:
        return
    ci = max(track.converged_index, 0)
    width = (1.2 + 1.3 * (n - 1 - rank)) if track.success else 0.75
    late = _pieces(xy[ci:])
    if late:
        rec.log(
            base,
            rr.LineStrips2D(
                late, colors=[color], labels=[label] + [""] * (len(late) - 1), radii=-width,
                draw_order=10.0 + rank if track.success else 5.0,
            ),
            static=True,
        )  # fmt: skip
    early = _pieces(xy[: ci + 1])
    if early:
        rec.log(
            f"{base}/early",
            rr.LineStrips2D(early, colors=[(*color[:3], _EARLY_ALPHA)], radii=-0.8,
                            draw_order=4.0),
            static=True,
        )  # fmt: skip
    rec.log(
        f"{base}/pose",
        rr.Points2D.from_fields(radii=-5.0, colors=[color], draw_order=30.0 + rank),
        static=True,
    )
    t = np.asarray(track.t_ns, dtype=np.int64)
    rel = (t - int(t[0])).astype("timedelta64[ns]")
    rec.send_columns(
        f"{base}/pose",
        indexes=[rr.TimeColumn(SCAN_TIME, duration=rel)],
        columns=rr.Points2D.columns(positions=xy.astype(np.float32)),
    )


def write_comparison(path: str | os.PathLike[str], logs: Sequence[ComparisonLog]) -> Path:
    """Write the comparison recording of ``logs`` to ``path`` (atomically); return it."""
    import rerun as rr

    if not logs:
        raise ValueError("no logs to compare")
    out = Path(path)
    rec = rr.RecordingStream(APPLICATION_ID, recording_id=uuid.uuid4().hex, send_properties=True)
    with atomic_path(out) as tmp:
        try:
            rec.save(str(tmp), default_blueprint=blueprint(logs))
            rec.send_recording_name("batch comparison")
            for log in logs:
                root = _part(log.name)
                log_world_frame(rec, root)
                if log.grid is not None:
                    log_map(rec, f"{root}/map", log.grid)
                for k, track in enumerate(log.tracks):
                    base = f"{root}/{_part(track.config)}/seed-{track.seed}"
                    _log_track(rec, base, track, k, len(log.tracks))
            rec.log("seeds", rr.TextDocument(seeds_markdown(logs), media_type="text/markdown"),
                    static=True)  # fmt: skip
            rec.flush()
        finally:
            rec.disconnect()
    return out
