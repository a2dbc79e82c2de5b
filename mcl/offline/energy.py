"""The energy of a whole path: end-point terms on the signed distance, odometry prior terms.

E(x_0:T) = sum_t sum_k -log(z_hit N(d_tk; 0, sigma_hit) + z_rand / z_max)
         + sum_t 1/2 |x_t - f(x_t-1, u_t)|^2_Sigma_t

the end-point (likelihood-field, Thrun Table 6.3) energy of every scan plus the odometry
motion prior between consecutive scans. d_tk is the end point's signed distance to the
obstacles' surface, interpolated bilinearly between cell centres; -log p(d) is tabulated at
1 mm. Every per-scan term is computed in parallel and summed in scan order, so the energy is
bit-identical whatever the thread count.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit, prange

from mcl.geometry import compose_delta, laser_pose, wrap_angle, wrap_angles
from mcl.offline.smoothing import RefineParams
from mcl.raycast.distance import distance_transform_m, signed_distance_m
from mcl.sensors.scan_geometry import beam_selection
from mcl.types import F64

__all__ = [
    "TABLE_STEP_M",
    "Problem",
    "bilinear",
    "build_problem",
    "cost_table",
    "energy_terms",
    "map_cost",
    "odom_cost",
    "sum_ordered",
]


TABLE_STEP_M = 0.001  # resolution of the tabulated -log p(d)


def cost_table(p: RefineParams, range_max_m: float) -> F64:
    """Return float64 (L,): -log(z_hit N(d; 0, sigma) + z_rand / z_max) at d = 0, 1 mm, ..."""
    d = np.arange(int(math.ceil(p.max_distance_m / TABLE_STEP_M)) + 2) * TABLE_STEP_M
    d = np.minimum(d, p.max_distance_m)
    norm = (1.0 - p.z_rand) / (p.sigma_hit_m * math.sqrt(2.0 * math.pi))
    out: F64 = -np.log(norm * np.exp(-0.5 * (d / p.sigma_hit_m) ** 2) + p.z_rand / range_max_m)
    return out


@njit(cache=True)
def bilinear(dist, ex, ey, res, ox, oy):  # type: ignore[no-untyped-def]
    """Return (on the grid, value, d/dx, d/dy) of dist (nx, ny) interpolated at (ex, ey) m.

    Cell centres are the interpolation nodes; off the grid (or in its last row or column)
    the first item is False and the others are 0.
    """
    u = (ex - ox) / res - 0.5  # cell centres at integer u, v
    v = (ey - oy) / res - 0.5
    i0 = int(math.floor(u))
    j0 = int(math.floor(v))
    if not (0 <= i0 < dist.shape[0] - 1 and 0 <= j0 < dist.shape[1] - 1):
        return False, 0.0, 0.0, 0.0
    fu = u - i0
    fv = v - j0
    d00 = dist[i0, j0]
    d10 = dist[i0 + 1, j0]
    d01 = dist[i0, j0 + 1]
    d11 = dist[i0 + 1, j0 + 1]
    d = (d00 * (1.0 - fu) + d10 * fu) * (1.0 - fv) + (d01 * (1.0 - fu) + d11 * fu) * fv
    gx = ((d10 - d00) * (1.0 - fv) + (d11 - d01) * fv) / res
    gy = ((d01 - d00) * (1.0 - fu) + (d11 - d10) * fu) / res
    return True, d, gx, gy


@njit(cache=True)
def map_cost(x, y, th, off, bx, by, nb, dist, res, ox, oy, table, dmax):  # type: ignore[no-untyped-def]
    """Return one pose's end-point energy: the sum over its nb laser-frame end points (bx, by)."""
    lx, ly, lt = laser_pose(x, y, th, off)
    c = math.cos(lt)
    s = math.sin(lt)
    inv = 1.0 / TABLE_STEP_M
    e = 0.0
    for k in range(nb):
        ex = lx + c * bx[k] - s * by[k]
        ey = ly + s * bx[k] + c * by[k]
        inside, d, _, _ = bilinear(dist, ex, ey, res, ox, oy)
        d = abs(d) if inside else dmax
        q = d * inv
        iq = int(q)
        if iq >= table.shape[0] - 1:
            e += table[table.shape[0] - 1]
        else:
            f = q - iq
            e += table[iq] * (1.0 - f) + table[iq + 1] * f
    return e


