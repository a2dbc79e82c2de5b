"""Benchmark a whole filter run on robotdata1: total time and a per-part breakdown.

Run from the repository root: ``.venv/bin/python benchmarks/bench_filter.py
[--particles 10000] [--beams 0] [--seed 0] [--threads 2] [--scans 0] [--kld]
[--baseline REV]``.

Setup: robotdata1 (713 scans) on the Wean map, default FilterConfig except ``n_particles``,
``n_beams_used`` (``--beams``; 0, all 180 beams, by default) and the parts that change the
particle count:
KLD-sampling, augmented MCL's injection and hypothesis keeping are off by default so that
the count stays at ``--particles`` (``--kld`` keeps the config's adaptive count and those
parts), global initialization, the range table from pipeline.cache. A short warm-up run
(30 scans) loads every Numba kernel from its cache first.

Timing: ``filter s`` is RunResult.filter_seconds (the update loop only); ``run_filter s`` is
the wall time of the whole call (it also builds the sensor, i.e. the beam table).

Breakdown: a second run with the same seed, in which the filter's parts are wrapped with
timers: mcl.filter's module globals ``sample_odometry_motion`` (motion) and
``estimate_pose_labelled`` (estimate), ``ParticleFilter._resample_indices`` (resample: the
resampler plus KLD sizing; the resampler's RESAMPLERS entry where that method is absent),
the sensor's ``log_likelihood`` (sensor, including z binning and tempering) and
``ParticleFilter.scan_agreement`` (agreement). "other" is the rest of the update loop: the
noise draws, weight normalization, ESS, policy, Particles bookkeeping and run_filter's own
per-scan recording. The wrapped run repeats the timed run's computations exactly (same seed);
a wrapper costs about a microsecond per call.

``--baseline REV``: whole runs with the fused beam kernel of mcl/sensors/beam.py at git
revision REV (swapped into mcl.sensors.beam_model) and with the current one, in turns, twice
each: filter seconds, CPU seconds of all threads, and whether the trajectories are identical.
"""

from __future__ import annotations

import argparse
import contextlib
import dataclasses
import time
from collections import defaultdict
from collections.abc import Callable, Iterator
from typing import Any

import _baseline
import _common as C
import numba
import numpy as np

import mcl.filter as mcl_filter
import mcl.localize as mcl_localize
from mcl.config import FilterConfig
from mcl.localize import prepare_map, run_filter
from mcl.resampling.resamplers import RESAMPLERS
from mcl.run import RunResult
from mcl.sensors.beam import BeamModelParams
from mcl.sensors.scan_geometry import beam_selection

TARGET_S = 10.0


class Timers:
    """Accumulated seconds and call counts per part."""

    def __init__(self) -> None:
        self.s: dict[str, float] = defaultdict(float)
        self.calls: dict[str, int] = defaultdict(int)

    def wrap(self, part: str, fn: Callable[..., Any]) -> Callable[..., Any]:
        def timed(*a: Any, **k: Any) -> Any:
            t0 = time.perf_counter()
            try:
                return fn(*a, **k)
            finally:
                self.s[part] += time.perf_counter() - t0
                self.calls[part] += 1

        return timed


@contextlib.contextmanager
def timed_parts(timers: Timers, resampler: str) -> Iterator[None]:
    """Temporarily wrap the filter's parts with timers (restored on exit)."""
    saved_motion = mcl_filter.sample_odometry_motion
    saved_estimate = mcl_filter.estimate_pose_labelled
    saved_resampler = RESAMPLERS[resampler]
    saved_indices = getattr(mcl_filter.ParticleFilter, "_resample_indices", None)
    saved_make_sensor = mcl_localize.make_sensor
    saved_agreement = mcl_filter.ParticleFilter.scan_agreement

    def make_sensor(*a: Any, **k: Any) -> Any:
        sensor = saved_make_sensor(*a, **k)
        sensor.log_likelihood = timers.wrap("sensor", sensor.log_likelihood)
        return sensor

    mcl_filter.sample_odometry_motion = timers.wrap("motion", saved_motion)
    mcl_filter.estimate_pose_labelled = timers.wrap("estimate", saved_estimate)
    if saved_indices is not None:
        mcl_filter.ParticleFilter._resample_indices = timers.wrap("resample", saved_indices)  # type: ignore[method-assign]
    else:
        RESAMPLERS[resampler] = timers.wrap("resample", saved_resampler)
    mcl_localize.make_sensor = make_sensor
    mcl_filter.ParticleFilter.scan_agreement = timers.wrap("agreement", saved_agreement)  # type: ignore[method-assign]
    try:
        yield
    finally:
        mcl_filter.sample_odometry_motion = saved_motion
        mcl_filter.estimate_pose_labelled = saved_estimate
        RESAMPLERS[resampler] = saved_resampler
        if saved_indices is not None:
            mcl_filter.ParticleFilter._resample_indices = saved_indices  # type: ignore[method-assign]
        mcl_localize.make_sensor = saved_make_sensor
        mcl_filter.ParticleFilter.scan_agreement = saved_agreement  # type: ignore[method-assign]


def agreement_summary(r: RunResult) -> tuple[float, float]:
    """Return the median scan agreement from convergence on, and over the last 50 scans."""
    ag = r.scan_agreement
    ci = r.converged_index
    since = float(np.nanmedian(ag[ci:])) if ci >= 0 else float("nan")
    return since, float(np.nanmedian(ag[-50:]))


