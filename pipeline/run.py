"""``mcl run``: localize one log end to end and write the recording and the other outputs.

The one input path: a bundled log name or a course log is converted to a ROS 2 MCAP (in a
temporary folder) and every input is then read with ``converters.mcap_reader.read_mcap``, so
running a course log and running its converted MCAP give the same result. Then: the range
table (disk cache), the filter over every scan, and the outputs, each written to a temporary
file and renamed into place: the Rerun recording, the TUM trajectory, the results MCAP
(AMCL-style topics next to the input's) and a JSON summary whose ``localized`` field tells
whether the run localized (converged, and median scan agreement over the last 80% of the scans
at least 0.85).
"""

from __future__ import annotations

import contextlib
import dataclasses
import json
import math
import tempfile
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from converters.atomic import atomic_path
from converters.errors import InputError
from converters.mcap_reader import McapLog
from mcl.estimate import Estimate
from mcl.filter import FilterConfig, ParticleFilter
from mcl.localize import PreparedMap, RunResult
from mcl.types import OccupancyGrid, ScanSequence

DEFAULT_LOG = "robotdata1"
DEFAULT_MAX_RECORDED_PARTICLES = 2000
LOCALIZED_MIN_AGREEMENT = 0.85
LOCALIZED_LAST_FRACTION = 0.8
LOCALIZED_MAX_JUMP_M = 0.5
ESTIMATES = ("smoothed", "online")
_MCAP_MAGIC = b"\x89MCAP"
_TABLE_MAX_RANGE_M = 655.0  # uint16 centimetres

Progress = Callable[[str, int, int], None]
"""``progress(stage, done, total)``: stage "load", "prepare", "filter" or "write"."""


@dataclass(frozen=True)
class RunOptions:
    """Everything ``mcl run`` takes; paths None mean "do not write" (``output``: default path)."""

    input: str = DEFAULT_LOG
    map_path: Path | None = None
    scan_topic: str = "/scan"
    odom_topic: str = "/odom"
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
    config: FilterConfig | None = None  # programmatic callers: used instead of config_path
    # "smoothed": the offline estimate, the most likely ancestral path of a final hypothesis
    # (mcl.smooth); "online": the filter's heaviest cluster at each scan.
    estimate: str = "smoothed"

    def __post_init__(self) -> None:
        if self.estimate not in ESTIMATES:
            raise ValueError(f"estimate must be one of {ESTIMATES}, got {self.estimate!r}")


@dataclass(frozen=True)
class LoadedInput:
    """The run's input, read from an MCAP (converted from a course log where needed).

    ``mcap_path`` is the MCAP the run read; for a course log it is a temporary conversion,
    removed when ``run`` returns.
    """

    name: str
    kind: str  # "bundled", "course_log" or "mcap"
    source: Path
    mcap_path: Path
    log: McapLog
    scans: ScanSequence
    grid: OccupancyGrid
    seconds: float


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


# ---------------------------------------------------------------------------------------------
# Input
# ---------------------------------------------------------------------------------------------


def is_mcap(path: Path) -> bool:
    """Return whether ``path`` starts with the MCAP magic bytes."""
    try:
        with open(path, "rb") as f:
            return f.read(len(_MCAP_MAGIC)) == _MCAP_MAGIC
    except OSError:
        return False


def input_stem(path: Path) -> str:
    """Return a log's name without ``.gz``, ``.log`` and ``.mcap`` suffixes."""
    name = path.name
    for suffix in (".gz", ".log", ".mcap"):
        name = name.removesuffix(suffix)
    return name


def parse_scan_range(text: str) -> tuple[int, int | None]:
    """Return (start, stop) of ``START:STOP`` (either may be empty) or ``N`` (first N scans)."""
    try:
        if ":" not in text:
            return 0, int(text)
        a, b = text.split(":", 1)
        return (int(a) if a.strip() else 0, int(b) if b.strip() else None)
    except ValueError:
        raise InputError("--scans", f"expected START:STOP or N, got {text!r}") from None


def parse_pose(text: str) -> tuple[float, float, float]:
    """Return (x_m, y_m, theta_rad) of ``X,Y,THETA``."""
    parts = text.replace(" ", "").split(",")
    try:
        values = [float(p) for p in parts]
    except ValueError:
        values = []
    if len(values) != 3 or not all(math.isfinite(v) for v in values):
        raise InputError("--initial-pose", f"expected X,Y,THETA (m, m, rad), got {text!r}")
    return (values[0], values[1], values[2])


