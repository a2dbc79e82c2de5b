"""Landmark localization end to end: read a landmark MCAP, run the filter, write the outputs.

The input is a ROS 2 MCAP with ``/landmarks`` (mcl_msgs/msg/LandmarkRanges), ``/odom`` and the
landmark map (``/landmark_map``, optional ``/map``), as ``mcl simulate-landmarks`` writes it
(``converters.landmark_mcap``); a landmark map file (``converters.landmark_map``) given with
``--map`` replaces the MCAP's. Outputs, each written to a temporary file and renamed: the Rerun
recording (``recordings.landmarks``), the TUM trajectory and a JSON summary. The run
``localized`` when the filter is converged from some step to the end and the median range
agreement (share of measured ranges within 3 sigma of the estimate's) over the last 80% of
the steps is at least 0.8; with ground truth the summary also gives the position error.
"""

from __future__ import annotations

import dataclasses
import json
import math
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from converters.atomic import StagedOutputs, atomic_path, check_output_paths
from converters.errors import InputError
from mcl.estimation.estimate import Estimate
from mcl.landmarks.filter import LandmarkConfig, LandmarkFilter, LandmarkRunResult
from mcl.landmarks.map import LandmarkMap, LandmarkSequence
from pipeline.progress import Progress
from pipeline.resources import check_particle_memory
from pipeline.run import DEFAULT_MAX_RECORDED_PARTICLES, default_recording_path

LOCALIZED_MIN_AGREEMENT = 0.8
LOCALIZED_LAST_FRACTION = 0.8
ERROR_FROM_FRACTION = 0.5  # position errors are averaged over the second half of the steps


@dataclass(frozen=True)
class LandmarkRunOptions:
    """What a landmark run takes; paths None mean "do not write" (``output``: default path).

    ``config`` replaces the defaults; ``particles``, ``roughening``, ``sigma_range_m`` and
    ``use_bearing`` override single settings of it when given.
    """

    input: Path
    map_path: Path | None = None
    output: Path | None = None
    record: bool = True
    particles: int | None = None
    seed: int = 0
    trajectory: Path | None = None
    summary_json: Path | None = None
    max_recorded_particles: int = DEFAULT_MAX_RECORDED_PARTICLES
    initial_pose: tuple[float, float, float] | None = None
    steps: tuple[int, int | None] | None = None
    config: LandmarkConfig | None = None
    roughening: bool | None = None
    sigma_range_m: float | None = None
    use_bearing: bool | None = None


@dataclass(frozen=True)
class LandmarkSummary:
    """The run's summary (JSON via ``to_json``); errors are None without ground truth.

    ``position_error_*_m`` are over the second half of the steps (after convergence in a
    successful run), ``heading_error_mean_rad`` likewise; times in seconds.
    """

    name: str
    input: str
    seed: int
    n_steps: int
    n_landmarks: int
    n_measurements: int
    has_bearing: bool
    n_particles: int
    roughening: bool
    tempering_ess_ratio: float | None
    sigma_range_m: float
    converged_index: int
    converged_t_s: float | None
    range_agreement_median_last80: float | None
    localized: bool
    position_error_mean_m: float | None
    position_error_rms_m: float | None
    position_error_final_m: float | None
    heading_error_mean_rad: float | None
    final_pose: tuple[float, float, float]
    mean_compute_ms: float
    seconds: dict[str, float] = field(default_factory=dict)
    outputs: dict[str, str] = field(default_factory=dict)

    def to_json(self) -> dict[str, Any]:
        """Return the summary as JSON-able values (NaN as null)."""

        def clean(v: Any) -> Any:
            if isinstance(v, float):
                return v if math.isfinite(v) else None
            if isinstance(v, (list, tuple)):
                return [clean(x) for x in v]
            if isinstance(v, dict):
                return {k: clean(x) for k, x in v.items()}
            return v

        out: dict[str, Any] = clean(dataclasses.asdict(self))
        return out

    def line(self) -> str:
        """Return the one-line human summary printed at the end of a run."""
        ci = self.converged_index
        conv = (
            f"converged at t={self.converged_t_s:.1f} s (step {ci})" if ci >= 0 else "not converged"
        )
        text = (
            f"{self.name}: {self.n_steps} steps, {self.n_landmarks} landmarks, "
            f"{self.n_particles} particles{' + roughening' if self.roughening else ''}"
            f"{' + tempering' if self.tempering_ess_ratio is not None else ''}, {conv}"
        )
        if self.position_error_mean_m is not None:
            text += f", mean position error {self.position_error_mean_m:.3f} m (second half)"
        agreement = self.range_agreement_median_last80
        text += f", range agreement {agreement if agreement is None else f'{agreement:.2f}'}"
        text += f", wall time {self.seconds.get('wall', 0.0):.1f} s"
        if not self.localized:
            text += " [did not localize]"
        rec = self.outputs.get("recording")
        return text + (f" -> {rec}" if rec else "")


