"""The landmark Rerun recording of a short simulated run, read back with Rerun's own reader."""

from __future__ import annotations

import subprocess
import sys
from collections import defaultdict
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from rerun.chunk import RrdReader

from mcl.landmarks.filter import LandmarkConfig, LandmarkRunResult, run_landmark_filter
from mcl.sim.landmarks import LandmarkScenario, LandmarkScenarioParams, simulate_landmarks
from recordings import landmarks as rl
from recordings.particles import ParticleHistory

N_STEPS = 30
K = 150


@dataclass(frozen=True)
class Run:
    sc: LandmarkScenario
    result: LandmarkRunResult
    history: ParticleHistory
    path: Path
    stats: Any


@pytest.fixture(scope="module")
def run(tmp_path_factory: pytest.TempPathFactory) -> Run:
    params = LandmarkScenarioParams(n_steps=N_STEPS, with_bearing=True, max_range_m=6.0)
    sc = simulate_landmarks(params, np.random.default_rng(4))
    history = ParticleHistory(K)
    cfg = LandmarkConfig(n_particles=400)
    result = run_landmark_filter(
        sc.sequence, sc.landmarks, cfg, 1, initial_pose=sc.sequence.truth[0],  # type: ignore[index]
        on_step=lambda i, pf, est: history.add(i, pf),
    )  # fmt: skip
    info = rl.LandmarkRecordingInfo("sim", "memory", 1, {"particles N": 400}, {"error": 0.04})
    path = tmp_path_factory.mktemp("rec") / "out" / "sim.rrd"
    stats = rl.write_landmark_recording(
        path, lmap=sc.landmarks, seq=sc.sequence, result=result, info=info, particles=history
    )
    return Run(sc, result, history, path, stats)


def chunks_by_entity(path: Path) -> dict[str, list[Any]]:
    out: dict[str, list[Any]] = defaultdict(list)
    for chunk in RrdReader(path).store().stream():
        out[chunk.entity_path].append(chunk)
    return out


def rows(chunks: list[Any], name: str) -> dict[int, Any]:
    """Return {step: value of column ``name``} over the temporal chunks."""
    out: dict[int, Any] = {}
    for c in chunks:
        if c.is_static:
            continue
        batch = c.to_record_batch()
        if name in batch.schema.names:
            steps = batch.column("step").to_pylist()
            out.update(zip(steps, batch.column(name).to_pylist(), strict=True))
    return out


def test_file_verifies_and_leaves_no_temp(run: Run) -> None:
    assert [p.name for p in run.path.parent.iterdir()] == ["sim.rrd"]
    assert run.stats.size_bytes == run.path.stat().st_size > 0
    rerun = Path(sys.executable).parent / "rerun"
    done = subprocess.run(
        [str(rerun), "rrd", "verify", str(run.path)], capture_output=True, text=True, timeout=120
    )
    assert done.returncode == 0, done.stderr


def test_entities_and_one_row_per_step(run: Run) -> None:
    chunks = chunks_by_entity(run.path)
    for entity in rl.entity_paths(has_grid=True, has_truth=True, has_bearing=True):
        assert "/" + entity in chunks, entity
    for entity in ("world/particles", "world/ranges", "world/estimate", "world/truth",
                   "metrics/error_m", "metrics/compute_ms"):  # fmt: skip
        key = "Points2D:positions" if "world/" in entity and "ranges" not in entity else None
        key = key or ("LineStrips2D:strips" if "ranges" in entity else "Scalars:scalars")
        assert sorted(rows(chunks["/" + entity], key)) == list(range(N_STEPS)), entity


def test_range_circles_are_the_measurements(run: Run) -> None:
    seq, lmap = run.sc.sequence, run.sc.landmarks
    strips = rows(chunks_by_entity(run.path)["/world/ranges"], "LineStrips2D:strips")
    assert [len(strips[i]) for i in range(N_STEPS)] == seq.counts.tolist()
    assert len(set(seq.counts.tolist())) > 1  # max_range_m hides some landmarks sometimes
    for i in (0, 13, N_STEPS - 1):
        ids, r, _b = seq.measurement(i)
        k = lmap.index_of(ids)
        for j, circle in enumerate(strips[i]):
            pts = np.array(circle)
            d = np.hypot(pts[:, 0] - lmap.x_m[k[j]], pts[:, 1] - lmap.y_m[k[j]])
            np.testing.assert_allclose(d, r[j], rtol=1e-5, atol=1e-5)


def test_particles_estimate_and_landmarks_match_the_run(run: Run) -> None:
    chunks = chunks_by_entity(run.path)
    pts = rows(chunks["/world/particles"], "Points2D:positions")
    assert [len(pts[i]) for i in range(N_STEPS)] == run.history.lengths.tolist()
    assert run.stats.n_particle_points == int(run.history.lengths.sum())
    est = rows(chunks["/world/estimate"], "Points2D:positions")
    got = np.array([est[i][0] for i in range(N_STEPS)])
    np.testing.assert_allclose(got, run.result.run.pose[:, :2], atol=1e-4)
    err = rows(chunks["/metrics/error_m"], "Scalars:scalars")
    want = run.result.position_error_m
    assert want is not None
    np.testing.assert_allclose([err[i][0] for i in range(N_STEPS)], want, rtol=1e-6)
    static = [c for c in chunks["/world/landmarks"] if c.is_static]
    batch = static[0].to_record_batch()
    labels = batch.column("Points2D:labels").to_pylist()[0]
    assert labels == [f"L{i}" for i in run.sc.landmarks.ids.tolist()]
