"""Rerun recordings of a short run, read back with Rerun's own reader and `rerun rrd verify`."""

from __future__ import annotations

import math
import subprocess
import sys
from collections import defaultdict
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from rerun.chunk import RrdReader

from converters.convert import convert_log
from converters.mcap_reader import read_mcap
from mcl.config import FilterConfig
from mcl.diagnostics.agreement import AgreementMap
from mcl.localize import PreparedMap, prepare_map, run_filter
from mcl.run import RunResult
from mcl.types import OccupancyGrid, ScanSequence
from recordings import rerun_recording as rrec
from recordings import style
from recordings.beams import HIT, INVALID, MAX, SHORT, UNEXPLAINED, classify_beams
from recordings.particles import ParticleHistory, particle_mass, thinning_indices
from tests.recordings._data import fast_config, small_course_log

N_SCANS = 60
K = 500


@dataclass(frozen=True)
class Run:
    scans: ScanSequence
    grid: OccupancyGrid
    pm: PreparedMap
    cfg: FilterConfig
    result: RunResult
    history: ParticleHistory
    path: Path
    stats: rrec.RecordingStats


@pytest.fixture(scope="module")
def run(tmp_path_factory: pytest.TempPathFactory) -> Run:
    tmp = tmp_path_factory.mktemp("rec")
    mcap = tmp / "small.mcap"
    from converters.bundled import bundled_map_path

    convert_log(small_course_log(tmp / "small.log"), bundled_map_path(), mcap)
    log = read_mcap(mcap, require_map=True)
    assert log.grid is not None
    scans = log.scans.slice(0, N_SCANS)
    cfg = fast_config(2000, kld=(K // 2, 3000))  # a varying particle count
    pm = prepare_map(log.grid, cfg)
    history = ParticleHistory(K)
    result = run_filter(scans, pm, cfg, 7, on_step=lambda i, pf, est: history.add(i, pf))
    beams = classify_beams(
        scans, result.pose, log.grid, pm.agreement, cfg.agreement_tolerance_m,
        cfg.occupied_threshold,
    )  # fmt: skip
    info = rrec.RecordingInfo("small", str(mcap), 7, "[filter]\n", {"mean agreement": 0.5})
    path = tmp / "out" / "small.rrd"
    stats = rrec.write_recording(
        path, scans=scans, result=result, grid=log.grid, beams=beams, info=info,
        particles=history, expected_ranges=True,
    )  # fmt: skip
    return Run(scans, log.grid, pm, cfg, result, history, path, stats)


def chunks_by_entity(path: Path) -> dict[str, list[Any]]:
    out: dict[str, list[Any]] = defaultdict(list)
    for chunk in RrdReader(path).store().stream():
        out[chunk.entity_path].append(chunk)
    return out


def temporal_column(chunks: list[Any], name: str) -> list[Any]:
    values: list[Any] = []
    for c in chunks:
        if c.is_static:
            continue
        batch = c.to_record_batch()
        if name in batch.schema.names:
            values += batch.column(name).to_pylist()
    return values


def test_file_verifies_and_has_no_temp_left(run: Run) -> None:
    assert run.path.is_file() and run.stats.size_bytes == run.path.stat().st_size
    assert [p.name for p in run.path.parent.iterdir()] == ["small.rrd"]
    rerun = Path(sys.executable).parent / "rerun"
    done = subprocess.run(
        [str(rerun), "rrd", "verify", str(run.path)], capture_output=True, text=True, timeout=120
    )
    assert done.returncode == 0, done.stderr


def test_entities_exist_with_one_row_per_scan(run: Run) -> None:
    chunks = chunks_by_entity(run.path)
    for entity in rrec.entity_paths(expected_ranges=True):
        assert "/" + entity in chunks, entity
    s = len(run.scans)
    per_step = [
        "world/particles", "world/estimate", "world/estimate/halo", "world/estimate/heading",
        "world/estimate/covariance", "world/scan/rays", "world/scan/end_points",
        "world/scan/expected", "metrics/n_particles", "metrics/spread_m", "metrics/compute_ms",
    ]  # fmt: skip
    for entity in per_step:
        steps = temporal_column(chunks["/" + entity], "step")
        assert sorted(steps) == list(range(s)), entity
    ess_steps = temporal_column(chunks["/metrics/ess_share"], "step")
    assert sorted(ess_steps) == np.flatnonzero(np.isfinite(run.result.ess)).tolist()


def test_timelines_are_step_and_scan_time(run: Run) -> None:
    chunks = chunks_by_entity(run.path)["/world/estimate"]
    rows = sorted(
        zip(temporal_column(chunks, "step"), temporal_column(chunks, "scan_time"), strict=True)
    )
    got_us = [t // np.timedelta64(1, "us") for _, t in rows]  # pyarrow gives timedelta (us)
    assert got_us == (run.scans.t_ns // 1000).tolist()


def test_particle_counts_and_beams_per_step(run: Run) -> None:
    chunks = chunks_by_entity(run.path)
    positions = temporal_column(chunks["/world/particles"], "Points2D:positions")
    assert len(positions) == len(run.scans)
    steps = temporal_column(chunks["/world/particles"], "step")
    kept = dict(zip(steps, [len(p) for p in positions], strict=True))
    expected = np.minimum(K, run.result.n_particles)
    assert [kept[i] for i in range(len(run.scans))] == expected.tolist()
    assert run.stats.n_particle_points == expected.sum()
    rays = temporal_column(chunks["/world/scan/rays"], "LineStrips2D:strips")
    ids = temporal_column(chunks["/world/scan/rays"], "LineStrips2D:class_ids")
    assert all(len(r) == run.scans.n_beams for r in rays)
    assert all(len(c) == run.scans.n_beams for c in ids)
    assert {v for row in ids for v in row} <= {HIT, SHORT, MAX, UNEXPLAINED}
    # end points for the readings that have one (not max range), in the same class ids
    ends = temporal_column(chunks["/world/scan/end_points"], "Points2D:class_ids")
    n_max = [sum(v == MAX for v in row) for row in ids]
    assert [len(e) for e in ends] == [run.scans.n_beams - m for m in n_max]
    assert all(MAX not in row for row in ends)


def test_estimate_positions_match_the_run(run: Run) -> None:
    chunks = chunks_by_entity(run.path)["/world/estimate"]
    rows = dict(
        zip(
            temporal_column(chunks, "step"),
            temporal_column(chunks, "Points2D:positions"),
            strict=True,
        )
    )
    got = np.array([rows[i][0] for i in range(len(run.scans))])
    np.testing.assert_allclose(got, run.result.pose[:, :2], atol=1e-4)


def test_static_map_blueprint_and_text(run: Run) -> None:
    chunks = chunks_by_entity(run.path)
    (map_chunk,) = chunks["/world/map"]
    assert map_chunk.is_static
    batch = map_chunk.to_record_batch()
    assert {"Image:buffer", "Image:format", "Transform3D:scale"} <= set(batch.schema.names)
    scale = batch.column("Transform3D:scale").to_pylist()[0][0]
    assert scale[:2] == pytest.approx([run.grid.resolution_m] * 2)
    reader = RrdReader(run.path)
    assert len(reader.recordings()) == 1 and len(reader.blueprints()) == 1
    (info,) = chunks["/info"]
    text = info.to_record_batch().column("TextDocument:text").to_pylist()[0][0]
    assert "**small**" in text and "seed 7" in text and "| result | value | setting |" in text
    (params,) = chunks["/parameters"]
    text = params.to_record_batch().column("TextDocument:text").to_pylist()[0][0]
    assert "```toml" in text and "[filter]" in text


def test_world_is_flipped_so_map_y_points_up(run: Run) -> None:
    # Rerun's 2D views are y-down; a static y-flip on /world shows the map un-mirrored.
    (world,) = chunks_by_entity(run.path)["/world"]
    assert world.is_static
    scale = world.to_record_batch().column("Transform3D:scale").to_pylist()[0][0]
    assert scale == pytest.approx([1.0, -1.0, 1.0])


def test_recovery_series_are_recorded(run: Run) -> None:
    chunks = chunks_by_entity(run.path)
    for key in ("injected", "kept_hypotheses", "w_slow", "w_fast"):
        assert f"/metrics/{key}" in chunks, key
    rs = run.result.recovery
    assert rs is not None
    got = np.array(temporal_column(chunks["/metrics/injected"], "Scalars:scalars"), float)
    assert got.size == len(run.scans)
    np.testing.assert_array_equal(np.sort(got.ravel()), np.sort(rs.n_injected.astype(float)))


def test_hit_share_is_the_filters_scan_agreement(run: Run) -> None:
    beams = classify_beams(
        run.scans, run.result.pose, run.grid, run.pm.agreement, run.cfg.agreement_tolerance_m,
        run.cfg.occupied_threshold,
    )  # fmt: skip
    np.testing.assert_allclose(beams.hit_share(), run.result.scan_agreement, equal_nan=True)


def test_classes_on_a_wall() -> None:
    # 6 m x 1 m at 0.1 m; a wall column at x = 3.0 .. 3.1 m (distances from cell centres).
    occ = np.zeros((60, 10))
    occ[30, :] = 1.0
    grid = OccupancyGrid(occ, np.zeros_like(occ, dtype=bool), 0.1)
    dist = np.abs(np.arange(60)[:, None] - 30.0).repeat(10, axis=1) * 0.1
    agreement = AgreementMap(dist, (occ >= 0.35).astype(np.uint8), 0.1, 0.0, 0.0)
    # robot at x = 0.55 facing +x; wall face at 3.0 m: expected range 2.45 m. Beams: on the
    # wall, far short of it, max range, and 4 m (through the wall: longer than expected).
    ranges = np.array([[2.45, 1.0, 8.0, 4.0]], dtype=np.float32)
    scans = ScanSequence(
        t_ns=np.array([0]), odom=np.zeros((1, 3)), laser_offset=np.zeros((1, 3)),
        ranges_m=ranges, angle_min_rad=0.0, angle_increment_rad=0.0, range_max_m=8.0,
    )  # fmt: skip
    pose = np.array([[0.55, 0.55, 0.0]])
    beams = classify_beams(scans, pose, grid, agreement, 0.2, 0.35)
    assert beams.classes[0].tolist() == [HIT, SHORT, MAX, UNEXPLAINED]
    # with a 1 m tolerance the 1 m reading (ending 1.45 m before the wall) is still short
    beams = classify_beams(scans, pose, grid, agreement, 1.0, 0.35)
    assert beams.classes[0].tolist() == [HIT, SHORT, MAX, UNEXPLAINED]
    assert beams.expected_m[0, 0] == pytest.approx(2.45, abs=1e-5)
    assert beams.counts() == {"hit": 1, "short": 1, "max": 1, "unexplained": 1, "invalid": 0}


def wall_scans() -> tuple[ScanSequence, np.ndarray, OccupancyGrid, AgreementMap]:
    """Return two scans of six beams with NaN (invalid) readings, a pose per scan and the wall
    map of test_classes_on_a_wall."""
    occ = np.zeros((60, 10))
    occ[30, :] = 1.0
    grid = OccupancyGrid(occ, np.zeros_like(occ, dtype=bool), 0.1)
    dist = np.abs(np.arange(60)[:, None] - 30.0).repeat(10, axis=1) * 0.1
    agreement = AgreementMap(dist, (occ >= 0.35).astype(np.uint8), 0.1, 0.0, 0.0)
    nan = np.nan
    ranges = np.array(
        [[2.45, nan, 1.0, 8.0, 4.0, nan], [nan, nan, 2.45, 2.45, 8.0, 1.0]], dtype=np.float32
    )
    scans = ScanSequence(
        t_ns=np.array([0, 100_000_000]), odom=np.zeros((2, 3)), laser_offset=np.zeros((2, 3)),
        ranges_m=ranges, angle_min_rad=0.0, angle_increment_rad=0.0, range_max_m=8.0,
    )  # fmt: skip
    return scans, np.array([[0.55, 0.55, 0.0], [0.55, 0.45, 0.0]]), grid, agreement


def test_invalid_readings_are_counted_not_drawn(tmp_path: Path) -> None:
    import rerun as rr

    scans, pose, grid, agreement = wall_scans()
    beams = classify_beams(scans, pose, grid, agreement, 0.2, 0.35)
    assert beams.classes.tolist() == [
        [HIT, INVALID, SHORT, MAX, UNEXPLAINED, INVALID],
        [INVALID, INVALID, HIT, HIT, MAX, SHORT],
    ]
    assert beams.counts()["invalid"] == 4
    np.testing.assert_array_equal(beams.hit_share(), [1 / 3, 2 / 3])  # valid non-max beams only
    path = tmp_path / "scan.rrd"
    rec = rr.RecordingStream(rrec.APPLICATION_ID, recording_id="scan-test")
    rec.save(str(path))
    rrec._log_scan(rec, beams, rrec.time_columns(scans.t_ns, np.arange(2)), True)
    rec.flush()
    rec.disconnect()
    chunks = chunks_by_entity(path)
    rays = temporal_column(chunks["/world/scan/rays"], "LineStrips2D:strips")
    ids = temporal_column(chunks["/world/scan/rays"], "LineStrips2D:class_ids")
    ends = temporal_column(chunks["/world/scan/end_points"], "Points2D:positions")
    expected = temporal_column(chunks["/world/scan/expected"], "Points2D:positions")
    assert [len(r) for r in rays] == [4, 4] and [len(e) for e in expected] == [4, 4]
    assert [len(e) for e in ends] == [3, 3]  # no max reading has an end point either
    assert all(INVALID not in row for row in ids)
    for logged in (rays, ends, expected):
        assert np.isfinite(np.array([v for row in logged for v in row], dtype=np.float64)).all()


def test_rays_start_at_the_laser_and_max_readings_are_clipped(run: Run) -> None:
    chunks = chunks_by_entity(run.path)["/world/scan/rays"]
    rows = dict(
        zip(
            temporal_column(chunks, "step"),
            temporal_column(chunks, "LineStrips2D:strips"),
            strict=True,
        )
    )
    ids = dict(
        zip(
            temporal_column(chunks, "step"),
            temporal_column(chunks, "LineStrips2D:class_ids"),
            strict=True,
        )
    )
    beams = classify_beams(
        run.scans, run.result.pose, run.grid, run.pm.agreement, run.cfg.agreement_tolerance_m,
        run.cfg.occupied_threshold,
    )  # fmt: skip
    for i in (0, len(run.scans) - 1):
        seg = np.array(rows[i], dtype=np.float64)  # (B, 2, 2)
        laser = np.repeat(beams.laser_pose[i : i + 1, :2], len(seg), axis=0)
        np.testing.assert_allclose(seg[:, 0], laser, atol=1e-4)
        length = np.linalg.norm(seg[:, 1] - seg[:, 0], axis=1)
        is_max = np.array(ids[i]) == MAX
        np.testing.assert_allclose(length[is_max], style.MAX_RAY_DRAWN_M, rtol=1e-4)
        np.testing.assert_allclose(seg[~is_max, 1], beams.end_points[i][~is_max], atol=1e-4)


def test_thinning_is_deterministic_and_spread() -> None:
    a = thinning_indices(10_000, 500, 3)
    assert np.array_equal(a, thinning_indices(10_000, 500, 3))
    assert a.shape == (500,) and np.all(np.diff(a) > 0) and a[0] >= 0 and a[-1] < 10_000
    assert not np.array_equal(a, thinning_indices(10_000, 500, 4))
    assert np.array_equal(thinning_indices(300, 500, 0), np.arange(300))


def test_particle_mass_counts_adjacent_copies() -> None:
    x = np.array([1.0, 1.0, 1.0, 2.0, 3.0, 3.0])
    w = np.full(6, 1 / 6)
    np.testing.assert_allclose(particle_mass(x, w), [3, 3, 3, 1, 2, 2])
    np.testing.assert_allclose(particle_mass(x, w, copies=False), np.ones(6))


def test_failed_write_leaves_nothing(
    run: Run, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    def boom(*args: object, **kwargs: object) -> int:
        raise RuntimeError("boom")

    monkeypatch.setattr(rrec, "log_all", boom)
    beams = classify_beams(run.scans, run.result.pose, run.grid, run.pm.agreement, 0.2, 0.35)
    with pytest.raises(RuntimeError, match="boom"):
        rrec.write_recording(
            tmp_path / "x.rrd", scans=run.scans, result=run.result, grid=run.grid, beams=beams,
            info=rrec.RecordingInfo("x", "x", 0, "", {}),
        )  # fmt: skip
    assert list(tmp_path.iterdir()) == []


def test_the_challenger_cloud_is_recorded_while_there_is_one(run: Run, tmp_path: Path) -> None:
    from types import SimpleNamespace

    from mcl.particles import Particles

    rng = np.random.default_rng(0)
    s = len(run.scans)

    def cloud(n: int) -> Particles:
        return Particles(rng.uniform(0, 8, n), rng.uniform(0, 8, n), rng.uniform(-3, 3, n),
                         np.full(n, -math.log(n)))  # fmt: skip

    history = ParticleHistory(K)
    for i in range(s):
        pf = SimpleNamespace(
            particles=cloud(800), injected=np.zeros(800, dtype=np.bool_), last_health=None,
            challenger=cloud(3000) if 10 <= i < 20 else None,
        )  # fmt: skip
        history.add(i, pf)  # type: ignore[arg-type]
    lengths = history.challenger_lengths
    assert lengths[10:20].tolist() == [K // 4] * 10 and lengths.sum() == 10 * (K // 4)
    assert history.challenger_xy.shape == (10 * (K // 4), 2)
    info = rrec.RecordingInfo("small", "x", 7, "[filter]\n", {})
    path = tmp_path / "c.rrd"
    beams = classify_beams(
        run.scans, run.result.pose, run.grid, run.pm.agreement, run.cfg.agreement_tolerance_m,
        run.cfg.occupied_threshold,
    )  # fmt: skip
    rrec.write_recording(
        path, scans=run.scans, result=run.result, grid=run.grid, beams=beams, info=info,
        particles=history,
    )  # fmt: skip
    chunks = chunks_by_entity(path)["/world/challenger"]
    steps = temporal_column(chunks, "step")
    positions = temporal_column(chunks, "Points2D:positions")
    kept = {st: len(p or []) for st, p in zip(steps, positions, strict=True)}
    assert {st for st, n in kept.items() if n} == set(range(10, 20))
    assert all(kept[st] == K // 4 for st in range(10, 20))


def test_legend_paths_moments_and_blueprint(run: Run, tmp_path: Path) -> None:
    import dataclasses

    from recordings.panel import moments
    from tests.recordings.test_layout import blueprint_rows, views

    s = len(run.scans)
    result = dataclasses.replace(run.result, converged=np.arange(s) >= 20)  # converged at 20
    beams = classify_beams(
        run.scans, result.pose, run.grid, run.pm.agreement, run.cfg.agreement_tolerance_m,
        run.cfg.occupied_threshold,
    )  # fmt: skip
    path = tmp_path / "conv.rrd"
    rrec.write_recording(
        path, scans=run.scans, result=result, grid=run.grid, beams=beams,
        info=rrec.RecordingInfo("small", "x", 7, "", {}), particles=run.history,
    )  # fmt: skip
    chunks = chunks_by_entity(path)
    (legend,) = chunks["/world/legend"]
    labels = legend.to_record_batch().column("Points2D:labels").to_pylist()[0]
    assert {"reported path / estimate", "online estimate", "dead reckoning", "scan: hit",
            "scan: short", "scan: max (clipped)", "scan: random"} <= set(labels)  # fmt: skip
    early = temporal_column(chunks["/world/reported_path/early"], "step")
    late = temporal_column(chunks["/world/reported_path"], "step")
    assert max(early) < 20 <= min(late) + 1 and max(late) == s - 1
    strips = temporal_column(chunks["/world/reported_path"], "LineStrips2D:strips")
    last = np.array(strips[int(np.argmax(late))][-1])
    if not result.odometry_jump_m[-1] > 0.5:  # the last pose is on a drawn piece
        np.testing.assert_allclose(last[-1], result.pose[-1, :2], atol=1e-4)
    dr = temporal_column(chunks["/world/dead_reckoning"], "step")
    assert min(dr) == 20
    logged = [row[0] for row in temporal_column(chunks["/moments"], "TextLog:text")]
    assert logged == [m.text for m in moments(result)] and "converged at scan 20" in logged[0]
    assert temporal_column(chunks["/metrics/moments/converged"], "step") == [20]
    # the covariance ellipse only where the filter is converged
    cov = dict(
        zip(
            temporal_column(chunks["/world/estimate/covariance"], "step"),
            temporal_column(chunks["/world/estimate/covariance"], "LineStrips2D:strips"),
            strict=True,
        )
    )
    assert all(not cov[i] for i in range(20))
    found = views(blueprint_rows(path))
    assert found["Map"][0] == "2D" and found["Run"][1] == "/info"
