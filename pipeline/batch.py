"""``mcl batch``: run every log x seed x configuration on Dask and store each run's results.

Jobs are the cross product of logs, seeds and configurations. They run on a Dask cluster: by
default an in-process ``distributed.LocalCluster`` of worker *processes* sized to the machine
(one worker per core, one task thread each, Numba threads per worker = cores // workers, so
the workers never oversubscribe the cores); ``scheduler="tcp://HOST:8786"`` sends the same
jobs to an existing cluster whose workers need only ``pip install`` of this project. The task
(``run_job``) is a top-level function of this module; it returns its results to the client,
which writes them, so workers need no shared file system (log and map *paths* must be
readable on the workers; bundled log names always are).

Each run is stored under ``<output>/<config>/<log>/seed-<n>/``:

- ``trajectory.tum``: the estimate per scan (TUM: t x y z qx qy qz qw; metres, seconds);
- ``metrics.json``: a ``RunRecord`` (status, worker, wall time and the ``mcl run`` summary);
- ``error.txt``: the error and traceback of a failed run;
- ``recording.rrd``: the run's Rerun recording (``record=True`` only);
- ``done``: written last; a run folder with ``done`` is finished and skipped on a re-run
  (failed runs too, unless ``retry_failed``).

Every file is written atomically (``converters.atomic.atomic_path``). ``<output>/<config>/
spec.json`` keeps what defines the runs of a configuration (the effective config, the scan
slice, the map); resuming into it with other settings is an error. A failing run is recorded
as failed and never stops the batch. At the end the summary (``pipeline.report``) is written.
"""

from __future__ import annotations

import contextlib
import dataclasses
import json
import logging
import math
import os
import re
import tempfile
import time
import traceback
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from converters.atomic import atomic_path
from converters.errors import InputError
from mcl.filter import FilterConfig
from mcl.types import F64, I64

__all__ = [
    "DEFAULT_CONFIG_NAME",
    "DEFAULT_LOGS",
    "BatchOptions",
    "BatchResult",
    "ConfigSpec",
    "Job",
    "JobOutput",
    "RunRecord",
    "available_cores",
    "batch_progress",
    "is_done",
    "load_config_specs",
    "log_name_of",
    "parse_seeds",
    "plan_jobs",
    "read_record",
    "run_batch",
    "run_job",
    "store_output",
]

DEFAULT_LOGS = ("robotdata1", "robotdata2", "robotdata3", "robotdata4", "robotdata5")
DEFAULT_CONFIG_NAME = "default"
DONE = "done"
TRAJECTORY = "trajectory.tum"
METRICS = "metrics.json"
ERROR = "error.txt"
RECORDING = "recording.rrd"
SPEC = "spec.json"
BATCH_JSON = "batch.json"
_NAME_OK = re.compile(r"[^A-Za-z0-9._-]+")

BatchProgress = Callable[[int, int, int, int], None]
"""``progress(done, failed, total, skipped)``: runs finished (failed included), failed, all
runs of the batch, and runs skipped because they were already finished."""


# ---------------------------------------------------------------------------------------------
# Jobs
# ---------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class ConfigSpec:
    """One configuration of a batch: its folder name, the effective config and its source."""

    name: str
    config: FilterConfig
    source: str  # the TOML file, or "defaults"


@dataclass(frozen=True)
class Job:
    """One run: a log (bundled name or path) x a seed x a configuration.

    ``scans`` slices the scans like ``mcl run --scans`` (None: all); ``numba_threads`` maps a
    worker host to the Numba thread count of each of its tasks (a missing host: its cores
    divided by its worker threads).
    """

    config_name: str
    config: FilterConfig
    log: str
    log_name: str
    seed: int
    map_path: str | None = None
    scans: tuple[int, int | None] | None = None
    record: bool = False
    max_recorded_particles: int = 2000
    numba_threads: tuple[tuple[str, int], ...] = ()

    @property
    def rel_dir(self) -> Path:
        """Return the run's folder relative to the batch output: ``<config>/<log>/seed-<n>``."""
        return Path(self.config_name) / self.log_name / f"seed-{self.seed}"


