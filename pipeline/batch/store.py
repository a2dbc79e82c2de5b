"""The results folder of a batch: each run's files, written atomically, ``done`` last."""

from __future__ import annotations

import contextlib
import dataclasses
import json
import math
import time
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

from converters.atomic import atomic_path
from converters.errors import InputError
from pipeline.batch.cluster import ClusterInfo, available_cores
from pipeline.batch.jobs import DEFAULT_CONFIG_NAME, ConfigSpec, JobOutput
from pipeline.batch.layout import BATCH_JSON, DONE, ERROR, METRICS, RECORDING, SPEC, TRAJECTORY

if TYPE_CHECKING:
    from pipeline.batch.runner import BatchOptions

__all__ = [
    "RunRecord",
    "check_or_write_spec",
    "is_done",
    "read_batch_json",
    "read_record",
    "store_output",
    "write_batch_json",
]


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


def check_or_write_spec(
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


def write_batch_json(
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