def main() -> None:
    """Print the benchmark tables."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--particles", type=int, default=10_000)
    ap.add_argument("--beams", type=int, default=0, help="beams used per scan (0: all)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--scans", type=int, default=0, help="first scans only (0: all)")
    ap.add_argument(
        "--kld", action="store_true",
        help="keep KLD-sampling, augmented MCL and hypotheses (adaptive count)",
    )  # fmt: skip
    ap.add_argument("--log", default="robotdata1")
    ap.add_argument("--cache-dir", default=None, help="range-table cache (default: pipeline's)")
    ap.add_argument("--baseline", default=None, help="git revision to compare with, in turns")
    C.add_layer_option(ap)
    args = ap.parse_args()
    C.set_layer(args.layer)

    C.header(f"whole filter run on {args.log}: {args.particles:,} particles, global init")
    data = C.load_wean(args.log, cache_dir=args.cache_dir)
    scans = data.scans if args.scans <= 0 else data.scans.slice(0, args.scans)
    cfg = FilterConfig(
        n_particles=args.particles,
        beam=dataclasses.replace(BeamModelParams(), n_beams_used=args.beams),
    )
    if not args.kld:  # a fixed count: every part that resizes the set off
        for part in ("kld", "augmented", "hypotheses"):
            if hasattr(cfg, part):
                off = dataclasses.replace(getattr(cfg, part), enabled=False)
                cfg = dataclasses.replace(cfg, **{part: off})
    numba.set_num_threads(min(args.threads, numba.config.NUMBA_NUM_THREADS))
    t0 = time.perf_counter()
    pm = prepare_map(data.grid, cfg, data.table)
    prep_s = time.perf_counter() - t0
    n_beams = len(beam_selection(scans.n_beams, args.beams))
    print(
        f"# {len(scans)} scans, {n_beams} beams (n_beams_used={args.beams}), "
        f"{numba.get_num_threads()} Numba threads, seed {args.seed}; log read "
        f"{data.load_s:.1f} s, range table {data.table_s:.1f} s, prepare_map {prep_s:.2f} s"
    )
    run_filter(data.scans.slice(0, 30), pm, cfg, args.seed)  # warm every kernel

    t0 = time.perf_counter()
    r = run_filter(scans, pm, cfg, args.seed)
    wall = time.perf_counter() - t0
    since, last50 = agreement_summary(r)
    n_upd = int(r.updated.sum())
    ok = "meets" if r.filter_seconds <= TARGET_S else "MISSES"
    C.print_table(
        ["filter s", "run_filter s", "updates", "ms/update", "resampled", "N mean",
         "converged at", "agreement med (since conv.)", "agreement med (last 50)"],
        [[f"{r.filter_seconds:.2f}", f"{wall:.2f}", n_upd,
          f"{r.filter_seconds / max(n_upd, 1) * 1e3:.1f}", int(r.resampled.sum()),
          f"{r.n_particles.mean():,.0f}", r.converged_index, f"{since:.3f}", f"{last50:.3f}"]],
    )  # fmt: skip
    print("# run_filter s - filter s = sensor construction (mostly build_beam_table)")
    print(f"# {r.filter_seconds:.2f} s {ok} the {TARGET_S:.0f} s target")

    timers = Timers()
    with timed_parts(timers, cfg.resampler):
        r2 = run_filter(scans, pm, cfg, args.seed)
    same = np.array_equal(r2.pose, r.pose)
    total = r2.filter_seconds
    parts = ["motion", "sensor", "resample", "estimate", "agreement"]
    rows = []
    for part in parts:
        s = timers.s.get(part, 0.0)
        c = timers.calls.get(part, 0)
        rows.append([part, c, f"{s:.3f}", f"{s / max(c, 1) * 1e3:.2f}", f"{100 * s / total:.1f}"])
    other = total - sum(timers.s.values())
    rows.append(["other", "", f"{other:.3f}", "", f"{100 * other / total:.1f}"])
    rows.append(["total", len(scans), f"{total:.3f}", f"{total / len(scans) * 1e3:.2f}", "100.0"])
    print(f"# breakdown (wrapped run, same seed; identical trajectory: {same})")
    C.print_table(["part", "calls", "s", "ms/call", "%"], rows)
    if args.baseline:
        compare_with(args.baseline, scans, pm, cfg, args.seed, r)
    C.footer()


def compare_with(
    rev: str, scans: Any, pm: Any, cfg: FilterConfig, seed: int, ref: RunResult
) -> None:
    """Run the filter with REV's fused beam kernel and the current one in turns."""
    import mcl.sensors.beam_model as mcl_models

    old = _baseline.module_at(rev, "mcl/sensors/beam.py", "mcl/sensor.py")
    now = mcl_models.beam_loglik_range_table
    rows = []
    try:
        for _ in range(2):
            for name, kernel in ((rev, old.beam_loglik_range_table), ("now", now)):
                mcl_models.beam_loglik_range_table = kernel
                run_filter(scans.slice(0, 30), pm, cfg, seed)  # load / compile the kernel
                c0 = time.process_time()
                r = run_filter(scans, pm, cfg, seed)
                cpu = time.process_time() - c0
                same = r.pose.tobytes() == ref.pose.tobytes()
                rows.append([name, f"{r.filter_seconds:.2f}", f"{cpu:.2f}", same])
    finally:
        mcl_models.beam_loglik_range_table = now
    print(f"# whole runs in turns with {rev}'s fused beam kernel")
    C.print_table(["sensor kernel", "filter s", "CPU s (all threads)", "same trajectory"], rows)


if __name__ == "__main__":
    main()