@njit(cache=True)
def odom_cost(a, b, oa, ob, sig):  # type: ignore[no-untyped-def]
    """Return 1/2 |b - f(a, oa -> ob)|^2 / sigma^2 of poses a, b (3,); sig (sigma_m, sigma_rad)."""
    pred = compose_delta(a, oa, ob)
    dx = b[0] - pred[0]
    dy = b[1] - pred[1]
    dt = wrap_angle(b[2] - pred[2])
    return 0.5 * ((dx * dx + dy * dy) / (sig[0] * sig[0]) + dt * dt / (sig[1] * sig[1]))


@njit(cache=True, parallel=True)
def energy_terms(path, odom, sig, off, bx, by, nb, dist, res, ox, oy, table, dmax):  # type: ignore[no-untyped-def]
    """Return float64 (S,): scan t's end-point energy plus its odometry term from t - 1."""
    s = path.shape[0]
    out = np.empty(s)
    for t in prange(s):
        e = map_cost(path[t, 0], path[t, 1], path[t, 2], off[t], bx[t], by[t], nb[t], dist, res,
                      ox, oy, table, dmax)  # fmt: skip
        if t > 0:
            e += odom_cost(path[t - 1], path[t], odom[t - 1], odom[t], sig[t])
        out[t] = e
    return out


@njit(cache=True)
def sum_ordered(a):  # type: ignore[no-untyped-def]
    """Return the sum of (S,) in index order (the same bits whatever the thread count)."""
    e = 0.0
    for v in a:
        e += v
    return e


@dataclass(frozen=True)
class Problem:
    """The arrays the kernels take, built once per (scans, map, params)."""

    odom: F64
    sig: F64
    off: F64
    bx: F64
    by: F64
    nb: np.ndarray
    dist: F64
    res: float
    ox: float
    oy: float
    table: F64
    dmax: float

    def args(self) -> tuple[object, ...]:
        return (self.odom, self.sig, self.off, self.bx, self.by, self.nb, self.dist, self.res,
                self.ox, self.oy, self.table, self.dmax)  # fmt: skip


def build_problem(
    odom: F64, laser_offset: F64, ranges_m: F64, beam_angles_rad: F64, range_max_m: float,
    occupied: np.ndarray, resolution_m: float, origin_x_m: float, origin_y_m: float,
    p: RefineParams, signed: bool = True,
) -> Problem:  # fmt: skip
    """Return the kernels' arrays: beams (the used ones, valid first), prior stds, map.

    The used beams are ``beam_selection(B, p.n_beams_used)``; a beam is valid when its reading
    is below ``range_max_m`` (max-range and invalid NaN readings are not: they are skipped).
    """
    k = beam_selection(np.asarray(beam_angles_rad).shape[0], p.n_beams_used)
    r = np.asarray(ranges_m, dtype=np.float64)[:, k]
    a = np.asarray(beam_angles_rad, dtype=np.float64)[k]
    valid = r < range_max_m  # False for NaN
    order = np.argsort(~valid, axis=1, kind="stable")  # valid beams first, in beam order
    rs = np.take_along_axis(r, order, axis=1)
    as_ = a[order]
    bx = np.ascontiguousarray(np.where(np.take_along_axis(valid, order, 1), rs * np.cos(as_), 0.0))
    by = np.ascontiguousarray(np.where(np.take_along_axis(valid, order, 1), rs * np.sin(as_), 0.0))
    o = np.ascontiguousarray(odom, dtype=np.float64)
    d = np.zeros(o.shape[0])
    turn = np.zeros(o.shape[0])
    d[1:] = np.hypot(np.diff(o[:, 0]), np.diff(o[:, 1]))
    turn[1:] = np.abs(wrap_angles(np.diff(o[:, 2])))
    sig = np.stack(
        [p.odom_sigma_m + p.odom_sigma_per_m * d, p.odom_sigma_rad + p.odom_sigma_per_turn * turn],
        axis=1,
    )
    if signed:
        sdf = signed_distance_m(occupied, resolution_m)
    else:  # to the nearest obstacle cell's edge, 0 inside: max(distance to its centre - half, 0)
        sdf = np.maximum(distance_transform_m(occupied, resolution_m) - 0.5 * resolution_m, 0.0)
    dist = np.ascontiguousarray(np.clip(sdf, -p.max_distance_m, p.max_distance_m))
    return Problem(
        o, np.ascontiguousarray(sig), np.ascontiguousarray(laser_offset, dtype=np.float64), bx,
        by, valid.sum(axis=1).astype(np.int64), dist, float(resolution_m), float(origin_x_m),
        float(origin_y_m), cost_table(p, range_max_m), float(p.max_distance_m),
    )  # fmt: skip