def parse_estimate(text: str) -> str:
    """Return the --estimate choice ("smoothed" or "online")."""
    if text not in ESTIMATES:
        raise InputError("--estimate", f"expected one of {', '.join(ESTIMATES)}, got {text!r}")
    return text


def load_input(
    spec: str,
    map_path: Path | None,
    workdir: Path,
    scan_topic: str = "/scan",
    odom_topic: str = "/odom",
) -> LoadedInput:
    """Return the input ``spec`` (bundled name, course log or MCAP) read from an MCAP.

    ``scan_topic`` / ``odom_topic`` name the LaserScan and Odometry topics of a foreign bag
    (our own conversions use the defaults). A course log is converted into ``workdir`` with
    its map (``map_path`` or the bundled Wean map) on ``/map``. An MCAP's own ``/map`` is
    used unless ``map_path`` is given.
    """
    from converters.bundled import resolve_log
    from converters.convert import convert_log
    from converters.maps import read_map
    from converters.mcap_reader import read_mcap
    from pipeline.inputs import resolve_log_and_map

    start = time.perf_counter()
    path = Path(spec)
    if path.is_file() and is_mcap(path):
        if map_path is not None and not map_path.is_file():
            raise InputError(map_path, "no such map file")
        log = read_mcap(path, scan_topic=scan_topic, odom_topic=odom_topic)
        grid = read_map(map_path) if map_path is not None else log.grid
        if grid is None:
            raise InputError(path, "the MCAP has no /map; give one with --map")
        kind, source, mcap_path = "mcap", path, path
    else:
        kind = "course_log" if path.is_file() else "bundled"
        source = resolve_log(spec)
        log_path, map_file = resolve_log_and_map(spec, map_path)
        mcap_path = workdir / f"{input_stem(log_path)}.mcap"
        convert_log(log_path, map_file, mcap_path)
        log = read_mcap(mcap_path, require_map=True)
        assert log.grid is not None
        grid = log.grid
    return LoadedInput(
        name=input_stem(source),
        kind=kind,
        source=source,
        mcap_path=mcap_path,
        log=log,
        scans=log.scans,
        grid=grid,
        seconds=time.perf_counter() - start,
    )


def effective_config(options: RunOptions) -> FilterConfig:
    """Return the run's FilterConfig: the file (or defaults) with ``--particles`` applied."""
    from pipeline.config import load_config

    cfg = options.config if options.config is not None else load_config(options.config_path)
    if options.particles is not None:
        if options.particles < 1:
            raise InputError("--particles", f"must be >= 1, got {options.particles}")
        cfg = dataclasses.replace(cfg, n_particles=int(options.particles))
    return cfg


# ---------------------------------------------------------------------------------------------
# Verdict and summary
# ---------------------------------------------------------------------------------------------


def localization_verdict(result: RunResult) -> dict[str, Any]:
    """Return whether the run localized (truth-free, issue 3's criteria).

    Localized: converged from some scan to the end, median scan agreement over the last 80%
    of the scans >= 0.85, and no estimate moved more than 0.5 m beyond what the odometry
    explains between consecutive scans (a jump means it was lost) over the last 80% of the
    scans, or from the final convergence on where that is earlier. Jumps are counted over the
    whole judged stretch, not only after the final convergence: a filter that flips between
    basins until near the end of the log must not pass on its last few scans.
    """
    s = len(result.t_ns)
    start = math.floor((1.0 - LOCALIZED_LAST_FRACTION) * s)
    tail = result.scan_agreement[start:]
    finite = tail[np.isfinite(tail)]
    median = float(np.median(finite)) if finite.size else float("nan")
    ci = result.converged_index
    converged = ci >= 0
    first = min(start, ci + 1) if converged else start
    judged = result.odometry_jump_m[max(first, 1) :]
    max_jump = float(judged.max()) if judged.size else 0.0
    n_jumps = int((judged > LOCALIZED_MAX_JUMP_M).sum())
    return {
        "converged": bool(converged),
        "scan_agreement_median_last80": median,
        "jumps_judged_from_index": int(first),
        "max_jump_m": max_jump,
        "n_jumps": n_jumps,
        "localized": bool(converged and median >= LOCALIZED_MIN_AGREEMENT and n_jumps == 0),
        "criteria": {
            "converged": "the filter is converged from some scan to the end",
            "min_median_scan_agreement": LOCALIZED_MIN_AGREEMENT,
            "over_last_fraction_of_scans": LOCALIZED_LAST_FRACTION,
            "max_jump_m": LOCALIZED_MAX_JUMP_M,
            "jumps_judged": "over the last fraction of the scans, or from the final convergence "
            "if earlier",
        },
    }


