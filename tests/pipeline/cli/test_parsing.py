"""Parsing the text values of command-line options."""

from __future__ import annotations

import pytest

from converters.errors import InputError
from pipeline.cli import parsing as pp


@pytest.mark.parametrize(
    ("text", "expected"),
    [("10", (0, 10)), ("5:20", (5, 20)), (":20", (0, 20)), ("7:", (7, None))],
)
def test_parse_scan_range(text: str, expected: tuple[int, int | None]) -> None:
    assert pp.parse_scan_range(text) == expected


def test_parse_pose() -> None:
    assert pp.parse_pose("1,2.5,-0.5") == (1.0, 2.5, -0.5)
    for bad in ("1,2", "a,b,c", "1,2,nan", "1,2,3,4"):
        with pytest.raises(InputError, match="--initial-pose"):
            pp.parse_pose(bad)
    with pytest.raises(InputError, match="--scans"):
        pp.parse_scan_range("a:b")


def test_parse_seeds() -> None:
    assert pp.parse_seeds("0-3") == (0, 1, 2, 3)
    assert pp.parse_seeds("5") == (5,)
    assert pp.parse_seeds("0,2,4-6,2") == (0, 2, 4, 5, 6)
    for bad in ("", "a", "3-1", "-1", "1-x"):
        with pytest.raises(InputError, match="--seeds"):
            pp.parse_seeds(bad)
