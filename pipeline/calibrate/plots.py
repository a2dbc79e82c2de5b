"""PNG plots of a beam-model calibration (matplotlib, no pyplot state; files written atomically).

- :func:`plot_sensor_model`: p(z | z*) for one expected range, as the seed project's figure for
  z* = 40 m, over the histogram of the readings whose expected range is near z* (when given):
  the whole range on a log scale, a zoom on the hit peak, and the four components (hit,
  short, max-range point mass, random) each in its own panel, learned next to the base model.
- :func:`plot_parameters`: the learned parameters next to the base configuration's (mixture
  weights, sigma_hit and lambda_short, odometry alphas) and the EM log-likelihood history.
- :func:`write_calibration_plots`: all of them for a ``pipeline.calibrate`` outcome.
- :func:`plot_config_sensor_model`: ``mcl plot-sensor-model``, p(z | z*) of a config's model.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from converters.atomic import atomic_path
from mcl.calibration.beam_mixture import BeamIntrinsics
from mcl.calibration.slices import ModelSlice
from mcl.config import FilterConfig
from mcl.types import F64
from pipeline.calibrate.report import model_slices, parameter_rows

if TYPE_CHECKING:
    from pipeline.calibrate.command import CalibrationOutcome

__all__ = [
    "calibration_plot_files",
    "plot_config_sensor_model",
    "plot_parameters",
    "plot_sensor_model",
    "write_calibration_plots",
]

_C = {
    "total": "#141414",
    "hit": "#28a046",
    "short": "#ff9600",
    "max": "#3c78e6",
    "rand": "#9650c8",
    "before": "#8c8c8c",
    "hist": "#9ec1f0",
}


def _figure(width_in: float, height_in: float) -> Any:
    """Return a matplotlib Figure with an Agg canvas (no pyplot, no global state)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(width_in, height_in), dpi=100)  # manual layout: constrained is slow
    FigureCanvasAgg(fig)
    return fig


def _save(fig: Any, path: Path) -> Path:
    """Write ``fig`` as PNG to ``path`` atomically; return the path."""
    with atomic_path(path) as tmp:
        fig.savefig(tmp, format="png")
    return path


def _hist(ax: Any, sl: ModelSlice, edges: F64, label: str) -> None:
    """Draw the window's histogram (density, normalized by all its readings) as one step area."""
    ax.stairs(sl.histogram(edges), edges, fill=True, color=_C["hist"], label=label)


