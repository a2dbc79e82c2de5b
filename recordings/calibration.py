"""Write a beam-model calibration as a Rerun recording: p(z | z*) curves next to the data.

One timeline, ``range_cm`` (sequence: the measured range z in whole centimetres), on which the
model densities are plotted as series, so that a time-series view draws p(z | z*) against z.
Entities, per expected range z* (``sensor_model/z40m`` for z* = 40 m):

- ``learned/{total,hit,short,rand}``: the learned model's density and its weighted
  components (1/m), averaged over the expected ranges of the window's readings;
- ``before/total``: the base configuration's model on the same readings;
- ``measured``: the histogram of the window's readings below range_max as a density (1/m,
  normalized by all the window's readings), drawn as steps over the same axis;
- ``histogram``: the same histogram as a bar chart (abscissa in metres, static).

The max-range point mass is not a density: its learned and measured shares are on the
``max_range`` page, the before/after parameters in the ``info`` panel.
``em/log_likelihood_per_reading`` is a bar chart of the log-likelihood per reading at the start
and after each EM iteration.
"""

from __future__ import annotations

import contextlib
import os
import uuid
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from converters.atomic import atomic_path
from mcl.calibration.slices import ModelSlice
from mcl.types import F64

APPLICATION_ID = "wean-mcl-calibration"
RANGE_TIMELINE = "range_cm"
HISTOGRAM_BIN_M = 0.05

COLORS: dict[str, tuple[int, int, int]] = {
    "total": (20, 20, 20),
    "hit": (40, 160, 70),
    "short": (255, 150, 0),
    "rand": (150, 80, 200),
    "before": (140, 140, 140),
    "measured": (60, 120, 230),
}


@dataclass(frozen=True)
class CalibrationView:
    """What the recording shows.

    ``learned`` and ``before``: one ModelSlice per z* (same z*, same readings), the learned
    and the base model; ``log_likelihood_per_reading``: float64 (I + 1,) EM history (nats);
    ``markdown``: the parameter table and provenance; ``title``: the recording's name.
    """

    title: str
    learned: list[ModelSlice]
    before: list[ModelSlice]
    log_likelihood_per_reading: F64
    markdown: str

    def __post_init__(self) -> None:
        if len(self.learned) != len(self.before):
            raise ValueError("learned and before need one slice per z* each")


def slice_tag(z_star_m: float) -> str:
    """Return the entity name of a z*: ``z40m``, ``z2.5m``."""
    return f"z{z_star_m:g}m"


def histogram_edges(sl: ModelSlice, bin_m: float = HISTOGRAM_BIN_M) -> F64:
    """Return float64 (H + 1,) bin edges from 0 to range_max (the last bin may be shorter)."""
    edges = np.arange(0.0, sl.range_max_m, bin_m)
    out: F64 = np.append(edges, sl.range_max_m)
    return out


def _range_axis(sl: ModelSlice) -> Any:
    """Return the z axis of one z*: from 0 to well past the peak (the whole range for far z*)."""
    import rerun.blueprint as rrb

    top_m = min(sl.range_max_m * 1.01, max(4.0 * sl.z_star_m, sl.z_star_m + 10.0))
    window = rrb.TimeRange(
        start=rrb.TimeRangeBoundary.absolute(seq=0),
        end=rrb.TimeRangeBoundary.absolute(seq=round(100.0 * top_m)),
    )
    return rrb.TimeAxis(view_range=window)


def blueprint(view: CalibrationView) -> Any:
    """Return the layout: a tab per z* (curves over z, histogram), EM and the parameters."""
    import rerun.blueprint as rrb

    tabs = []
    for sl in view.learned:
        tag = slice_tag(sl.z_star_m)
        tabs.append(
            rrb.Vertical(
                rrb.TimeSeriesView(
                    name=f"p(z | z* = {sl.z_star_m:g} m), z in cm",
                    origin=f"/sensor_model/{tag}",
                    axis_x=_range_axis(sl),
                    plot_legend=rrb.PlotLegend(corner="RightTop", visible=True),
                    contents=[
                        f"/sensor_model/{tag}/learned/**", f"/sensor_model/{tag}/before/**",
                        f"/sensor_model/{tag}/measured",
                    ],
                ),
                rrb.BarChartView(
                    name=f"readings with z* near {sl.z_star_m:g} m (density, z in m)",
                    origin=f"/sensor_model/{tag}/histogram",
                ),
                row_shares=[2, 1],
                name=f"z* = {sl.z_star_m:g} m",
            )
        )  # fmt: skip
    return rrb.Blueprint(
        rrb.Horizontal(
            rrb.Tabs(*tabs, name="Sensor model"),
            rrb.Vertical(
                rrb.Tabs(
                    rrb.TextDocumentView(name="Parameters", origin="/info"),
                    rrb.TextDocumentView(name="Max-range readings", origin="/max_range"),
                ),
                rrb.BarChartView(name="EM log-likelihood per reading", origin="/em"),
                row_shares=[2, 1],
            ),
            column_shares=[3, 2],
        ),
        rrb.TimePanel(timeline=RANGE_TIMELINE, state="collapsed"),
        rrb.BlueprintPanel(state="collapsed"),
        rrb.SelectionPanel(state="collapsed"),
    )


