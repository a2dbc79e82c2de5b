"""Streaming a run while it is processed (to a file here: the viewer gets the same stream)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from converters.bundled import bundled_map_path
from converters.convert import convert_log
from converters.mcap_reader import read_mcap
from mcl.localize import prepare_map, run_filter
from recordings import rerun_recording as rrec
from recordings.beams import classify_beams
from recordings.live import LiveStream
from recordings.particles import ParticleHistory
from tests.recordings._data import fast_config, small_course_log
from tests.recordings.test_layout import blueprint_rows, views
from tests.recordings.test_recording import chunks_by_entity, temporal_column


def test_live_stream_sends_each_step_then_the_offline_results(tmp_path: Path) -> None:
    mcap = tmp_path / "small.mcap"
    convert_log(small_course_log(tmp_path / "small.log", 120), bundled_map_path(), mcap)
    log = read_mcap(mcap, require_map=True)
    assert log.grid is not None
    scans = log.scans.slice(0, 30)
    cfg = fast_config(500)
    pm = prepare_map(log.grid, cfg)
    out = tmp_path / "live.rrd"
    live = LiveStream(str(out), log.grid, scans, "small")
    history = ParticleHistory(200)
    sent: list[int] = []

    def on_step(i: int, pf: object, est: object) -> None:
        history.add(i, pf)  # type: ignore[arg-type]
        live.step(i, est, pf.last_health, history)  # type: ignore[arg-type, attr-defined]
        sent.append(i)

    result = run_filter(scans, pm, cfg, 3, on_step=on_step)
    beams = classify_beams(
        scans, result.pose, log.grid, pm.agreement, cfg.agreement_tolerance_m,
        cfg.occupied_threshold,
    )  # fmt: skip
    info = rrec.RecordingInfo("small", str(mcap), 3, "[filter]\n", {"localized": False})
    live.finish(result=result, beams=beams, info=info)
    chunks = chunks_by_entity(out)
    for entity in ("world/particles", "world/online_estimate", "world/scan/rays",
                   "metrics/live/scan_agreement", "metrics/live/n_particles"):  # fmt: skip
        assert sorted(set(temporal_column(chunks["/" + entity], "step"))) == sent, entity
    # the offline part: the reported estimate, classified rays, panels
    assert sorted(temporal_column(chunks["/world/estimate"], "step")) == sent
    assert "/info" in chunks and "/parameters" in chunks and "/world/map" in chunks
    assert temporal_column(chunks["/metrics/scan_agreement"], "step")  # the offline series
    # while it runs the plots show the live series; the final blueprint the offline ones
    health = "Scan agreement, ESS share (0-1)"
    both = [views(blueprint_rows(out, k)) for k in range(2)]
    assert all({"Map", "Run", "Moments", health} <= set(found) for found in both)
    has_live = sorted(any("/live/" in c for c in found[health][2]) for found in both)
    assert has_live == [False, True]


def test_live_rays_skip_invalid_readings(tmp_path: Path) -> None:
    from types import SimpleNamespace

    from tests.recordings.test_recording import wall_scans

    scans, pose, grid, _ = wall_scans()
    out = tmp_path / "live.rrd"
    live = LiveStream(str(out), grid, scans, "wall")
    for i in range(2):
        live.step(i, SimpleNamespace(pose=pose[i]), None, None)  # type: ignore[arg-type]
    live._send()
    live.close()
    rays = temporal_column(chunks_by_entity(out)["/world/scan/rays"], "LineStrips2D:strips")
    assert [len(r) for r in rays] == [4, 4]
    assert np.isfinite(np.array([v for row in rays for v in row], dtype=np.float64)).all()
