"""``mcl run``: localize one log end to end and write the recording and the other outputs.

The input (``pipeline.inputs``: every log is read from an MCAP), then the range table (disk
cache, ``pipeline.cache``), the filter over every scan, the offline smoothing, and the outputs,
each written to a temporary file and renamed into place: the Rerun recording, the TUM
trajectory, the results MCAP (AMCL-style topics next to the input's) and a JSON summary whose
``localized`` field is the truth-free verdict of ``pipeline.summary``.
"""

from __future__ import annotations

import contextlib
import dataclasses
import json
import tempfile
import time
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from converters.atomic import StagedOutputs, atomic_path, check_output_paths
from converters.errors import InputError
from mcl.config import FilterConfig
from mcl.estimation.estimate import Estimate
from mcl.filter import ParticleFilter
from mcl.localize import PreparedMap
from mcl.run import RunResult
from mcl.types import OccupancyGrid, ScanSequence
from pipeline.inputs import BagOptions, LoadedInput, load_input
from pipeline.progress import Progress
from pipeline.resources import check_memory
from pipeline.summary import build_summary, localization_verdict, summary_line

__all__ = [
    "DEFAULT_LOG",
    "ESTIMATES",
    "RunOptions",
    "RunOutcome",
    "Timings",
    "effective_config",
    "prepare",
    "run",
]

DEFAULT_LOG = "robotdata1"
DEFAULT_MAX_RECORDED_PARTICLES = 2000
ESTIMATES = ("smoothed", "online")

if TYPE_CHECKING:
    from recordings.live import LiveStream
    from recordings.particles import ParticleHistory


@dataclass(frozen=True)
class RunOptions:
    """Everything ``mcl run`` takes; paths None mean "do not write" (``output``: default path).

    ``estimate``: "smoothed", the offline estimate (the most likely ancestral path of a final
    hypothesis), or "online", the filter's heaviest cluster at each scan. ``config`` (for
    programmatic callers) is used instead of ``config_path``. ``topics``: a bag's topics and
    frames (None: found on their own). ``live``: also stream the run
    while it is processed to a new viewer ("spawn") or to a running one (its URL).
    """

    input: str = DEFAULT_LOG
    map_path: Path | None = None
    topics: BagOptions = field(default_factory=BagOptions)
    output: Path | None = None
    record: bool = True
    config_path: Path | None = None
    particles: int | None = None
    seed: int = 0
    trajectory: Path | None = None
    mcap_out: Path | None = None
    summary_json: Path | None = None
    max_recorded_particles: int = DEFAULT_MAX_RECORDED_PARTICLES
    expected_ranges: bool = False
    initial_pose: tuple[float, float, float] | None = None
    scans: tuple[int, int | None] | None = None
    cache_dir: Path | None = None
    config: FilterConfig | None = None
    estimate: str = "smoothed"
    live: str | None = None

    def __post_init__(self) -> None:
        if self.estimate not in ESTIMATES:
            raise ValueError(f"estimate must be one of {ESTIMATES}, got {self.estimate!r}")


@dataclass
class Timings:
    """Seconds spent per stage.

    ``load``: conversion and reading; ``prepare``: range table and map arrays;
    ``filter_setup``: building the sensor model and the initial particles (in run_filter);
    ``filter``: the filter's updates; ``step_hooks``: the per-step particle snapshots and
    progress; ``recording``: beam classes and the .rrd; ``outputs``: TUM, MCAP.
    """

    load: float = 0.0
    prepare: float = 0.0
    filter_setup: float = 0.0
    filter: float = 0.0
    step_hooks: float = 0.0
    recording: float = 0.0
    outputs: float = 0.0
    wall: float = 0.0


@dataclass
class RunOutcome:
    """What a run produced: the input, config, per-scan results, summary and output paths."""

    input: LoadedInput
    config: FilterConfig
    result: RunResult
    summary: dict[str, Any]
    timings: Timings
    outputs: dict[str, Path] = field(default_factory=dict)

    def summary_line(self) -> str:
        """Return the one-line human summary printed at the end of ``mcl run``."""
        return summary_line(self.summary)


def effective_config(options: RunOptions) -> FilterConfig:
    """Return the run's FilterConfig: the file (or defaults) with ``--particles`` applied."""
    from pipeline.config import load_config

    cfg = options.config if options.config is not None else load_config(options.config_path)
    if options.particles is not None:
        if options.particles < 1:
            raise InputError("--particles", f"must be >= 1, got {options.particles}")
        cfg = dataclasses.replace(cfg, n_particles=int(options.particles))
    return cfg


def default_recording_path(name: str) -> Path:
    """Return ``runs/<name>.rrd`` under the current working directory."""
    return Path.cwd() / "runs" / f"{name}.rrd"


