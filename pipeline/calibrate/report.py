"""The texts of a calibration: the before/after table, the summary, the config's title."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from mcl.calibration.beam_mixture import BeamIntrinsics
from mcl.calibration.slices import ModelSlice, model_slice
from mcl.config import FilterConfig
from pipeline.calibrate.readings import BeamReadings
from recordings.calibration import CalibrationView

if TYPE_CHECKING:
    from pipeline.calibrate.command import CalibrationOutcome

__all__ = [
    "DEFAULT_Z_STARS_M",
    "ParamRow",
    "config_text",
    "model_slices",
    "outcome_view",
    "parameter_rows",
    "parameter_table",
    "summary_markdown",
    "summary_text",
]

DEFAULT_Z_STARS_M = (1.0, 2.0, 5.0, 10.0, 20.0, 40.0)
GRID_STEP_M = 0.01  # the z grid of the drawn and recorded densities


@dataclass(frozen=True)
class ParamRow:
    """One learned parameter before and after: name, unit, textbook name, values (SI)."""

    section: str
    name: str
    unit: str
    textbook: str
    before: float
    after: float


def parameter_rows(before: FilterConfig, after: FilterConfig) -> list[ParamRow]:
    """Return the learned parameters before and after (weights normalized)."""
    b = BeamIntrinsics.from_beam_params(before.beam)
    a = BeamIntrinsics.from_beam_params(after.beam)
    rows = [
        ParamRow("beam", "z_hit", "", "z_hit", b.z_hit, a.z_hit),
        ParamRow("beam", "z_short", "", "z_short", b.z_short, a.z_short),
        ParamRow("beam", "z_max", "", "z_max", b.z_max, a.z_max),
        ParamRow("beam", "z_rand", "", "z_rand", b.z_rand, a.z_rand),
        ParamRow("beam", "sigma_hit_m", "m", "sigma_hit", b.sigma_hit_m, a.sigma_hit_m),
        ParamRow(
            "beam", "lambda_short_per_m", "1/m", "lambda_short", b.lambda_short_per_m,
            a.lambda_short_per_m,
        ),
    ]  # fmt: skip
    units = {"alpha1": "rad²/rad²", "alpha2": "rad²/m²", "alpha3": "m²/m²", "alpha4": "m²/rad²"}
    for name, unit in units.items():
        rows.append(
            ParamRow(
                "motion",
                name,
                unit,
                name,
                getattr(before.motion, name),
                getattr(after.motion, name),
            )
        )
    return rows


def parameter_table(before: FilterConfig, after: FilterConfig) -> str:
    """Return a text table of the learned parameters, before and after (columns aligned)."""
    rows = parameter_rows(before, after)
    labels = [f"[{r.section}] {r.name}" + (f" ({r.unit})" if r.unit else "") for r in rows]
    width = max(len("parameter"), *(len(label) for label in labels))
    lines = [f"{'parameter':<{width}}  {'before':>12}  {'after':>12}"]
    for label, r in zip(labels, rows, strict=True):
        lines.append(f"{label:<{width}}  {r.before:>12.5g}  {r.after:>12.5g}")
    return "\n".join(lines)


def config_text(outcome: CalibrationOutcome) -> str:
    """Return the TOML text of the calibrated config, with a title naming its provenance."""
    from pipeline.config import render_config

    cal = outcome.calibration
    title = (
        f"Calibrated by `mcl calibrate` from {outcome.log_name} ({outcome.trajectory.source}; "
        f"{len(cal.readings):,} readings from {cal.n_scans_used:,} scans): [beam] z_hit, z_short, "
        "z_max, z_rand, sigma_hit_m, lambda_short_per_m by EM (Thrun et al. 2005, Table 6.2)"
        + (
            ", [motion] alpha1..alpha4 by maximum likelihood of the odometry residuals"
            if cal.motion_applied
            else ""
        )
        + "; every other value is the base configuration's."
    )
    return render_config(cal.after, title=title)


def summary_text(outcome: CalibrationOutcome) -> str:
    """Return the human report printed by ``mcl calibrate``: data, fit, before/after table."""
    cal = outcome.calibration
    em = cal.beam
    t = outcome.trajectory
    lines = [f"{outcome.log_name}: poses from {t.source}"]
    if t.seed is not None:
        med = t.scan_agreement_median
        verdict = "localized" if t.localized else "did NOT localize"
        agreement = f"{med:.3f}" if med is not None and math.isfinite(med) else "-"
        lines[-1] += (
            f" (seed {t.seed}, converged at scan {t.converged_index}, {verdict}, median scan "
            f"agreement {agreement})"
        )
    lines.append(
        f"data: {len(cal.readings):,} readings from {cal.n_scans_used:,} scans "
        f"({em.n_max_readings:,} at max range, {cal.readings.n_dropped:,} dropped: laser pose "
        f"inside an obstacle); EM: {em.iterations} iterations, "
        f"{'converged' if em.converged else 'NOT converged'}, log-likelihood per reading "
        f"{em.log_likelihood[0] / em.n_measurements:.4f} -> {em.mean_log_likelihood:.4f}"
    )
    if cal.motion is not None:
        m = cal.motion
        extra = ""
        if m.floor_rot_rad2 or m.floor_trans_m2:
            extra = (
                f", trajectory noise floor {math.sqrt(m.floor_rot_rad2):.4g} rad, "
                f"{math.sqrt(m.floor_trans_m2):.4g} m"
            )
        written = (
            "written" if cal.motion_applied
            else "not written: the config keeps the base alphas (--apply-motion writes them)"
        )  # fmt: skip
        lines.append(f"motion: {m.n_segments} update segments{extra}; fitted alphas {written}")
    else:
        lines.append("motion: not fitted")
    lines.append(parameter_table(cal.before, cal.learned))
    lines += [f"warning: {w}" for w in outcome.warnings]
    for name, path in outcome.outputs.items():
        lines.append(f"wrote {name}: {path}")
    return "\n".join(lines)


def model_slices(
    params: BeamIntrinsics, readings: BeamReadings | None, z_stars_m: tuple[float, ...],
    range_max_m: float | None = None,
) -> list[ModelSlice]:  # fmt: skip
    """Return p(z | z*) of ``params`` for each z* with the readings near it (none: the model)."""
    zmax = readings.range_max_m if readings is not None else range_max_m
    if zmax is None:
        raise ValueError("range_max_m is needed without readings")
    grid = np.arange(0.0, zmax, GRID_STEP_M)
    return [
        model_slice(
            params,
            zmax,
            z,
            grid,
            readings.z_m if readings is not None else None,
            readings.zstar_m if readings is not None else None,
            max_average=100,
        )
        for z in z_stars_m
    ]


def outcome_view(outcome: CalibrationOutcome, z_stars_m: tuple[float, ...]) -> CalibrationView:
    """Return what the calibration recording shows for an outcome."""
    cal = outcome.calibration
    before = BeamIntrinsics.from_beam_params(cal.before.beam)
    return CalibrationView(
        title=f"mcl calibrate {outcome.log_name}",
        learned=model_slices(cal.beam.params, cal.readings, z_stars_m),
        before=model_slices(before, cal.readings, z_stars_m),
        log_likelihood_per_reading=cal.beam.log_likelihood / max(cal.beam.n_measurements, 1),
        markdown=summary_markdown(outcome),
    )


def summary_markdown(outcome: CalibrationOutcome) -> str:
    """Return the calibration summary as markdown (the recording's text panel)."""
    cal = outcome.calibration
    lines = [
        f"# Calibration of {outcome.log_name}",
        "",
        f"Poses: {outcome.trajectory.source}. Data: {len(cal.readings):,} readings from "
        f"{cal.n_scans_used:,} scans ({cal.beam.n_max_readings:,} at max range). EM: "
        f"{cal.beam.iterations} iterations (Thrun et al. 2005, Table 6.2).",
        "",
        "| parameter | unit | before | after |",
        "| --- | --- | ---: | ---: |",
    ]
    for r in parameter_rows(cal.before, cal.learned):
        lines.append(f"| [{r.section}] {r.name} | {r.unit} | {r.before:.5g} | {r.after:.5g} |")
    return "\n".join(lines) + "\n"
