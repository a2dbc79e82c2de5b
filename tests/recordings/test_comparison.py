"""The batch comparison recording: tracks broken at jumps, early stretches apart, the table."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from mcl.types import OccupancyGrid
from recordings.comparison import ComparisonLog, ComparisonTrack, write_comparison
from tests.recordings.test_layout import blueprint_rows, views
from tests.recordings.test_recording import chunks_by_entity


def test_tracks_split_at_convergence_and_jumps(tmp_path: Path) -> None:
    s = 40
    t = np.arange(s, dtype=np.int64) * 100_000_000
    pose = np.zeros((s, 3))
    pose[:, 0] = 10.0 + 0.05 * np.arange(s)
    pose[:, 1] = 10.0
    pose[:3, :2] = [[30.0, 30.0], [25.0, 5.0], [2.0, 2.0]]  # before convergence: all over
    grid = OccupancyGrid(np.zeros((400, 400)), np.zeros((400, 400), dtype=bool), 0.1)
    shift = np.array([0.0, 0.01, 0.0])
    tracks = [ComparisonTrack("A", k, t, pose + k * shift, True, 5) for k in range(2)]
    out = write_comparison(tmp_path / "c.rrd", [ComparisonLog("L", grid, tracks)])
    chunks = chunks_by_entity(out)
    late = chunks["/L/A/seed-0"][0].to_record_batch().column("LineStrips2D:strips").to_pylist()
    (strip,) = late[0]
    np.testing.assert_allclose(np.array(strip), pose[5:, :2], atol=1e-5)
    radii = [
        chunks[f"/L/A/seed-{k}"][0].to_record_batch().column("LineStrips2D:radii").to_pylist()
        for k in range(2)
    ]
    assert radii[0][0][0] < radii[1][0][0] < 0  # the first seed wider (UI points are < 0)
    early = chunks["/L/A/seed-0/early"][0].to_record_batch().column("LineStrips2D:strips")
    # poses 0..5: the jumps 0-1, 1-2 and 2-3 leave one drawn piece 3..5
    (piece,) = early.to_pylist()[0]
    np.testing.assert_allclose(np.array(piece), pose[3:6, :2], atol=1e-5)
    text = chunks["/seeds"][0].to_record_batch().column("TextDocument:text").to_pylist()[0][0]
    assert "| L | A | 1 | orange | yes | 0.5 |" in text
    found = views(blueprint_rows(out))
    assert found["L"][0] == "2D" and found["Seeds"][:2] == ("TextDocument", "/seeds")
    rows = blueprint_rows(out)
    (vb,) = next(r for e, r in rows.items() if e.endswith("/VisualBounds2D"))[
        "VisualBounds2D:range"
    ]
    assert vb["x_range"][1] - vb["x_range"][0] < 30.0  # zoomed to the converged paths, not 40 m
