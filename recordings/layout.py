"""The viewer layout of a run's recording: the map on the left, panel and plots on the right.

Right column, top to bottom: tabs "Run" (the verdict, key results and settings), "Moments"
(convergence, jumps, take-overs as a log) and "Parameters" (the whole configuration); the
health plots "Scan agreement and ESS share" and "Particles" (count, challenger poses, injected
poses, in thousands); tabs with the position spread, augmented MCL's weights and the compute
time. Every plot spans the whole run with the time cursor on it.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from mcl.types import F64, OccupancyGrid

__all__ = ["make_blueprint", "path_bounds", "whole_run_axis"]

_PAD_M = 6.0  # margin around the paths' extent in the map view


def path_bounds(grid: OccupancyGrid, xy: F64 | None) -> tuple[float, float, float, float]:
    """Return (x0, x1, y0, y1) metres: the paths' extent (N, 2) padded, within the map.

    The box keeps the view's aspect roughly square-ish so the map is not squeezed; without a
    path it is the whole map.
    """
    w, h = grid.size_m
    mx0, my0 = grid.origin_x_m, grid.origin_y_m
    if xy is None or len(xy) == 0 or not np.isfinite(xy).all():
        return mx0, mx0 + w, my0, my0 + h
    x0, y0 = np.min(xy, axis=0) - _PAD_M
    x1, y1 = np.max(xy, axis=0) + _PAD_M
    side = max(x1 - x0, y1 - y0, 20.0)
    cx, cy = 0.5 * (x0 + x1), 0.5 * (y0 + y1)
    x0, x1 = max(mx0, cx - 0.6 * side), min(mx0 + w, cx + 0.6 * side)
    y0, y1 = max(my0, cy - 0.5 * side), min(my0 + h, cy + 0.5 * side)
    return float(x0), float(x1), float(y0), float(y1)


def whole_run_axis() -> Any:
    """Return a time axis showing the whole run (the cursor moves over it), zoom locked."""
    import rerun.blueprint as rrb

    everything = rrb.TimeRange(
        start=rrb.TimeRangeBoundary.infinite(), end=rrb.TimeRangeBoundary.infinite()
    )
    return rrb.TimeAxis(view_range=everything)


def make_blueprint(
    bounds: tuple[float, float, float, float],
    timeline: str,
    counts_top: float | None = None,
    live: bool = False,
) -> Any:
    """Return the layout of a run's recording; ``bounds`` (x0, x1, y0, y1) frame the map view.

    ``counts_top``: the top of the particle-count plot (thousands), so that the counts after
    convergence read instead of being flattened by the initial cloud (which leaves the plot
    at the top); None: fit the data. ``live``: also plot the live stream's ``metrics/live/*``.
    """
    import rerun.blueprint as rrb

    x0, x1, y0, y1 = bounds
    axis = whole_run_axis()

    def with_live(contents: list[str]) -> list[str]:
        extra = [c.replace("/metrics/", "/metrics/live/") for c in contents] if live else []
        return contents + extra

    def plot(name: str, contents: list[str], y: tuple[float, float] | None = None,
             corner: Any = "RightTop") -> Any:  # fmt: skip
        return rrb.TimeSeriesView(
            name=name,
            contents=contents,
            axis_x=axis,
            axis_y=rrb.ScalarAxis(range=y, zoom_lock=y is not None) if y else None,
            plot_legend=rrb.PlotLegend(corner=corner, visible=True),
        )

    panel = rrb.Tabs(
        rrb.TextDocumentView(name="Run", origin="/info"),
        rrb.TextLogView(name="Moments", origin="/moments"),
        rrb.TextDocumentView(name="Parameters", origin="/parameters"),
        active_tab=0,
    )
    health = plot(
        "Scan agreement, ESS share (0-1)",
        [*with_live(["/metrics/scan_agreement", "/metrics/ess_share"]), "/metrics/moments/**"],
        y=(0.0, 1.75),
    )
    counts = plot(
        "Particles (thousands)" if counts_top is None else "Particles (thousands; initial off top)",
        [*with_live(["/metrics/n_particles"]), "/metrics/challenger", "/metrics/injected"],
        y=(0.0, counts_top) if counts_top is not None else None,
    )
    more = rrb.Tabs(
        plot("Position spread (m)", with_live(["/metrics/spread_m"])),
        plot(
            "Augmented MCL (nats per beam)",
            ["/metrics/w_slow", "/metrics/w_fast", "/metrics/challenger_score"],
            corner="RightBottom",
        ),
        plot("Kept hypotheses", ["/metrics/kept_hypotheses"]),
        plot("Compute per scan (ms)", ["/metrics/compute_ms"]),
        active_tab=0,
    )
    return rrb.Blueprint(
        rrb.Horizontal(
            rrb.Spatial2DView(
                name="Map",
                origin="/",
                contents=["/world/**"],
                visual_bounds=rrb.VisualBounds2D(x_range=[x0, x1], y_range=[-y1, -y0]),
            ),
            rrb.Vertical(panel, health, counts, more, row_shares=[1.5, 1, 1, 1]),
            column_shares=[3, 2],
        ),
        rrb.TimePanel(timeline=timeline, state="collapsed"),
        rrb.BlueprintPanel(state="collapsed"),
        rrb.SelectionPanel(state="collapsed"),
    )
