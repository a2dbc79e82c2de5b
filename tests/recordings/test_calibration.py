"""The calibration recording's layout: curves over the whole range, tabs, panels collapsed."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from mcl.calibration.beam_mixture import BeamIntrinsics
from mcl.calibration.slices import model_slice
from recordings.calibration import CalibrationView, write_calibration_recording
from tests.recordings.test_layout import blueprint_rows, views
from tests.recordings.test_recording import chunks_by_entity


def test_calibration_recording_layout_and_pages(tmp_path: Path) -> None:
    params = BeamIntrinsics(z_hit=0.8, z_short=0.1, z_max=0.05, z_rand=0.05, sigma_hit_m=0.2,
                            lambda_short_per_m=0.5)  # fmt: skip
    z = np.linspace(0.0, 30.0, 301)
    rng = np.random.default_rng(0)
    zs = rng.uniform(1.8, 2.2, 200)
    reads = zs + rng.normal(0.0, 0.2, 200)
    sl = model_slice(params, 30.0, 2.0, z, reads, zs)
    view = CalibrationView("cal", [sl], [sl], np.array([-2.0, -1.5]), "# Calibration\n")
    out = write_calibration_recording(tmp_path / "cal.rrd", view)
    chunks = chunks_by_entity(out)
    assert "/info" in chunks and "/max_range" in chunks
    page = chunks["/max_range"][0].to_record_batch().column("TextDocument:text").to_pylist()
    assert "Max-range readings per window" in page[0][0]
    rows = blueprint_rows(out)
    found = views(rows)
    assert found["Parameters"][:2] == ("TextDocument", "/info")
    assert found["Max-range readings"][:2] == ("TextDocument", "/max_range")
    curve = next(e for e, r in rows.items() if r.get("ViewBlueprint:class_identifier")
                 == ["TimeSeries"])  # fmt: skip
    (axis,) = rows[curve + "/TimeAxis"]["TimeAxis:view_range"]
    assert axis["start"] == 0 and axis["end"] == 1200  # z* = 2 m: 0 .. z* + 10 m, in cm
    collapsed = rows["/selection_panel"]["PanelBlueprint:state"]  # collapsed, as before
    assert rows["/blueprint_panel"]["PanelBlueprint:state"] == collapsed
