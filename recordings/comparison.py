"""One Rerun recording comparing the runs of a batch: every seed's trajectory on the map.

Entities, in map coordinates (metres), one subtree per log:

- ``<log>/map``: the occupancy map image scaled into map coordinates (static), logged exactly
  as in a run's recording (``recordings.scene.log_map``), y-flipped to point up;
- ``<log>/<config>/seed-<n>``: the whole estimated trajectory as a line strip (static), in
  the seed's colour, thin and faded when the run did not succeed;
- ``<log>/<config>/seed-<n>/pose``: the estimate at each scan on the ``scan_time`` timeline
  (the log's clock from its first scan), so scrubbing shows where the seeds go and converge.

The blueprint opens one 2D map view per log (tabs).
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

from converters.atomic import atomic_path
from mcl.types import F64, I64, OccupancyGrid
from recordings.rerun_recording import APPLICATION_ID, SCAN_TIME
from recordings.scene import log_map, log_world_frame, world_bounds

__all__ = ["ComparisonLog", "ComparisonTrack", "blueprint", "seed_color", "write_comparison"]

_MAX_POINTS = 2000  # per static trajectory line; longer ones are decimated
# Tableau-10 (sRGB): seed k gets colour k mod 10.
_TAB10 = (
    (31, 119, 180), (255, 127, 14), (44, 160, 44), (214, 39, 40), (148, 103, 189),
    (140, 86, 75), (227, 119, 194), (127, 127, 127), (188, 189, 34), (23, 190, 207),
)  # fmt: skip
_FAILED_ALPHA = 110


@dataclass(frozen=True)
class ComparisonTrack:
    """One run's trajectory: t_ns int64 (S,), pose float64 (S, 3) x_m, y_m, theta_rad."""

    config: str
    seed: int
    t_ns: I64
    pose: F64
    success: bool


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
        bounds = world_bounds(log.grid) if log.grid is not None else None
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
        root,
        rrb.TimePanel(timeline=SCAN_TIME),
        rrb.SelectionPanel(state="collapsed"),
        collapse_panels=False,
    )


def _decimate(xy: F64) -> F64:
    """Return at most about _MAX_POINTS points of a (S, 2) path, keeping its last point."""
    d = max(1, math.ceil(xy.shape[0] / _MAX_POINTS))
    return xy if d == 1 else np.concatenate([xy[::d], xy[-1:]])


def _log_track(rec: Any, base: str, track: ComparisonTrack) -> None:
    """Log one track: the static line strip and the per-scan pose on ``scan_time``."""
    import rerun as rr

    color = seed_color(track.seed, track.success)
    label = f"{track.config} seed {track.seed}" + ("" if track.success else " (failed)")
    xy = np.asarray(track.pose[:, :2], dtype=np.float64)
    if xy.shape[0] == 0:
        return
    strip = _decimate(xy)
    if strip.shape[0] == 1:
        strip = np.concatenate([strip, strip])
    rec.log(
        base,
        rr.LineStrips2D(
            [strip.astype(np.float32)], colors=[color], labels=[label],
            radii=[-1.5 if track.success else -0.75], draw_order=10.0 if track.success else 5.0,
        ),
        static=True,
    )  # fmt: skip
    rec.log(
        f"{base}/pose",
        rr.Points2D.from_fields(radii=-4.0, colors=[color], draw_order=12.0),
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
                for track in log.tracks:
                    _log_track(rec, f"{root}/{_part(track.config)}/seed-{track.seed}", track)
            rec.flush()
        finally:
            rec.disconnect()
    return out