def plot_sensor_model(
    learned: ModelSlice, path: Path, *, before: ModelSlice | None = None,
    title: str | None = None, learned_label: str = "learned", before_label: str = "before",
) -> Path:  # fmt: skip
    """Draw p(z | z*) of ``learned`` (and ``before``) over the window's readings; write PNG."""
    sl = learned
    zmax = sl.range_max_m
    z = sl.z_m
    sig = sl.params.sigma_hit_m
    fig = _figure(13.0, 8.5)
    grid = fig.add_gridspec(
        2, 4, height_ratios=[1.35, 1.0], left=0.06, right=0.98, bottom=0.07, top=0.9,
        hspace=0.32, wspace=0.5,
    )  # fmt: skip
    ax_full = fig.add_subplot(grid[0, :2])
    ax_zoom = fig.add_subplot(grid[0, 2:])
    comps = [fig.add_subplot(grid[1, k]) for k in range(4)]
    have_data = sl.n_readings > 0
    n_label = f"measured, {sl.n_readings} readings with |z* - {sl.z_star_m:g}| <= "
    n_label += f"{sl.half_width_m:.2g} m"

    # Whole range, log scale: the short rise near 0, the peak, the random floor, the max mass.
    if have_data:
        _hist(ax_full, sl, np.append(np.arange(0.0, zmax, 0.25), zmax), n_label)
    ax_full.plot(z, sl.total, color=_C["total"], lw=1.6, label=f"{learned_label} p(z | z*)")
    if before is not None:
        ax_full.plot(z, before.total, color=_C["before"], lw=1.2, ls="--",
                     label=f"{before_label} p(z | z*)")  # fmt: skip
    ax_full.vlines([zmax], 0, [sl.max_mass], color=_C["max"], lw=3,
                   label=f"max-range mass {sl.max_mass:.3g}")  # fmt: skip
    if have_data:
        ax_full.plot([zmax], [sl.max_fraction], "o", color=_C["max"], mfc="white",
                     label=f"measured max share {sl.max_fraction:.3g}")  # fmt: skip
    floor = max(float(np.min(sl.total[sl.total > 0])) / 5.0, 1e-6) if np.any(sl.total > 0) else 1e-6
    ax_full.set_yscale("log")
    ax_full.set_ylim(floor, max(float(sl.total.max()) * 2.0, 1.0))
    ax_full.set_xlim(0.0, zmax * 1.02)
    ax_full.set_xlabel("measured range z (m)")
    ax_full.set_ylabel("density (1/m); max-range: probability")
    ax_full.set_title(f"p(z | z*), z* = {sl.z_star_m:g} m (log scale)", y=1.01)
    ax_full.legend(fontsize=8, loc="upper right")  # empty there: the peak is at z*

    # Zoom on the hit peak, linear scale.
    half = max(6.0 * sig, 0.5, 2.0 * sl.half_width_m)
    lo, hi = max(sl.z_star_m - half, 0.0), min(sl.z_star_m + half, zmax)
    sel = (z >= lo) & (z <= hi)
    if have_data:
        width = max(min(sig / 3.0, (hi - lo) / 40.0), 0.01)
        _hist(ax_zoom, sl, np.arange(lo, hi + width, width), "measured")
    ax_zoom.plot(z[sel], sl.total[sel], color=_C["total"], lw=1.8, label=learned_label)
    ax_zoom.plot(z[sel], sl.hit[sel], color=_C["hit"], lw=1.0, ls=":", label="hit part")
    if before is not None:
        ax_zoom.plot(z[sel], before.total[sel], color=_C["before"], lw=1.2, ls="--",
                     label=before_label)  # fmt: skip
    ax_zoom.set_xlim(lo, hi)
    ax_zoom.set_xlabel("measured range z (m)")
    ax_zoom.set_ylabel("density (1/m)")
    ax_zoom.set_title(f"around z* ({learned_label} sigma_hit = {sig:.3g} m)", y=1.01)
    ax_zoom.legend(fontsize=8, loc="upper right")

    # The four components, each alone.
    specs = [("hit", "z_hit p_hit"), ("short", "z_short p_short"), ("max", "z_max (point mass)"),
             ("rand", "z_rand p_rand")]  # fmt: skip
    for ax, (key, label) in zip(comps, specs, strict=True):
        if key == "max":
            names = [learned_label] + ([before_label] if before is not None else [])
            vals = [sl.max_mass] + ([before.max_mass] if before is not None else [])
            colors = [_C["max"]] + ([_C["before"]] if before is not None else [])
            if have_data:
                names.append("measured")
                vals.append(sl.max_fraction)
                colors.append(_C["hist"])
            ax.bar(names, vals, color=colors)
            ax.set_ylabel("probability at z = z_max")
            for k, v in enumerate(vals):
                ax.annotate(f"{v:.3g}", (k, v), ha="center", va="bottom", fontsize=8)
        else:
            ax.plot(z, getattr(sl, key), color=_C[key], lw=1.5, label=learned_label)
            if before is not None:
                ax.plot(z, getattr(before, key), color=_C["before"], lw=1.0, ls="--",
                        label=before_label)  # fmt: skip
            ax.set_xlim(0.0, zmax)
            ax.set_xlabel("z (m)")
            ax.set_ylabel("density (1/m)")
            if key == "hit":
                ax.set_xlim(lo, hi)
            ax.ticklabel_format(axis="y", style="sci", scilimits=(-2, 3))  # short tick labels
            ax.legend(fontsize=7, loc="upper right")
        ax.set_title(label, fontsize=10, y=1.01)
    p = sl.params
    fig.suptitle(
        (title + "\n" if title else "")
        + f"{learned_label}: z_hit {p.z_hit:.3f}, z_short {p.z_short:.3f}, z_max {p.z_max:.3f}, "
        f"z_rand {p.z_rand:.3f}, sigma_hit {p.sigma_hit_m:.3g} m, lambda_short "
        f"{p.lambda_short_per_m:.3g} 1/m (z_max range {zmax:g} m)",
        fontsize=10,
    )
    return _save(fig, Path(path))


