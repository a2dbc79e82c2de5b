"""PNG plots of a results folder (matplotlib, no pyplot state; files written atomically)."""

from __future__ import annotations

import math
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


_PAD_M = 3.0  # margin around the paths' extent
_JUMP_M = 1.0  # a step longer than this between consecutive scans breaks a drawn path


def _pieces(xy: np.ndarray) -> list[np.ndarray]:
    """Return the runs of a (S, 2) path between jumps (steps longer than ``_JUMP_M``)."""
    if xy.shape[0] < 2:
        return []
    step = np.linalg.norm(np.diff(xy, axis=0), axis=1)
    return [p for p in np.split(xy, np.flatnonzero(step > _JUMP_M) + 1) if p.shape[0] >= 2]


Limits = tuple[tuple[float, float], tuple[float, float]]


def _extent(parts: list[np.ndarray], grid: OccupancyGrid | None) -> Limits:
    """Return the (x, y) limits: the converged paths' extent padded (the known map without)."""
    if parts:
        xy = np.concatenate(parts)
        lo, hi = xy.min(axis=0) - _PAD_M, xy.max(axis=0) + _PAD_M
    elif grid is not None:
        x0, y0, x1, y1 = _known_box(grid)
        lo, hi = np.array([x0, y0]), np.array([x1, y1])
    else:
        lo, hi = np.zeros(2), np.ones(2)
    side = np.maximum(hi - lo, 8.0)  # at least 8 m, so a short path is not magnified absurdly
    mid = 0.5 * (lo + hi)
    return (float(mid[0] - side[0] / 2), float(mid[0] + side[0] / 2)), (
        float(mid[1] - side[1] / 2), float(mid[1] + side[1] / 2))  # fmt: skip


def plot_trajectories(
    path: Path, log: str, rows: Sequence[RunRow], grid: OccupancyGrid | None
) -> Path:
    """Plot every seed's trajectory of one log over the map, one panel per config; save PNG.

    The view is zoomed to the converged paths. Before convergence (or for a run that never
    converged) a thin dotted line, broken where it jumps; after it a solid line, each seed a
    little thinner than the one before so overlapping paths all show, dashed for a run that
    did not succeed. The legend sits below the panels, off the data.
    """
    from matplotlib.figure import Figure
    from matplotlib.lines import Line2D

    from recordings.comparison import seed_color
    from recordings.scene import map_image

    configs = sorted({r.config for r in rows})
    tracks = {(r.config, r.seed): load_trajectory(r) for r in rows}
    late: list[np.ndarray] = []
    for r in rows:
        tr = tracks[(r.config, r.seed)]
        if tr is not None and tr[0].size and r.converged_index >= 0:
            late += _pieces(tr[1][r.converged_index :, :2])
    x_lim, y_lim = _extent(late, grid)
    aspect = (y_lim[1] - y_lim[0]) / max(x_lim[1] - x_lim[0], 1e-9)
    panel_w = 7.0
    n_legend = min(len({r.seed for r in rows}), 20)
    fig = Figure(
        figsize=(panel_w * len(configs), min(max(panel_w * aspect, 3.0), 12.0) + 1.2
                 + 0.25 * math.ceil(n_legend / 5)),
        layout="constrained",
    )  # fmt: skip
    axes = fig.subplots(1, len(configs), squeeze=False)[0]
    handles: dict[str, Any] = {}
    for ax, config in zip(axes, configs, strict=True):
        members = [r for r in rows if r.config == config]
        if grid is not None:
            w, h = grid.size_m
            x0, y0 = grid.origin_x_m, grid.origin_y_m
            ax.imshow(
                map_image(grid), cmap="gray", vmin=0, vmax=255, origin="lower",
                extent=(x0, x0 + w, y0, y0 + h), interpolation="nearest",
            )  # fmt: skip
        for rank, r in enumerate(members):
            tr = tracks[(r.config, r.seed)]
            if tr is None or tr[0].size == 0:
                continue
            xy = tr[1][:, :2]
            red, green, blue = (v / 255 for v in seed_color(r.seed)[:3])
            c = (red, green, blue)
            ci = r.converged_index if r.converged_index >= 0 else xy.shape[0]
            for piece in _pieces(xy[: ci + 1]):
                ax.plot(piece[:, 0], piece[:, 1], color=c, lw=0.7, ls=":", alpha=0.7)
            lw = 1.0 + 1.2 * (len(members) - 1 - rank) / max(len(members) - 1, 1) * 2
            for piece in _pieces(xy[ci:]):
                ax.plot(piece[:, 0], piece[:, 1], color=c, lw=lw, ls="-" if r.success else "--",
                        solid_capstyle="round")  # fmt: skip
            label = f"seed {r.seed}" + ("" if r.success else " (not successful)")
            handles.setdefault(label, Line2D([], [], color=c, lw=2.0,
                                             ls="-" if r.success else "--"))  # fmt: skip
        n_ok = sum(r.success for r in members)
        ax.set_title(f"{log} / {config}: {n_ok}/{len(members)} succeeded", fontsize=11)
        ax.set_xlabel("x (m)")
        ax.set_ylabel("y (m)")
        ax.set_xlim(*x_lim)
        ax.set_ylim(*y_lim)
        ax.set_aspect("equal")
    if handles and len(handles) <= 20:
        handles["before convergence"] = Line2D([], [], color="0.3", lw=0.9, ls=":")
        fig.legend(list(handles.values()), list(handles), loc="outside lower center",
                   ncols=min(len(handles), 5), fontsize=9, frameon=False)  # fmt: skip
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
