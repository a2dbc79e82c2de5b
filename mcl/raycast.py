"""Ray casting on occupancy grids: exact traversal, Bresenham, distance marching, lookup table.

Every caster answers the same question: from a start point ``(x_m, y_m)`` along the world angle
``angle_rad``, how far is it to where the ray *enters* the first occupied cell (``occupied == 1``)?

Common semantics (all casters, up to each method's approximation):

- World -> cell: ``ix = floor((x - origin_x) / res)``, ``iy = floor((y - origin_y) / res)``;
  arrays are indexed ``[ix, iy]`` (axis 0 along world x), as :class:`mcl.types.OccupancyGrid`.
- The world outside the map is free: a ray that leaves the map keeps going (and never hits).
- The result is capped at ``max_range_m``; a start inside an occupied cell gives 0.0.

Casters (``RAY_CASTERS``):

- ``"exact"``: Amanatides & Woo (1987) voxel traversal, exact up to float64 rounding.
- ``"bresenham"``: Bresenham (1965) integer line from the start cell to the cell at
  ``start + max_range * dir``; the range is the distance from the start point to the centre of
  the first occupied cell on the line (the seed project's method).
- ``"marching"``: sphere tracing on a Euclidean distance transform (as range_libc's RayMarching):
  step by the distance to the nearest occupied cell centre, stop inside an occupied cell.
- ``"table"``: a precomputed :class:`RangeTable` of exact ranges from every free cell's centre
  at ``n_angles`` discrete angles (position snapped to the cell centre, angle to the nearest bin).

Kernel layer: each caster has a scalar ``@njit`` kernel and a parallel ``*_many`` kernel
``(map arrays..., poses (N, 3), beam_angles_rad (B,), max_range_m) -> float32 (N, B)`` where
``poses`` are laser poses ``x_m, y_m, theta_rad`` and beam ``b`` is cast at ``theta + beam[b]``.
Map arrays must be C-contiguous (the ``prepare_*`` / ``build_*`` helpers guarantee it).

Object layer: :func:`make_caster` turns a grid into a :class:`PreparedCaster` whose
``cast_many(poses, beam_angles_rad, max_range_m)`` works identically for every name.
Nothing here reads files; the range table's disk cache lives in ``pipeline.cache``.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
from llvmlite import ir  # type: ignore[import-untyped]
from numba import njit, prange, types
from numba.core import cgutils
from numba.extending import intrinsic
from numpy.typing import NDArray

from mcl.distance import distance_transform_m
from mcl.types import OccupancyGrid

__all__ = [
    "CASTER_NAMES",
    "RAY_CASTERS",
    "PreparedCaster",
    "RangeTable",
    "RayCaster",
    "RayMap",
    "build_range_table",
    "cast_bresenham",
    "cast_bresenham_many",
    "cast_exact",
    "cast_exact_many",
    "cast_marching",
    "cast_marching_many",
    "cast_table_many",
    "make_caster",
    "prefetch",
    "prefetch_bins",
    "prepare_distance_map",
    "prepare_ray_map",
    "table_range_m",
]

# fastmath without nnan/ninf/reassoc: the kernels rely on IEEE comparisons and exact sums.
_FM = {"nsz", "arcp", "contract"}
_BIG = 1.0e30  # "never" in parametric distance (cells); finite so that fastmath stays safe.
_TWO_PI = 2.0 * math.pi


@intrinsic
def prefetch(typingctx, arr, idx):  # type: ignore[no-untyped-def]
    """Hint the CPU to fetch the cache line of 1D ``arr[idx]`` (``llvm.prefetch``; no effect on
    results). ``idx`` must be in range; used to hide the latency of random table rows."""
    if not isinstance(arr, types.Array) or arr.ndim != 1 or not isinstance(idx, types.Integer):
        return None

    def codegen(context, builder, signature, args):  # type: ignore[no-untyped-def]
        aty = signature.args[0]
        ary = context.make_array(aty)(context, builder, args[0])
        ptr = cgutils.get_item_pointer(  # type: ignore[no-untyped-call]
            context, builder, aty, ary, [args[1]], wraparound=False
        )
        i32 = ir.IntType(32)
        fnty = ir.FunctionType(ir.VoidType(), [ptr.type, i32, i32, i32])
        fn = cgutils.get_or_insert_function(  # type: ignore[no-untyped-call]
            builder.module, fnty, "llvm.prefetch.p0"
        )
        builder.call(fn, [ptr, i32(0), i32(3), i32(1)])  # read, high locality, data cache
        return context.get_dummy_value()

    return types.void(arr, idx), codegen


# --------------------------------------------------------------------------------------------
# Prepared maps
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class RayMap:
    """Arrays for the kernels: ``occupied`` uint8 (nx, ny), 1 where a ray stops, plus geometry."""

    occupied: NDArray[np.uint8]
    resolution_m: float
    origin_x_m: float
    origin_y_m: float

    @property
    def shape(self) -> tuple[int, int]:
        """Return (nx, ny)."""
        return (int(self.occupied.shape[0]), int(self.occupied.shape[1]))


def prepare_ray_map(grid: OccupancyGrid, occupied_threshold: float = 0.35) -> RayMap:
    """Return a RayMap: uint8 (nx, ny) 1 where P(occ) >= ``occupied_threshold`` or unknown."""
    occ = np.ascontiguousarray(grid.occupied_mask(occupied_threshold), dtype=np.uint8)
    return RayMap(
        occupied=occ,
        resolution_m=float(grid.resolution_m),
        origin_x_m=float(grid.origin_x_m),
        origin_y_m=float(grid.origin_y_m),
    )


def prepare_distance_map(ray_map: RayMap) -> NDArray[np.float32]:
    """Return float32 (nx, ny) metres to the nearest occupied cell centre (F&H 2012 EDT)."""
    return np.ascontiguousarray(
        distance_transform_m(ray_map.occupied, ray_map.resolution_m), dtype=np.float32
    )


# --------------------------------------------------------------------------------------------
# Exact: Amanatides & Woo (1987)
# --------------------------------------------------------------------------------------------


@njit(cache=True, fastmath=_FM)
def _exact_outside(flat, nx, ny, inv_res, res, ox, oy, x_m, y_m, dx, dy, max_range_m):  # type: ignore[no-untyped-def]
    """Return metres to the first occupied cell from a start outside the map (A&W 1987)."""
    fx = (x_m - ox) * inv_res
    fy = (y_m - oy) * inv_res
    ix = math.floor(fx)
    iy = math.floor(fy)
    max_t = max_range_m * inv_res
    if dx > 0.0:
        sx, tdx = 1, 1.0 / dx
        tmx = (ix + 1 - fx) * tdx
    elif dx < 0.0:
        sx, tdx = -1, -1.0 / dx
        tmx = (fx - ix) * tdx
    else:
        sx, tdx, tmx = 0, _BIG, _BIG
    if dy > 0.0:
        sy, tdy = 1, 1.0 / dy
        tmy = (iy + 1 - fy) * tdy
    elif dy < 0.0:
        sy, tdy = -1, -1.0 / dy
        tmy = (fy - iy) * tdy
    else:
        sy, tdy, tmy = 0, _BIG, _BIG
    while True:
        if tmx < tmy:
            t = tmx
            ix += sx
            tmx += tdx
        else:
            t = tmy
            iy += sy
            tmy += tdy
        if t >= max_t:
            return max_range_m
        if (ix < 0 and sx <= 0) or (ix >= nx and sx >= 0):
            return max_range_m  # outside and moving away: a line never re-enters the map
        if (iy < 0 and sy <= 0) or (iy >= ny and sy >= 0):
            return max_range_m
        if 0 <= ix < nx and 0 <= iy < ny and flat[ix * ny + iy] != 0:
            return t * res


_FRAC_BITS = 40  # fixed-point fraction bits for the minor coordinate in the exact caster
_FRAC_ONE = float(1 << _FRAC_BITS)


@njit(cache=True, fastmath=_FM, inline="always")
def _exact_cells(flat, flat_t, nx, ny, fx, fy, ix, iy, dx, dy, max_t):  # type: ignore[no-untyped-def]
    """Return the parametric distance (cells) to the first occupied cell, -1.0 if none < max_t.

    Amanatides & Woo (1987) traversal from a free in-map start cell (ix, iy) = floor(fx, fy),
    organised by columns of the major axis u (|du| >= |dv|): each unit step in u enters cell
    A = (u, v_in) across a u-edge and, where floor(v) changes inside the column, cell
    B = (u, v_out) across a v-edge. Both are read every column (no unpredictable branch); v
    advances in 40-bit fixed point (drift < 1e-9 cell across the map); the column count to max
    range / map exit is precomputed; the hit distance is solved in closed form. ``flat`` is the
    C-order (nx*ny,) map and ``flat_t`` its transpose, so that v is always the contiguous axis.
    """
    if abs(dx) >= abs(dy):
        fl, fu, fv, du, dv, iu, iv, nu, nv = flat, fx, fy, dx, dy, ix, iy, nx, ny
    else:
        fl, fu, fv, du, dv, iu, iv, nu, nv = flat_t, fy, fx, dy, dx, iy, ix, ny, nx
    adu = abs(du)
    m = dv / adu  # change of v per unit step of u, |m| <= 1
    if du > 0.0:
        su = 1
        e = iu + 1 - fu
        n_cols = nu - 1 - iu  # further columns inside the map
    else:
        su = -1
        e = fu - iu
        n_cols = iu
    v = fv + e * m  # v at the first u-edge
    # First column: the start cell is free; the ray may still cross a v-edge before the u-edge.
    ivb = math.floor(v)
    if ivb != iv:
        if ivb < 0 or ivb >= nv:
            return -1.0
        if fl[iu * nv + ivb] != 0:
            tc = ((ivb if ivb > iv else iv) - fv) / dv
            return tc if tc < max_t else -1.0
    # Column k >= 1 is entered at t_k = (e + k - 1) / |du|; it counts while t_k < max_t.
    n_range = math.ceil(max_t * adu - e + 1.0) - 1
    if n_range < n_cols:
        n_cols = n_range
    iva = ivb
    vq = round(v * _FRAC_ONE)
    mq = round(m * _FRAC_ONE)
    nv_u = np.uint64(nv)
    base = iu * nv
    step = su * nv
    for k in range(n_cols):  # noqa: B007 (k is read after the loop)
        base += step
        vq += mq
        ivb = vq >> _FRAC_BITS
        va = fl[np.uint64(base + iva)]
        if np.uint64(ivb) >= nv_u:  # leaves the map through a v side after cell A
            if va != 0:
                break
            return -1.0
        vb = fl[np.uint64(base + ivb)]
        if (va | vb) != 0:
            if va != 0:
                break
            tc = ((ivb if ivb > iva else iva) - fv) / dv
            return tc if tc < max_t else -1.0
        iva = ivb
    else:
        return -1.0
    # Cell A of column k + 1 was hit: it is entered across the u-edge at t = (e + k) / |du|.
    return (e + k) / adu


@njit(cache=True, fastmath=_FM, inline="always")
def _exact_dir(flat, flat_t, nx, ny, inv_res, res, ox, oy, x_m, y_m, dx, dy, max_range_m):  # type: ignore[no-untyped-def]
    """Return metres to the first occupied cell along unit (dx, dy) (Amanatides & Woo 1987)."""
    fx = (x_m - ox) * inv_res
    fy = (y_m - oy) * inv_res
    ix = math.floor(fx)
    iy = math.floor(fy)
    if ix < 0 or ix >= nx or iy < 0 or iy >= ny:
        return _exact_outside(flat, nx, ny, inv_res, res, ox, oy, x_m, y_m, dx, dy, max_range_m)
    if flat[ix * ny + iy] != 0:
        return 0.0
    t = _exact_cells(flat, flat_t, nx, ny, fx, fy, ix, iy, dx, dy, max_range_m * inv_res)
    return t * res if t >= 0.0 else max_range_m


@njit(cache=True, fastmath=_FM)
def cast_exact(  # type: ignore[no-untyped-def]
    occupied, resolution_m, origin_x_m, origin_y_m, x_m, y_m, angle_rad, max_range_m
):
    """Return the exact range (m) on uint8 (nx, ny) ``occupied`` (Amanatides & Woo 1987)."""
    nx, ny = occupied.shape
    flat = occupied.reshape(nx * ny)
    flat_t = np.ascontiguousarray(occupied.T).reshape(nx * ny)
    return _exact_dir(
        flat, flat_t, nx, ny, 1.0 / resolution_m, resolution_m, origin_x_m, origin_y_m,
        x_m, y_m, math.cos(angle_rad), math.sin(angle_rad), max_range_m,
    )  # fmt: skip


@njit(cache=True, fastmath=_FM, inline="always")
def _exact_fan(both, nx, ny, fx, fy, ix, iy, dxs, dys, max_t, ints, flts, out):  # type: ignore[no-untyped-def]
    """Write into ``out`` (K,) the parametric distance (cells) to the first occupied cell along
    each unit direction (dxs, dys) (K,) from (fx, fy) in the free in-map cell (ix, iy); -1.0
    where there is none before max_t. The traversal of :func:`_exact_cells`, bit for bit.

    ``both`` is the C-order (nx*ny,) map followed by its transpose, so that v is always the
    contiguous axis (an offset, not a choice of array: no reference counting per ray);
    ``ints`` int64 (6, K) and ``flts`` float64 (4, K) are scratch. Two passes: every ray's
    setup first (independent, branch-free work the CPU overlaps: the divisions and roundings
    are off the traversal's critical path), then the traversals, each of which ends in one
    unpredictable loop exit.
    """
    k_rays = dxs.shape[0]
    for r in range(k_rays):
        dx = dxs[r]
        dy = dys[r]
        major = abs(dx) >= abs(dy)  # u = x
        fu = fx if major else fy
        fv = fy if major else fx
        du = dx if major else dy
        dv = dy if major else dx
        iu = ix if major else iy
        nu = nx if major else ny
        adu = abs(du)
        m = dv / adu
        pos = du > 0.0
        e = (iu + 1 - fu) if pos else (fu - iu)
        n_cols = (nu - 1 - iu) if pos else iu
        v = fv + e * m
        n_range = math.ceil(max_t * adu - e + 1.0) - 1
        ints[0, r] = 1 if major else 0
        ints[1, r] = 1 if pos else -1
        ints[2, r] = math.floor(v)
        ints[3, r] = n_range if n_range < n_cols else n_cols
        ints[4, r] = round(v * _FRAC_ONE)
        ints[5, r] = round(m * _FRAC_ONE)
        flts[0, r] = fv
        flts[1, r] = dv
        flts[2, r] = e
        flts[3, r] = adu
    for r in range(k_rays):
        major = ints[0, r] != 0
        off = 0 if major else nx * ny
        iu = ix if major else iy
        iv = iy if major else ix
        nv = ny if major else nx
        nv_u = np.uint64(nv)
        ivb = ints[2, r]
        fv = flts[0, r]
        dv = flts[1, r]
        t = -1.0
        # First column: the ray may cross a v-edge before the u-edge, into (iu, ivb) (the
        # start cell itself, free, when it does not: so read it unconditionally).
        if np.uint64(ivb) >= nv_u:
            out[r] = t
            continue
        if both[np.uint64(off + iu * nv + ivb)] != 0:
            tc = ((ivb if ivb > iv else iv) - fv) / dv
            out[r] = tc if tc < max_t else t
            continue
        n_cols = ints[3, r]
        vq = ints[4, r]
        mq = ints[5, r]
        base = off + iu * nv
        step = ints[1, r] * nv
        iva = ivb
        k = 0
        while k < n_cols:
            base += step
            vq += mq
            ivb = vq >> _FRAC_BITS
            va = both[np.uint64(base + iva)]
            if np.uint64(ivb) >= nv_u:  # leaves the map through a v side after cell A
                if va != 0:
                    t = (flts[2, r] + k) / flts[3, r]
                break
            vb = both[np.uint64(base + ivb)]
            if (va | vb) != 0:
                if va != 0:  # cell A, entered across the u-edge
                    t = (flts[2, r] + k) / flts[3, r]
                else:
                    tc = ((ivb if ivb > iva else iva) - fv) / dv
                    t = tc if tc < max_t else -1.0
                break
            iva = ivb
            k += 1
        out[r] = t


_FAN_CHUNK = 16  # poses (cells) per task of the parallel exact kernels: scratch per task


@njit(cache=True, fastmath=_FM, parallel=True)
def cast_exact_many(  # type: ignore[no-untyped-def]
    occupied, resolution_m, origin_x_m, origin_y_m, poses, beam_angles_rad, max_range_m
):
    """Return float32 (N, B) exact ranges for (N, 3) poses, (B,) beams (Amanatides & Woo 1987)."""
    nx, ny = occupied.shape
    both = np.concatenate(
        (occupied.reshape(nx * ny), np.ascontiguousarray(occupied.T).reshape(nx * ny))
    )
    flat = both[: nx * ny]
    n = poses.shape[0]
    nb = beam_angles_rad.shape[0]
    out = np.empty((n, nb), dtype=np.float32)
    cb = np.cos(beam_angles_rad)
    sb = np.sin(beam_angles_rad)
    inv_res = 1.0 / resolution_m
    max_t = max_range_m * inv_res
    cap = np.float32(max_range_m)
    for c in prange((n + _FAN_CHUNK - 1) // _FAN_CHUNK):
        dxs = np.empty(nb)
        dys = np.empty(nb)
        ints = np.empty((6, nb), dtype=np.int64)
        flts = np.empty((4, nb))
        ts = np.empty(nb)
        for i in range(c * _FAN_CHUNK, min(n, (c + 1) * _FAN_CHUNK)):
            x = poses[i, 0]
            y = poses[i, 1]
            ct = math.cos(poses[i, 2])
            st = math.sin(poses[i, 2])
            fx = (x - origin_x_m) * inv_res
            fy = (y - origin_y_m) * inv_res
            ix = math.floor(fx)
            iy = math.floor(fy)
            for b in range(nb):
                dxs[b] = ct * cb[b] - st * sb[b]
                dys[b] = st * cb[b] + ct * sb[b]
            if ix < 0 or ix >= nx or iy < 0 or iy >= ny:
                for b in range(nb):
                    out[i, b] = _exact_outside(
                        flat, nx, ny, inv_res, resolution_m, origin_x_m, origin_y_m,
                        x, y, dxs[b], dys[b], max_range_m,
                    )  # fmt: skip
            elif flat[ix * ny + iy] != 0:
                for b in range(nb):
                    out[i, b] = 0.0
            else:
                _exact_fan(both, nx, ny, fx, fy, ix, iy, dxs, dys, max_t, ints, flts, ts)
                for b in range(nb):
                    out[i, b] = ts[b] * resolution_m if ts[b] >= 0.0 else cap
    return out


# --------------------------------------------------------------------------------------------
# Bresenham (1965)
# --------------------------------------------------------------------------------------------


@njit(cache=True, fastmath=_FM, inline="always")
def _bresenham_dir(flat, nx, ny, inv_res, res, ox, oy, x_m, y_m, dx, dy, max_range_m):  # type: ignore[no-untyped-def]
    """Return metres to the first occupied cell centre on the integer line (Bresenham 1965)."""
    fx = (x_m - ox) * inv_res
    fy = (y_m - oy) * inv_res
    x0 = math.floor(fx)
    y0 = math.floor(fy)
    max_t = max_range_m * inv_res
    x1 = math.floor(fx + max_t * dx)
    y1 = math.floor(fy + max_t * dy)
    if 0 <= x0 < nx and 0 <= y0 < ny and flat[x0 * ny + y0] != 0:
        return 0.0
    ddx = abs(x1 - x0)
    ddy = -abs(y1 - y0)
    sx = 1 if x1 > x0 else (-1 if x1 < x0 else 0)
    sy = 1 if y1 > y0 else (-1 if y1 < y0 else 0)
    err = ddx + ddy
    x = x0
    y = y0
    while x != x1 or y != y1:
        e2 = 2 * err
        if e2 >= ddy:
            err += ddy
            x += sx
        if e2 <= ddx:
            err += ddx
            y += sy
        if 0 <= x < nx and 0 <= y < ny:
            if flat[x * ny + y] != 0:
                cx = x + 0.5 - fx
                cy = y + 0.5 - fy
                r = math.sqrt(cx * cx + cy * cy) * res
                return r if r < max_range_m else max_range_m
        elif ((x < 0 and sx <= 0) or (x >= nx and sx >= 0)
              or (y < 0 and sy <= 0) or (y >= ny and sy >= 0)):  # fmt: skip
            return max_range_m
    return max_range_m


@njit(cache=True, fastmath=_FM)
def cast_bresenham(  # type: ignore[no-untyped-def]
    occupied, resolution_m, origin_x_m, origin_y_m, x_m, y_m, angle_rad, max_range_m
):
    """Return the range (m) to the first occupied cell centre on the line (Bresenham 1965)."""
    nx, ny = occupied.shape
    flat = occupied.reshape(nx * ny)
    return _bresenham_dir(
        flat, nx, ny, 1.0 / resolution_m, resolution_m, origin_x_m, origin_y_m,
        x_m, y_m, math.cos(angle_rad), math.sin(angle_rad), max_range_m,
    )  # fmt: skip


@njit(cache=True, fastmath=_FM, parallel=True)
def cast_bresenham_many(  # type: ignore[no-untyped-def]
    occupied, resolution_m, origin_x_m, origin_y_m, poses, beam_angles_rad, max_range_m
):
    """Return float32 (N, B) Bresenham (1965) ranges for (N, 3) poses and (B,) beams."""
    nx, ny = occupied.shape
    flat = occupied.reshape(nx * ny)
    n = poses.shape[0]
    nb = beam_angles_rad.shape[0]
    out = np.empty((n, nb), dtype=np.float32)
    cb = np.cos(beam_angles_rad)
    sb = np.sin(beam_angles_rad)
    inv_res = 1.0 / resolution_m
    for i in prange(n):
        x = poses[i, 0]
        y = poses[i, 1]
        ct = math.cos(poses[i, 2])
        st = math.sin(poses[i, 2])
        for b in range(nb):
            dx = ct * cb[b] - st * sb[b]
            dy = st * cb[b] + ct * sb[b]
            out[i, b] = _bresenham_dir(
                flat, nx, ny, inv_res, resolution_m, origin_x_m, origin_y_m,
                x, y, dx, dy, max_range_m,
            )  # fmt: skip
    return out


# --------------------------------------------------------------------------------------------
# Ray marching on a distance transform (sphere tracing, as range_libc's RayMarching)
# --------------------------------------------------------------------------------------------

# Step = distance - _MARCH_MARGIN cells (at least _MARCH_MIN_STEP cells): the distance is from
# the cell centre, so stepping it in full can overshoot the wall by up to a cell.
_MARCH_MARGIN = 0.5
_MARCH_MIN_STEP = 0.5


@njit(cache=True, fastmath=_FM, inline="always")
def _marching_dir(flat, nx, ny, inv_res, res, ox, oy, x_m, y_m, dx, dy, max_range_m):  # type: ignore[no-untyped-def]
    """Return metres to the first occupied cell by sphere tracing on a distance field in metres."""
    fx = (x_m - ox) * inv_res
    fy = (y_m - oy) * inv_res
    max_t = max_range_m * inv_res
    t = 0.0
    while t < max_t:
        px = fx + t * dx
        py = fy + t * dy
        ix = math.floor(px)
        iy = math.floor(py)
        if 0 <= ix < nx and 0 <= iy < ny:
            d = flat[ix * ny + iy] * inv_res  # cells
            if d < 0.5:
                return t * res
            step = d - _MARCH_MARGIN
            t += step if step > _MARCH_MIN_STEP else _MARCH_MIN_STEP
        else:
            # Outside the map (free): gone for good if moving away, else jump towards the box.
            if (px < 0.0 and dx <= 0.0) or (px >= nx and dx >= 0.0):
                return max_range_m
            if (py < 0.0 and dy <= 0.0) or (py >= ny and dy >= 0.0):
                return max_range_m
            gx = -px if px < 0.0 else (px - nx if px >= nx else 0.0)
            gy = -py if py < 0.0 else (py - ny if py >= ny else 0.0)
            g = math.sqrt(gx * gx + gy * gy)
            t += g if g > _MARCH_MIN_STEP else _MARCH_MIN_STEP
    return max_range_m


@njit(cache=True, fastmath=_FM)
def cast_marching(  # type: ignore[no-untyped-def]
    distance_m, resolution_m, origin_x_m, origin_y_m, x_m, y_m, angle_rad, max_range_m
):
    """Return the range (m) by sphere tracing on a (nx, ny) distance field in metres."""
    nx, ny = distance_m.shape
    flat = distance_m.reshape(nx * ny)
    return _marching_dir(
        flat, nx, ny, 1.0 / resolution_m, resolution_m, origin_x_m, origin_y_m,
        x_m, y_m, math.cos(angle_rad), math.sin(angle_rad), max_range_m,
    )  # fmt: skip


@njit(cache=True, fastmath=_FM, parallel=True)
def cast_marching_many(  # type: ignore[no-untyped-def]
    distance_m, resolution_m, origin_x_m, origin_y_m, poses, beam_angles_rad, max_range_m
):
    """Return float32 (N, B) sphere-traced ranges on a (nx, ny) distance field for (N, 3) poses."""
    nx, ny = distance_m.shape
    flat = distance_m.reshape(nx * ny)
    n = poses.shape[0]
    nb = beam_angles_rad.shape[0]
    out = np.empty((n, nb), dtype=np.float32)
    cb = np.cos(beam_angles_rad)
    sb = np.sin(beam_angles_rad)
    inv_res = 1.0 / resolution_m
    for i in prange(n):
        x = poses[i, 0]
        y = poses[i, 1]
        ct = math.cos(poses[i, 2])
        st = math.sin(poses[i, 2])
        for b in range(nb):
            dx = ct * cb[b] - st * sb[b]
            dy = st * cb[b] + ct * sb[b]
            out[i, b] = _marching_dir(
                flat, nx, ny, inv_res, resolution_m, origin_x_m, origin_y_m,
                x, y, dx, dy, max_range_m,
            )  # fmt: skip
    return out


# --------------------------------------------------------------------------------------------
# Range table over (free cell, angle bin)
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class RangeTable:
    """Exact ranges from free cell centres: uint16 cm (n_free, n_angles), rows via int32 (nx, ny).

    ``cell_index[ix, iy]`` is the row of cell (ix, iy) in ``ranges_cm`` (-1 for cells without a
    row); ``ranges_cm[row, a]`` is the exact range in centimetres (rounded) from the cell centre
    at world angle ``a * 2 * pi / n_angles``, capped at ``max_range_m``. Rows are [cell, angle]
    so a scan's consecutive beams of one pose are one contiguous run (wrapping at n_angles).
    """

    cell_index: NDArray[np.int32]
    ranges_cm: NDArray[np.uint16]
    n_angles: int
    resolution_m: float
    origin_x_m: float
    origin_y_m: float
    max_range_m: float

    @property
    def nbytes(self) -> int:
        """Return the bytes held by the table's arrays."""
        return int(self.cell_index.nbytes + self.ranges_cm.nbytes)


@njit(cache=True, fastmath=_FM, parallel=True)
def _build_table_kernel(occupied, resolution_m, ox, oy, cells_x, cells_y, n_angles, max_range_m):  # type: ignore[no-untyped-def]
    """Return uint16 (n_free, n_angles) exact cm from cell centres (Amanatides & Woo 1987).

    The listed cells must be free cells of the map (build_range_table passes such cells).
    """
    nx, ny = occupied.shape
    both = np.concatenate(
        (occupied.reshape(nx * ny), np.ascontiguousarray(occupied.T).reshape(nx * ny))
    )
    flat = both[: nx * ny]
    n = cells_x.shape[0]
    out = np.empty((n, n_angles), dtype=np.uint16)
    step = 2.0 * math.pi / n_angles
    ca = np.empty(n_angles)
    sa = np.empty(n_angles)
    for a in range(n_angles):
        ca[a] = math.cos(a * step)
        sa[a] = math.sin(a * step)
    inv_res = 1.0 / resolution_m
    max_t = max_range_m * inv_res
    for c in prange((n + _FAN_CHUNK - 1) // _FAN_CHUNK):
        ints = np.empty((6, n_angles), dtype=np.int64)
        flts = np.empty((4, n_angles))
        ts = np.empty(n_angles)
        for i in range(c * _FAN_CHUNK, min(n, (c + 1) * _FAN_CHUNK)):
            ix = cells_x[i]
            iy = cells_y[i]
            x = ox + (ix + 0.5) * resolution_m
            y = oy + (iy + 0.5) * resolution_m
            fx = (x - ox) * inv_res
            fy = (y - oy) * inv_res
            if math.floor(fx) != ix or math.floor(fy) != iy or flat[ix * ny + iy] != 0:
                for a in range(n_angles):  # not a free cell centre: the scalar path
                    r = _exact_dir(
                        flat, both[nx * ny :], nx, ny, inv_res, resolution_m, ox, oy, x, y,
                        ca[a], sa[a], max_range_m,
                    )  # fmt: skip
                    out[i, a] = np.uint16(int(r * 100.0 + 0.5))
                continue
            _exact_fan(both, nx, ny, fx, fy, ix, iy, ca, sa, max_t, ints, flts, ts)
            for a in range(n_angles):
                r = ts[a] * resolution_m if ts[a] >= 0.0 else max_range_m
                out[i, a] = np.uint16(int(r * 100.0 + 0.5))
    return out


def build_range_table(
    ray_map: RayMap, free: NDArray[np.bool_], n_angles: int, max_range_m: float
) -> RangeTable:
    """Return a RangeTable of exact ranges from each ``free`` (nx, ny) cell centre per angle bin."""
    if free.shape != ray_map.occupied.shape:
        raise ValueError(f"free mask shape {free.shape} != map shape {ray_map.occupied.shape}")
    if n_angles < 1:
        raise ValueError(f"n_angles must be >= 1, got {n_angles}")
    if not 0.0 < max_range_m <= 655.35:
        raise ValueError(f"max_range_m must be in (0, 655.35] to fit uint16 cm, got {max_range_m}")
    cells_x, cells_y = np.nonzero(free)  # row-major order: row k is the k-th free cell in C order
    cell_index = np.full(free.shape, -1, dtype=np.int32)
    cell_index[cells_x, cells_y] = np.arange(cells_x.shape[0], dtype=np.int32)
    ranges_cm = _build_table_kernel(
        np.ascontiguousarray(ray_map.occupied, dtype=np.uint8),
        float(ray_map.resolution_m), float(ray_map.origin_x_m), float(ray_map.origin_y_m),
        cells_x.astype(np.int64), cells_y.astype(np.int64), int(n_angles), float(max_range_m),
    )  # fmt: skip
    return RangeTable(
        cell_index=cell_index,
        ranges_cm=ranges_cm,
        n_angles=int(n_angles),
        resolution_m=float(ray_map.resolution_m),
        origin_x_m=float(ray_map.origin_x_m),
        origin_y_m=float(ray_map.origin_y_m),
        max_range_m=float(max_range_m),
    )


@njit(cache=True, fastmath=_FM)
def table_range_m(  # type: ignore[no-untyped-def]
    cell_index, ranges_cm, n_angles, resolution_m, origin_x_m, origin_y_m, x_m, y_m, angle_rad
):
    """Return the tabled range (m) at the start cell and nearest angle bin; -1.0 if no row."""
    nx, ny = cell_index.shape
    ix = math.floor((x_m - origin_x_m) / resolution_m)
    iy = math.floor((y_m - origin_y_m) / resolution_m)
    if ix < 0 or ix >= nx or iy < 0 or iy >= ny:
        return -1.0
    row = cell_index[ix, iy]
    if row < 0:
        return -1.0
    a = math.floor(angle_rad * (n_angles / _TWO_PI) + 0.5) % n_angles
    return ranges_cm[row, a] * 0.01


_PREFETCH_AHEAD = 2  # poses: fetch a later pose's table row while reading this one's


@njit(cache=True, fastmath=_FM, inline="always")
def prefetch_bins(flat, base, first, span, n_angles):  # type: ignore[no-untyped-def]
    """Prefetch ``flat[base + (first + m) % n_angles]`` for m in [0, span] (uint16, 64 B lines)."""
    for m in range(0, span + 32, 32):
        a = first + (m if m < span else span)
        prefetch(flat, base + (a - n_angles if a >= n_angles else a))  # type: ignore[call-arg]


@njit(cache=True, fastmath=_FM, parallel=True)
def cast_table_many(  # type: ignore[no-untyped-def]
    cell_index, ranges_cm, n_angles, resolution_m, origin_x_m, origin_y_m,
    poses, beam_angles_rad, max_range_m,
):  # fmt: skip
    """Return float32 (N, B) tabled ranges for (N, 3) poses; 0.0 for poses whose cell has no row.

    Two passes: each pose's row first, then the lookups, prefetching a later pose's bins
    (random rows of a large table otherwise stall on memory). With every |beam| < 2 pi the
    bin wraps are branch-free selects (the loop vectorizes); else a modulo per beam.
    """
    nx, ny = cell_index.shape
    n = poses.shape[0]
    nb = beam_angles_rad.shape[0]
    out = np.empty((n, nb), dtype=np.float32)
    per_rad = n_angles / _TWO_PI
    beam_bins = beam_angles_rad * per_rad  # fractional bins relative to the pose
    inv_res = 1.0 / resolution_m
    cap = np.float32(max_range_m)
    flat = ranges_cm.reshape(ranges_cm.size)
    small = True  # every beam within one turn: bins need at most one wrap down, two up
    lo = 0.0
    hi = 0.0
    for b in range(nb):
        small = small and -n_angles < beam_bins[b] < n_angles
        lo = min(lo, beam_bins[b]) if b > 0 else beam_bins[b]
        hi = max(hi, beam_bins[b]) if b > 0 else beam_bins[b]
    span = min(int(hi - lo) + 2, n_angles - 1) if small else n_angles - 1
    first_off = int(math.floor(lo)) if small else 0
    rows = np.empty(n, dtype=np.int64)
    pose_bin = np.empty(n)
    for i in prange(n):
        ix = math.floor((poses[i, 0] - origin_x_m) * inv_res)
        iy = math.floor((poses[i, 1] - origin_y_m) * inv_res)
        row = -1
        if 0 <= ix < nx and 0 <= iy < ny:
            row = cell_index[ix, iy]
        rows[i] = row
        # Pose angle in bins, reduced to [0, n_angles) (up to rounding at the ends).
        th = poses[i, 2] * per_rad
        pose_bin[i] = th - math.floor(th / n_angles) * n_angles
    for i in prange(n):
        ahead = i + _PREFETCH_AHEAD
        if ahead < n and rows[ahead] >= 0:
            f = int(pose_bin[ahead]) + first_off
            f = f + n_angles if f < 0 else f
            prefetch_bins(flat, rows[ahead] * n_angles, f % n_angles, span, n_angles)
        row = rows[i]
        if row < 0:
            for b in range(nb):
                out[i, b] = 0.0
            continue
        base = row * n_angles
        th = pose_bin[i]
        if small:
            for b in range(nb):
                a = math.floor(th + beam_bins[b] + 0.5)  # in [-n_angles, 2 n_angles]
                a = a + n_angles if a < 0 else a
                a = a - n_angles if a >= n_angles else a
                a = a - n_angles if a >= n_angles else a
                r = np.float32(flat[base + a]) * np.float32(0.01)
                out[i, b] = r if r < cap else cap
        else:
            for b in range(nb):
                a = math.floor(th + beam_bins[b] + 0.5) % n_angles
                r = np.float32(flat[base + a]) * np.float32(0.01)
                out[i, b] = r if r < cap else cap
    return out


# --------------------------------------------------------------------------------------------
# Registry and the uniform prepared-caster API
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class RayCaster:
    """A registered caster: name and parallel ``(map args..., poses, beams, max_range)`` kernel."""

    name: str
    cast_many: Callable[..., NDArray[np.float32]]
    map_kind: str  # "occupied" (RayMap.occupied), "distance" (metres field), "table" (RangeTable)
    description: str


RAY_CASTERS: dict[str, RayCaster] = {
    "exact": RayCaster(
        "exact", cast_exact_many, "occupied", "Amanatides & Woo (1987) grid traversal, exact"
    ),
    "bresenham": RayCaster(
        "bresenham", cast_bresenham_many, "occupied",
        "Bresenham (1965) line, range to the first occupied cell's centre",
    ),
    "marching": RayCaster(
        "marching", cast_marching_many, "distance",
        "sphere tracing on a Euclidean distance transform (range_libc RayMarching)",
    ),
    "table": RayCaster(
        "table", cast_table_many, "table",
        "lookup of exact ranges from free cell centres at n_angles angle bins",
    ),
}  # fmt: skip
CASTER_NAMES: tuple[str, ...] = tuple(RAY_CASTERS)


@dataclass(frozen=True)
class PreparedCaster:
    """Caster bound to its map arrays; ``cast_many(poses, beams, max_range)`` -> float32 (N, B)."""

    caster: RayCaster
    map_args: tuple[Any, ...]

    @property
    def name(self) -> str:
        """Return the registered caster name."""
        return self.caster.name

    def cast_many(
        self, poses: NDArray[np.float64], beam_angles_rad: NDArray[np.float64], max_range_m: float
    ) -> NDArray[np.float32]:
        """Return float32 (N, B) ranges for (N, 3) laser poses and (B,) beam angles (rel. theta)."""
        p = np.ascontiguousarray(poses, dtype=np.float64)
        if p.ndim != 2 or p.shape[1] != 3:
            raise ValueError(f"poses must have shape (N, 3), got {p.shape}")
        b = np.ascontiguousarray(beam_angles_rad, dtype=np.float64).reshape(-1)
        out: NDArray[np.float32] = self.caster.cast_many(*self.map_args, p, b, float(max_range_m))
        return out


def make_caster(
    name: str,
    grid: OccupancyGrid | None = None,
    *,
    occupied_threshold: float = 0.35,
    ray_map: RayMap | None = None,
    distance_m: NDArray[np.floating] | None = None,
    range_table: RangeTable | None = None,
    n_angles: int = 360,
    table_max_range_m: float = 81.91,
) -> PreparedCaster:
    """Return the named caster bound to its prepared map, building what is missing from ``grid``.

    ``"exact"`` / ``"bresenham"`` need a RayMap (from ``ray_map`` or ``grid``); ``"marching"``
    needs a distance field (``distance_m`` or computed from the RayMap); ``"table"`` uses
    ``range_table`` when given (e.g. from ``pipeline.cache.load_or_build_range_table``), else
    builds one from ``grid`` with ``n_angles`` and ``table_max_range_m`` (seconds on Wean).
    """
    if name not in RAY_CASTERS:
        raise ValueError(f"unknown ray caster {name!r}; choose one of {', '.join(CASTER_NAMES)}")
    caster = RAY_CASTERS[name]
    if caster.map_kind == "table" and range_table is not None:
        t = range_table
        return PreparedCaster(
            caster,
            (t.cell_index, t.ranges_cm, t.n_angles, t.resolution_m, t.origin_x_m, t.origin_y_m),
        )
    if ray_map is None:
        if grid is None:
            raise ValueError(f"caster {name!r} needs a grid or prepared map arrays")
        ray_map = prepare_ray_map(grid, occupied_threshold)
    geometry = (ray_map.resolution_m, ray_map.origin_x_m, ray_map.origin_y_m)
    if caster.map_kind == "occupied":
        return PreparedCaster(caster, (ray_map.occupied, *geometry))
    if caster.map_kind == "distance":
        dist = (
            prepare_distance_map(ray_map)
            if distance_m is None
            else np.ascontiguousarray(distance_m, dtype=np.float32)
        )
        return PreparedCaster(caster, (dist, *geometry))
    free = ray_map.occupied == 0
    t = build_range_table(ray_map, free, n_angles, table_max_range_m)
    return PreparedCaster(
        caster, (t.cell_index, t.ranges_cm, t.n_angles, t.resolution_m, t.origin_x_m, t.origin_y_m)
    )