def plot_parameters(
    before: FilterConfig, after: FilterConfig, path: Path, *,
    log_likelihood_per_reading: F64 | None = None, title: str | None = None,
) -> Path:  # fmt: skip
    """Draw the learned parameters next to the base ones (and the EM history); write PNG."""
    rows = {r.name: r for r in parameter_rows(before, after)}
    n_panels = 4 if log_likelihood_per_reading is not None else 3
    fig = _figure(4.0 * n_panels, 4.2)
    fig.subplots_adjust(left=0.05, right=0.99, bottom=0.16, top=0.84, wspace=0.3)
    axes = [fig.add_subplot(1, n_panels, k + 1) for k in range(n_panels)]

    def pairs(ax: Any, names: Sequence[str], log: bool = False) -> None:
        x = np.arange(len(names))
        b = [rows[n].before for n in names]
        a = [rows[n].after for n in names]
        ax.bar(x - 0.2, b, 0.4, color=_C["before"], label="before")
        ax.bar(x + 0.2, a, 0.4, color=_C["hit"], label="after")
        ax.set_xticks(x, [f"{n}\n({rows[n].unit})" if rows[n].unit else n for n in names],
                      fontsize=8)  # fmt: skip
        for k in range(len(names)):
            for dx, v in ((-0.2, b[k]), (0.2, a[k])):
                ax.annotate(f"{v:.3g}", (k + dx, v), ha="center", va="bottom", fontsize=7)
        if log:
            ax.set_yscale("log")
        ax.legend(fontsize=8)

    pairs(axes[0], ["z_hit", "z_short", "z_max", "z_rand"])
    axes[0].set_title("beam mixture weights", y=1.01)
    pairs(axes[1], ["sigma_hit_m", "lambda_short_per_m"])
    axes[1].set_title("sigma_hit (m), lambda_short (1/m)", y=1.01)
    alphas = ["alpha1", "alpha2", "alpha3", "alpha4"]
    positive = all(rows[n].before > 0 and rows[n].after > 0 for n in alphas)
    pairs(axes[2], alphas, log=positive)
    axes[2].set_title("odometry alphas (Thrun Table 5.6)", y=1.01)
    if log_likelihood_per_reading is not None:
        ll = np.asarray(log_likelihood_per_reading, dtype=np.float64)
        ok = np.isfinite(ll)
        axes[3].plot(np.flatnonzero(ok), ll[ok], "o-", color=_C["total"], ms=3)
        axes[3].set_xlabel("EM iteration")
        axes[3].set_ylabel("log-likelihood per reading (nats)")
        axes[3].set_title("EM (Thrun Table 6.2)", y=1.01)
    if title:
        fig.suptitle(title, fontsize=10)
    return _save(fig, Path(path))


def calibration_plot_files(z_stars_m: Sequence[float]) -> dict[str, str]:
    """Return output key -> file name of the calibration plots for the given z* (m)."""
    out = {
        f"plot sensor_model_z{float(z):g}m": f"sensor_model_z{float(z):g}m.png" for z in z_stars_m
    }
    out["plot parameters"] = "parameters.png"
    return out


def write_calibration_plots(
    outcome: CalibrationOutcome, paths: Mapping[str, Path], z_stars_m: Sequence[float]
) -> list[tuple[str, Path]]:
    """Write each plot of ``calibration_plot_files`` to ``paths[key]``; return (key, path).

    One ``sensor_model_z<z*>m`` per z* (the learned model beside the base one) and
    ``parameters``; ``paths`` may be temporaries that the caller renames when all are done.
    """
    cal = outcome.calibration
    zs = tuple(float(z) for z in z_stars_m)
    learned = model_slices(cal.beam.params, cal.readings, zs)
    before = model_slices(BeamIntrinsics.from_beam_params(cal.before.beam), cal.readings, zs)
    out: list[tuple[str, Path]] = []
    for z, a, b in zip(zs, learned, before, strict=True):
        key = f"plot sensor_model_z{z:g}m"
        path = plot_sensor_model(
            a,
            Path(paths[key]),
            before=b,
            title=f"{outcome.log_name}: learned beam model",
        )
        out.append((key, path))
    ll = cal.beam.log_likelihood / max(cal.beam.n_measurements, 1)
    path = plot_parameters(
        cal.before,
        cal.learned,
        Path(paths["plot parameters"]),
        log_likelihood_per_reading=ll,
        title=f"{outcome.log_name}: calibrated vs base parameters",
    )
    out.append(("plot parameters", path))
    return out


def plot_config_sensor_model(
    config: Path | None, output: Path, z_star_m: float, range_max_m: float,
    compare_defaults: bool = True,
) -> Path:  # fmt: skip
    """Draw p(z | z*) of a config's beam model (and the defaults', dashed); write PNG."""
    from converters.errors import InputError
    from pipeline.config import load_config

    if not range_max_m > 0:
        raise InputError("--range-max", f"must be > 0, got {range_max_m}")
    if not 0 <= z_star_m <= range_max_m:
        raise InputError("--z-star", f"must be in [0, --range-max], got {z_star_m}")
    cfg = load_config(config)
    params = BeamIntrinsics.from_beam_params(cfg.beam)
    [learned] = model_slices(params, None, (z_star_m,), range_max_m)
    before = None
    if compare_defaults:
        default = BeamIntrinsics.from_beam_params(FilterConfig().beam)
        [before] = model_slices(default, None, (z_star_m,), range_max_m)
    name = str(config) if config is not None else "shipped defaults"
    return plot_sensor_model(
        learned, output, before=before, title=f"beam model of {name}",
        learned_label="config", before_label="defaults",
    )  # fmt: skip
