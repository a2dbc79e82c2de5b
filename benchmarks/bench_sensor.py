"""Benchmark the full sensor update on Wean Hall: particle-beam evaluations per second.

Run from the repository root: ``.venv/bin/python benchmarks/bench_sensor.py
[--n 10000 100000] [--threads 1 2] [--repeats 5] [--scan 200]``.

One call of ``SensorModel.log_likelihood(particles, scan)`` as the filter makes it (all 180
beams, ``beam_step=1``; weights, z bins, laser offset and tempering included) for N particles
uniform over the free cells with uniform heading, on one robotdata1 scan. Models: the beam
model on the range table (the default, fused lookup + tabulated log p), the likelihood field,
and the beam model over the exact caster (expected ranges cast per call, in chunks). Each
(model, N, threads) is the best of ``--repeats`` calls after one warm-up call (JIT compile or
cache load excluded). Throughput = N x beams / time, in millions per second.
"""

from __future__ import annotations

import argparse
import dataclasses

import _common as C
import numba
import numpy as np

from mcl.filter import FilterConfig, Scan
from mcl.localize import geometry_of, make_sensor, prepare_map
from mcl.sensor import BeamModelParams, LikelihoodFieldParams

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
    C.add_layer_option(ap)
    args = ap.parse_args()
    C.set_layer(args.layer)

    C.header("sensor update: particle-beam evaluations per second (robotdata1 scan, Wean)")
    data = C.load_wean(cache_dir=args.cache_dir)
    beam = dataclasses.replace(BeamModelParams(), beam_step=1)
    lf = dataclasses.replace(LikelihoodFieldParams(), beam_step=1)
    base = FilterConfig(beam=beam, likelihood_field=lf)
    geometry = geometry_of(data.scans)
    pm = prepare_map(data.grid, base, data.table)
    scan = Scan(
        data.scans.ranges_m[args.scan].astype(np.float64), data.scans.laser_offset[args.scan]
    )
    models = {
        "beam/table": make_sensor(pm, base, geometry),
        "likelihood_field": make_sensor(
            pm, dataclasses.replace(base, sensor_model="likelihood_field"), geometry
        ),
        "beam/exact": make_sensor(pm, dataclasses.replace(base, ray_caster="exact"), geometry),
    }
    n_beams = len(range(0, geometry.n_beams, 1))
    threads = C.thread_counts(args.threads)
    print(
        f"# {n_beams} beams (beam_step=1), scan {args.scan}, range table {C.N_ANGLES} bins, "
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
    C.footer()


if __name__ == "__main__":
    main()