def _json_float(v: float) -> float | None:
    return float(v) if math.isfinite(v) else None


def build_summary(
    loaded: LoadedInput, cfg: FilterConfig, seed: int, result: RunResult, timings: Timings,
    outputs: dict[str, Path],
) -> dict[str, Any]:  # fmt: skip
    """Return the JSON-able summary of a run."""
    s = len(result.t_ns)
    ci = result.converged_index
    first = np.flatnonzero(result.converged)
    t0 = int(result.t_ns[0]) if s else 0
    agreement = result.scan_agreement[np.isfinite(result.scan_agreement)]
    verdict = localization_verdict(result)
    final = result.pose[-1] if s else np.full(3, np.nan)
    return {
        "log": loaded.name,
        "input": str(loaded.source),
        "input_kind": loaded.kind,
        "seed": int(seed),
        "n_scans": s,
        "n_particles": int(cfg.n_particles),
        "n_particles_min": int(result.n_particles.min()) if s else 0,
        "n_particles_max": int(result.n_particles.max()) if s else 0,
        "n_particles_mean": float(result.n_particles.mean()) if s else 0.0,
        "sensor_model": cfg.sensor_model,
        "ray_caster": cfg.ray_caster,
        "converged_index": int(ci),
        "converged_t_s": _json_float((int(result.t_ns[ci]) - t0) / 1e9) if ci >= 0 else None,
        "first_converged_index": int(first[0]) if first.size else -1,
        "scan_agreement_mean": _json_float(float(agreement.mean())) if agreement.size else None,
        **{k: (_json_float(v) if isinstance(v, float) else v) for k, v in verdict.items()},
        "final_pose": [_json_float(float(v)) for v in final],
        "n_updates": int(result.updated.sum()),
        "n_resampled": int(result.resampled.sum()),
        "n_zero_likelihood": int(result.zero_likelihood.sum()),
        **_recovery_summary(result),
        "seconds": {k: round(v, 4) for k, v in dataclasses.asdict(timings).items()},
        "outputs": {k: str(v) for k, v in outputs.items()},
    }


def _recovery_summary(result: RunResult) -> dict[str, Any]:
    """Return the augmented-MCL and hypothesis-keeping counts of a run."""
    rs = result.recovery
    if rs is None:
        return {}
    return {
        "n_injected_total": int(rs.n_injected.sum()),
        "n_injection_steps": int((rs.n_injected > 0).sum()),
        "n_kept_hypotheses_max": int(rs.n_kept.max()) if rs.n_kept.size else 0,
        "n_challenger_steps": int((rs.n_challenger > 0).sum()),
        "challenger_switch_t_s": [
            round(float(t - result.t_ns[0]) / 1e9, 3) for t in result.t_ns[rs.switched]
        ],
    }


def summary_line(summary: dict[str, Any]) -> str:
    """Return "log: S scans, N particles, converged at t=..., mean scan agreement ..., wall ..."."""
    ci = summary["converged_index"]
    if ci >= 0:
        conv = f"converged at t={summary['converged_t_s']:.1f} s (scan {ci})"
    else:
        conv = "not converged"
    mean = summary["scan_agreement_mean"]
    sec = summary["seconds"]
    n, lo, hi = summary["n_particles"], summary["n_particles_min"], summary["n_particles_max"]
    count = f"{n} particles"
    if (lo, hi) != (n, n):
        count += f" (adapted {lo}..{hi}, mean {summary['n_particles_mean']:.0f})"
    text = (
        f"{summary['log']}: {summary['n_scans']} scans, {count}, "
        f"{conv}, mean scan agreement {mean if mean is None else f'{mean:.3f}'}, "
        f"wall time {sec['wall']:.1f} s (filter {sec['filter_setup'] + sec['filter']:.1f} s, "
        f"recording {sec['recording'] + sec['step_hooks']:.1f} s)"
    )
    switches = summary.get("challenger_switch_t_s") or []
    if switches:
        at = ", ".join(f"{t:.1f}" for t in switches)
        text += f", relocalized (augmented MCL's challenger took over) at t={at} s"
    if not summary["localized"]:
        text += " [did not localize]"
    rec = summary["outputs"].get("recording")
    return text + (f" -> {rec}" if rec else "")


