"""`mcl batch`: a small batch on an in-process LocalCluster and on a real multi-process Dask
cluster (scheduler + two workers started here) gives bit-identical runs; resume; failures."""

from __future__ import annotations

import dataclasses
import json
import os
import shutil
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest

from converters.errors import InputError
from mcl.config import FilterConfig
from pipeline.batch import jobs, runner, store
from pipeline.batch.cluster import available_cores
from pipeline.config import render_config
from pipeline.trajectory import read_tum_ns
from tests.recordings._data import fast_config, small_course_log

SEEDS = (0, 1, 2)
SCANS = (0, 60)
BAD_LOG = "no-such-log"


def quick_config() -> FilterConfig:
    """Return the fast test config with every optional add-on (``enabled`` fields) off."""
    cfg = fast_config(200)
    for f in dataclasses.fields(cfg):
        value: Any = getattr(cfg, f.name)
        if hasattr(value, "enabled") and hasattr(value, "__dataclass_fields__"):
            changes: dict[str, Any] = {f.name: dataclasses.replace(value, enabled=False)}
            cfg = dataclasses.replace(cfg, **changes)
    return cfg


@dataclasses.dataclass(frozen=True)
class Inputs:
    root: Path
    logs: tuple[str, str]
    config: Path


@pytest.fixture(scope="module")
def inputs(tmp_path_factory: pytest.TempPathFactory) -> Inputs:
    root = tmp_path_factory.mktemp("batch")
    a = small_course_log(root / "wean_a.log", 200)
    # a second, different log: the start of robotdata2
    import gzip

    from converters.bundled import bundled_log_path

    with gzip.open(bundled_log_path("robotdata2"), "rt") as f:
        lines = [next(f) for _ in range(200)]
    b = root / "wean_b.log"
    b.write_text("".join(lines))
    cfg = root / "quick.toml"
    cfg.write_text(render_config(quick_config()))
    return Inputs(root, (str(a), str(b)), cfg)


def options(inputs: Inputs, out: Path, logs: tuple[str, ...], **kw: object) -> runner.BatchOptions:
    base = runner.BatchOptions(
        logs=logs, seeds=SEEDS, configs=(str(inputs.config),), output=out, scans=SCANS,
        workers=2, report=False,
    )  # fmt: skip
    return dataclasses.replace(base, **kw)  # type: ignore[arg-type]


@dataclasses.dataclass(frozen=True)
class Done:
    out: Path
    result: runner.BatchResult
    progress: tuple[tuple[int, int, int, int], ...]


@pytest.fixture(scope="module")
def local(inputs: Inputs) -> Done:
    """The batch (2 logs + a missing one) x 3 seeds on the default in-process LocalCluster."""
    calls: list[tuple[int, int, int, int]] = []
    out = inputs.root / "local"
    opts = options(inputs, out, (*inputs.logs, BAD_LOG), report=True)
    result = runner.run_batch(opts, lambda *a: calls.append(a))
    return Done(out, result, tuple(calls))


@pytest.fixture(scope="module")
def cluster(inputs: Inputs) -> Iterator[str]:
    """Start `dask scheduler` and two `dask worker` processes on localhost; yield the address."""
    dask = Path(sys.executable).parent / "dask"
    sched_file = inputs.root / "scheduler.json"
    env = {**os.environ, "NUMBA_NUM_THREADS": "1", "NUMBA_THREADING_LAYER": "workqueue"}
    procs: list[subprocess.Popen[bytes]] = []
    log = open(inputs.root / "dask.log", "wb")  # closed in the finally below
    try:
        procs.append(
            subprocess.Popen(
                [str(dask), "scheduler", "--host", "127.0.0.1", "--port", "0", "--no-dashboard",
                 "--scheduler-file", str(sched_file)],
                env=env, stdout=log, stderr=subprocess.STDOUT,
            )
        )  # fmt: skip
        deadline = time.monotonic() + 60
        while not sched_file.is_file() and time.monotonic() < deadline:
            time.sleep(0.1)
        address = json.loads(sched_file.read_text())["address"]
        for _ in range(2):
            procs.append(
                subprocess.Popen(
                    [str(dask), "worker", address, "--nthreads", "1", "--no-nanny",
                     "--no-dashboard", "--host", "127.0.0.1", "--death-timeout", "60"],
                    env=env, stdout=log, stderr=subprocess.STDOUT, cwd=inputs.root,
                )
            )  # fmt: skip
        import distributed

        dd: Any = distributed
        with dd.Client(address, timeout="30s") as client:
            client.wait_for_workers(2, timeout=90)
        yield address
    finally:
        for p in reversed(procs):
            p.terminate()
        for p in reversed(procs):
            try:
                p.wait(timeout=20)
            except subprocess.TimeoutExpired:
                p.kill()
                p.wait()
        log.close()