@dataclass(frozen=True)
class JobOutput:
    """What ``run_job`` returns: the trajectory (t_ns (S,), pose (S, 3) x_m, y_m, theta_rad),
    the ``mcl run`` summary, or the error of a failed run; the recording's bytes if asked."""

    job: Job
    ok: bool
    t_ns: I64 | None
    pose: F64 | None
    summary: dict[str, Any] | None
    error: str | None
    error_detail: str | None
    recording: bytes | None
    wall_s: float
    worker: str
    numba_threads: int


@dataclass(frozen=True)
class RunRecord:
    """The ``metrics.json`` of one run: status "ok" or "failed", where and how long it ran,
    and the ``mcl run`` summary (None for a failed run)."""

    status: str
    config: str
    log: str
    input: str
    seed: int
    error: str | None
    worker: str
    numba_threads: int
    wall_s: float
    summary: dict[str, Any] | None

    @property
    def ok(self) -> bool:
        """Return whether the run finished without error."""
        return self.status == "ok"


def _host_of(address: str) -> str:
    """Return the host of a Dask address like ``tcp://10.0.0.1:40123``."""
    rest = address.split("://", 1)[-1]
    return rest.rsplit(":", 1)[0] if ":" in rest else rest


def available_cores() -> int:
    """Return the CPU cores this process may run on (affinity mask, else ``os.cpu_count``)."""
    if hasattr(os, "sched_getaffinity"):
        return max(1, len(os.sched_getaffinity(0)))
    return max(1, os.cpu_count() or 1)


def _worker_context() -> tuple[str, int]:
    """Return (this worker's address, its task threads), or ("local", 1) outside a worker."""
    try:
        from distributed import get_worker

        worker = get_worker()
    except (ImportError, ValueError):
        return "local", 1
    return str(worker.address), int(getattr(worker.state, "nthreads", 1) or 1)