# ---------------------------------------------------------------------------------------------
# The run
# ---------------------------------------------------------------------------------------------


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
    """Return ``mcl.localize.prepare_map`` of the grid (with a range table if the config uses
    the table ray caster)."""
    from mcl.localize import prepare_map
    from pipeline.cache import load_or_build_range_table

    table = None
    if cfg.sensor_model == "beam" and cfg.ray_caster == "table":
        n_angles = max(1, round(2.0 * math.pi / abs(scans.angle_increment_rad)))
        table = load_or_build_range_table(
            grid,
            n_angles=n_angles,
            max_range_m=min(float(scans.range_max_m), _TABLE_MAX_RANGE_M),
            occupied_threshold=cfg.occupied_threshold,
            cache_dir=cache_dir,
        )
    return prepare_map(grid, cfg, table)


def run(options: RunOptions, progress: Progress | None = None) -> RunOutcome:
    """Run MCL on ``options.input`` and write the requested outputs; return what it produced."""
    from mcl.localize import run_filter, smoothed_view
    from pipeline.config import render_config
    from recordings.particles import ParticleHistory

    wall_start = time.perf_counter()
    timings = Timings()
    report = progress if progress is not None else (lambda stage, done, total: None)
    cfg = effective_config(options)
    if options.max_recorded_particles < 1:
        raise InputError("--max-recorded-particles", "must be >= 1")
    initial = np.asarray(options.initial_pose, dtype=np.float64) if options.initial_pose else None
    with _workdir() as workdir:
        report("load", 0, 1)
        loaded = load_input(
            options.input, options.map_path, workdir, options.scan_topic, options.odom_topic
        )
        scans = loaded.scans
        if options.scans is not None:
            start, stop = options.scans
            scans = scans.slice(max(start, 0), len(scans) if stop is None else stop)
            loaded = dataclasses.replace(loaded, scans=scans)
        if len(scans) == 0:
            raise InputError(loaded.source, "no scans to run on")
        timings.load = loaded.seconds
        report("load", 1, 1)

        t = time.perf_counter()
        report("prepare", 0, 1)
        pm = prepare(loaded.grid, scans, cfg, options.cache_dir)
        timings.prepare = time.perf_counter() - t

        want_particles = options.record or options.mcap_out is not None
        history = ParticleHistory(options.max_recorded_particles) if want_particles else None
        total = len(scans)
        hook_seconds = 0.0

        def on_step(i: int, pf: ParticleFilter, est: Estimate) -> None:
            nonlocal hook_seconds
            t_hook = time.perf_counter()
            if history is not None:
                history.add(i, pf)
            if i == 0:  # the filter's own setup (sensor model, particles) ends at step 0
                report("prepare", 1, 1)
                report("filter", 0, total)
            report("filter", i + 1, total)
            hook_seconds += time.perf_counter() - t_hook

        t = time.perf_counter()
        result = run_filter(scans, pm, cfg, options.seed, initial_pose=initial, on_step=on_step,
                            smooth=options.estimate == "smoothed")  # fmt: skip
        filter_wall = time.perf_counter() - t
        online_verdict = localization_verdict(result)
        if options.estimate == "smoothed":
            result = smoothed_view(result, scans, pm.agreement, cfg.agreement_tolerance_m)
        timings.filter = float(result.compute_ms.sum()) / 1e3
        timings.step_hooks = hook_seconds
        timings.filter_setup = max(0.0, filter_wall - timings.filter - hook_seconds)

        outputs: dict[str, Path] = {}
        if options.record:
            from recordings.beams import classify_beams
            from recordings.rerun_recording import RecordingInfo, write_recording

            t = time.perf_counter()
            report("write", 0, 1)
            out = options.output or default_recording_path(loaded.name)
            beams = classify_beams(
                scans, result.pose, loaded.grid, pm.agreement, cfg.agreement_tolerance_m,
                cfg.occupied_threshold,
            )  # fmt: skip
            verdict = localization_verdict(result)
            ci = result.converged_index
            results_table: dict[str, Any] = {
                "scans": len(scans),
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
                "filter time (s)": timings.filter,
                "mean compute per scan (ms)": float(result.compute_ms.mean()),
            }
            rs = result.recovery
            if rs is not None and rs.n_challenger.any():
                t_sw = (result.t_ns[rs.switched] - result.t_ns[0]) / 1e9
                results_table["augmented MCL: scans with a challenger"] = int(
                    (rs.n_challenger > 0).sum()
                )
                results_table["augmented MCL: challenger took over at t (s)"] = (
                    ", ".join(f"{x:.1f}" for x in t_sw) if t_sw.size else "never"
                )
            info = RecordingInfo(
                log_name=loaded.name,
                source=str(loaded.source),
                seed=options.seed,
                config_toml=render_config(cfg, title="The configuration of this run."),
                results=results_table,
            )
            write_recording(
                out, scans=scans, result=result, grid=loaded.grid, beams=beams, info=info,
                particles=history, expected_ranges=options.expected_ranges,
            )  # fmt: skip
            outputs["recording"] = out
            timings.recording = time.perf_counter() - t
            report("write", 1, 1)

        t = time.perf_counter()
        if options.trajectory is not None:
            from pipeline.trajectory import write_tum

            outputs["trajectory"] = write_tum(options.trajectory, result.t_ns, result.pose)
        if options.mcap_out is not None:
            from pipeline.results_mcap import write_results_mcap

            write_results_mcap(
                loaded.mcap_path, options.mcap_out, result, scans.odom,
                odom_frame=loaded.log.odom_frame, particles=history,
            )  # fmt: skip
            outputs["mcap"] = options.mcap_out
        timings.outputs = time.perf_counter() - t
    timings.wall = time.perf_counter() - wall_start
    if options.summary_json is not None:
        outputs["summary"] = options.summary_json
    summary = build_summary(loaded, cfg, options.seed, result, timings, outputs)
    summary["estimate"] = options.estimate
    online_pose = result.online_pose if result.online_pose is not None else result.pose
    keys = ("localized", "n_jumps", "max_jump_m", "scan_agreement_median_last80")
    summary["online"] = {k: online_verdict[k] for k in keys}
    final_online = [float(v) for v in online_pose[-1]] if len(online_pose) else []
    summary["online"]["final_pose"] = final_online
    if options.summary_json is not None:
        _write_json(options.summary_json, summary)
    return RunOutcome(loaded, cfg, result, summary, timings, outputs)


