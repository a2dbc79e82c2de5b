"""Settings of the offline estimate: one source for the refinement's fields, validation."""

from __future__ import annotations

import dataclasses
from typing import Any

import pytest

from mcl.offline.smoothing import SMOOTH_SCORES, RefineParams, SmoothingParams
from mcl.params import param_doc, param_docs


def test_every_field_is_documented() -> None:
    for cls in (RefineParams, SmoothingParams):
        docs = param_docs(cls)
        assert set(docs) == {f.name for f in dataclasses.fields(cls)}
        assert all(d.doc for d in docs.values())


def test_refinement_fields_take_their_default_and_doc_from_refine_params() -> None:
    shared = {"sigma_hit_m": "sigma_hit_m", "refine_iterations": "iterations",
              "move_jumps": "move_breaks", "move_jumps_across": "move_across"}  # fmt: skip
    s, r = SmoothingParams(), RefineParams()
    for s_name, r_name in shared.items():
        assert getattr(s, s_name) == getattr(r, r_name)
        assert param_doc(SmoothingParams, s_name) == param_doc(RefineParams, r_name)
    assert s.refine_params() == r


def test_refine_params_carries_the_config_fields() -> None:
    s = SmoothingParams(sigma_hit_m=0.05, refine_iterations=3, move_jumps=False,
                        move_jumps_across=True, odom_sigma_per_turn=0.1)  # fmt: skip
    r = s.refine_params()
    assert (r.sigma_hit_m, r.iterations, r.move_breaks, r.move_across) == (0.05, 3, False, True)
    assert r.odom_sigma_per_turn == 0.1
    assert (r.tolerance_nats, r.break_m, r.break_rad) == (1.0, 0.5, 0.5)


@pytest.mark.parametrize(
    "kwargs",
    [{"candidates": 0}, {"n_beams_used": -1}, {"score": "best"}, {"refine": False},
     {"sigma_hit_m": 0.0}, {"z_rand": 1.0}, {"refine_iterations": -1}],
)  # fmt: skip
def test_invalid_smoothing_settings_are_rejected(kwargs: dict[str, Any]) -> None:
    with pytest.raises(ValueError):
        SmoothingParams(**kwargs)


def test_scores_without_refinement_are_allowed() -> None:
    assert "end_point" in SMOOTH_SCORES
    assert not SmoothingParams(score="end_point", refine=False).refine
