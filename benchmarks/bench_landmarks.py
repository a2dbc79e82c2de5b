"""Benchmark landmark localization: position error and time per step against the particle count.

Run from the repository root: ``.venv/bin/python benchmarks/bench_landmarks.py
[--n 100 200 500 1000 2000 5000 10000 20000 50000 100000] [--seeds 5] [--steps 200]
[--variants plain roughening tempering tempering+roughening]
[--png docs/images/landmark_accuracy.png] [--layer workqueue]``.

The scenario is the seed's (mcl.sim.landmarks defaults): a 10 m x 10 m walled map, 6 landmarks,
a robot driving a 5 m x 5 m loop in 0.15 m commanded steps, 200 steps; range-only measurements
with noise std 0.1 m; true motion = command + odometry-model noise alpha1..4 = 0.01, 0.001,
0.01, 0.001 (Thrun Table 5.6), which the filter's motion model matches. Each seed simulates
its own run (noise and truth; scenario seed 1000 + s) and seeds its filter (s). Every filter
starts lost (uniform over the free cells, uniform heading), resamples (systematic) after every
step and reports the heaviest cluster's mean.

Variants: ``plain``, the seed's bootstrap filter; ``roughening``, plus Gordon's roughening
after resampling (K = 0.2); ``tempering``, plus the shared filter's adaptive tempering (a step
may shrink the ESS by at most half); ``tempering+roughening``, both (mcl.landmarks defaults).

Per run: the mean position error over the second half of the steps; the run "localized" when
that is below 0.25 m. Per N and variant: the median over seeds, the mean over the localized
runs, how many localized, and the median time per step (one ``LandmarkFilter.update``:
motion, landmark likelihood, weights, tempering, estimate, resampling, roughening; step 0,
which may compile, is left out). A last table repeats N = 2,000 with a filter that moves every
particle by exactly the command (no motion noise, the seed's step 2 without its "optional
motion noise"): impoverishment, and what roughening does about it.

Timings are wall-clock on a shared machine (noisy); the errors are deterministic per seed.
"""

from __future__ import annotations

import argparse
import dataclasses
import time
from dataclasses import dataclass
from pathlib import Path

import _common as C
import numpy as np

from mcl.landmarks.filter import LandmarkConfig, run_landmark_filter
from mcl.motion.odometry import OdometryMotionParams
from mcl.sim.landmarks import LandmarkScenario, LandmarkScenarioParams, simulate_landmarks

LOCALIZED_M = 0.25
SEED_BASE = 1000  # scenario seeds SEED_BASE + s; filter seeds s
COLORS = {
    "plain": "tab:blue", "roughening": "tab:orange", "tempering": "tab:green",
    "tempering+roughening": "tab:red",
}  # fmt: skip


def variants() -> dict[str, LandmarkConfig]:
    """Return the four filter variants by name."""
    full = LandmarkConfig()
    plain = full.plain()
    return {
        "plain": plain,
        "roughening": dataclasses.replace(plain, roughening=full.roughening),
        "tempering": dataclasses.replace(
            plain, adaptive_tempering_ess_ratio=full.adaptive_tempering_ess_ratio
        ),
        "tempering+roughening": full,
    }


@dataclass(frozen=True)
class Cell:
    """Aggregate over seeds for one (variant, N)."""

    variant: str
    n: int
    errors_m: np.ndarray  # (seeds,) mean position error over the second half, per run
    ms_per_step: float

    @property
    def ok(self) -> np.ndarray:
        """Return bool (seeds,): the runs that localized."""
        out: np.ndarray = self.errors_m < LOCALIZED_M
        return out

    @property
    def median_m(self) -> float:
        """Return the median error over all runs."""
        return float(np.median(self.errors_m))

    @property
    def mean_ok_m(self) -> float:
        """Return the mean error over the localized runs (NaN if none)."""
        return float(self.errors_m[self.ok].mean()) if self.ok.any() else float("nan")


