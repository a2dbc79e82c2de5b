"""Grids shared by the ray-casting tests: the hand grid and its cases, random grids, Wean."""

from __future__ import annotations

import gzip
import math
from pathlib import Path

import numpy as np
import pytest

from mcl.types import OccupancyGrid

REPO = Path(__file__).resolve().parents[3]
WEAN_PATHS = (
    REPO / "converters" / "data" / "wean" / "wean.dat.gz",
    Path("/work/shared/data/wean/wean.dat"),
)

RES = 0.1
MAX_R = 5.0
# Absolute tolerance (m) against the hand-computed exact range, per caster. Starts are cell
# centres and angles are table bins, so the table is exact up to its centimetre rounding;
# "auto" picks the table on a grid this small. The CDDTs snap the start across the ray to
# its row's centre line (half a cell). The coarse table's blocks are single cells on a grid
# this small (its sample is the start), its uint8 ranges in steps of MAX_R / 255.
HAND_TOL = {
    "exact": 1e-9, "table": 0.005 + 1e-6, "bresenham": 0.1, "marching": 0.1, "cddt": 0.05,
    "pcddt": 0.05, "coarse": MAX_R / 255 / 2 + 1e-6, "auto": 0.005 + 1e-6,
}  # fmt: skip


def hand_grid() -> OccupancyGrid:
    """Return a 10x10 grid at 0.1 m: a wall along column ix=7 and one along row iy=8."""
    occ = np.zeros((10, 10))
    occ[7, :] = 1.0
    occ[:, 8] = 0.9
    unknown = np.zeros((10, 10), dtype=bool)
    occ[0, 0] = 1.0  # an unknown cell holds 1.0 and stops rays too
    unknown[0, 0] = True
    return OccupancyGrid(occ, unknown, RES)


# (x_m, y_m, world angle_rad, max_range_m, exact range): start at cell (2, 3)'s centre.
S60 = math.sin(math.radians(60.0))
HAND_CASES = [
    pytest.param(0.25, 0.35, 0.0, MAX_R, 0.45, id="+x to the column wall"),
    pytest.param(0.25, 0.35, math.pi / 2, MAX_R, 0.45, id="+y to the row wall"),
    pytest.param(0.25, 0.35, math.pi, MAX_R, MAX_R, id="-x leaves the map"),
    pytest.param(0.25, 0.35, -math.pi / 2, MAX_R, MAX_R, id="-y leaves the map"),
    pytest.param(0.25, 0.35, math.radians(30), MAX_R, 0.45 / S60, id="30 deg to the column wall"),
    pytest.param(0.25, 0.35, math.radians(60), MAX_R, 0.45 / S60, id="60 deg to the row wall"),
    pytest.param(0.25, 0.35, math.radians(120), MAX_R, MAX_R, id="120 deg leaves via x=0"),
    pytest.param(0.25, 0.35, 0.0, 0.3, 0.3, id="max-range cap"),
    pytest.param(0.75, 0.35, 1.0, MAX_R, 0.0, id="start in an occupied cell"),
    pytest.param(0.45, 0.15, math.radians(-135), MAX_R, MAX_R, id="-135 deg leaves via y=0"),
    pytest.param(0.35, 0.05, math.pi, MAX_R, 0.25, id="-x to the unknown cell"),
]  # fmt: skip


def read_wean() -> OccupancyGrid:
    """Return the Wean map: file values are P(free), -1 unknown, file row index = x."""
    path = next((p for p in WEAN_PATHS if p.exists()), None)
    if path is None:
        pytest.skip("Wean map not available")
    opener = gzip.open if path.suffix == ".gz" else open
    with opener(path, "rt") as f:
        text = f.read()
    _, _, body = text.partition("global_map[0]:")
    first, _, rest = body.partition("\n")
    nx, ny = (int(v) for v in first.split())
    v = np.array(rest.split(), dtype=np.float64)[: nx * ny].reshape(nx, ny)
    unknown = v < 0
    return OccupancyGrid(np.where(unknown, 1.0, 1.0 - v), unknown, 0.1)


def random_grid(rng: np.random.Generator) -> tuple[np.ndarray, float]:
    """Return a random uint8 (nx, ny) occupied mask (2..39 cells a side) and a resolution (m)."""
    nx, ny = (int(v) for v in rng.integers(2, 40, 2))
    return (rng.random((nx, ny)) < rng.uniform(0.02, 0.3)).astype(np.uint8), float(
        rng.uniform(0.05, 0.5)
    )
