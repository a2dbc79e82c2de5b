"""The "Run" panel of a recording and the verdict's moments (convergence, jumps, take-overs).

The panel is one compact markdown page readable without scrolling in a 1600 x 1000 window:
the verdict in one line, then a two-by-two table of the key results and the key settings. The
whole configuration goes to its own "Parameters" page.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import PurePath
from typing import Any

import numpy as np

from mcl.run import RunResult

__all__ = ["Moment", "moments", "run_panel", "settings_markdown"]

JUMP_M = 0.5  # the verdict's jump threshold (pipeline.summary.LOCALIZED_MAX_JUMP_M)
_SETTING_WORDS = ("ray caster", "sensor model", "resampler", "particles (initial)")
# Shown in the title and verdict lines instead of the table.
_IN_HEADER = ("scans", "converged at scan", "converged at t (s)", "localized",
              "mean compute per scan (ms)")  # fmt: skip
_SHORTER = {"augmented MCL: ": "", "scans with a challenger": "scans with challenger",
            "challenger took over at t (s)": "take-over at t (s)",
            "median scan agreement (last 80%)": "median agreement, last 80%",
            "particles (min / mean / max)": "particles min/mean/max",
            "mean compute per scan (ms)": "compute per scan (ms)"}  # fmt: skip


@dataclass(frozen=True)
class Moment:
    """One moment of the verdict: scan index, kind ("converged", "jump", "take-over"), text."""

    index: int
    kind: str
    text: str


def moments(result: RunResult) -> list[Moment]:
    """Return the run's moments in time order: convergence, estimate jumps, take-overs."""
    out: list[Moment] = []
    t0 = int(result.t_ns[0]) if len(result.t_ns) else 0
    ci = result.converged_index
    if ci >= 0:
        t = (int(result.t_ns[ci]) - t0) / 1e9
        out.append(Moment(ci, "converged", f"converged at scan {ci} (t = {t:.1f} s), to the end"))
    start = max(ci + 1, 1) if ci >= 0 else 1
    jumps = result.odometry_jump_m
    for i in np.flatnonzero(jumps[start:] > JUMP_M) + start:
        out.append(Moment(int(i), "jump", f"estimate jumped {jumps[i]:.2f} m beyond odometry"))
    rs = result.recovery
    if rs is not None:
        for i in np.flatnonzero(rs.switched):
            out.append(Moment(int(i), "take-over", "the challenger took over the tracked cloud"))
    return sorted(out, key=lambda m: m.index)


def _fmt(value: Any) -> str:
    if isinstance(value, bool):
        return "yes" if value else "no"
    if isinstance(value, float):
        return f"{value:.3g}" if abs(value) < 1000 else f"{value:.0f}"
    return str(value)


def run_panel(
    title: str, source: str, seed: int, results: Mapping[str, Any], settings: Mapping[str, Any],
    found: list[Moment],
) -> str:  # fmt: skip
    """Return the panel's markdown: title, verdict line, key results beside key settings."""
    res = dict(results)
    sets = dict(settings)
    for key in list(res):
        if any(w in key for w in _SETTING_WORDS):
            sets.setdefault(key, res.pop(key))
    localized = res.get("localized")
    scans = res.get("scans")
    for key in _IN_HEADER:
        res.pop(key, None)
    for key in list(res):
        short = key
        for long_text, short_text in _SHORTER.items():
            short = short.replace(long_text, short_text)
        res[short] = res.pop(key)
    verdict = {True: "**LOCALIZED**", False: "**NOT LOCALIZED**"}.get(bool(localized), "")
    verdict = verdict if localized is not None else "no verdict"
    n_jumps = sum(m.kind == "jump" for m in found)
    n_take = sum(m.kind == "take-over" for m in found)
    conv = next((m for m in found if m.kind == "converged"), None)
    conv_text = conv.text.split("(t = ")[1].split(")")[0] if conv else "never"
    lines = [
        f"**{title}** · seed {seed} · {scans} scans · `{PurePath(source).name}`",
        "",
        f"{verdict} · converged at {conv_text} · {n_jumps} jumps · {n_take} take-overs",
        "",
        "| result | value | setting | value |",
        "|:--|--:|:--|:--|",
    ]
    left = [(k, _fmt(v)) for k, v in res.items()]
    right = [(k, _fmt(v)) for k, v in sets.items()]
    for i in range(max(len(left), len(right))):
        a = left[i] if i < len(left) else ("", "")
        b = right[i] if i < len(right) else ("", "")
        lines.append(f"| {a[0]} | {a[1]} | {b[0]} | {b[1]} |")
    return "\n".join(lines) + "\n"


def settings_markdown(config_toml: str, beam_counts: Mapping[str, int]) -> str:
    """Return the "Parameters" page: the beam classes' totals and the whole configuration."""
    total = max(sum(beam_counts.values()), 1)
    lines = ["| beams (from the estimate) | count | share |", "|:--|--:|--:|"]
    lines += [f"| {k} | {n} | {n / total:.3f} |" for k, n in beam_counts.items()]
    lines += ["", "```toml", config_toml.rstrip(), "```", ""]
    return "\n".join(lines)
