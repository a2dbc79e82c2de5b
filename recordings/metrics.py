"""The run recording's time series: health signals, augmented MCL's, the verdict's moments.

``metrics/<key>`` series (styles static, one value per step where finite): scan agreement,
ESS share (ESS over the count the update weighed), particle, challenger and injected counts
in thousands, position spread, compute time, augmented MCL's weights and challenger score;
``metrics/moments/<kind>``: a marker at each moment of the verdict (convergence, jumps,
take-overs) in the health plot; ``moments``: the same as a text log.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np

from mcl.run import RunResult
from mcl.types import F64
from recordings import style
from recordings.panel import moments

__all__ = ["log_metrics"]

STEP = "step"  # the timelines of recordings.rerun_recording (which imports this module)
SCAN_TIME = "scan_time"
_MOMENT_Y = {"converged": 1.08, "jump": 1.08, "take-over": 1.04}
_MOMENT_MARKER: dict[str, Any] = {"converged": "Diamond", "jump": "Cross", "take-over": "Up"}

_SERIES: dict[str, tuple[str, tuple[int, int, int]]] = {
    "scan_agreement": ("scan agreement", (20, 170, 60)),
    "ess_share": ("ESS / particles", (230, 120, 20)),
    "n_particles": ("particles", (90, 90, 90)),
    "challenger": ("challenger poses", style.CHALLENGER),
    "injected": ("injected", style.INJECTED),
    "spread_m": ("position spread (m)", (60, 120, 220)),
    "compute_ms": ("compute (ms)", (170, 70, 170)),
    "kept_hypotheses": ("kept hypotheses", (150, 90, 220)),
    "w_slow": ("log w_slow", (90, 90, 200)),
    "w_fast": ("log w_fast", (240, 90, 90)),
    "challenger_score": ("challenger score", style.CHALLENGER),
}


def log_metrics(
    rec: Any, result: RunResult, time_columns: Callable[..., list[Any]], epoch_ns: int
) -> None:
    """Log the time series (styles static, values per step) and the verdict's moments."""
    import rerun as rr

    for key, (name, color) in _SERIES.items():
        rec.log(
            f"metrics/{key}", rr.SeriesLines(names=name, colors=[color], widths=1.5), static=True
        )
    s = len(result.t_ns)
    steps = np.arange(s, dtype=np.int64)
    n = result.n_particles.astype(np.float64)
    weighted = np.concatenate([n[:1], n[:-1]])  # the update weighs the previous step's set
    with np.errstate(invalid="ignore", divide="ignore"):
        share = result.ess / np.maximum(weighted, 1.0)
    values: dict[str, F64] = {
        "scan_agreement": result.scan_agreement,
        "ess_share": share,
        "n_particles": n / 1e3,
        "spread_m": result.spread_m,
        "compute_ms": result.compute_ms,
    }
    rs = result.recovery
    if rs is not None:
        values["injected"] = rs.n_injected.astype(np.float64) / 1e3
        values["kept_hypotheses"] = rs.n_kept.astype(np.float64)
        values["w_slow"] = rs.log_w_slow
        values["w_fast"] = rs.log_w_fast
        values["challenger"] = rs.n_challenger.astype(np.float64) / 1e3
        values["challenger_score"] = rs.challenger_score
    for key, v in values.items():
        ok = np.isfinite(v)
        if ok.any():
            rec.send_columns(
                f"metrics/{key}",
                indexes=time_columns(result.t_ns[ok], steps[ok]),
                columns=rr.Scalars.columns(scalars=v[ok]),
            )
    found = moments(result)
    for kind, color in style.MOMENT_COLORS.items():
        idx = np.array([m.index for m in found if m.kind == kind], dtype=np.int64)
        entity = f"metrics/moments/{kind}"
        rec.log(
            entity,
            rr.SeriesPoints(names=kind, colors=[color], markers=_MOMENT_MARKER[kind],
                            marker_sizes=6.0),
            static=True,
        )  # fmt: skip
        if idx.size:
            rec.send_columns(
                entity,
                indexes=time_columns(result.t_ns[idx], idx),
                columns=rr.Scalars.columns(scalars=np.full(idx.size, _MOMENT_Y[kind])),
            )
    for m in found:
        rec.set_time(STEP, sequence=m.index)
        t = int(result.t_ns[m.index])
        if t > epoch_ns:
            rec.set_time(SCAN_TIME, timestamp=np.datetime64(t, "ns"))
        else:
            rec.set_time(SCAN_TIME, duration=np.timedelta64(t, "ns"))
        level = "WARN" if m.kind == "jump" else "INFO"
        rec.log("moments", rr.TextLog(m.text, level=level, color=style.MOMENT_COLORS[m.kind]))
    rec.reset_time()
