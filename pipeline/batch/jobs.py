"""One run of a batch: a log x a seed x a configuration, and running it on a Dask worker."""

from __future__ import annotations

import dataclasses
import tempfile
import time
import traceback
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from converters.bag_assembly import BagOptions
from converters.errors import InputError
from mcl.config import FilterConfig
from mcl.types import F64, I64
from pipeline.batch.cluster import available_cores, host_of
from pipeline.batch.layout import NAME_OK, RECORDING, TRAJECTORY
from pipeline.run import DEFAULT_MAX_RECORDED_PARTICLES

__all__ = [
    "DEFAULT_CONFIG_NAME",
    "DEFAULT_LOGS",
    "ConfigSpec",
    "Job",
    "JobOutput",
    "failed_output",
    "load_config_specs",
    "log_name_of",
    "plan_jobs",
    "run_job",
]

DEFAULT_LOGS = ("robotdata1", "robotdata2", "robotdata3", "robotdata4", "robotdata5")
DEFAULT_CONFIG_NAME = "default"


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
    topics: BagOptions = field(default_factory=BagOptions)
    scans: tuple[int, int | None] | None = None
    record: bool = False
    max_recorded_particles: int = DEFAULT_MAX_RECORDED_PARTICLES
    numba_threads: tuple[tuple[str, int], ...] = ()
    temp_root: str | None = None  # the batch's folder for temporaries (removed at its end)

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
    wanted = plan.get(host_of(address), max(1, available_cores() // max(task_threads, 1)))
    n = max(1, min(int(wanted), int(nb.config.NUMBA_NUM_THREADS)))
    nb.set_num_threads(n)
    return n


def run_job(job: Job) -> JobOutput:
    """Run one job with ``pipeline.run.run``; never raise for a failing run (it is returned)."""
    from pipeline.run import RunOptions, run

    start = time.perf_counter()
    address, task_threads = _worker_context()
    threads = 0
    saved_tempdir = tempfile.tempdir
    try:
        threads = _set_numba_threads(job, address, task_threads)
        if job.temp_root is not None and Path(job.temp_root).is_dir():
            tempfile.tempdir = job.temp_root  # so a killed worker's temporaries are swept up
        with tempfile.TemporaryDirectory(prefix="mcl-batch-") as tmp:
            rec_path = Path(tmp) / RECORDING
            options = RunOptions(
                input=job.log,
                map_path=Path(job.map_path) if job.map_path is not None else None,
                topics=job.topics,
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
        if _caused_by_interrupt(exc):  # Ctrl-C inside a kernel: the batch stops, not the run
            raise
        return failed_output(job, exc, time.perf_counter() - start, address, threads)
    finally:
        tempfile.tempdir = saved_tempdir


def _caused_by_interrupt(exc: BaseException) -> bool:
    """Return whether ``exc`` wraps a KeyboardInterrupt (Numba reports one as a SystemError)."""
    cur: BaseException | None = exc
    for _ in range(10):
        if cur is None:
            return False
        if isinstance(cur, KeyboardInterrupt):
            return True
        cur = cur.__cause__ or cur.__context__
    return False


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


def log_name_of(spec: str) -> str:
    """Return the results folder name of a log: the file's stem, the bundled name, else ``spec``."""
    from converters.bundled import bundled_log_names
    from pipeline.inputs import input_stem

    path = Path(spec)
    if path.exists():
        return NAME_OK.sub("_", input_stem(path)) or "log"
    key = spec.removesuffix(".gz").removesuffix(".log")
    if key in bundled_log_names():
        return key
    return NAME_OK.sub("_", input_stem(path)) or "log"


def _log_spec(spec: str) -> str:
    """Return an existing log path (a file or a bag folder) made absolute (workers run
    elsewhere), else ``spec``."""
    path = Path(spec)
    return str(path.resolve()) if path.exists() else spec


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
            name = NAME_OK.sub("_", path.name.removesuffix(".toml")) or "config"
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
    topics: BagOptions | None = None,
    scans: tuple[int, int | None] | None = None,
    record: bool = False,
    max_recorded_particles: int = DEFAULT_MAX_RECORDED_PARTICLES,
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
            config_name=cfg.name,
            config=cfg.config,
            log=log,
            log_name=name,
            seed=int(seed),
            map_path=mp,
            topics=topics if topics is not None else BagOptions(),
            scans=scans,
            record=record,
            max_recorded_particles=max_recorded_particles,
        )
        for cfg in configs
        for name, log in names.items()
        for seed in seeds
    ]
