"""The truth-free verdict of a run and its JSON summary and one-line report.

A run localized when the filter is converged from some scan to the end, the median scan
agreement over the last 80% of the scans is at least 0.85, and no estimate jumps more than
0.5 m beyond what the odometry explains over the judged stretch (see ``localization_verdict``).
"""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

if TYPE_CHECKING:
    from mcl.config import FilterConfig
    from mcl.run import RunResult
    from pipeline.inputs import LoadedInput

__all__ = [
    "LOCALIZED_LAST_FRACTION",
    "LOCALIZED_MAX_JUMP_M",
    "LOCALIZED_MIN_AGREEMENT",
    "build_summary",
    "localization_verdict",
    "summary_line",
    "verdict_criteria_text",
]

LOCALIZED_MIN_AGREEMENT = 0.85
LOCALIZED_LAST_FRACTION = 0.8
LOCALIZED_MAX_JUMP_M = 0.5


def verdict_criteria_text() -> str:
    """Return the three conditions of ``localized`` as one sentence fragment."""
    return (
        f"converged from some scan to the end, median scan agreement over the last "
        f"{LOCALIZED_LAST_FRACTION:.0%} of the scans >= {LOCALIZED_MIN_AGREEMENT:g}, and no "
        f"jump of the estimate > {LOCALIZED_MAX_JUMP_M:g} m beyond the odometry over that "
        "stretch (or from the convergence on, if earlier)"
    )


def localization_verdict(result: RunResult) -> dict[str, Any]:
    """Return whether the run localized (truth-free).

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
    loaded: LoadedInput, cfg: FilterConfig, seed: int, result: RunResult, timings: Any,
    outputs: dict[str, Path],
) -> dict[str, Any]:  # fmt: skip
    """Return the JSON-able summary of a run (``timings``: a dataclass of seconds per stage)."""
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
        "warnings": list(loaded.warnings),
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
    """Return "log: S scans, N particles, converged at t=..., ..., wall ... -> outputs"."""
    ci = summary["converged_index"]
    if ci >= 0:
        conv = f"converged at t={summary['converged_t_s']:.1f} s (scan {ci})"
    else:
        conv = "not converged"
    mean = summary["scan_agreement_mean"]
    sec = summary["seconds"]
    outputs: dict[str, str] = summary["outputs"]
    n, lo, hi = summary["n_particles"], summary["n_particles_min"], summary["n_particles_max"]
    count = f"{n} particles"
    if (lo, hi) != (n, n):
        count += f" (adapted {lo}..{hi}, mean {summary['n_particles_mean']:.0f})"
    stages = f"filter {sec['filter_setup'] + sec['filter']:.1f} s"
    if "recording" in outputs:
        stages += f", recording {sec['recording'] + sec['step_hooks']:.1f} s"
    caster = summary.get("ray_caster_used")
    if caster:
        auto = " (auto)" if summary.get("ray_caster") == "auto" else ""
        caster = f"ray caster {caster}{auto}, "
    text = (
        f"{summary['log']}: {summary['n_scans']} scans, {count}, "
        f"{conv}, mean scan agreement {mean if mean is None else f'{mean:.3f}'}, "
        f"{caster or ''}wall time {sec['wall']:.1f} s ({stages})"
    )
    switches = summary.get("challenger_switch_t_s") or []
    if switches:
        at = ", ".join(f"{t:.1f}" for t in switches)
        text += f", relocalized (augmented MCL's challenger took over) at t={at} s"
    if not summary["localized"]:
        text += " [did not localize]"
    if not outputs:
        return text + "; wrote nothing"
    return text + " -> " + ", ".join(f"{kind} {path}" for kind, path in outputs.items())