@pytest.fixture(scope="module")
def remote(inputs: Inputs, cluster: str) -> Done:
    """The same batch (without the missing log) on the multi-process cluster."""
    out = inputs.root / "remote"
    result = runner.run_batch(options(inputs, out, inputs.logs, scheduler=cluster))
    return Done(out, result, ())


def run_dirs(out: Path, logs: tuple[str, ...] = ("wean_a", "wean_b")) -> list[Path]:
    return [out / "quick" / log / f"seed-{s}" for log in logs for s in SEEDS]


def comparable(record: store.RunRecord) -> dict[str, object]:
    """Return a run's summary without the timings, the worker and other per-run specifics."""
    assert record.summary is not None
    return {k: v for k, v in record.summary.items() if k not in ("seconds", "input")}


def test_local_batch_stores_every_run(local: Done) -> None:
    r = local.result
    assert (r.n_total, r.n_ok, r.n_failed, r.n_skipped) == (9, 6, 3, 0)
    assert r.cluster is not None and r.cluster.local and r.cluster.n_workers == 2
    for d in run_dirs(local.out):
        assert sorted(p.name for p in d.iterdir()) == ["done", "metrics.json", "trajectory.tum"]
        rec = store.read_record(d)
        assert rec.ok and rec.summary is not None and rec.error is None
        t_ns, pose = read_tum_ns(d / "trajectory.tum")
        assert t_ns.shape == (SCANS[1],) == (rec.summary["n_scans"],) and pose.shape == (60, 3)
        assert rec.summary["seed"] == rec.seed and rec.summary["n_particles"] == 200
    leftovers = [p for p in local.out.rglob("*") if ".tmp" in p.name]
    assert leftovers == []
    assert (local.out / "quick" / "config.toml").is_file()
    spec = json.loads((local.out / "quick" / "spec.json").read_text())
    assert spec["scans"] == list(SCANS)


