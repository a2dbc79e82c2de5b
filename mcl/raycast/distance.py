"""Exact Euclidean distance transform on grids (Felzenszwalb & Huttenlocher 2012), Numba."""

from __future__ import annotations

import numpy as np
from numba import njit, prange
from numpy.typing import NDArray

__all__ = ["distance_transform_m", "signed_distance_m", "squared_distance_transform_cells"]

_INF = 1.0e20  # "no site yet"; finite so that differences of two of them stay 0, not NaN


@njit(cache=True)
def _lower_envelope_1d(f, out, v, z):  # type: ignore[no-untyped-def]
    """Write out[q] = min_p (q - p)^2 + f[p] for (n,) f: parabola lower envelope (F&H 2012)."""
    n = f.shape[0]
    k = 0
    v[0] = 0
    z[0] = -np.inf
    z[1] = np.inf
    for q in range(1, n):
        fq = f[q] + q * q
        while True:
            p = v[k]
            s = (fq - (f[p] + p * p)) / (2.0 * (q - p))
            if s <= z[k]:
                k -= 1
            else:
                break
        k += 1
        v[k] = q
        z[k] = s
        z[k + 1] = np.inf
    k = 0
    for q in range(n):
        while z[k + 1] < q:
            k += 1
        p = v[k]
        out[q] = (q - p) * (q - p) + f[p]


@njit(cache=True, parallel=True)
def squared_distance_transform_cells(occupied):  # type: ignore[no-untyped-def]
    """Return float64 (nx, ny) squared distances (cells^2) to the nearest nonzero cell (F&H)."""
    nx, ny = occupied.shape
    d = np.empty((nx, ny), dtype=np.float64)
    # Pass 1: along axis 1 (y) for every x row.
    for ix in prange(nx):
        f = np.empty(ny)
        for iy in range(ny):
            f[iy] = 0.0 if occupied[ix, iy] != 0 else _INF
        row = np.empty(ny)
        v = np.empty(ny, dtype=np.int64)
        z = np.empty(ny + 1)
        _lower_envelope_1d(f, row, v, z)
        for iy in range(ny):
            d[ix, iy] = row[iy]
    # Pass 2: along axis 0 (x) for every y column.
    for iy in prange(ny):
        f = np.empty(nx)
        for ix in range(nx):
            f[ix] = d[ix, iy]
        col = np.empty(nx)
        v = np.empty(nx, dtype=np.int64)
        z = np.empty(nx + 1)
        _lower_envelope_1d(f, col, v, z)
        for ix in range(nx):
            d[ix, iy] = col[ix]
    return d


def distance_transform_m(occupied: NDArray[np.uint8], resolution_m: float) -> NDArray[np.float64]:
    """Return float64 (nx, ny) metres from each cell centre to the nearest occupied one (F&H 2012).

    ``occupied`` is uint8 (or bool) (nx, ny), nonzero on occupied cells (which get 0.0). With no
    occupied cell at all every distance is ``inf``.
    """
    occ = np.ascontiguousarray(occupied).astype(np.uint8, copy=False)
    if occ.ndim != 2:
        raise ValueError(f"occupied must be 2D, got shape {occ.shape}")
    if occ.size == 0:
        return np.zeros(occ.shape, dtype=np.float64)
    sq: NDArray[np.float64] = squared_distance_transform_cells(occ)
    out: NDArray[np.float64] = np.sqrt(sq) * float(resolution_m)
    out[sq >= 0.5 * _INF] = np.inf
    return out


def signed_distance_m(occupied: NDArray[np.uint8], resolution_m: float) -> NDArray[np.float64]:
    """Return float64 (nx, ny) signed metres from each cell centre to the obstacles' surface.

    Positive in free cells (the distance to the nearest occupied cell's centre less half a
    cell), negative inside obstacles (minus the distance to the nearest free cell's centre less
    half a cell), so that interpolating it between a free and an occupied neighbour gives 0 on
    their shared edge. Unlike the unsigned transform it rises again inside a wall, so a model
    built on it does not reward end points that sink into walls. +inf (-inf) where the grid has
    no occupied (free) cell at all.
    """
    occ = np.ascontiguousarray(occupied).astype(np.uint8, copy=False)
    outside = distance_transform_m(occ, resolution_m)
    inside = distance_transform_m((occ == 0).astype(np.uint8), resolution_m)
    half = 0.5 * float(resolution_m)
    out: NDArray[np.float64] = np.where(occ != 0, -(inside - half), outside - half)
    return out
