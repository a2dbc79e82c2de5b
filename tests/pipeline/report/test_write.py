"""`mcl report`: the summary of a results folder built by hand with known numbers."""

from __future__ import annotations

import csv
import io
import subprocess
import sys
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from rerun.chunk import RrdReader
from typer.testing import CliRunner

from converters.errors import InputError
from mcl.config import FilterConfig
from pipeline.batch import jobs, store
from pipeline.cli import app
from pipeline.report import render, runs, write
from pipeline.report import summary as rs
from pipeline.trajectory import write_tum

S = 11
T0_NS = 1_000_000_005  # odd nanoseconds: stamps must survive TUM exactly
# config A: 4 seeds at y offsets 0, 1, 3, 10 m; seeds 0..2 localize (converged at scans 2, 4, 6)
A_OFFSETS = (0.0, 1.0, 3.0, 10.0)
A_CONVERGED = (2, 4, 6, -1)
A_AGREEMENT = (0.9, 0.88, 0.95, 0.5)
A_PARTICLES = (100.0, 200.0, 300.0, 400.0)


def t_ns() -> np.ndarray:
    return T0_NS + np.arange(S, dtype=np.int64) * 1_000_000_000


def pose(offset_m: float) -> np.ndarray:
    k = np.arange(S, dtype=np.float64)
    return np.stack([10.0 + 0.5 * k, 20.0 + offset_m + 0.0 * k, np.full(S, 0.25)], axis=1)


def summary(seed: int, ci: int, localized: bool, agreement: float, particles: float) -> dict[
    str, Any
]:  # fmt: skip
    return {
        "seed": seed, "n_scans": S, "converged_index": ci,
        "converged_t_s": float(ci) if ci >= 0 else None, "localized": localized,
        "scan_agreement_median_last80": agreement, "n_particles_mean": particles,
        "n_particles_max": int(particles) + 7,
    }  # fmt: skip


def job(config: str, seed: int) -> jobs.Job:
    return jobs.Job(config, FilterConfig(), "robotdata1", "L", seed)


def make_results(root: Path) -> Path:
    for seed in range(4):
        ci = A_CONVERGED[seed]
        out = jobs.JobOutput(
            job("A", seed), True, t_ns(), pose(A_OFFSETS[seed]),
            summary(seed, ci, ci >= 0, A_AGREEMENT[seed], A_PARTICLES[seed]),
            None, None, None, float(seed + 1), "tcp://w", 1,
        )  # fmt: skip
        store.store_output(root, out)
    ok = jobs.JobOutput(
        job("B", 0), True, t_ns(), pose(0.0), summary(0, 0, True, 0.99, 50.0), None, None, None,
        2.0, "tcp://w", 1,
    )  # fmt: skip
    store.store_output(root, ok)
    store.store_output(root, jobs.failed_output(job("B", 1), RuntimeError("boom"), 0.5, "tcp://w"))
    # an unfinished run (no done marker) is not reported
    (root / "B" / "L" / "seed-2").mkdir(parents=True)
    return root


@pytest.fixture()
def results(tmp_path: Path) -> Path:
    return make_results(tmp_path / "results")


def groups_by_config(results: Path, truth: Path | None = None) -> dict[str, rs.GroupSummary]:
    rows = [runs.with_truth(r, truth) for r in runs.collect_runs(results)]
    return {g.config: g for g in rs.summarize(rows)}


def test_collect_reads_finished_runs_only(results: Path) -> None:
    rows = runs.collect_runs(results)
    assert [(r.config, r.seed, r.ok) for r in rows] == [
        ("A", 0, True), ("A", 1, True), ("A", 2, True), ("A", 3, True), ("B", 0, True),
        ("B", 1, False),
    ]  # fmt: skip
    assert rows[4].converged_t_s == 0.0 and rows[5].error == "RuntimeError: boom"


def test_truth_free_summary_numbers(results: Path) -> None:
    g = groups_by_config(results)
    a, b = g["A"], g["B"]
    assert (a.runs, a.failed, a.successes, a.success_rate) == (4, 0, 3, 0.75)
    assert a.success_basis == "localized" and a.converged == 3
    assert (a.converge_q1_s, a.converge_median_s, a.converge_q3_s) == (3.0, 4.0, 5.0)
    assert a.scan_agreement_median == pytest.approx(0.89)
    assert (a.particles_mean, a.particles_max) == (250.0, 407)
    assert (a.wall_median_s, a.wall_total_s) == (2.5, 10.0)
    assert a.ate_median_m is None
    assert (b.runs, b.failed, b.successes, b.converged) == (2, 1, 1, 1)
    assert b.spread_m is None  # one successful seed: no pair
    assert b.converge_median_s == 0.0 and b.converge_q1_s == b.converge_q3_s == 0.0