def test_numba_threads_do_not_oversubscribe(local: Done) -> None:
    expected = max(1, available_cores() // 2)
    assert {rec.numba_threads for rec in local.result.records if rec.ok} == {expected}
    assert len({rec.worker for rec in local.result.records}) >= 1


def test_failing_run_is_recorded_and_the_batch_goes_on(local: Done) -> None:
    failed = [rec for rec in local.result.records if not rec.ok]
    assert sorted(rec.seed for rec in failed) == list(SEEDS)
    for s in SEEDS:
        d = local.out / "quick" / BAD_LOG / f"seed-{s}"
        assert sorted(p.name for p in d.iterdir()) == ["done", "error.txt", "metrics.json"]
        rec = store.read_record(d)
        assert rec.status == "failed" and rec.summary is None
        assert rec.error is not None and rec.error.startswith(f"{BAD_LOG}: no such file")
        assert (d / "error.txt").read_text().splitlines()[0] == rec.error
        assert "Traceback" in (d / "error.txt").read_text()


def test_progress_counts_runs_and_failures(local: Done) -> None:
    calls = local.progress
    assert calls[0] == (0, 0, 9, 0) and calls[-1] == (9, 3, 9, 0)
    assert [c[0] for c in calls] == list(range(10))


def test_summary_is_written_at_the_end(local: Done) -> None:
    names = {p.name for p in local.result.summary_paths}
    assert {"summary.csv", "summary.md", "comparison.rrd", "convergence.png"} <= names
    assert {"trajectories-wean_a.png", "trajectories-wean_b.png"} <= names
    md = (local.out / "summary.md").read_text()
    assert f"| {BAD_LOG} | quick | 0/3 (3 failed) |" in md
    assert json.loads((local.out / "batch.json").read_text())["failed"] == 3


def test_multiprocess_cluster_gives_bit_identical_runs(local: Done, remote: Done) -> None:
    r = remote.result
    assert (r.n_total, r.n_ok, r.n_failed) == (6, 6, 0)
    assert r.cluster is not None and not r.cluster.local and r.cluster.n_workers == 2
    assert all(rec.worker.startswith("tcp://127.0.0.1:") for rec in r.records)
    for a, b in zip(run_dirs(local.out), run_dirs(remote.out), strict=True):
        assert (a / "trajectory.tum").read_bytes() == (b / "trajectory.tum").read_bytes()
        assert comparable(store.read_record(a)) == comparable(store.read_record(b))
    # the runs differ between seeds, so the comparison above is not vacuous
    seeds = [(d / "trajectory.tum").read_bytes() for d in run_dirs(local.out)[:3]]
    assert len(set(seeds)) == 3


def test_rerun_skips_finished_runs_without_a_cluster(inputs: Inputs, local: Done) -> None:
    calls: list[tuple[int, int, int, int]] = []
    again = runner.run_batch(
        options(inputs, local.out, (*inputs.logs, BAD_LOG)), lambda *a: calls.append(a)
    )
    assert (again.n_total, again.n_skipped, again.n_ok, again.n_failed) == (9, 9, 0, 0)
    assert again.cluster is None and calls == [(9, 0, 9, 9)]


def test_resume_runs_only_unfinished_and_retries_failed(
    inputs: Inputs, local: Done, cluster: str
) -> None:
    out = inputs.root / "resume"
    shutil.copytree(local.out, out)
    victim = out / "quick" / "wean_b" / "seed-1"
    before = (victim / "trajectory.tum").read_bytes()
    (victim / "done").unlink()  # as if the batch was interrupted while storing this run
    (victim / "trajectory.tum").write_text("partial")
    result = runner.run_batch(
        options(inputs, out, (*inputs.logs, BAD_LOG), scheduler=cluster, retry_failed=True)
    )
    assert (result.n_skipped, result.n_ok, result.n_failed) == (5, 1, 3)
    assert (victim / "trajectory.tum").read_bytes() == before
    assert sorted((r.log, r.seed) for r in result.records if r.ok) == [("wean_b", 1)]


def test_resume_with_other_settings_is_refused(inputs: Inputs, local: Done) -> None:
    with pytest.raises(InputError, match=r"spec\.json: holds runs made with another scans"):
        runner.run_batch(options(inputs, local.out, inputs.logs, scans=(0, 50)))
    with pytest.raises(InputError, match="config_toml"):
        runner.run_batch(options(inputs, local.out, inputs.logs, particles=301))


def test_record_stores_the_runs_recording(inputs: Inputs, tmp_path: Path) -> None:
    cfg = jobs.load_config_specs([str(inputs.config)])[0]
    job = jobs.Job(cfg.name, cfg.config, inputs.logs[0], "wean_a", 4, scans=(0, 20), record=True)
    out = jobs.run_job(job)
    assert out.ok and out.recording is not None, out.error
    rec = store.store_output(tmp_path, out)
    d = tmp_path / "quick" / "wean_a" / "seed-4"
    assert rec.summary is not None and rec.summary["outputs"]["recording"] == "recording.rrd"
    from rerun.chunk import RrdReader

    assert len(RrdReader(d / "recording.rrd").recordings()) == 1
    # storing the same run again without a recording leaves no stale one behind
    store.store_output(tmp_path, dataclasses.replace(out, recording=None))
    assert not (d / "recording.rrd").exists() and store.is_done(d)