def _set_numba_threads(job: Job, address: str, task_threads: int) -> int:
    """Set this task's Numba thread count (clamped to the process's pool); return it."""
    import numba

    nb: Any = numba  # numba's config module is untyped
    plan = dict(job.numba_threads)
    wanted = plan.get(_host_of(address), max(1, available_cores() // max(task_threads, 1)))
    n = max(1, min(int(wanted), int(nb.config.NUMBA_NUM_THREADS)))
    nb.set_num_threads(n)
    return n


def run_job(job: Job) -> JobOutput:
    """Run one job with ``pipeline.run.run``; never raise for a failing run (it is returned)."""
    from pipeline.run import RunOptions, run

    start = time.perf_counter()
    address, task_threads = _worker_context()
    threads = 0
    try:
        threads = _set_numba_threads(job, address, task_threads)
        with tempfile.TemporaryDirectory(prefix="mcl-batch-") as tmp:
            rec_path = Path(tmp) / RECORDING
            options = RunOptions(
                input=job.log,
                map_path=Path(job.map_path) if job.map_path is not None else None,
                output=rec_path,
                record=job.record,
                config=job.config,
                seed=job.seed,
                scans=job.scans,
                max_recorded_particles=job.max_recorded_particles,
            )
            outcome = run(options)
            recording = rec_path.read_bytes() if job.record else None
        summary = dict(outcome.summary)
        summary["outputs"] = {"trajectory": TRAJECTORY}
        if recording is not None:
            summary["outputs"]["recording"] = RECORDING
        return JobOutput(
            job=job, ok=True, t_ns=outcome.result.t_ns.copy(), pose=outcome.result.pose.copy(),
            summary=summary, error=None, error_detail=None, recording=recording,
            wall_s=time.perf_counter() - start, worker=address, numba_threads=threads,
        )  # fmt: skip
    except Exception as exc:  # a failing run is a result, not a crash of the batch
        return failed_output(job, exc, time.perf_counter() - start, address, threads)


def failed_output(
    job: Job, exc: BaseException, wall_s: float, worker: str, threads: int = 0
) -> JobOutput:
    """Return the JobOutput of a run that raised ``exc`` (InputError: its one line)."""
    if isinstance(exc, InputError):
        message = str(exc)
    else:
        message = f"{type(exc).__name__}: {exc}".splitlines()[0] if str(exc) else type(exc).__name__
    detail = "".join(traceback.format_exception(type(exc), exc, exc.__traceback__))
    return JobOutput(
        job=job, ok=False, t_ns=None, pose=None, summary=None, error=message,
        error_detail=detail, recording=None, wall_s=wall_s, worker=worker, numba_threads=threads,
    )  # fmt: skip


# ---------------------------------------------------------------------------------------------
# Storing results
# ---------------------------------------------------------------------------------------------


def is_done(run_dir: Path) -> bool:
    """Return whether ``run_dir`` holds a finished run (its ``done`` marker exists)."""
    return (run_dir / DONE).is_file()


def _write_text(path: Path, text: str) -> None:
    with atomic_path(path) as tmp:
        tmp.write_text(text, encoding="utf-8")


def _json_text(data: Any) -> str:
    return json.dumps(data, indent=2, allow_nan=False) + "\n"


def store_output(output_dir: Path, out: JobOutput) -> RunRecord:
    """Write one run's files under ``output_dir/<config>/<log>/seed-<n>/``, ``done`` last."""
    from pipeline.trajectory import write_tum

    run_dir = output_dir / out.job.rel_dir
    with contextlib.suppress(FileNotFoundError):
        (run_dir / DONE).unlink()
    run_dir.mkdir(parents=True, exist_ok=True)
    record = RunRecord(
        status="ok" if out.ok else "failed",
        config=out.job.config_name,
        log=out.job.log_name,
        input=out.job.log,
        seed=out.job.seed,
        error=out.error,
        worker=out.worker,
        numba_threads=out.numba_threads,
        wall_s=round(out.wall_s, 4),
        summary=out.summary,
    )
    if out.ok:
        assert out.t_ns is not None and out.pose is not None
        write_tum(run_dir / TRAJECTORY, out.t_ns, out.pose)
        if out.recording is not None:
            with atomic_path(run_dir / RECORDING) as tmp:
                tmp.write_bytes(out.recording)
        for stale in (ERROR,) if out.recording is not None else (ERROR, RECORDING):
            with contextlib.suppress(FileNotFoundError):
                (run_dir / stale).unlink()
    else:
        _write_text(run_dir / ERROR, f"{out.error}\n\n{out.error_detail or ''}")
        for stale in (TRAJECTORY, RECORDING):
            with contextlib.suppress(FileNotFoundError):
                (run_dir / stale).unlink()
    _write_text(run_dir / METRICS, _json_text(dataclasses.asdict(record)))
    _write_text(run_dir / DONE, record.status + "\n")
    return record


def read_record(run_dir: Path) -> RunRecord:
    """Return the RunRecord of ``run_dir/metrics.json``; raise InputError if it is unreadable."""
    path = run_dir / METRICS
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
        names = {f.name for f in dataclasses.fields(RunRecord)}
        return RunRecord(**{k: v for k, v in data.items() if k in names})
    except FileNotFoundError:
        raise InputError(path, "no such file") from None
    except (json.JSONDecodeError, TypeError) as exc:
        raise InputError(path, f"not a run record: {exc}") from None


# ---------------------------------------------------------------------------------------------
# Planning
# ---------------------------------------------------------------------------------------------


def parse_seeds(text: str) -> tuple[int, ...]:
    """Return the seeds of ``"0-19"``, ``"3"`` or ``"0,2,5-9"`` (inclusive ranges), in order."""
    seeds: list[int] = []
    try:
        for part in text.replace(" ", "").split(","):
            if not part:
                continue
            if "-" in part[1:]:
                a, b = part.split("-", 1) if not part.startswith("-") else (part, "")
                lo, hi = int(a), int(b)
                if hi < lo:
                    raise ValueError
                seeds.extend(range(lo, hi + 1))
            else:
                seeds.append(int(part))
    except ValueError:
        raise InputError(
            "--seeds", f"expected N, A-B or a comma list of them, got {text!r}"
        ) from None
    if not seeds or min(seeds) < 0:
        raise InputError("--seeds", f"expected non-negative seeds, got {text!r}")
    return tuple(dict.fromkeys(seeds))


def log_name_of(spec: str) -> str:
    """Return the results folder name of a log: the file's stem, the bundled name, else ``spec``."""
    from converters.bundled import bundled_log_names
    from pipeline.run import input_stem

    path = Path(spec)
    if path.is_file():
        return input_stem(path)
    key = spec.removesuffix(".gz").removesuffix(".log")
    if key in bundled_log_names():
        return key
    return _NAME_OK.sub("_", input_stem(path)) or "log"


def _log_spec(spec: str) -> str:
    """Return an existing log path made absolute (workers run elsewhere), else ``spec``."""
    path = Path(spec)
    return str(path.resolve()) if path.is_file() else spec


def load_config_specs(
    configs: Sequence[str | Path], particles: int | None = None
) -> list[ConfigSpec]:
    """Return one ConfigSpec per TOML file ("default" or none: the shipped defaults).

    ``particles`` overrides ``n_particles`` in each. Raise InputError for an unreadable or
    invalid file, or two configurations with the same name.
    """
    from pipeline.config import load_config

    if particles is not None and particles < 1:
        raise InputError("--particles", f"must be >= 1, got {particles}")
    specs: list[ConfigSpec] = []
    for item in configs or [DEFAULT_CONFIG_NAME]:
        path = Path(item)
        if str(item) == DEFAULT_CONFIG_NAME and not path.is_file():
            spec = ConfigSpec(DEFAULT_CONFIG_NAME, load_config(None), "defaults")
        else:
            name = _NAME_OK.sub("_", path.name.removesuffix(".toml")) or "config"
            spec = ConfigSpec(name, load_config(path), str(path))
        if particles is not None:
            spec = dataclasses.replace(
                spec, config=dataclasses.replace(spec.config, n_particles=int(particles))
            )
        if any(s.name == spec.name for s in specs):
            raise InputError(item, f"two configurations named {spec.name!r}; rename one file")
        specs.append(spec)
    return specs


def plan_jobs(
    logs: Sequence[str],
    seeds: Sequence[int],
    configs: Sequence[ConfigSpec],
    *,
    map_path: Path | None = None,
    scans: tuple[int, int | None] | None = None,
    record: bool = False,
    max_recorded_particles: int = 2000,
) -> list[Job]:
    """Return the jobs of every config x log x seed (in that nesting order)."""
    names: dict[str, str] = {}
    for spec in logs:
        name = log_name_of(spec)
        if name in names and names[name] != _log_spec(spec):
            raise InputError(spec, f"two logs named {name!r} ({names[name]}); rename one")
        names[name] = _log_spec(spec)
    mp = str(map_path.resolve()) if map_path is not None else None
    return [
        Job(
            config_name=cfg.name, config=cfg.config, log=log, log_name=name, seed=int(seed),
            map_path=mp, scans=scans, record=record,
            max_recorded_particles=max_recorded_particles,
        )
        for cfg in configs
        for name, log in names.items()
        for seed in seeds
    ]


def _spec_data(cfg: ConfigSpec, map_path: Path | None, scans: tuple[int, int | None] | None) -> (
    dict[str, Any]
):  # fmt: skip
    """Return what defines a configuration's runs (stored as ``<config>/spec.json``)."""
    from pipeline.config import render_config

    return {
        "config_toml": render_config(cfg.config, title=f"The configuration {cfg.name}."),
        "scans": list(scans) if scans is not None else None,
        "map": str(map_path.resolve()) if map_path is not None else None,
    }


def _check_or_write_spec(
    output_dir: Path, cfg: ConfigSpec, map_path: Path | None, scans: tuple[int, int | None] | None
) -> None:
    """Write ``<config>/spec.json`` (and config.toml), or check that it matches this batch."""
    data = _spec_data(cfg, map_path, scans)
    path = output_dir / cfg.name / SPEC
    if path.is_file():
        try:
            old = json.loads(path.read_text(encoding="utf-8"))
        except json.JSONDecodeError as exc:
            raise InputError(path, f"not valid JSON: {exc}") from None
        changed = [k for k in data if old.get(k) != data[k]]
        if changed:
            raise InputError(
                path,
                f"holds runs made with another {', '.join(changed)} than {cfg.source} and these "
                "options; write to another -o folder or remove it",
            )
        return
    _write_text(output_dir / cfg.name / "config.toml", data["config_toml"])
    _write_text(path, _json_text(data))


# ---------------------------------------------------------------------------------------------
# Cluster
# ---------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class ClusterInfo:
    """Where the jobs run: the scheduler address, workers, task threads, Numba thread plan."""

    scheduler: str
    local: bool
    n_workers: int
    n_threads: int
    numba_threads: tuple[tuple[str, int], ...]


def _numba_plan(client: Any) -> tuple[tuple[str, int], ...]:
    """Return (host, Numba threads per task) = cores of the host // task threads on it."""
    workers = client.scheduler_info()["workers"]
    cores = client.run(available_cores)
    threads: dict[str, int] = {}
    host_cores: dict[str, int] = {}
    for address, info in workers.items():
        host = _host_of(address)
        threads[host] = threads.get(host, 0) + int(info.get("nthreads", 1))
        host_cores[host] = max(host_cores.get(host, 1), int(cores.get(address, 1)))
    return tuple(sorted((h, max(1, host_cores[h] // max(threads[h], 1))) for h in threads))


@contextlib.contextmanager
def open_cluster(scheduler: str | None, workers: int | None) -> Iterator[tuple[Any, ClusterInfo]]:
    """Yield (a ``distributed.Client``, ClusterInfo): a LocalCluster, or ``scheduler``'s."""
    import distributed

    dd: Any = distributed  # distributed's API is untyped
    if scheduler is not None:
        try:
            client = dd.Client(scheduler, timeout="30s")
        except (OSError, TimeoutError) as exc:
            raise InputError("--scheduler", f"cannot connect to {scheduler}: {exc}") from None
        try:
            if not client.scheduler_info()["workers"]:
                client.wait_for_workers(1, timeout=60)
            info = client.scheduler_info()["workers"]
            yield client, ClusterInfo(
                scheduler=scheduler, local=False, n_workers=len(info),
                n_threads=sum(int(w.get("nthreads", 1)) for w in info.values()),
                numba_threads=_numba_plan(client),
            )  # fmt: skip
        finally:
            client.close()
        return
    cores = available_cores()
    n = workers if workers is not None else cores
    if n < 1:
        raise InputError("--workers", f"must be >= 1, got {n}")
    per = max(1, cores // n)
    env = {
        "NUMBA_NUM_THREADS": str(per),
        "NUMBA_THREADING_LAYER": os.environ.get("NUMBA_THREADING_LAYER", "workqueue"),
        "OMP_NUM_THREADS": "1",
    }
    cluster = dd.LocalCluster(
        n_workers=n, threads_per_worker=1, processes=True, dashboard_address=None,
        silence_logs=logging.ERROR, env=env,
    )  # fmt: skip
    try:
        client = dd.Client(cluster)
        try:
            client.wait_for_workers(n, timeout=120)
            yield client, ClusterInfo(
                scheduler=str(cluster.scheduler_address), local=True, n_workers=n, n_threads=n,
                numba_threads=_numba_plan(client),
            )  # fmt: skip
        finally:
            client.close()
    finally:
        cluster.close()


# ---------------------------------------------------------------------------------------------
# The batch
# ---------------------------------------------------------------------------------------------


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
    scans: tuple[int, int | None] | None = None
    particles: int | None = None
    retry_failed: bool = False
    max_recorded_particles: int = 2000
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
        options.logs, options.seeds, configs, map_path=options.map_path, scans=options.scans,
        record=options.record, max_recorded_particles=options.max_recorded_particles,
    )  # fmt: skip
    out_dir = options.output
    for cfg in configs:
        _check_or_write_spec(out_dir, cfg, options.map_path, options.scans)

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
    n_ok = n_failed = 0
    report(skipped, 0, total, skipped)
    records: list[RunRecord] = []
    cluster: ClusterInfo | None = None
    if todo:
        with open_cluster(options.scheduler, options.workers) as (client, cluster):
            import distributed

            dd: Any = distributed
            planned = [dataclasses.replace(j, numba_threads=cluster.numba_threads) for j in todo]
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
    wall = time.perf_counter() - start
    _write_batch_json(out_dir, options, cluster, total, skipped, n_ok, n_failed, wall)
    paths: tuple[Path, ...] = ()
    if options.report:
        from pipeline.report import write_report

        paths = write_report(out_dir, truth_dir=options.truth_dir).paths()
    return BatchResult(
        n_total=total, n_skipped=skipped, n_ok=n_ok, n_failed=n_failed, wall_s=wall,
        records=tuple(records), cluster=cluster, summary_paths=paths,
    )  # fmt: skip


def _write_batch_json(
    out_dir: Path, options: BatchOptions, cluster: ClusterInfo | None, total: int, skipped: int,
    n_ok: int, n_failed: int, wall: float,
) -> None:  # fmt: skip
    """Write ``<output>/batch.json``: the last batch's options, cluster, counts and wall time."""
    data = {
        "logs": list(options.logs),
        "seeds": list(options.seeds),
        "configs": list(options.configs) or [DEFAULT_CONFIG_NAME],
        "truth_dir": str(options.truth_dir.resolve()) if options.truth_dir else None,
        "map": str(options.map_path.resolve()) if options.map_path else None,
        "scans": list(options.scans) if options.scans is not None else None,
        "particles": options.particles,
        "record": options.record,
        "scheduler": None if cluster is None or cluster.local else cluster.scheduler,
        "n_workers": cluster.n_workers if cluster is not None else 0,
        "numba_threads": dict(cluster.numba_threads) if cluster is not None else {},
        "cores": available_cores(),
        "runs": total,
        "skipped": skipped,
        "ok": n_ok,
        "failed": n_failed,
        "wall_s": round(wall, 3),
        "finished_unix_s": math.floor(time.time()),
    }
    _write_text(out_dir / BATCH_JSON, _json_text(data))


def read_batch_json(out_dir: Path) -> dict[str, Any] | None:
    """Return ``<output>/batch.json`` as written by the last batch, or None if absent/bad."""
    try:
        data = json.loads((out_dir / BATCH_JSON).read_text(encoding="utf-8"))
    except (OSError, json.JSONDecodeError):
        return None
    return data if isinstance(data, dict) else None


# ---------------------------------------------------------------------------------------------
# Progress on stderr
# ---------------------------------------------------------------------------------------------


@contextlib.contextmanager
def batch_progress(enabled: bool = True) -> Iterator[BatchProgress]:
    """Yield a ``progress(done, failed, total, skipped)`` drawing a rich bar on stderr."""
    if not enabled:
        yield lambda done, failed, total, skipped: None
        return
    from rich.console import Console
    from rich.progress import (
        BarColumn,
        MofNCompleteColumn,
        SpinnerColumn,
        TextColumn,
        TimeElapsedColumn,
        TimeRemainingColumn,
    )
    from rich.progress import Progress as RichProgress

    bar = RichProgress(
        SpinnerColumn(),
        TextColumn("runs"),
        BarColumn(),
        MofNCompleteColumn(),
        TextColumn("{task.fields[failed]} failed, {task.fields[skipped]} already done"),
        TimeElapsedColumn(),
        TextColumn("ETA"),
        TimeRemainingColumn(),
        console=Console(stderr=True),
        refresh_per_second=4,
    )
    state: dict[str, Any] = {}

    def update(done: int, failed: int, total: int, skipped: int) -> None:
        task = state.get("task")
        if task is None:
            # the bar starts at the runs already done, so the ETA counts only the new ones
            state["task"] = bar.add_task(
                "runs", total=total, completed=done, failed=failed, skipped=skipped
            )
            return
        bar.update(task, completed=done, total=total, failed=failed, skipped=skipped)

    with bar:
        yield update
