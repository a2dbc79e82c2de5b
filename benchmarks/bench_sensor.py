"""Benchmark the full sensor update on Wean Hall: particle-beam evaluations per second.

Run from the repository root: ``.venv/bin/python benchmarks/bench_sensor.py
[--n 10000 100000] [--threads 1 2] [--repeats 5] [--scan 200] [--baseline REV]``.

One call of ``SensorModel.log_likelihood(particles, scan)`` as the filter makes it (all 180
beams, ``n_beams_used=0``; weights, z bins, laser offset and tempering included) for N particles
uniform over the free cells with uniform heading, on one robotdata1 scan. Models: the beam
model on the range table (the default, fused lookup + tabulated log p), the likelihood field,
and the beam model over the exact caster (expected ranges cast per call, in chunks). Each
(model, N, threads) is the best of ``--repeats`` calls after one warm-up call (JIT compile or
cache load excluded). Throughput = N x beams / time, in millions per second.

``--baseline REV``: the fused beam kernel of mcl/sensors/beam.py at git revision REV and the current
one, timed in turns on the same inputs (the machine is shared: the ratio survives other load),
outputs compared byte for byte; particles uniform over free space ("random", the global
phase) and a converged-like cloud (0.2 m, 3 deg around a pose in open space: few table rows,
cached); "at floor" is the share of particles outside free space (scored without lookups).
"""

from __future__ import annotations

import argparse
import dataclasses
from typing import Any

import _baseline
import _common as C
import numba
import numpy as np

from mcl.config import FilterConfig
from mcl.localize import PreparedMap, geometry_of, make_sensor, prepare_map
from mcl.sensors.beam import BeamModelParams
from mcl.sensors.likelihood_field import LikelihoodFieldParams
from mcl.types import Scan

TARGET_M_PER_S = 150.0  # beam model on the range table, 2 threads


