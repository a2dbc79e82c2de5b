"""The calibration's before/after table."""

from __future__ import annotations

import dataclasses

from mcl.config import FilterConfig
from pipeline.calibrate.report import parameter_table


def test_parameter_table_columns_line_up() -> None:
    base = FilterConfig()
    after = dataclasses.replace(base, beam=dataclasses.replace(base.beam, sigma_hit_m=0.123))
    lines = parameter_table(base, after).splitlines()
    assert lines[0].startswith("parameter") and len(lines) == 11
    assert len({len(line) for line in lines}) == 1  # every row as wide as the header
    ends = {line.index("before") for line in lines[:1]}
    assert ends and any("[beam] lambda_short_per_m (1/m)" in line for line in lines)
    assert any(line.split()[-1] == "0.123" for line in lines)