def test_cross_seed_spread_of_the_successful_seeds(results: Path) -> None:
    # seeds 0, 1, 2 sit 0, 1 and 3 m apart in y (seed 3 failed to localize and is left out):
    # pairwise distances 1, 3, 2 m
    assert groups_by_config(results)["A"].spread_m == pytest.approx(2.0)


def test_truth_decides_success_and_gives_ate(results: Path, tmp_path: Path) -> None:
    from mcl.evaluation.truth import truth_metrics

    truth = tmp_path / "truth"
    truth.mkdir()
    write_tum(truth / "L.tum", t_ns(), pose(0.0))
    g = groups_by_config(results, truth)
    a = g["A"]
    assert a.success_basis == "truth"
    expected = [truth_metrics(t_ns(), pose(o), t_ns(), pose(0.0)) for o in A_OFFSETS]
    assert a.successes == sum(m.success for m in expected)
    assert expected[0].success and expected[-1].success is False
    ates = [m.ate_rmse_m for m in expected if m.ate_rmse_m is not None]
    assert a.ate_median_m == pytest.approx(float(np.median(ates)))
    assert g["B"].successes == 1  # the failed run stays a failure


def test_csv_and_markdown(results: Path) -> None:
    groups = list(groups_by_config(results).values())
    rows = list(csv.DictReader(io.StringIO(render.render_csv(groups))))
    assert [r["config"] for r in rows] == ["A", "B"]
    assert rows[0]["success_rate"] == "0.75" and rows[0]["ate_median_m"] == ""
    assert rows[1]["failed"] == "1" and rows[1]["spread_m"] == ""
    md = render.render_markdown(groups, {"runs": 6, "wall_s": 12.345, "n_workers": 2, "cores": 2})
    assert "wall time 12.3 s on 2 workers, 2 cores" in md
    assert "| L | A | 3/4 | 4.0 [3.0, 5.0] (n=3) | - | 0.890 | 2.00 | 250 | 2.5 |" in md
    assert "| L | B | 1/2 (1 failed) |" in md
    # the truth-free verdict states all three criteria
    assert "converged" in md and ">= 0.85" in md and "no jump of the estimate > 0.5 m" in md


def test_write_report_files_plots_and_comparison(results: Path) -> None:
    paths = write.write_report(results)
    assert paths.csv.read_text().startswith("log,config,runs,")
    assert "# Batch summary" in paths.markdown.read_text()
    assert [p.name for p in paths.trajectory_plots] == ["trajectories-L.png"]
    assert paths.convergence_plot is not None and paths.comparison is not None
    for png in (*paths.trajectory_plots, paths.convergence_plot):
        assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and png.stat().st_size > 10_000
    assert [p for p in results.rglob("*") if ".tmp" in p.name] == []

    rerun = Path(sys.executable).parent / "rerun"
    verify = subprocess.run(
        [str(rerun), "rrd", "verify", str(paths.comparison)], capture_output=True, text=True,
        timeout=120,
    )  # fmt: skip
    assert verify.returncode == 0, verify.stderr
    reader = RrdReader(paths.comparison)
    assert len(reader.recordings()) == 1 and len(reader.blueprints()) == 1
    chunks: dict[str, list[Any]] = {}
    for chunk in reader.store().stream():
        chunks.setdefault(chunk.entity_path, []).append(chunk)
    assert all(c.is_static for c in chunks["/L/map"])
    tracks = {f"/L/A/seed-{s}" for s in range(4)} | {"/L/B/seed-0"}
    assert tracks <= set(chunks) and "/L/B/seed-1" not in chunks  # the failed run has none
    strip = chunks["/L/A/seed-1"][0].to_record_batch().column("LineStrips2D:strips")
    np.testing.assert_allclose(
        np.array(strip.to_pylist()[0][0]), pose(1.0)[A_CONVERGED[1] :, :2], atol=1e-5
    )  # the converged stretch; the path before convergence is a faint strip of its own
    n_rows = sum(len(c.to_record_batch()) for c in chunks["/L/A/seed-1/pose"] if not c.is_static)
    assert n_rows == S


def test_report_of_a_missing_folder_is_an_input_error(tmp_path: Path) -> None:
    with pytest.raises(InputError, match="no such results folder"):
        write.write_report(tmp_path / "nothing")


def test_cli_report_and_batch_errors(results: Path) -> None:
    runner = CliRunner()
    done = runner.invoke(app, ["report", str(results), "--no-plots", "--no-recording"])
    assert done.exit_code == 0, done.output
    assert "| L | A | 3/4 |" in done.output and "summary.csv" in done.output
    bad = runner.invoke(app, ["batch", "robotdata1", "--seeds", "x", "-o", str(results)])
    assert bad.exit_code == 1 and bad.output.strip().startswith("error: --seeds: expected")
    missing = runner.invoke(app, ["report", str(results / "nope")])
    assert missing.exit_code == 1 and "no such results folder" in missing.output