def _markdown(view: CalibrationView) -> str:
    """Return the "Max-range readings" page: the max-range shares per z*."""
    lines = ["## Max-range readings per window", ""]
    lines += ["| z* (m) | window (m) | readings | measured share | learned z_max | before |"]
    lines += ["| ---: | ---: | ---: | ---: | ---: | ---: |"]
    for a, b in zip(view.learned, view.before, strict=True):
        share = "-" if a.n_readings == 0 else f"{a.max_fraction:.4f}"
        lines.append(
            f"| {a.z_star_m:g} | ±{a.half_width_m:.2f} | {a.n_readings} | {share} | "
            f"{a.max_mass:.4f} | {b.max_mass:.4f} |"
        )
    return "\n".join(lines) + "\n"


def _log_all(rec: Any, view: CalibrationView) -> None:
    """Log every entity of the calibration recording."""
    import rerun as rr

    rec.log("info", rr.TextDocument(view.markdown, media_type="text/markdown"), static=True)
    rec.log("max_range", rr.TextDocument(_markdown(view), media_type="text/markdown"),
            static=True)  # fmt: skip
    ll = np.asarray(view.log_likelihood_per_reading, dtype=np.float64)
    if ll.size:
        finite = np.where(np.isfinite(ll), ll, np.nan)
        rec.log(
            "em/log_likelihood_per_reading",
            rr.BarChart(finite, abscissa=np.arange(ll.size, dtype=np.float64)),
            static=True,
        )
    for learned, before in zip(view.learned, view.before, strict=True):
        tag = slice_tag(learned.z_star_m)
        root = f"sensor_model/{tag}"
        steps = np.round(learned.z_m * 100.0).astype(np.int64)
        series = {
            "learned/total": learned.total,
            "learned/hit": learned.hit,
            "learned/short": learned.short,
            "learned/rand": learned.rand,
            "before/total": before.total,
        }
        for name, values in series.items():
            key = name.split("/")[-1] if name.startswith("learned") else "before"
            label = f"{'learned' if name.startswith('learned') else 'before'} {name.split('/')[-1]}"
            rec.log(
                f"{root}/{name}",
                rr.SeriesLines(colors=[COLORS[key]], names=[label], widths=[2.0]),
                static=True,
            )
            rec.send_columns(
                f"{root}/{name}",
                indexes=[rr.TimeColumn(RANGE_TIMELINE, sequence=steps)],
                columns=rr.Scalars.columns(scalars=np.asarray(values, dtype=np.float64)),
            )
        if learned.n_readings:
            edges = histogram_edges(learned)
            dens = learned.histogram(edges)
            rec.log(
                f"{root}/measured",
                rr.SeriesLines(
                    colors=[COLORS["measured"]], names=["measured (histogram)"], widths=[1.5],
                    interpolation_mode="StepAfter",
                ),
                static=True,
            )  # fmt: skip
            rec.send_columns(
                f"{root}/measured",
                indexes=[
                    rr.TimeColumn(RANGE_TIMELINE, sequence=np.round(edges[:-1] * 100).astype(int))
                ],
                columns=rr.Scalars.columns(scalars=dens),
            )
            rec.log(
                f"{root}/histogram",
                rr.BarChart(
                    dens, abscissa=0.5 * (edges[:-1] + edges[1:]), widths=np.diff(edges),
                    color=COLORS["measured"],
                ),
                static=True,
            )  # fmt: skip


def write_calibration_recording(path: str | os.PathLike[str], view: CalibrationView) -> Path:
    """Write the calibration recording to ``path`` (temp file + rename: no partial output)."""
    import rerun as rr

    out = Path(path)
    rec = rr.RecordingStream(APPLICATION_ID, recording_id=uuid.uuid4().hex, send_properties=True)
    with atomic_path(out) as tmp:
        try:
            rec.save(str(tmp), default_blueprint=blueprint(view))
            rec.send_recording_name(view.title)
            _log_all(rec, view)
            rec.flush()
        except BaseException:
            with contextlib.suppress(Exception):
                rec.disconnect()
            raise
        rec.disconnect()
    return out