@contextlib.contextmanager
def _workdir() -> Iterator[Path]:
    with tempfile.TemporaryDirectory(prefix="mcl-run-") as tmp:
        yield Path(tmp)


# ---------------------------------------------------------------------------------------------
# Progress on stderr
# ---------------------------------------------------------------------------------------------


@contextlib.contextmanager
def console_progress(enabled: bool = True) -> Iterator[Progress]:
    """Yield a ``progress(stage, done, total)`` drawing a rich progress bar on stderr."""
    if not enabled:
        yield lambda stage, done, total: None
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

    labels = {
        "load": "reading input",
        "prepare": "preparing map",
        "filter": "filtering",
        "write": "writing recording",
    }
    console = Console(stderr=True)
    bar = RichProgress(
        SpinnerColumn(),
        TextColumn("{task.description:<18}"),
        BarColumn(),
        MofNCompleteColumn(),
        TextColumn("{task.fields[rate]}"),
        TimeElapsedColumn(),
        TimeRemainingColumn(),
        console=console,
        transient=False,
        refresh_per_second=8,
    )
    tasks: dict[str, Any] = {}
    last: dict[str, float] = {}

    def update(stage: str, done: int, total: int) -> None:
        task = tasks.get(stage)
        if task is None:
            task = tasks[stage] = bar.add_task(labels.get(stage, stage), total=total, rate="")
        now = time.perf_counter()
        if stage == "filter" and done not in (0, total) and now - last.get(stage, 0.0) < 0.1:
            return  # the bar redraws on its own; skip most per-scan updates
        last[stage] = now
        rate = ""
        if stage == "filter":
            speed = bar.tasks[task].speed if done else None
            rate = f"{speed:6.1f} scans/s" if speed else ""
            bar.update(task, completed=done, total=total, rate=rate)
        else:
            bar.update(task, completed=done, total=total)

    with bar:
        yield update