def _write_json(path: Path, data: dict[str, Any]) -> Path:
    with atomic_path(path) as tmp:
        tmp.write_text(json.dumps(data, indent=2, allow_nan=False) + "\n", encoding="utf-8")
    return path


def prepare(
    grid: OccupancyGrid, scans: ScanSequence, cfg: FilterConfig, cache_dir: Path | None = None
) -> PreparedMap:
    """Return ``mcl.localize.prepare_map`` of the grid, with the disk-cached range table (or
    coarse table, or CDDT) of the ray caster the config names or "auto" picks
    (``resolve_ray_caster``); the tables hold rows for the cells the scans' laser can be in
    (``laser_cells``)."""
    from mcl.localize import (
        coarse_blocks,
        laser_cells,
        laser_reach_m,
        prepare_map,
        resolve_ray_caster,
    )
    from mcl.raycast.table import table_settings
    from pipeline.cache import load_or_build_cddt, load_or_build_coarse, load_or_build_range_table

    table = None
    cddt = None
    coarse = None
    caster = ""
    reach = laser_reach_m(scans)
    if cfg.sensor_model == "beam":
        inc, range_max = scans.angle_increment_rad, scans.range_max_m
        rows = laser_cells(grid, cfg, reach)
        caster, _ = resolve_ray_caster(grid, cfg, inc, range_max, rows)
        n_angles, max_range_m = table_settings(inc, range_max)
        thr = cfg.occupied_threshold
        if caster == "table":
            table = load_or_build_range_table(
                grid,
                n_angles=n_angles,
                max_range_m=max_range_m,
                occupied_threshold=thr,
                cache_dir=cache_dir,
                rows=rows,
            )
        elif caster in ("cddt", "pcddt"):
            cddt = load_or_build_cddt(grid, n_angles, caster == "pcddt", thr, cache_dir)
        elif caster == "coarse":
            coarse = load_or_build_coarse(
                grid, rows, n_angles, max_range_m,
                cfg.ray_caster_memory_mb, coarse_blocks(grid, cfg), thr, cache_dir,
            )  # fmt: skip
    return prepare_map(grid, cfg, table, cddt, caster, coarse, reach)


def _results_table(
    cfg: FilterConfig, result: RunResult, filter_s: float, ray_caster: str = ""
) -> dict[str, Any]:
    """Return the results shown in the recording's text panel (``ray_caster``: the one used)."""
    verdict = localization_verdict(result)
    ci = result.converged_index
    table: dict[str, Any] = {
        "scans": len(result.t_ns),
        "particles (initial)": cfg.n_particles,
        "particles (min / mean / max)": (
            f"{int(result.n_particles.min())} / {result.n_particles.mean():.0f} / "
            f"{int(result.n_particles.max())}"
        ),
        "converged at scan": ci if ci >= 0 else "never",
        "converged at t (s)": (
            (int(result.t_ns[ci]) - int(result.t_ns[0])) / 1e9 if ci >= 0 else "-"
        ),
        "mean scan agreement": float(np.nanmean(result.scan_agreement)),
        "median scan agreement (last 80%)": verdict["scan_agreement_median_last80"],
        "localized": verdict["localized"],
        "filter time (s)": filter_s,
        "mean compute per scan (ms)": float(result.compute_ms.mean()),
    }
    if ray_caster:
        auto = " (auto)" if cfg.ray_caster == "auto" else ""
        table["ray caster"] = f"{ray_caster}{auto}"
    rs = result.recovery
    if rs is not None and rs.n_challenger.any():
        t_sw = (result.t_ns[rs.switched] - result.t_ns[0]) / 1e9
        table["augmented MCL: scans with a challenger"] = int((rs.n_challenger > 0).sum())
        table["augmented MCL: challenger took over at t (s)"] = (
            ", ".join(f"{x:.1f}" for x in t_sw) if t_sw.size else "never"
        )
    return table


def _key_settings(cfg: FilterConfig, options: RunOptions) -> dict[str, Any]:
    """Return the settings the recording's "Run" panel shows beside the results."""
    aug = cfg.augmented
    return {
        "particles (initial)": cfg.n_particles,
        "sensor model": cfg.sensor_model,
        "resampler": cfg.resampler,
        "KLD-sampling": "on" if cfg.kld.enabled else "off",
        "augmented MCL": "on" if aug.enabled else "off",
        "estimate": options.estimate,
    }