def run_cell(variant: str, n: int, cfg: LandmarkConfig, scenarios: list[LandmarkScenario]) -> Cell:
    """Run every scenario with N particles; return the aggregate."""
    errors = []
    ms = []
    for s, sc in enumerate(scenarios):
        r = run_landmark_filter(
            sc.sequence, sc.landmarks, dataclasses.replace(cfg, n_particles=n), s
        )
        err = r.position_error_m
        assert err is not None
        errors.append(float(err[len(err) // 2 :].mean()))
        ms.append(r.run.compute_ms[1:])
    return Cell(variant, n, np.array(errors), float(np.median(np.concatenate(ms))))


def cm(v: float) -> str:
    """Return metres as centimetres with one decimal (or '-')."""
    if not np.isfinite(v):
        return "-"
    return f"{100.0 * v:.1f}" if v < 10.0 else f"{100.0 * v:.0f}"


def tables(cells: list[Cell], names: list[str], n_seeds: int) -> list[str]:
    """Return the Markdown tables: median error (localized), mean of localized, ms per step."""
    by = {(c.variant, c.n): c for c in cells}
    ns = sorted({c.n for c in cells})
    head = "| N | " + " | ".join(names) + " |"
    rule = "|---:|" + "---:|" * len(names)
    out = [
        f"Median position error over {n_seeds} seeds, cm (runs localized, error < "
        f"{LOCALIZED_M * 100:.0f} cm):", "", head, rule,
    ]  # fmt: skip
    for n in ns:
        row = [f"{cm(by[v, n].median_m)} ({int(by[v, n].ok.sum())}/{n_seeds})" for v in names]
        out.append(f"| {n:,} | " + " | ".join(row) + " |")
    out += ["", "Mean position error of the localized runs, cm:", "", head, rule]
    for n in ns:
        out.append(f"| {n:,} | " + " | ".join(cm(by[v, n].mean_ok_m) for v in names) + " |")
    out += ["", "Median time per step, ms (2 shared cores, noisy):", "", head, rule]
    for n in ns:
        row = [f"{by[v, n].ms_per_step:.2f}" for v in names]
        out.append(f"| {n:,} | " + " | ".join(row) + " |")
    return out


def plot(cells: list[Cell], names: list[str], path: Path, title: str) -> None:
    """Write the PNG: median error (min-max band), share localized, time per step against N."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (ax1, ax2, ax3) = plt.subplots(1, 3, figsize=(15, 4.4))
    for variant in names:
        cs = sorted((c for c in cells if c.variant == variant), key=lambda c: c.n)
        color = COLORS.get(variant, "black")
        ns = np.array([c.n for c in cs])
        med = np.array([c.median_m for c in cs]) * 100
        ax1.plot(ns, med, "o-", color=color, label=variant)
        if variant in ("plain", "tempering+roughening"):
            lo = np.array([c.errors_m.min() for c in cs]) * 100
            hi = np.array([c.errors_m.max() for c in cs]) * 100
            ax1.fill_between(ns, lo, hi, color=color, alpha=0.12)
        ax2.plot(ns, [c.ok.mean() for c in cs], "o-", color=color, label=variant)
        ax3.plot(ns, [c.ms_per_step for c in cs], "o-", color=color, label=variant)
    ax1.axhline(4.0, color="grey", ls=":", lw=1)
    ax1.axhline(3.8, color="grey", ls="--", lw=1)
    ax1.annotate("seed: 4 cm @ 2,000", (2000, 4.0), (2500, 9.0), fontsize=8, color="grey",
                 arrowprops={"arrowstyle": "-", "color": "grey"})  # fmt: skip
    ax1.annotate("seed: 3.8 cm @ 10,000", (10000, 3.8), (12000, 2.6), fontsize=8, color="grey",
                 arrowprops={"arrowstyle": "-", "color": "grey"})  # fmt: skip
    ax1.set_ylabel("mean position error, second half (cm)")
    ax1.set_title("Accuracy: median over seeds (band: min-max)")
    ax2.set_ylabel(f"share of runs localized (error < {LOCALIZED_M * 100:.0f} cm)")
    ax2.set_title("Global localization success")
    ax2.set_ylim(-0.05, 1.05)
    ax3.set_ylabel("median time per step (ms)")
    ax3.set_title("Cost (2 shared cores, noisy)")
    for ax in (ax1, ax2, ax3):
        ax.set_xscale("log")
        ax.set_xlabel("particles N")
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=8)
    ax1.set_yscale("log")
    ax3.set_yscale("log")
    fig.suptitle(title, fontsize=9)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main() -> None:
    """Print the tables and write the PNG."""
    all_variants = variants()
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument(
        "--n", type=int, nargs="+",
        default=[100, 200, 500, 1000, 2000, 5000, 10000, 20000, 50000, 100000],
    )  # fmt: skip
    ap.add_argument("--seeds", type=int, default=5)
    ap.add_argument("--steps", type=int, default=200)
    ap.add_argument("--variants", nargs="+", choices=list(all_variants), default=list(all_variants))
    ap.add_argument(
        "--png", type=Path, default=C.REPO / "docs" / "images" / "landmark_accuracy.png"
    )
    ap.add_argument(
        "--impoverishment-n", type=int, nargs="*", default=[2000],
        help="N for the no-motion-noise table (none: skip it)",
    )  # fmt: skip
    C.add_layer_option(ap)
    args = ap.parse_args()
    C.set_layer(args.layer)
    C.header("landmark localization: error and time per step against N")
    params = LandmarkScenarioParams(n_steps=args.steps)
    print(
        f"# scenario: {params.size_m:g} m map, {params.n_landmarks} landmarks, {args.steps} "
        f"steps of {params.step_m} m, sigma_range {params.sigma_range_m} m (range only), "
        f"motion alphas {tuple(params.motion.as_array().tolist())}; {args.seeds} seeds"
    )
    scenarios = [
        simulate_landmarks(params, np.random.Generator(np.random.PCG64(SEED_BASE + s)))
        for s in range(args.seeds)
    ]
    names: list[str] = args.variants
    # Warm-up: load (or compile) the kernels before timing.
    sc0 = scenarios[0]
    run_landmark_filter(sc0.sequence.slice(0, 5), sc0.landmarks, LandmarkConfig(), 0)
    cells: list[Cell] = []
    t0 = time.perf_counter()
    for n in args.n:
        for name in names:
            cells.append(run_cell(name, n, all_variants[name], scenarios))
        print(f"# N = {n}: done at {time.perf_counter() - t0:.0f} s", flush=True)
    print()
    for line in tables(cells, names, args.seeds):
        print(line)
    title = (
        f"10 m x 10 m map, {params.n_landmarks} landmarks, range noise "
        f"{params.sigma_range_m * 100:g} cm (range only), {args.steps} steps of "
        f"{params.step_m * 100:g} cm, motion noise alpha = 0.01, 0.001, 0.01, 0.001; "
        f"{args.seeds} seeds, global start"
    )
    plot(cells, names, args.png, title)
    print(f"\n# wrote {args.png}")

    if args.impoverishment_n:
        still = OdometryMotionParams(
            alpha1=0.0, alpha2=0.0, alpha3=0.0, alpha4=0.0, update_min_d_m=0.0,
            update_min_a_rad=0.0,
        )  # fmt: skip
        print("\nImpoverishment: the filter moves every particle by exactly the command.\n")
        print(f"| N | motion noise in the filter | {' | '.join(names)} |")
        print("|---:|---|" + "---:|" * len(names))
        for n in args.impoverishment_n:
            for label, motion in (("matched", None), ("none", still)):
                row = []
                for name in names:
                    cfg = all_variants[name]
                    if motion is not None:
                        cfg = dataclasses.replace(cfg, motion=motion)
                    c = run_cell(name, n, cfg, scenarios)
                    row.append(f"{cm(c.median_m)} ({int(c.ok.sum())}/{args.seeds})")
                print(f"| {n:,} | {label} | " + " | ".join(row) + " |", flush=True)
    C.footer()


if __name__ == "__main__":
    main()
