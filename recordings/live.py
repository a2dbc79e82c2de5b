"""Stream a run to a Rerun viewer while it is processed, then add the offline results.

``LiveStream`` opens a recording stream to a viewer it spawns (``target="spawn"``), to a
viewer already running (a ``rerun+http://`` URL) or to an .rrd file (any other string: what
the overhead benchmark uses), with the run recording's blueprint. Each filter step logs the
thinned particle cloud, the filter's estimate, the scan's rays from it and the health
scalars; ``finish`` sends what only the whole run knows (the reported path, beam classes,
moments, the panels) into the same recording and zooms the map view to the paths.
"""

from __future__ import annotations

import time
import uuid
from typing import Any

import numpy as np

from mcl.diagnostics.health import StepHealth
from mcl.estimation.estimate import Estimate
from mcl.geometry import laser_poses
from mcl.run import RunResult
from mcl.types import OccupancyGrid, ScanSequence
from recordings import style
from recordings.beams import BeamClasses
from recordings.layout import make_blueprint, path_bounds
from recordings.particles import ParticleHistory
from recordings.rerun_recording import (
    APPLICATION_ID,
    SCAN_TIME,
    RecordingInfo,
    blueprint_for,
    log_all,
    log_styles,
    time_columns,
)
from recordings.scene import log_map, log_world_frame

__all__ = ["LiveStream"]

_LIVE_RAY = (120, 120, 120, 110)  # rays before their classes are known (end of the run)
# The filter's own signals while it runs; the final blueprint shows the offline ones instead.
_LIVE_SERIES = {
    "scan_agreement": ("scan agreement (live)", (20, 170, 60)),
    "ess_share": ("ESS / particles (live)", (230, 120, 20)),
    "n_particles": ("particles (live)", (90, 90, 90)),
    "spread_m": ("position spread (live, m)", (60, 120, 220)),
}
_BATCH_STEPS = 25  # steps sent per batch ...
_BATCH_S = 0.25  # ... or after this long (the viewer stays current)