def main() -> None:
    """Print the benchmark table."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, nargs="+", default=[10_000, 100_000], help="particle counts")
    ap.add_argument("--threads", type=int, nargs="+", default=[1, 2])
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--scan", type=int, default=200, help="robotdata1 scan index to score")
    ap.add_argument("--exact-max-n", type=int, default=10_000,
                    help="skip the (slow) exact caster above this N")  # fmt: skip
    ap.add_argument("--cache-dir", default=None, help="range-table cache (default: pipeline's)")
    ap.add_argument("--baseline", default=None, help="git revision to compare with, in turns")
    C.add_layer_option(ap)
    args = ap.parse_args()
    C.set_layer(args.layer)

    C.header("sensor update: particle-beam evaluations per second (robotdata1 scan, Wean)")
    data = C.load_wean(cache_dir=args.cache_dir)
    beam = dataclasses.replace(BeamModelParams(), n_beams_used=0)
    lf = dataclasses.replace(LikelihoodFieldParams(), n_beams_used=0)
    base = FilterConfig(beam=beam, likelihood_field=lf)
    geometry = geometry_of(data.scans)
    pm = prepare_map(data.grid, base, data.table)
    scan = Scan(
        data.scans.ranges_m[args.scan].astype(np.float64), data.scans.laser_offset[args.scan]
    )
    models: dict[str, Any] = {
        "beam/table": make_sensor(pm, base, geometry),
        "likelihood_field": make_sensor(
            pm, dataclasses.replace(base, sensor_model="likelihood_field"), geometry
        ),
        "beam/exact": make_sensor(pm, dataclasses.replace(base, ray_caster="exact"), geometry),
    }
    n_beams = len(range(0, geometry.n_beams, 1))
    threads = C.thread_counts(args.threads)
    print(
        f"# {n_beams} beams (all), scan {args.scan}, range table {C.N_ANGLES} bins, "
        f"{data.table.nbytes / 1e6:.0f} MB; best of {args.repeats} after a warm-up call"
    )
    warm = C.random_free_particles(pm.free, 256, seed=1)
    for m in models.values():
        m.log_likelihood(warm, scan)  # compile / load the cached kernels

    rows = []
    summary: dict[tuple[str, int, int], float] = {}
    for name, model in models.items():
        for n in args.n:
            if name == "beam/exact" and n > args.exact_max_n:
                continue
            p = C.random_free_particles(pm.free, n, seed=0)
            ref = None
            for t in threads:
                numba.set_num_threads(t)
                out = model.log_likelihood(p, scan)  # warm at this size and thread count
                ref = out if ref is None else ref
                assert np.array_equal(out, ref), "thread count changed the result"
                s = C.best_time(lambda m=model, q=p: m.log_likelihood(q, scan), args.repeats)
                rate = n * n_beams / s / 1e6
                summary[(name, n, t)] = rate
                one = summary.get((name, n, threads[0]), rate)
                rows.append([name, f"{n:,}", t, f"{s * 1e3:.2f}", f"{rate:.1f}",
                             f"{rate / one:.2f}x"])  # fmt: skip
    C.print_table(["model", "N", "threads", "ms/call", "M evals/s", "vs 1 thr"], rows)
    t_max = max(threads)
    for n in args.n:
        rate = summary.get(("beam/table", n, t_max))
        if rate is not None:
            ok = "meets" if rate >= TARGET_M_PER_S else "MISSES"
            print(f"# beam/table N={n:,} {t_max} threads: {rate:.0f} M/s {ok} the "
                  f"{TARGET_M_PER_S:.0f} M/s target")  # fmt: skip
    if args.baseline:
        compare_with(args.baseline, models["beam/table"], pm, scan, args.n, threads, args.repeats)
    C.footer()


def compare_with(
    rev: str, model: Any, pm: PreparedMap, scan: Scan, ns: list[int], threads: list[int],
    repeats: int,
) -> None:  # fmt: skip
    """Time the fused beam kernel at ``rev`` and now in turns; check equal outputs."""
    old = _baseline.module_at(rev, "mcl/sensors/beam.py", "mcl/sensor.py")
    from mcl.sensors.beam import beam_loglik_range_table

    t = model.range_table
    z_bins = model.table.z_bins(scan.ranges_m[model.beam_idx])
    k = model.beam_idx.shape[0]
    g = model.geometry
    print(f"# fused beam kernel in turns with {rev}, {k} beams (M evals per wall s best / median,"
          " and per CPU s of all threads)")  # fmt: skip
    rows = []
    for n in ns:
        rand = C.random_free_particles(pm.free, n, seed=0)
        # The cloud's centre: of the first random poses, the one farthest from obstacles (so
        # that the cloud, like a converged filter's, lies in free space, not at the floor).
        a_ = pm.agreement
        cx = np.floor((rand.x[:200] - a_.origin_x_m) / a_.resolution_m).astype(np.int64)
        cy = np.floor((rand.y[:200] - a_.origin_y_m) / a_.resolution_m).astype(np.int64)
        c = int(np.argmax(a_.dist_m[cx, cy]))
        rng = np.random.default_rng(1)
        cloud = (rand.x[c] + 0.2 * rng.standard_normal(n), rand.y[c] + 0.2 * rng.standard_normal(n),
                 rand.theta[c] + 0.05 * rng.standard_normal(n))  # fmt: skip
        for kind, (x, y, th) in (("random", (rand.x, rand.y, rand.theta)), ("cloud", cloud)):
            a = (x, y, th, np.ascontiguousarray(scan.offset, dtype=np.float64), g.angle_min_rad,
                 g.angle_increment_rad, model.beam_idx, z_bins, t.cell_index, t.ranges_cm,
                 t.n_angles, t.resolution_m, t.origin_x_m, t.origin_y_m, model.table.log_p,
                 model.table.resolution_m, model.off_map_log_p, pm.admissible.mask)  # fmt: skip
            f_old = lambda a=a: old.beam_loglik_range_table(*a)  # noqa: E731
            f_new = lambda a=a: beam_loglik_range_table(*a)  # noqa: E731
            ll = f_new()
            same = f_old().tobytes() == ll.tobytes()
            floor = float(np.mean(ll == model.off_map_log_p * k))
            for thr in threads:
                numba.set_num_threads(thr)
                o, w = _baseline.interleaved([f_old, f_new], repeats)
                m = n * k / 1e6
                rows.append([kind, f"{n:,}", f"{floor:.2f}", thr,
                             f"{m / o.best_s:.0f} / {m / o.median_s:.0f}",
                             f"{m / w.best_s:.0f} / {m / w.median_s:.0f}",
                             f"{m / o.best_cpu_s:.0f}", f"{m / w.best_cpu_s:.0f}",
                             f"{o.median_s / w.median_s:.2f}x", same])  # fmt: skip
    numba.set_num_threads(max(threads))
    C.print_table(["particles", "N", "at floor", "threads", f"{rev} wall", "now wall",
                   f"{rev} per CPU s", "now per CPU s", "speed-up (median)", "identical"],
                  rows)  # fmt: skip


if __name__ == "__main__":
    main()
