"""Calibration (``mcl calibrate``): EM speed, learned parameters, simulated truth, comparison.

Run from the repository root, e.g. ``.venv/bin/python benchmarks/bench_calibrate.py --real``.

Modes (any combination; none given: ``--speed``):

- ``--speed``: EM (Thrun Table 6.2) on synthetic readings drawn from a known mixture:
  iterations, seconds, readings per second, and the recovered parameters.
- ``--simulated``: ``mcl simulate`` writes Wean logs with known beam-model noise and their
  ground truth; ``mcl calibrate LOG --trajectory TRUTH`` learns the model back. Prints learned
  vs true parameters and whether sigma_hit and the four mixture weights are within 20%.
  The simulator's noise maps onto the beam mixture as: z_hit = 1 - p_short - p_max - p_rand,
  z_short = p_short (its short readings are the same exponential truncated to [0, z*]),
  z_max = p_max, z_rand = p_rand (uniform on [0, range_max)), sigma_hit = its Gaussian's std,
  lambda_short = its rate. Differences that are not in the mixture: the simulator *clips* a
  hit outside [0, range_max] onto the ends instead of renormalizing the Gaussian (only z*
  within a few sigma of 0 or range_max is affected, and a hit at z* = range_max becomes a max
  reading), and it rounds every reading to 1 cm (variance + (0.01 m)^2 / 12, i.e. sigma
  0.1 m -> 0.10004 m). Its odometry noise (random walk per sqrt(metre), per-log scale and
  heading drift) is not the rot1-trans-rot2 model, so the fitted alphas are printed next to
  the simulator's parameters without a pass/fail.
- ``--real``: for each bundled log, ``mcl calibrate LOG`` from a defaults run (seeds from
  ``--calib-seed``, ``--tries`` of them until one localizes); prints the learned parameters per
  log and writes each config to ``--out``/LOG.toml.
- ``--compare``: for each log, ``mcl run`` over ``--seeds`` seeds with the shipped defaults and
  with the calibrated config (``--out``/LOG.toml, calibrated first if missing); prints the
  success rate (``localized``: converged and median scan agreement over the last 80% >= 0.85)
  and the median over seeds of that scan agreement; ``--beam-only`` adds the calibrated beam
  model with the default alphas. The issue's comparison is 20 seeds on all five logs
  (``--compare --seeds 20``): 200 runs (300 with ``--beam-only``), about an hour on 2 quiet
  cores (robotdata2 alone has 2251 scans).

Calibration and evaluation use different seeds (``--calib-seed``, default 1000, vs 0..N-1).
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import _common  # noqa: F401  (puts the repository root on sys.path)
import numpy as np
from _common import footer, header, print_table, set_layer

LOGS = ("robotdata1", "robotdata2", "robotdata3", "robotdata4", "robotdata5")


# ---------------------------------------------------------------------------------------------
# --speed
# ---------------------------------------------------------------------------------------------


def speed(n: int, repeat: int) -> None:
    """Time EM on synthetic readings (range_max 81.83 m, z* uniform in [0.3, 30] m)."""
    from mcl.calibration.beam_em import fit_beam_model
    from mcl.calibration.beam_mixture import BeamIntrinsics, sample_beam_model

    true = BeamIntrinsics(0.75, 0.1, 0.03, 0.12, 0.2, 0.3)
    zmax = 81.83
    rng = np.random.Generator(np.random.PCG64(0))
    zs = rng.uniform(0.3, 30.0, n)
    z = sample_beam_model(zs, true, zmax, rng)
    fit_beam_model(z[:1000], zs[:1000], zmax)  # compile / load the Numba cache
    best = math.inf
    fit = None
    for _ in range(max(repeat, 1)):
        t0 = time.perf_counter()
        fit = fit_beam_model(z, zs, zmax)
        best = min(best, time.perf_counter() - t0)
    assert fit is not None
    p = fit.params
    print(f"## EM on {n} synthetic readings (best of {repeat})")
    print_table(
        ["readings", "iterations", "seconds", "readings x iterations / s"],
        [[n, fit.iterations, f"{best:.3f}", f"{n * fit.iterations / best / 1e6:.1f} M"]],
    )
    rows = []
    for name, t, g in zip(
        ["z_hit", "z_short", "z_max", "z_rand", "sigma_hit_m", "lambda_short_per_m"],
        [*true.weights(), true.sigma_hit_m, true.lambda_short_per_m],
        [*p.weights(), p.sigma_hit_m, p.lambda_short_per_m],
        strict=True,
    ):
        rows.append([name, f"{t:.4g}", f"{g:.4g}", f"{100 * (g - t) / t:+.1f}%"])
    print_table(["parameter", "true", "learned", "error"], rows)
    print()


# ---------------------------------------------------------------------------------------------
# --simulated
# ---------------------------------------------------------------------------------------------


@dataclasses.dataclass(frozen=True)
class SimVariant:
    """One simulated laser: hit std (m), short / max / rand probabilities."""

    sigma_m: float
    p_short: float
    p_max: float
    p_rand: float


SIM_VARIANTS = (
    SimVariant(0.10, 0.05, 0.02, 0.02),  # the simulator's defaults
    SimVariant(0.30, 0.10, 0.05, 0.08),  # a noisier laser
)


def _mcl(*args: str) -> str:
    """Run ``python -m pipeline ARGS`` from the repository root; return its stdout."""
    repo = Path(__file__).resolve().parents[1]
    env = dict(os.environ, PYTHONPATH=str(repo))
    env.setdefault("NUMBA_THREADING_LAYER", "workqueue")
    done = subprocess.run(
        [sys.executable, "-m", "pipeline", *args], cwd=repo, env=env, capture_output=True,
        text=True, check=False,
    )  # fmt: skip
    if done.returncode != 0:
        raise SystemExit(f"mcl {' '.join(args)} failed:\n{done.stderr}")
    return done.stdout


def simulated(duration_s: float, seed: int, beam_step: int) -> bool:
    """Simulate, calibrate against the truth, print learned vs true; return all within 20%."""
    from mcl.sim.laser import LaserParams
    from mcl.sim.odometry import OdometryParams
    from pipeline.calibrate.command import CalibrateOptions, calibrate

    lam = LaserParams().lambda_short_per_m
    all_ok = True
    for v in SIM_VARIANTS:
        with tempfile.TemporaryDirectory() as tmp:
            log = Path(tmp) / "sim.log"
            truth = Path(tmp) / "sim.tum"
            t0 = time.perf_counter()
            line = _mcl(
                "simulate", "-o", str(log), "--truth", str(truth), "--seed", str(seed),
                "--duration", f"{duration_s:g}", "--noise-sigma-m", f"{v.sigma_m:g}",
                "--short-prob", f"{v.p_short:g}", "--max-prob", f"{v.p_max:g}",
                "--rand-prob", f"{v.p_rand:g}", "--no-progress",
            ).strip()  # fmt: skip
            t_sim = time.perf_counter() - t0
            t0 = time.perf_counter()
            out = calibrate(
                CalibrateOptions(
                    input=str(log), trajectory=truth, beam_step=beam_step, fit_motion=True
                )
            )
            t_cal = time.perf_counter() - t0
        cal = out.calibration
        p = cal.beam.params
        true_w = (1.0 - v.p_short - v.p_max - v.p_rand, v.p_short, v.p_max, v.p_rand)
        print(f"## simulated: {line.split(' -> ')[0]}")
        print(
            f"# {len(cal.readings)} readings of {cal.n_scans_used} scans, EM "
            f"{cal.beam.iterations} iterations; simulate {t_sim:.1f} s, calibrate {t_cal:.1f} s"
        )
        rows = []
        names = ["z_hit", "z_short", "z_max", "z_rand", "sigma_hit_m", "lambda_short_per_m"]
        trues = [*true_w, v.sigma_m, lam]
        learned = [*p.weights(), p.sigma_hit_m, p.lambda_short_per_m]
        for k, (name, t, g) in enumerate(zip(names, trues, learned, strict=True)):
            err = (g - t) / t
            checked = k < 5  # sigma_hit and the weights: the 20% criterion
            ok = abs(err) <= 0.2
            all_ok &= ok or not checked
            rows.append([name, f"{t:.4g}", f"{g:.4g}", f"{100 * err:+.1f}%",
                         ("ok" if ok else "FAIL") if checked else "(not required)"])  # fmt: skip
        print_table(["parameter", "simulator", "learned", "error", "within 20%"], rows)
        if cal.motion is not None:
            o = OdometryParams()
            a = cal.motion.params
            print(
                f"# alphas learned: {a.alpha1:.3g} {a.alpha2:.3g} {a.alpha3:.3g} {a.alpha4:.3g} "
                f"({cal.motion.n_segments} segments); simulator odometry: trans "
                f"{o.sigma_trans_m_per_sqrt_m:g} m/sqrt(m), rot {o.sigma_rot_rad_per_sqrt_rad:g} "
                f"rad/sqrt(rad) + {o.sigma_rot_rad_per_sqrt_m:g} rad/sqrt(m), scale sd "
                f"{o.scale_error_sd:g}, heading bias sd {o.heading_bias_sd_rad_per_m:g} rad/m "
                "(another model: no pass/fail)"
            )
        print()
    print(f"# simulated: sigma_hit and mixture weights within 20%: {'yes' if all_ok else 'NO'}")
    return all_ok


# ---------------------------------------------------------------------------------------------
# --real and --compare
# ---------------------------------------------------------------------------------------------


def calibrate_log(log: str, out_dir: Path, calib_seed: int, tries: int, beam_step: int) -> object:
    """Calibrate a bundled log from a defaults run; write ``out_dir/LOG.toml``."""
    from pipeline.calibrate.command import CalibrateOptions, calibrate

    return calibrate(
        CalibrateOptions(
            input=log, output=out_dir / f"{log}.toml", seed=calib_seed, tries=tries,
            beam_step=beam_step,
        )
    )  # fmt: skip


def real(logs: list[str], out_dir: Path, calib_seed: int, tries: int, beam_step: int) -> None:
    """Print the learned parameters per log (and write the configs)."""
    from pipeline.calibrate.command import CalibrationOutcome

    rows = []
    for log in logs:
        t0 = time.perf_counter()
        out = calibrate_log(log, out_dir, calib_seed, tries, beam_step)
        assert isinstance(out, CalibrationOutcome)
        dt = time.perf_counter() - t0
        cal = out.calibration
        p = cal.beam.params
        m = cal.learned.motion
        t = out.trajectory
        rows.append([
            log, f"{t.seed}{'' if t.localized else ' (not localized)'}", t.converged_index,
            len(cal.readings), f"{p.z_hit:.3f}", f"{p.z_short:.3f}", f"{p.z_max:.4f}",
            f"{p.z_rand:.3f}", f"{p.sigma_hit_m:.3f}", f"{p.lambda_short_per_m:.3f}",
            f"{m.alpha1:.3g}", f"{m.alpha2:.3g}", f"{m.alpha3:.3g}", f"{m.alpha4:.3g}",
            cal.beam.iterations, f"{dt:.1f}",
        ])  # fmt: skip
        for w in out.warnings:
            print(f"# {log}: warning: {w}")
    print("## learned parameters per log (mcl calibrate LOG: defaults run, then EM)")
    print_table(
        ["log", "seed", "conv. scan", "readings", "z_hit", "z_short", "z_max", "z_rand",
         "sigma_hit_m", "lambda_1/m", "alpha1", "alpha2", "alpha3", "alpha4", "EM it.", "s"],
        rows,
    )  # fmt: skip
    print(f"# configs written to {out_dir}/")
    print()


def compare(
    logs: list[str], seeds: int, out_dir: Path, calib_seed: int, tries: int, beam_step: int,
    beam_only: bool,
) -> None:  # fmt: skip
    """Run defaults vs calibrated config over seeds; print success rates and agreement.

    With ``beam_only`` a third config, the calibrated beam model with the default alphas,
    separates the effect of the sensor model from that of the motion model.
    """
    from mcl.config import FilterConfig
    from pipeline.config import load_config
    from pipeline.run import RunOptions, run

    rows = []
    for log in logs:
        cfg_path = out_dir / f"{log}.toml"
        if not cfg_path.is_file():
            calibrate_log(log, out_dir, calib_seed, tries, beam_step)
        calibrated = load_config(cfg_path)
        configs: dict[str, FilterConfig | None] = {"defaults": None, "calibrated": calibrated}
        if beam_only:
            configs["beam only"] = dataclasses.replace(calibrated, motion=FilterConfig().motion)
        stats: dict[str, tuple[int, list[float], float]] = {}
        for name, cfg in configs.items():
            ok = 0
            med: list[float] = []
            t0 = time.perf_counter()
            for seed in range(seeds):
                s = run(RunOptions(input=log, record=False, seed=seed, config=cfg)).summary
                ok += bool(s["localized"])
                m = s["scan_agreement_median_last80"]
                med.append(float(m) if m is not None else float("nan"))
            stats[name] = (ok, med, time.perf_counter() - t0)
        for name, (ok, med, sec) in stats.items():
            rows.append([log, name, f"{ok}/{seeds}", f"{statistics.median(med):.3f}",
                         f"{min(med):.3f}", f"{sec:.0f}"])  # fmt: skip
        print("# " + log + ": " + ", ".join(f"{k} {v[0]}/{seeds}" for k, v in stats.items()),
              flush=True)  # fmt: skip
    print(f"## defaults vs calibrated config, {seeds} seeds per log (seeds 0..{seeds - 1})")
    print_table(
        ["log", "config", "localized", "median scan agreement (median over seeds)", "worst",
         "s"],
        rows,
    )  # fmt: skip
    print()


def main() -> None:
    """Parse the modes and print their tables."""
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("--speed", action="store_true", help="EM speed on synthetic readings")
    ap.add_argument("--simulated", action="store_true", help="learned vs simulator parameters")
    ap.add_argument("--real", action="store_true", help="learned parameters per bundled log")
    ap.add_argument("--compare", action="store_true", help="defaults vs calibrated over seeds")
    ap.add_argument(
        "--beam-only", action="store_true",
        help="--compare: also the calibrated beam model with the default alphas (the same "
        "as 'calibrated' unless the configs were written with mcl calibrate --apply-motion)",
    )  # fmt: skip
    ap.add_argument("--logs", nargs="+", default=list(LOGS))
    ap.add_argument("--seeds", type=int, default=20, help="--compare: seeds per log and config")
    ap.add_argument("--out", type=Path, default=Path("runs/calibration"),
                    help="folder of the calibrated configs (LOG.toml)")  # fmt: skip
    ap.add_argument("--calib-seed", type=int, default=1000, help="first seed of the defaults run")
    ap.add_argument("--tries", type=int, default=5, help="seeds tried until a run localizes")
    ap.add_argument("--beam-step", type=int, default=2)
    ap.add_argument("--readings", type=int, default=200_000, help="--speed: synthetic readings")
    ap.add_argument("--repeat", type=int, default=2, help="--speed: best of N")
    ap.add_argument("--duration", type=float, default=120.0, help="--simulated: log length (s)")
    ap.add_argument("--sim-seed", type=int, default=0, help="--simulated: simulator seed")
    args = ap.parse_args()
    set_layer(os.environ.get("NUMBA_THREADING_LAYER", "workqueue"))  # as the mcl CLI
    if not (args.speed or args.simulated or args.real or args.compare):
        args.speed = True
    header("mcl calibrate: EM (Thrun Table 6.2) and odometry alphas")
    print("# timings on a shared machine are noisy")
    ok = True
    if args.speed:
        speed(args.readings, args.repeat)
    if args.simulated:
        ok = simulated(args.duration, args.sim_seed, args.beam_step)
    if args.real:
        real(args.logs, args.out, args.calib_seed, args.tries, args.beam_step)
    if args.compare:
        compare(args.logs, args.seeds, args.out, args.calib_seed, args.tries, args.beam_step,
                args.beam_only)  # fmt: skip
    footer()
    if not ok:
        sys.exit(1)


if __name__ == "__main__":
    main()