class LiveStream:
    """A recording stream fed step by step from the filter's ``on_step``."""

    def __init__(self, target: str, grid: OccupancyGrid, scans: ScanSequence, name: str) -> None:
        """Open the stream to ``target`` and log the static scene (map, styles, legend)."""
        import rerun as rr

        self.scans = scans
        self.grid = grid
        self.rec = rr.RecordingStream(APPLICATION_ID, recording_id=uuid.uuid4().hex)
        bounds = path_bounds(grid, None)
        blueprint = make_blueprint(bounds, SCAN_TIME, live=True)
        if target == "spawn":
            self.rec.spawn(default_blueprint=blueprint)
        elif target.startswith(("rerun://", "rerun+http://", "rerun+https://")):
            self.rec.connect_grpc(target, default_blueprint=blueprint)
        else:
            self.rec.save(target, default_blueprint=blueprint)
        self.rec.send_recording_name(f"{name} (live)")
        log_world_frame(self.rec)
        log_map(self.rec, "world/map", grid)
        log_styles(self.rec, bounds)
        note = f"**{name}** · running: {len(scans.t_ns)} scans. The verdict, the results and "
        note += "the reported path appear here when the run ends."
        self.rec.log("info", rr.TextDocument(note, media_type="text/markdown"), static=True)
        for key, (label, color) in _LIVE_SERIES.items():
            self.rec.log(f"metrics/live/{key}", rr.SeriesLines(names=label, colors=[color]),
                         static=True)  # fmt: skip
        self._angles = scans.beam_angles_rad()
        self._steps: list[int] = []
        self._pose: list[Any] = []
        self._cloud: list[tuple[Any, Any]] = []
        self._rays: list[Any] = []
        self._scalars: list[tuple[float, float, float, float]] = []
        self._last_n = 0  # the count the next update weighs (0: not known yet)
        self._sent = time.perf_counter()

    def step(self, i: int, est: Estimate, health: StepHealth | None,
             history: ParticleHistory | None) -> None:  # fmt: skip
        """Buffer step ``i`` (cloud from ``history``, estimate, rays, scalars); send in batches."""
        pose = np.asarray(est.pose, dtype=np.float64)
        self._steps.append(i)
        self._pose.append(pose[:2].copy())
        if history is not None and len(history) == i + 1:
            x, y, _, mass = history.step(i)
            self._cloud.append((np.stack([x, y], axis=1), mass))
        else:
            self._cloud.append((np.zeros((0, 2), np.float32), np.zeros(0, np.float32)))
        lp = laser_poses(pose[None, :], self.scans.laser_offset[i : i + 1])[0]
        r = np.minimum(self.scans.ranges_m[i].astype(np.float64), self.scans.range_max_m)
        valid = ~np.isnan(r)  # invalid readings are not drawn
        r = np.where(r[valid] >= self.scans.range_max_m, style.MAX_RAY_DRAWN_M, r[valid])
        a = lp[2] + self._angles[valid]
        ends = np.stack([lp[0] + r * np.cos(a), lp[1] + r * np.sin(a)], axis=1)
        self._rays.append(np.stack([np.broadcast_to(lp[:2], ends.shape), ends], axis=1))
        nan = float("nan")
        if health is not None:
            n = max(health.n_particles, 1)
            share = health.ess / self._last_n if health.updated and self._last_n else nan
            self._last_n = n
            row = (health.scan_agreement, share, n / 1e3, health.spread_m)
        else:
            row = (nan, nan, nan, nan)
        self._scalars.append(row)
        now = time.perf_counter()
        if len(self._steps) >= _BATCH_STEPS or now - self._sent > _BATCH_S:
            self._send()
            self._sent = now

    def _send(self) -> None:
        """Send the buffered steps as columns (one call per entity)."""
        import rerun as rr

        if not self._steps:
            return
        idx = np.asarray(self._steps, dtype=np.int64)
        times = time_columns(self.scans.t_ns[idx], idx)
        rec = self.rec
        xy = np.concatenate([c[0] for c in self._cloud])
        colors = style.weight_colors(np.concatenate([c[1] for c in self._cloud]))
        lengths = np.asarray([c[0].shape[0] for c in self._cloud])
        rec.send_columns(
            "world/particles",
            indexes=times,
            columns=rr.Points2D.columns(positions=xy, colors=colors).partition(lengths),
        )
        rec.send_columns(
            "world/online_estimate",
            indexes=times,
            columns=rr.Points2D.columns(positions=np.asarray(self._pose)),
        )
        rays = np.concatenate(self._rays).astype(np.float32)
        rec.send_columns(
            "world/scan/rays",
            indexes=times,
            columns=rr.LineStrips2D.columns(
                strips=rays, colors=np.tile(np.array(_LIVE_RAY, np.uint8), (rays.shape[0], 1))
            ).partition(np.asarray([r.shape[0] for r in self._rays], dtype=np.int64)),
        )  # fmt: skip
        values = np.asarray(self._scalars, dtype=np.float64)
        for k, key in enumerate(("scan_agreement", "ess_share", "n_particles", "spread_m")):
            ok = np.isfinite(values[:, k])
            if ok.any():
                rec.send_columns(
                    f"metrics/live/{key}",
                    indexes=time_columns(self.scans.t_ns[idx[ok]], idx[ok]),
                    columns=rr.Scalars.columns(scalars=values[ok, k]),
                )
        self._steps, self._pose, self._cloud, self._rays, self._scalars = [], [], [], [], []

    def finish(
        self, *, result: RunResult, beams: BeamClasses, info: RecordingInfo,
        expected_ranges: bool = False,
    ) -> None:  # fmt: skip
        """Send the offline results into the live recording, zoom to the paths, close it."""
        self._send()
        rec = self.rec
        log_all(rec, self.scans, result, self.grid, beams, info, None, expected_ranges)
        rec.send_blueprint(blueprint_for(self.grid, result), make_active=True)
        rec.flush()
        rec.disconnect()

    def close(self) -> None:
        """Close the stream without the offline results (the run failed)."""
        rec: Any = self.rec
        rec.disconnect()
