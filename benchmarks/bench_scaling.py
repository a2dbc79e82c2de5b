"""Benchmark how one filter update scales with the particle count: time and bytes per particle.

Run from the repository root: ``.venv/bin/python benchmarks/bench_scaling.py
[--n 1000 10000 100000 1000000] [--updates 20] [--start 60] [--threads 2]``.

For each N: a ParticleFilter (default FilterConfig, all 180 beams, KLD-sampling off so that N
stays fixed) starts from a global initialization; its first update at scan ``start - 1``
(no motion yet) is not timed; the next ``--updates`` scans of robotdata1 are timed one by
one (``ParticleFilter.update``: motion, beam model on the range table, weights, estimate,
policy resampling, scan agreement) and the mean, min and max are printed. All these scans
move the robot past the motion gate, so every timed update runs every part. The sensor (and
its beam table) is built once and shared by all N. A warm-up pass at N = 1,000 loads the
Numba kernels from their cache first.

Memory is measured in a separate pass with tracemalloc (which sees NumPy's and Numba's array
allocations): ``state B/p`` is the particle arrays (x, y, theta, log_w: float64) per
particle; ``peak temp B/p`` is the peak of the allocations made during one more update above
what was allocated before it, per particle (new particle arrays, noise draws, likelihoods,
weights, estimator and resampler scratch). Map-sized arrays (range table, beam table) are
fixed costs and printed once.
"""

from __future__ import annotations

import argparse
import dataclasses
import time
import tracemalloc

import _common as C
import numba
import numpy as np

from mcl.config import FilterConfig
from mcl.diagnostics.agreement import ScanAgreement
from mcl.filter import ParticleFilter
from mcl.initialization import init_uniform_free
from mcl.localize import PreparedMap, geometry_of, make_sensor, prepare_map
from mcl.sensors.beam import BeamModelParams
from mcl.sensors.protocol import SensorModel as SensorLike
from mcl.types import Control, Scan, ScanSequence


def new_filter(
    cfg: FilterConfig, n: int, pm: PreparedMap, sensor: SensorLike, scans: ScanSequence, seed: int
) -> ParticleFilter:
    """Return a filter with n particles uniform over free space."""
    c = dataclasses.replace(cfg, n_particles=n)
    rng = np.random.Generator(np.random.PCG64(seed))
    particles = init_uniform_free(pm.free, n, rng)
    agreement = ScanAgreement(
        pm.agreement, scans.beam_angles_rad(), scans.range_max_m, c.agreement_tolerance_m
    )
    return ParticleFilter(c, sensor, pm.free, rng, particles, agreement=agreement)


def step(pf: ParticleFilter, scans: ScanSequence, ranges: np.ndarray, i: int) -> None:
    """Run the filter's update on scan i (control from scan i - 1)."""
    pf.update(Control(scans.odom[i - 1], scans.odom[i]), Scan(ranges[i], scans.laser_offset[i]))


def main() -> None:
    """Print the benchmark table."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, nargs="+", default=[1_000, 10_000, 100_000, 1_000_000])
    ap.add_argument("--updates", type=int, default=20)
    ap.add_argument("--start", type=int, default=60, help="first timed scan of robotdata1")
    ap.add_argument("--threads", type=int, nargs="+", default=[2])
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--no-memory", action="store_true", help="skip the tracemalloc pass")
    ap.add_argument("--cache-dir", default=None, help="range-table cache (default: pipeline's)")
    C.add_layer_option(ap)
    args = ap.parse_args()
    C.set_layer(args.layer)

    C.header("filter update vs particle count (robotdata1, Wean, 180 beams, global init)")
    data = C.load_wean(cache_dir=args.cache_dir)
    scans = data.scans
    ranges = scans.ranges_m.astype(np.float64)
    cfg = FilterConfig(beam=dataclasses.replace(BeamModelParams(), n_beams_used=0))
    if hasattr(cfg, "kld"):
        cfg = dataclasses.replace(cfg, kld=dataclasses.replace(cfg.kld, enabled=False))
    pm = prepare_map(data.grid, cfg, data.table)
    sensor = make_sensor(pm, cfg, geometry_of(scans))
    table_mb = data.table.nbytes / 1e6
    beam_table = getattr(sensor, "table", None)
    bt_mb = beam_table.log_p.nbytes / 1e6 if beam_table is not None else 0.0
    timed = range(args.start, args.start + args.updates)
    odom = scans.odom
    moved = [float(np.hypot(*(odom[i, :2] - odom[i - 1, :2]))) for i in timed]
    print(
        f"# scans {timed.start}..{timed.stop - 1} (steps {min(moved) * 100:.1f}-"
        f"{max(moved) * 100:.1f} cm); fixed: range table {table_mb:.0f} MB, beam table "
        f"{bt_mb:.0f} MB"
    )

    warm = new_filter(cfg, 1_000, pm, sensor, scans, args.seed)  # load every kernel
    for i in range(args.start - 1, args.start + 3):
        step(warm, scans, ranges, i)

    threads = C.thread_counts(args.threads)
    rows = []
    for n in args.n:
        mem = ("", "")
        if not args.no_memory:
            pf = new_filter(cfg, n, pm, sensor, scans, args.seed)
            step(pf, scans, ranges, args.start - 1)
            state = sum(a.nbytes for a in (pf.particles.x, pf.particles.y, pf.particles.theta,
                                           pf.particles.log_w))  # fmt: skip
            tracemalloc.start()
            base = tracemalloc.get_traced_memory()[0]
            tracemalloc.reset_peak()
            step(pf, scans, ranges, args.start)
            peak = tracemalloc.get_traced_memory()[1] - base
            tracemalloc.stop()
            mem = (f"{state / n:.0f}", f"{peak / n:.0f}")
            del pf
        for t in threads:
            numba.set_num_threads(t)
            pf = new_filter(cfg, n, pm, sensor, scans, args.seed)
            step(pf, scans, ranges, args.start - 1)
            ms = []
            resampled = 0
            for i in timed:
                t0 = time.perf_counter()
                step(pf, scans, ranges, i)
                ms.append((time.perf_counter() - t0) * 1e3)
                h = pf.last_health
                assert h is not None and h.updated
                resampled += int(h.resampled)
            a = np.array(ms)
            rows.append([f"{n:,}", t, f"{a.mean():.2f}", f"{a.min():.2f}", f"{a.max():.2f}",
                         f"{a.mean() / n * 1e6:.0f}", resampled, *mem])  # fmt: skip
            del pf
    C.print_table(
        [
            "N",
            "threads",
            "ms/update",
            "min",
            "max",
            "ns/particle",
            "resampled",
            "state B/p",
            "peak temp B/p",
        ],
        rows,
    )
    C.footer()


if __name__ == "__main__":
    main()
