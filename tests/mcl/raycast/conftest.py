"""Fixtures of the ray-casting tests: every caster on the hand grid, and the Wean map."""

from __future__ import annotations

import pytest

from mcl.raycast.registry import CASTER_NAMES, PreparedCaster, make_caster
from mcl.types import OccupancyGrid
from tests.mcl.raycast._grids import MAX_R, hand_grid, read_wean


@pytest.fixture(scope="module")
def hand_casters() -> dict[str, PreparedCaster]:
    """Return every registered caster prepared on the hand grid (table: 360 bins, 5 m)."""
    g = hand_grid()
    return {n: make_caster(n, g, n_angles=360, table_max_range_m=MAX_R) for n in CASTER_NAMES}


@pytest.fixture(scope="module")
def wean() -> OccupancyGrid:
    """The Wean Hall map (skips when the map file is missing)."""
    return read_wean()
