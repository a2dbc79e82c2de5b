"""The recording's blueprint: views, their contents and axes, read back from the .rrd."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import pytest
from rerun.chunk import RrdReader

from mcl.types import OccupancyGrid
from recordings.layout import make_blueprint, path_bounds


def blueprint_rows(path: Path, which: int = -1) -> dict[str, dict[str, Any]]:
    """Return {entity path: {column: last value}} of one of the recording's blueprints."""
    reader = RrdReader(path)
    bp = reader.blueprints()[which]
    out: dict[str, dict[str, Any]] = {}
    for chunk in reader.store(store=bp).stream():
        batch = chunk.to_record_batch()
        row = out.setdefault(chunk.entity_path, {})
        for name in batch.schema.names:
            if ":" in name:
                row[name] = batch.column(name).to_pylist()[-1]
    return out


def views(rows: dict[str, dict[str, Any]]) -> dict[str, tuple[str, str, list[str]]]:
    """Return {view name: (class, origin, contents queries)}."""
    out = {}
    for entity, row in rows.items():
        if "ViewBlueprint:display_name" in row:
            contents = rows.get(entity + "/ViewContents", {}).get("ViewContents:query", [])
            out[row["ViewBlueprint:display_name"][0]] = (
                row["ViewBlueprint:class_identifier"][0],
                row["ViewBlueprint:space_origin"][0],
                contents,
            )
    return out


def test_blueprint_written_with_the_recording(tmp_path: Path) -> None:
    import rerun as rr

    path = tmp_path / "bp.rrd"
    rec = rr.RecordingStream("test")
    rec.save(str(path), default_blueprint=make_blueprint((0.0, 10.0, 0.0, 8.0), "scan_time"))
    rec.log("metrics/x", rr.Scalars(1.0), static=True)
    rec.flush()
    rec.disconnect()
    rows = blueprint_rows(path)
    found = views(rows)
    assert found["Map"][:2] == ("2D", "/") and found["Map"][2] == ["/world/**"]
    assert found["Run"][:2] == ("TextDocument", "/info")
    assert found["Moments"][:2] == ("TextLog", "/moments")
    assert found["Parameters"][:2] == ("TextDocument", "/parameters")
    health = found["Scan agreement, ESS share (0-1)"]
    assert health[0] == "TimeSeries"
    assert {"/metrics/scan_agreement", "/metrics/ess_share", "/metrics/moments/**"} <= set(
        health[2]
    )
    assert "/metrics/n_particles" in found["Particles (thousands)"][2]
    assert "/metrics/spread_m" in found["Position spread (m)"][2]
    # every plot shows the whole run (an unbounded x range) and has a visible legend
    for entity, row in rows.items():
        if row.get("ViewBlueprint:class_identifier") == ["TimeSeries"]:
            assert rows[entity + "/TimeAxis"]["TimeAxis:view_range"] == [
                {"start": None, "end": None}
            ]
            assert rows[entity + "/PlotLegend"]["PlotLegend:visible"] == [True]
    bounds = next(r for e, r in rows.items() if e.endswith("/VisualBounds2D"))
    (vb,) = bounds["VisualBounds2D:range"]
    assert vb["x_range"] == pytest.approx([0.0, 10.0]) and vb["y_range"] == pytest.approx(
        [-8.0, 0.0]
    )  # the world's y-flip
    assert rows["/time_panel"]["TimePanelBlueprint:timeline"] == ["scan_time"]


def test_path_bounds_hold_the_path_inside_the_map() -> None:
    grid = OccupancyGrid(np.zeros((800, 800)), np.zeros((800, 800), dtype=bool), 0.1)
    xy = np.array([[30.0, 40.0], [45.0, 42.0]])
    x0, x1, y0, y1 = path_bounds(grid, xy)
    assert x0 < 30.0 and x1 > 45.0 and y0 < 40.0 and y1 > 42.0
    assert x1 - x0 < 40.0  # zoomed to the path, not the 80 m map
    assert path_bounds(grid, None) == (0.0, 80.0, 0.0, 80.0)
    edge = path_bounds(grid, np.array([[1.0, 1.0], [2.0, 2.0]]))
    assert edge[0] == 0.0 and edge[2] == 0.0  # clipped to the map
