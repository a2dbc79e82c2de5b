"""Settings of the offline estimate: which ancestral path it reports and how it refines it.

``RefineParams`` holds the end-point model, odometry prior, jump handling and iterations of
the path refinement (mcl.offline.refine); it is the one source of those fields' defaults and
docs. ``SmoothingParams`` (the ``[smoothing]`` table of a config file) adds how many final
clusters are traced back and how their paths are scored, and repeats the refinement's
user-facing fields under their config names; ``SmoothingParams.refine_params`` builds the
``RefineParams`` from them.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any

from mcl.params import param, param_doc

__all__ = ["SMOOTH_SCORES", "RefineParams", "SmoothingParams"]

SMOOTH_SCORES = ("refined", "end_point", "filter")


@dataclass(frozen=True)
class RefineParams:
    """The end-point model, odometry prior, jumps and iterations of ``refine_paths``."""

    sigma_hit_m: float = param(
        0.1,
        "Std of the end-point model's Gaussian on the end point's distance to the nearest "
        "obstacle.",
        unit="m",
        source="sigma_hit, Thrun Table 6.3",
    )
    z_rand: float = param(
        0.1,
        "Weight of the end-point model's uniform component (z_hit = 1 - z_rand).",
        unit="probability 0..1",
        source="z_rand, Thrun Table 6.3",
    )
    max_distance_m: float = param(
        1.0, "End point distances beyond this are clamped.", unit="m", source="Thrun Table 6.3"
    )
    n_beams_used: int = param(
        90,
        "Beams per scan used by the end-point energy and score, spread evenly over the field of "
        "view: every (n // n_beams_used)-th of a scan's n beams, from the first (at least "
        "n_beams_used of them; 0 = all beams). Max-range and invalid (NaN) readings among them "
        "are skipped.",
        unit="count",
    )
    odom_sigma_m: float = param(
        0.002,
        "The prior's std of each position component about the odometry's prediction from the "
        "previous scan, at rest; it grows by odom_sigma_per_m.",
        unit="m",
    )
    odom_sigma_per_m: float = param(
        0.05, "The position std's growth per metre driven between two scans.", unit="m/m"
    )
    odom_sigma_rad: float = param(
        0.002,
        "The prior's heading std at rest; it grows by odom_sigma_per_turn.",
        unit="rad",
    )
    odom_sigma_per_turn: float = param(
        0.05, "The heading std's growth per radian turned between two scans.", unit="rad/rad"
    )
    iterations: int = param(
        20,
        "At most this many Levenberg-Marquardt steps per path.",
        unit="count",
        source="Marquardt 1963",
    )
    tolerance_nats: float = param(
        1.0, "Stop when a Levenberg-Marquardt step lowers the energy by less.", unit="nats"
    )
    break_m: float = param(
        0.5,
        "Where the input path moves more than this beyond what the odometry explains between "
        "two scans (a relocalization in the genealogy, or a kidnapping), the two sides are not "
        "tied by the prior.",
        unit="m",
    )
    break_rad: float = param(
        0.5,
        "Where the input path turns more than this beyond what the odometry explains between "
        "two scans, the two sides are not tied by the prior.",
        unit="rad",
    )
    move_breaks: bool = param(
        True,
        "Before refining, move each jump of a traced path (over break_m = 0.5 m or break_rad "
        "= 0.5 rad beyond the odometry between two scans: where the genealogy relocalized, "
        "seconds after a kidnapping) back to the scan where the end points switch from fitting "
        "the segment before to fitting the segment after, carried back by the odometry; a jump "
        "only moves earlier.",
        unit="bool",
    )
    move_across: bool = param(
        False,
        "Carry the segment after a jump back over earlier jumps too, the jumps taken from the "
        "last one back: after a kidnapping the genealogy often relocalizes in a burst of jumps "
        "between short-lived clusters of injected particles, of which only the last is the "
        "robot (the kidnap preset sets it).",
        unit="bool",
    )

    def __post_init__(self) -> None:
        if not (self.sigma_hit_m > 0 and self.max_distance_m > 0 and 0 < self.z_rand < 1):
            raise ValueError("need sigma_hit_m > 0, max_distance_m > 0 and 0 < z_rand < 1")
        if self.n_beams_used < 0 or self.iterations < 0:
            raise ValueError("need n_beams_used >= 0 and iterations >= 0")
        if not (self.odom_sigma_m > 0 and self.odom_sigma_rad > 0):
            raise ValueError("need odom_sigma_m > 0 and odom_sigma_rad > 0")
        if self.odom_sigma_per_m < 0 or self.odom_sigma_per_turn < 0:
            raise ValueError("odom_sigma_per_m and odom_sigma_per_turn must be >= 0")
        if not (self.tolerance_nats >= 0 and self.break_m > 0 and self.break_rad > 0):
            raise ValueError("need tolerance_nats >= 0, break_m > 0 and break_rad > 0")


# SmoothingParams field -> the RefineParams field it sets (same default, doc and unit).
_REFINE_FIELDS = {
    "sigma_hit_m": "sigma_hit_m",
    "max_distance_m": "max_distance_m",
    "z_rand": "z_rand",
    "n_beams_used": "n_beams_used",
    "odom_sigma_m": "odom_sigma_m",
    "odom_sigma_per_m": "odom_sigma_per_m",
    "odom_sigma_rad": "odom_sigma_rad",
    "odom_sigma_per_turn": "odom_sigma_per_turn",
    "refine_iterations": "iterations",
    "move_jumps": "move_breaks",
    "move_jumps_across": "move_across",
}


def _refine_field(name: str) -> Any:
    """Return a settings field with the default and ``ParamDoc`` of RefineParams ``name``."""
    default = {f.name: f.default for f in dataclasses.fields(RefineParams)}[name]
    doc = param_doc(RefineParams, name)
    assert doc is not None
    return param(default, doc.doc, unit=doc.unit, source=doc.source)


@dataclass(frozen=True)
class SmoothingParams:
    """How the offline estimate picks one ancestral path among the final hypotheses."""

    candidates: int = param(
        24, "How many of the last update's heaviest clusters are traced back.", unit="count"
    )
    score: str = param(
        "refined",
        '"refined" ranks the refined candidate paths by the end-point energy of all scans '
        "plus the odometry prior (mcl.offline.refine), on the distance to the nearest obstacle "
        'cell (0 inside walls; needs refine); "end_point" by their log-likelihood over all '
        'scans under a sharp likelihood field (the settings below, untempered); "filter" '
        "under the filter's own sensor model, which is broad and tempered on purpose (so that "
        "few particles survive unmodelled clutter) and so between a handful of whole paths can "
        "prefer a roughly aligned one over the one whose scans match the walls best.",
        source="likelihood field, Thrun Table 6.3",
    )
    sigma_hit_m: float = _refine_field("sigma_hit_m")
    max_distance_m: float = _refine_field("max_distance_m")
    z_rand: float = _refine_field("z_rand")
    n_beams_used: int = _refine_field("n_beams_used")
    refine: bool = param(
        True,
        "Before the score, move each candidate path's poses to the nearby minimum of the "
        "end-point energy (the settings above, on the signed distance to the walls' surface, "
        "interpolated) plus an odometry prior between consecutive scans (mcl.offline.refine), "
        "so that copies of one basin traced by different runs score alike and the reported "
        "path lies on the walls.",
        unit="bool",
    )
    odom_sigma_m: float = _refine_field("odom_sigma_m")
    odom_sigma_per_m: float = _refine_field("odom_sigma_per_m")
    odom_sigma_rad: float = _refine_field("odom_sigma_rad")
    odom_sigma_per_turn: float = _refine_field("odom_sigma_per_turn")
    refine_iterations: int = _refine_field("iterations")
    move_jumps: bool = _refine_field("move_breaks")
    move_jumps_across: bool = _refine_field("move_across")

    def __post_init__(self) -> None:
        self.refine_params()  # validates the refinement's fields
        if self.candidates < 1 or self.n_beams_used < 0:
            raise ValueError("need candidates >= 1 and n_beams_used >= 0")
        if self.score not in SMOOTH_SCORES:
            raise ValueError(f"unknown smoothing score {self.score!r}; use one of {SMOOTH_SCORES}")
        if self.score == "refined" and not self.refine:
            raise ValueError('the "refined" smoothing score needs refine = true')

    def refine_params(self) -> RefineParams:
        """Return the path refinement's settings (its end-point model is the score's)."""
        return RefineParams(**{r: getattr(self, s) for s, r in _REFINE_FIELDS.items()})
