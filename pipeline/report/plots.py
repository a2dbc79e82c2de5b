"""PNG plots of a results folder (matplotlib, no pyplot state; files written atomically)."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from converters.atomic import atomic_path
from mcl.types import OccupancyGrid
from pipeline.report.runs import RunRow, load_trajectory

__all__ = ["plot_convergence", "plot_trajectories"]


def _savefig(fig: Any, path: Path) -> Path:
    with atomic_path(path) as tmp:
        fig.savefig(tmp, format="png", dpi=110)
    return path


def plot_trajectories(
    path: Path, log: str, rows: Sequence[RunRow], grid: OccupancyGrid | None
) -> Path:
    """Plot every seed's trajectory of one log over the map, one panel per config; save PNG.

    Before convergence (or for a run that never converged) a thin line; after it a thick one,
    dashed for a run that did not succeed.
    """
    from matplotlib.figure import Figure

    from recordings.comparison import seed_color
    from recordings.scene import map_image

    configs = sorted({r.config for r in rows})
    tracks = {(r.config, r.seed): load_trajectory(r) for r in rows}
    boxes = [_known_box(grid)] if grid is not None else []
    for tr in tracks.values():
        if tr is not None and tr[0].size:
            xy = tr[1]
            boxes.append((xy[:, 0].min(), xy[:, 1].min(), xy[:, 0].max(), xy[:, 1].max()))
    b = np.asarray(boxes) if boxes else np.array([[0.0, 0.0, 1.0, 1.0]])
    x_lim = (float(b[:, 0].min()) - 2.0, float(b[:, 2].max()) + 2.0)
    y_lim = (float(b[:, 1].min()) - 2.0, float(b[:, 3].max()) + 2.0)
    aspect = (y_lim[1] - y_lim[0]) / max(x_lim[1] - x_lim[0], 1e-9)
    panel_w = 6.5
    fig = Figure(
        figsize=(panel_w * len(configs), min(max(panel_w * aspect, 2.5), 12.0) + 0.9),
        layout="constrained",
    )
    axes = fig.subplots(1, len(configs), squeeze=False)[0]
    for ax, config in zip(axes, configs, strict=True):
        members = [r for r in rows if r.config == config]
        if grid is not None:
            w, h = grid.size_m
            x0, y0 = grid.origin_x_m, grid.origin_y_m
            ax.imshow(
                map_image(grid), cmap="gray", vmin=0, vmax=255, origin="lower",
                extent=(x0, x0 + w, y0, y0 + h), interpolation="nearest",
            )  # fmt: skip
        for r in members:
            tr = tracks[(r.config, r.seed)]
            if tr is None or tr[0].size == 0:
                continue
            xy = tr[1][:, :2]
            c = tuple(v / 255 for v in seed_color(r.seed)[:3])
            ci = r.converged_index if r.converged_index >= 0 else xy.shape[0]
            label = f"seed {r.seed}" + ("" if r.success else " (not successful)")
            ax.plot(
                xy[: ci + 1, 0], xy[: ci + 1, 1], color=c, lw=0.6, alpha=0.8,
                label=label if ci >= xy.shape[0] else None,
            )  # fmt: skip
            if ci < xy.shape[0]:
                ax.plot(
                    xy[ci:, 0], xy[ci:, 1], color=c, lw=1.6, ls="-" if r.success else "--",
                    label=label,
                )  # fmt: skip
        n_ok = sum(r.success for r in members)
        ax.set_title(f"{log} / {config}: {n_ok}/{len(members)} succeeded", fontsize=10)
        ax.set_xlabel("x (m)")
        ax.set_ylabel("y (m)")
        ax.set_xlim(*x_lim)
        ax.set_ylim(*y_lim)
        ax.set_aspect("equal")
        if len(members) <= 20 and ax.get_legend_handles_labels()[0]:
            ax.legend(fontsize=6, ncols=2, loc="best")
    return _savefig(fig, path)


def _known_box(grid: OccupancyGrid) -> tuple[float, float, float, float]:
    """Return (x_min, y_min, x_max, y_max) in metres of the map's known cells (all if none)."""
    ix, iy = np.nonzero(~grid.unknown)
    nx, ny = grid.shape
    if ix.size == 0:
        ix, iy = np.array([0, nx - 1]), np.array([0, ny - 1])
    r = grid.resolution_m
    return (
        grid.origin_x_m + float(ix.min()) * r, grid.origin_y_m + float(iy.min()) * r,
        grid.origin_x_m + float(ix.max() + 1) * r, grid.origin_y_m + float(iy.max() + 1) * r,
    )  # fmt: skip


def plot_convergence(path: Path, rows: Sequence[RunRow]) -> Path:
    """Plot each config's time-to-converge distribution, one panel per log; save PNG."""
    from matplotlib.figure import Figure

    logs = sorted({r.log for r in rows})
    configs = sorted({r.config for r in rows})
    width = max(4.0, 1.6 * len(configs) + 1.5)
    fig = Figure(figsize=(width * len(logs), 4.0), layout="constrained")
    axes = fig.subplots(1, len(logs), squeeze=False)[0]
    rng = np.random.Generator(np.random.PCG64(0))  # jitter only; fixed so the plot is stable
    for ax, log in zip(axes, logs, strict=True):
        data, labels = [], []
        for k, config in enumerate(configs):
            members = [r for r in rows if r.log == log and r.config == config]
            ttc = [r.time_to_converge_s for r in members if r.time_to_converge_s is not None]
            data.append(ttc)
            labels.append(f"{config}\n{len(ttc)}/{len(members)} conv.")
            if ttc:
                x = k + 1 + rng.uniform(-0.12, 0.12, len(ttc))
                ax.scatter(x, ttc, s=10, alpha=0.7, zorder=3)
        if any(data):
            ax.boxplot([d if d else [np.nan] for d in data], widths=0.5, showfliers=False)
        ax.set_xticks(range(1, len(configs) + 1), labels, fontsize=8)
        ax.set_xlim(0.5, len(configs) + 0.5)
        ax.set_title(log, fontsize=10)
        ax.set_ylabel("time to converge (s)")
    return _savefig(fig, path)
