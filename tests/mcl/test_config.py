"""FilterConfig: every field documented, the ratios validated (None is off, a bool is refused)."""

from __future__ import annotations

import dataclasses

import pytest

from mcl.config import FilterConfig
from mcl.params import param_docs


def test_every_field_of_every_section_is_documented() -> None:
    cfg = FilterConfig()
    docs = param_docs(FilterConfig)
    assert set(docs) == {f.name for f in dataclasses.fields(FilterConfig)}
    for f in dataclasses.fields(FilterConfig):
        part = getattr(cfg, f.name)
        if dataclasses.is_dataclass(part):
            names = {g.name for g in dataclasses.fields(part)}
            assert set(param_docs(type(part))) == names, f.name


@pytest.mark.parametrize("name", ["adaptive_tempering_ess_ratio", "resample_ess_fraction"])
@pytest.mark.parametrize("value", [False, True, 0.0, 1.5, -0.1, "0.5"])
def test_ratios_refuse_bools_and_values_outside_0_1(name: str, value: object) -> None:
    with pytest.raises(ValueError, match=name):
        FilterConfig(**{name: value})  # type: ignore[arg-type]


@pytest.mark.parametrize("name", ["adaptive_tempering_ess_ratio", "resample_ess_fraction"])
def test_ratios_accept_none_as_off_and_numbers_in_0_1(name: str) -> None:
    for value in (None, 0.25, 1.0, 1):
        assert getattr(FilterConfig(**{name: value}), name) == value


def test_count_and_resampler_are_validated() -> None:
    with pytest.raises(ValueError, match="n_particles"):
        FilterConfig(n_particles=0)
    with pytest.raises(ValueError, match="resampler"):
        FilterConfig(resampler="nope")