@dataclass(frozen=True)
class LandmarkOutcome:
    """What a landmark run produced."""

    landmarks: LandmarkMap
    sequence: LandmarkSequence
    config: LandmarkConfig
    result: LandmarkRunResult
    summary: LandmarkSummary


def is_landmark_input(spec: str | Path) -> bool:
    """Return whether ``spec`` is an MCAP file with a landmark measurement topic."""
    from converters.landmark_mcap import has_landmark_topic

    path = Path(spec)
    return path.is_file() and has_landmark_topic(path)


def effective_landmark_config(options: LandmarkRunOptions) -> LandmarkConfig:
    """Return the run's LandmarkConfig: ``options.config`` (or defaults) with overrides."""
    cfg = options.config if options.config is not None else LandmarkConfig()
    if options.particles is not None:
        if options.particles < 1:
            raise InputError("--particles", f"must be >= 1, got {options.particles}")
        cfg = dataclasses.replace(cfg, n_particles=int(options.particles))
    if options.roughening is not None:
        cfg = dataclasses.replace(
            cfg, roughening=dataclasses.replace(cfg.roughening, enabled=options.roughening)
        )
    sensor = cfg.sensor
    if options.sigma_range_m is not None:
        if not options.sigma_range_m > 0:
            raise InputError("--sigma-range-m", f"must be > 0, got {options.sigma_range_m}")
        sensor = dataclasses.replace(sensor, sigma_range_m=float(options.sigma_range_m))
    if options.use_bearing is not None:
        sensor = dataclasses.replace(sensor, use_bearing=options.use_bearing)
    return dataclasses.replace(cfg, sensor=sensor)


def _summary(
    name: str, source: str, lmap: LandmarkMap, seq: LandmarkSequence, cfg: LandmarkConfig,
    seed: int, result: LandmarkRunResult, seconds: dict[str, float], outputs: dict[str, str],
) -> LandmarkSummary:  # fmt: skip
    """Return the summary of a finished run."""
    run = result.run
    s = len(seq)
    ci = run.converged_index
    tail = run.scan_agreement[math.floor((1.0 - LOCALIZED_LAST_FRACTION) * s) :]
    finite = tail[np.isfinite(tail)]
    agreement = float(np.median(finite)) if finite.size else None
    localized = ci >= 0 and agreement is not None and agreement >= LOCALIZED_MIN_AGREEMENT
    err = result.position_error_m
    herr = result.heading_error_rad
    k0 = math.floor(ERROR_FROM_FRACTION * s)
    final = run.pose[-1] if s else np.full(3, np.nan)
    return LandmarkSummary(
        name=name, input=source, seed=int(seed), n_steps=s, n_landmarks=len(lmap),
        n_measurements=int(seq.start[-1]), has_bearing=seq.has_bearing,
        n_particles=cfg.n_particles, roughening=cfg.roughening.enabled,
        tempering_ess_ratio=cfg.adaptive_tempering_ess_ratio,
        sigma_range_m=cfg.sensor.sigma_range_m, converged_index=int(ci),
        converged_t_s=(int(run.t_ns[ci]) - int(run.t_ns[0])) / 1e9 if ci >= 0 else None,
        range_agreement_median_last80=agreement, localized=bool(localized),
        position_error_mean_m=float(err[k0:].mean()) if err is not None and s else None,
        position_error_rms_m=(
            float(np.sqrt(np.mean(err[k0:] ** 2))) if err is not None and s else None
        ),
        position_error_final_m=float(err[-1]) if err is not None and s else None,
        heading_error_mean_rad=float(herr[k0:].mean()) if herr is not None and s else None,
        final_pose=(float(final[0]), float(final[1]), float(final[2])),
        mean_compute_ms=float(run.compute_ms.mean()) if s else 0.0,
        seconds={k: round(v, 4) for k, v in seconds.items()}, outputs=outputs,
    )  # fmt: skip