def _write_recording(
    out: Path, options: RunOptions, loaded: LoadedInput, cfg: FilterConfig, pm: PreparedMap,
    result: RunResult, history: ParticleHistory | None, filter_s: float,
    live: LiveStream | None = None,
) -> None:  # fmt: skip
    """Write the run's Rerun recording to ``out`` (and the offline results to ``live``)."""
    from pipeline.config import render_config
    from recordings.beams import classify_beams
    from recordings.rerun_recording import RecordingInfo, write_recording

    scans = loaded.scans
    beams = classify_beams(
        scans, result.pose, loaded.grid, pm.agreement, cfg.agreement_tolerance_m,
        cfg.occupied_threshold,
    )  # fmt: skip
    info = RecordingInfo(
        log_name=loaded.name,
        source=str(loaded.source),
        seed=options.seed,
        config_toml=render_config(cfg, title="The configuration of this run."),
        results=_results_table(cfg, result, filter_s, pm.ray_caster),
        settings=_key_settings(cfg, options),
    )
    write_recording(
        out, scans=scans, result=result, grid=loaded.grid, beams=beams, info=info,
        particles=history, expected_ranges=options.expected_ranges,
    )  # fmt: skip
    if live is not None:
        live.finish(result=result, beams=beams, info=info, expected_ranges=options.expected_ranges)


def _input_mcap(loaded: LoadedInput, workdir: Path) -> Path:
    """Return an MCAP of the run's input: the one read, or the bag written as one."""
    if loaded.mcap_path is not None:
        return loaded.mcap_path
    from converters.mcap_writer import write_sequences_mcap

    path = workdir / f"{loaded.name}-input.mcap"
    with path.open("wb") as out:
        write_sequences_mcap(out, loaded.log.scans, loaded.log.odometry, loaded.grid)
    return path


def _open_live(options: RunOptions, loaded: LoadedInput) -> LiveStream | None:
    """Return the live stream ``options.live`` asks for (None without); it needs the .rrd."""
    if options.live is None:
        return None
    if not options.record:
        raise InputError("--spawn/--connect", "streams the run's recording: drop --no-recording")
    from recordings.live import LiveStream

    return LiveStream(options.live, loaded.grid, loaded.scans, loaded.name)


def _load(options: RunOptions, workdir: Path) -> LoadedInput:
    """Return the run's input with the ``--scans`` slice applied."""
    loaded = load_input(options.input, options.map_path, workdir, options.topics)
    if options.scans is not None:
        start, stop = options.scans
        scans = loaded.scans
        scans = scans.slice(max(start, 0), len(scans) if stop is None else stop)
        loaded = dataclasses.replace(loaded, scans=scans)
    if len(loaded.scans) == 0:
        raise InputError(loaded.source, "no scans to run on")
    return loaded


