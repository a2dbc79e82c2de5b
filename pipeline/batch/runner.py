"""Run a batch: plan every config x log x seed, skip finished runs, run the rest, store them."""

from __future__ import annotations

import dataclasses
import os
import shutil
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from converters.bag_assembly import BagOptions
from converters.errors import InputError
from pipeline.batch.cluster import ClusterInfo, open_cluster
from pipeline.batch.jobs import (
    DEFAULT_LOGS,
    Job,
    failed_output,
    load_config_specs,
    plan_jobs,
    run_job,
)
from pipeline.batch.store import (
    RunRecord,
    check_or_write_spec,
    is_done,
    read_record,
    store_output,
    write_batch_json,
)
from pipeline.progress import BatchProgress
from pipeline.run import DEFAULT_MAX_RECORDED_PARTICLES

__all__ = ["BatchOptions", "BatchResult", "run_batch"]


@dataclass(frozen=True)
class BatchOptions:
    """Everything ``mcl batch`` takes.

    ``configs``: TOML files ("default" or none: the shipped defaults); ``scans``: a slice of
    every log's scans; ``particles``: n_particles override; ``scheduler``: a Dask scheduler
    address (None: a LocalCluster of ``workers`` processes, default one per core).
    """

    logs: tuple[str, ...] = DEFAULT_LOGS
    seeds: tuple[int, ...] = tuple(range(20))
    configs: tuple[str, ...] = ()
    output: Path = Path("results")
    truth_dir: Path | None = None
    record: bool = False
    scheduler: str | None = None
    workers: int | None = None
    map_path: Path | None = None
    topics: BagOptions = field(default_factory=BagOptions)
    scans: tuple[int, int | None] | None = None
    particles: int | None = None
    retry_failed: bool = False
    max_recorded_particles: int = DEFAULT_MAX_RECORDED_PARTICLES
    report: bool = True


@dataclass(frozen=True)
class BatchResult:
    """What a batch did: run counts, the records of the runs it ran, wall time, summary."""

    n_total: int
    n_skipped: int
    n_ok: int
    n_failed: int
    wall_s: float
    records: tuple[RunRecord, ...] = ()
    cluster: ClusterInfo | None = None
    summary_paths: tuple[Path, ...] = field(default_factory=tuple)

    def line(self) -> str:
        """Return the one-line human summary of the batch."""
        ran = self.n_ok + self.n_failed
        where = ""
        if self.cluster is not None:
            kind = "local cluster" if self.cluster.local else self.cluster.scheduler
            where = f" on {kind} ({self.cluster.n_workers} workers)"
        return (
            f"{self.n_total} runs: {ran} ran{where}, {self.n_failed} failed, "
            f"{self.n_skipped} already done; wall time {self.wall_s:.1f} s"
        )


def run_batch(options: BatchOptions, progress: BatchProgress | None = None) -> BatchResult:
    """Run every config x log x seed not yet done; store each run; write the summary."""
    report = progress if progress is not None else (lambda done, failed, total, skipped: None)
    start = time.perf_counter()
    if options.truth_dir is not None and not options.truth_dir.is_dir():
        raise InputError(options.truth_dir, "no such truth folder")
    if options.map_path is not None and not options.map_path.is_file():
        raise InputError(options.map_path, "no such map file")
    if not options.logs:
        raise InputError("LOGS", "no logs to run")
    if not options.seeds:
        raise InputError("--seeds", "no seeds to run")
    configs = load_config_specs(options.configs, options.particles)
    jobs = plan_jobs(
        options.logs, options.seeds, configs, map_path=options.map_path, topics=options.topics,
        scans=options.scans,
        record=options.record, max_recorded_particles=options.max_recorded_particles,
    )  # fmt: skip
    out_dir = options.output
    for cfg in configs:
        check_or_write_spec(out_dir, cfg, options.map_path, options.scans)

    def finished(job: Job) -> bool:
        run_dir = out_dir / job.rel_dir
        if not is_done(run_dir):
            return False
        if options.retry_failed:
            try:
                return read_record(run_dir).ok
            except InputError:
                return False
        return True

    todo = [j for j in jobs if not finished(j)]
    skipped = len(jobs) - len(todo)
    total = len(jobs)
    report(skipped, 0, total, skipped)
    records: list[RunRecord] = []
    cluster: ClusterInfo | None = None
    temp_root = out_dir / f".tmp-batch-{os.getpid()}"
    if todo:
        temp_root.mkdir(parents=True, exist_ok=True)
    try:
        if todo:
            cluster = _run_jobs(options, out_dir, todo, temp_root, records, report, skipped, total)
    finally:  # also on SIGINT / SIGTERM: no temporary of any worker is left behind
        shutil.rmtree(temp_root, ignore_errors=True)
    n_ok = sum(1 for r in records if r.ok)
    n_failed = len(records) - n_ok
    wall = time.perf_counter() - start
    write_batch_json(out_dir, options, cluster, total, skipped, n_ok, n_failed, wall)
    paths: tuple[Path, ...] = ()
    if options.report:
        from pipeline.report.write import write_report

        paths = write_report(out_dir, truth_dir=options.truth_dir).paths()
    return BatchResult(
        n_total=total, n_skipped=skipped, n_ok=n_ok, n_failed=n_failed, wall_s=wall,
        records=tuple(records), cluster=cluster, summary_paths=paths,
    )  # fmt: skip


def _run_jobs(
    options: BatchOptions, out_dir: Path, todo: list[Job], temp_root: Path,
    records: list[RunRecord], report: BatchProgress, skipped: int, total: int,
) -> ClusterInfo:  # fmt: skip
    """Run ``todo`` on the cluster, storing each run as it completes; return the cluster's info."""
    n_ok = n_failed = 0
    with open_cluster(options.scheduler, options.workers, temp_root) as (client, cluster):
        import distributed

        dd: Any = distributed
        planned = [
            dataclasses.replace(j, numba_threads=cluster.numba_threads, temp_root=str(temp_root))
            for j in todo
        ]
        futures = client.map(run_job, planned, pure=False)
        by_future = dict(zip(futures, planned, strict=True))
        try:
            for future in dd.as_completed(futures):
                job = by_future.pop(future)
                try:
                    out = future.result()
                except Exception as exc:  # the worker died or the task could not run
                    out = failed_output(job, exc, 0.0, "unknown")
                future.release()
                record = store_output(out_dir, out)
                records.append(record)
                if record.ok:
                    n_ok += 1
                else:
                    n_failed += 1
                report(skipped + n_ok + n_failed, n_failed, total, skipped)
        except BaseException:
            client.cancel(list(by_future))
            raise
    return cluster