def run_landmarks(options: LandmarkRunOptions, progress: Progress | None = None) -> LandmarkOutcome:
    """Run landmark MCL on ``options.input`` and write the requested outputs."""
    from converters.landmark_map import read_landmark_map
    from converters.landmark_mcap import read_landmark_mcap
    from mcl.landmarks.filter import run_landmark_filter
    from pipeline.inputs import input_stem
    from recordings.particles import ParticleHistory

    wall = time.perf_counter()
    report = progress if progress is not None else (lambda stage, done, total: None)
    cfg = effective_landmark_config(options)
    if options.max_recorded_particles < 1:
        raise InputError("--max-recorded-particles", "must be >= 1")
    if options.seed < 0:
        raise InputError("--seed", f"must be >= 0, got {options.seed}")
    check_particle_memory(cfg.n_particles)
    name = input_stem(options.input)
    targets = {
        "recording": (options.output or default_recording_path(name)) if options.record else None,
        "trajectory": options.trajectory,
        "summary": options.summary_json,
    }
    flags = {"recording": "-o", "trajectory": "--trajectory", "summary": "--summary-json"}
    wanted = {k: p for k, p in targets.items() if p is not None}
    check_output_paths(  # before any work
        {flags[k]: p for k, p in wanted.items()},
        (options.input, options.map_path),
    )
    seconds: dict[str, float] = {}
    report("load", 0, 1)
    t = time.perf_counter()
    log = read_landmark_mcap(options.input)
    lmap = read_landmark_map(options.map_path) if options.map_path is not None else log.landmarks
    seq = log.sequence
    if options.steps is not None:
        a, b = options.steps
        seq = seq.slice(a, len(seq) if b is None else b)
    if len(seq) == 0:
        raise InputError(options.input, "no landmark measurements to run on")
    seconds["load"] = time.perf_counter() - t
    report("load", 1, 1)

    history = ParticleHistory(options.max_recorded_particles) if options.record else None
    total = len(seq)

    def on_step(i: int, pf: LandmarkFilter, est: Estimate) -> None:
        if history is not None:
            history.add(i, pf)
        report("filter", i + 1, total)

    report("filter", 0, total)
    t = time.perf_counter()
    pose0 = np.asarray(options.initial_pose, float) if options.initial_pose is not None else None
    result = run_landmark_filter(seq, lmap, cfg, options.seed, initial_pose=pose0, on_step=on_step)
    seconds["filter"] = time.perf_counter() - t
    with StagedOutputs(wanted) as staged:  # all outputs replace their targets at the end
        outputs: dict[str, str] = {}
        if options.record:
            from recordings.landmarks import LandmarkRecordingInfo, write_landmark_recording

            report("write", 0, 1)
            t = time.perf_counter()
            pre = _summary(name, str(options.input), lmap, seq, cfg, options.seed, result, {}, {})
            info = LandmarkRecordingInfo(
                name=name, source=str(options.input), seed=options.seed,
                parameters=_parameters(cfg), results=_results(pre),
            )  # fmt: skip
            write_landmark_recording(
                staged.temp("recording"), lmap=lmap, seq=seq, result=result, info=info,
                particles=history,
            )  # fmt: skip
            outputs["recording"] = str(staged.targets["recording"])
            seconds["recording"] = time.perf_counter() - t
            report("write", 1, 1)
        if options.trajectory is not None:
            from pipeline.trajectory import write_tum

            write_tum(staged.temp("trajectory"), result.run.t_ns, result.run.pose)
            outputs["trajectory"] = str(options.trajectory)
        if options.summary_json is not None:
            outputs["summary"] = str(options.summary_json)
        seconds["wall"] = time.perf_counter() - wall
        summary = _summary(
            name, str(options.input), lmap, seq, cfg, options.seed, result, seconds, outputs
        )
        if options.summary_json is not None:
            with atomic_path(staged.temp("summary")) as tmp:
                text = json.dumps(summary.to_json(), indent=2, allow_nan=False) + "\n"
                tmp.write_text(text, encoding="utf-8")
        staged.commit()
    return LandmarkOutcome(lmap, seq, cfg, result, summary)


def _parameters(cfg: LandmarkConfig) -> dict[str, Any]:
    """Return the settings shown in the recording's text panel, with units."""
    m, s, r = cfg.motion, cfg.sensor, cfg.roughening
    return {
        "particles N": cfg.n_particles,
        "sigma_range_m": s.sigma_range_m,
        "sigma_bearing_rad (use_bearing)": f"{s.sigma_bearing_rad} ({s.use_bearing})",
        "outside_free_penalty_nats": s.outside_free_penalty_nats,
        "motion alpha1..4": f"{m.alpha1}, {m.alpha2}, {m.alpha3}, {m.alpha4}",
        "resampler (ESS fraction)": f"{cfg.resampler} ({cfg.resample_ess_fraction})",
        "adaptive tempering ESS ratio": cfg.adaptive_tempering_ess_ratio,
        "roughening (K, caps m / rad)": (
            f"{r.enabled} ({r.k}, {r.max_sigma_m} / {r.max_sigma_rad})"
        ),
    }


def _results(s: LandmarkSummary) -> dict[str, Any]:
    """Return the results shown in the recording's text panel."""
    out: dict[str, Any] = {
        "converged at step": s.converged_index if s.converged_index >= 0 else "never",
        "median range agreement (last 80%)": s.range_agreement_median_last80,
        "localized": s.localized,
        "mean compute per step (ms)": s.mean_compute_ms,
    }
    if s.position_error_mean_m is not None:
        out["mean position error, second half (m)"] = s.position_error_mean_m
        out["RMS position error, second half (m)"] = s.position_error_rms_m
        out["mean heading error, second half (rad)"] = s.heading_error_mean_rad
    return out