def run(options: RunOptions, progress: Progress | None = None) -> RunOutcome:
    """Run MCL on ``options.input`` and write the requested outputs; return what it produced."""
    from mcl.localize import run_filter
    from mcl.offline.best_path import smoothed_view
    from recordings.particles import ParticleHistory

    wall_start = time.perf_counter()
    timings = Timings()
    report = progress if progress is not None else (lambda stage, done, total: None)
    cfg = effective_config(options)
    if options.max_recorded_particles < 1:
        raise InputError("--max-recorded-particles", "must be >= 1")
    if options.seed < 0:
        raise InputError("--seed", f"must be >= 0, got {options.seed}")
    check_memory(cfg)
    initial = np.asarray(options.initial_pose, dtype=np.float64) if options.initial_pose else None
    smooth = options.estimate == "smoothed"
    _check_explicit_outputs(options)  # before any work; the default -o needs the log's name
    with StagedOutputs({}) as staged, _workdir() as workdir, contextlib.ExitStack() as closing:
        report("load", 0, 1)
        loaded = _load(options, workdir)
        scans = loaded.scans
        timings.load = loaded.seconds
        report("load", 1, 1)
        staged.targets.update(_output_targets(options, loaded))
        check_memory(cfg, loaded.grid, scans)

        t = time.perf_counter()
        report("prepare", 0, 1)
        try:
            pm = prepare(loaded.grid, scans, cfg, options.cache_dir)
        except ValueError as exc:  # e.g. a map with no free cell for these thresholds
            raise InputError(options.map_path or loaded.source, str(exc)) from None
        timings.prepare = time.perf_counter() - t

        live = _open_live(options, loaded)
        if live is not None:  # a failed or interrupted run still closes the viewer's stream
            closing.callback(live.close)
        want_particles = options.record or options.mcap_out is not None
        history = ParticleHistory(options.max_recorded_particles) if want_particles else None
        total = len(scans)
        hook_seconds = 0.0

        def on_step(i: int, pf: ParticleFilter, est: Estimate) -> None:
            nonlocal hook_seconds
            t_hook = time.perf_counter()
            if history is not None:
                history.add(i, pf)
            if live is not None:
                live.step(i, est, pf.last_health, history)
            if i == 0:  # the filter's own setup (sensor model, particles) ends at step 0
                report("prepare", 1, 1)
                report("filter", 0, total)
            report("filter", i + 1, total)
            if smooth and i + 1 == total:  # run_filter smooths the path after the last scan
                report("smooth", 0, 1)
            hook_seconds += time.perf_counter() - t_hook

        t = time.perf_counter()
        result = run_filter(scans, pm, cfg, options.seed, initial_pose=initial, on_step=on_step,
                            smooth=smooth)  # fmt: skip
        filter_wall = time.perf_counter() - t
        online_verdict = localization_verdict(result)
        if smooth:
            result = smoothed_view(result, scans, pm.agreement, cfg.agreement_tolerance_m)
            report("smooth", 1, 1)
        timings.filter = float(result.compute_ms.sum()) / 1e3
        timings.step_hooks = hook_seconds
        timings.filter_setup = max(0.0, filter_wall - timings.filter - hook_seconds)

        outputs: dict[str, Path] = {}
        if options.record:
            t = time.perf_counter()
            report("write", 0, 1)
            tmp = staged.temp("recording")
            _write_recording(tmp, options, loaded, cfg, pm, result, history, timings.filter,
                             live)  # fmt: skip
            outputs["recording"] = staged.targets["recording"]
            timings.recording = time.perf_counter() - t
            report("write", 1, 1)

        t = time.perf_counter()
        if options.trajectory is not None:
            from pipeline.trajectory import write_tum

            write_tum(staged.temp("trajectory"), result.t_ns, result.pose)
            outputs["trajectory"] = options.trajectory
        if options.mcap_out is not None:
            from converters.mcap_writer import ODOM_FRAME
            from converters.results_mcap import write_results_mcap

            write_results_mcap(
                _input_mcap(loaded, workdir), staged.temp("mcap"), result, scans.odom,
                odom_frame=loaded.log.odom_frame if loaded.mcap_path is not None else ODOM_FRAME,
                particles=history,
            )  # fmt: skip
            outputs["mcap"] = options.mcap_out
        timings.outputs = time.perf_counter() - t
        timings.wall = time.perf_counter() - wall_start
        if options.summary_json is not None:
            outputs["summary"] = options.summary_json
        summary = build_summary(loaded, cfg, options.seed, result, timings, outputs)
        summary["ray_caster_used"] = pm.ray_caster or None
        summary["estimate"] = options.estimate
        online_pose = result.online_pose if result.online_pose is not None else result.pose
        keys = ("localized", "n_jumps", "max_jump_m", "scan_agreement_median_last80")
        summary["online"] = {k: online_verdict[k] for k in keys}
        final_online = [float(v) for v in online_pose[-1]] if len(online_pose) else []
        summary["online"]["final_pose"] = final_online
        if options.summary_json is not None:
            _write_json(staged.temp("summary"), summary)
        staged.commit()  # every output is complete: all of them replace their targets now
        closing.pop_all()  # the stream was finished with the recording
    return RunOutcome(loaded, cfg, result, summary, timings, outputs)


_OUTPUT_FLAGS = {"recording": "-o", "trajectory": "--trajectory", "mcap": "--mcap-out",
                 "summary": "--summary-json"}  # fmt: skip


def _checked_outputs(
    options: RunOptions, recording: Path | None, inputs: tuple[Path | None, ...]
) -> dict[str, Path]:
    """Return the run's output paths by kind (the recording at ``recording``), each checked
    by ``check_output_paths`` against the others and the ``inputs``."""
    paths: dict[str, Path | None] = {
        "recording": recording if options.record else None,
        "trajectory": options.trajectory,
        "mcap": options.mcap_out,
        "summary": options.summary_json,
    }
    wanted = {k: p for k, p in paths.items() if p is not None}
    check_output_paths({_OUTPUT_FLAGS[k]: p for k, p in wanted.items()}, inputs)
    return wanted


def _check_explicit_outputs(options: RunOptions) -> None:
    """Check the output paths given explicitly before loading (the default -o needs a name)."""
    source = Path(options.input)
    _checked_outputs(options, options.output, (source if source.exists() else None,
                                               options.map_path))  # fmt: skip


def _output_targets(options: RunOptions, loaded: LoadedInput) -> dict[str, Path]:
    """Return the run's output paths by kind, each checked before the filter starts."""
    recording = options.output or default_recording_path(loaded.name)
    return _checked_outputs(options, recording, (loaded.source, options.map_path))


@contextlib.contextmanager
def _workdir() -> Iterator[Path]:
    with tempfile.TemporaryDirectory(prefix="mcl-run-") as tmp:
        yield Path(tmp)
