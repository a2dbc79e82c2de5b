"""Exact ray casting: Amanatides & Woo (1987) voxel traversal, exact up to float64 rounding.

"A Fast Voxel Traversal Algorithm for Ray Tracing", Eurographics 1987. A scalar kernel
(:func:`cast_exact`) and parallel ones: map arrays, poses (N, 3) ``x_m, y_m, theta_rad`` of
the laser, beam angles (B,) relative to theta, max range -> float32 (N, B). Semantics as in
:mod:`mcl.raycast.ray_map`. :func:`cast_exact_prepared_many` takes the map arguments of
:func:`exact_map_args` (the occupied mask and its Chebyshev clearance, :mod:`mcl.raycast.skip`,
prepared once) and skips empty space with results bit-identical to the scalar traversal;
:func:`cast_exact_many` prepares them on each call.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, prange
from numpy.typing import NDArray

from mcl.raycast.ray_map import KERNEL_FASTMATH as _FM
from mcl.raycast.skip import clearance_both, unit_clearance_both

__all__ = ["cast_exact", "cast_exact_many", "cast_exact_prepared_many", "exact_map_args"]

_BIG = 1.0e30  # "never" in parametric distance (cells); finite so that fastmath stays safe.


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


@njit(cache=True, fastmath=_FM, error_model="numpy")  # x / 0.0 is inf, as in the fans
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


# Clearance up to which the fan steps single columns before it starts to skip: next to
# walls, where skips are short, single steps cost less.
_PLAIN_MAX = 4
# int64 scratch rows per ray of the fan. Setup: major axis, sign of du, floor(v), columns,
# fixed-point v and slope. For rays going on to skipping: nv, column step, iva, the columns,
# v, slope, column offset, clearance, (row 8) the list of those rays, columns done.
_FAN_INTS = 10
_IDLE_COLS = 1 << 62  # column count of the idle ray: never reached


@njit(cache=True, fastmath=_FM, error_model="numpy")
def _ray_end(kind, flts, r, k, iva, ivb, max_t):  # type: ignore[no-untyped-def]
    """Return fan ray r's parametric distance (cells) for the end ``kind`` (1 none, 2 A, 3 B)."""
    if kind == 2:  # cell A of column k + 1, entered across the u-edge at t = (e + k) / |du|
        return (flts[2, r] + k) / flts[3, r]
    if kind == 3:  # cell B (row ivb, entered from row iva across the v-edge)
        tc = ((ivb if ivb > iva else iva) - flts[0, r]) / flts[1, r]
        return tc if tc < max_t else -1.0
    return -1.0


@njit(cache=True, fastmath=_FM, inline="always")
def _ray_first(codes, nx, ny, ix, iy, ints, flts, r):  # type: ignore[no-untyped-def]
    """Return (kind, base, vq, iva, ivb, k, c, step, nv): fan ray r through its first columns.

    The start column, then single columns (:func:`_exact_cells`) until one's cell of clearance
    c > _PLAIN_MAX. kind 0: the ray goes on from there (the state of :func:`_ray_step`, k >= 1
    columns done), else how it ended (:func:`_ray_end`). The start column's v-cell is floor(v)
    at the first u-edge, which the fixed-point v may round up from: no skip starts there; after
    a column, v's cells are the fixed point's.
    """
    major = ints[0, r] != 0
    off = 0 if major else nx * ny
    iu = ix if major else iy
    iv = iy if major else ix
    nv = ny if major else nx
    ivb = ints[2, r]
    base = off + iu * nv
    # The ray may cross a v-edge before the u-edge, into (iu, ivb) (the start cell itself,
    # free, when it does not: so read it unconditionally).
    if np.uint64(ivb) >= np.uint64(nv):
        return 1, base, 0, iv, ivb, 0, 0, 0, nv
    if codes[np.uint64(base + ivb)] == 0:
        return 3, base, 0, iv, ivb, 0, 0, 0, nv
    if ints[3, r] < 1:
        return 1, base, 0, iv, ivb, 0, 0, 0, nv
    step = ints[1, r] * nv
    n_cols = ints[3, r]
    mq = ints[5, r]
    vq = ints[4, r]
    iva = ivb
    k = 0
    while True:
        base += step
        vq += mq
        ivb = vq >> _FRAC_BITS
        va = codes[np.uint64(base + iva)]
        if np.uint64(ivb) >= np.uint64(nv):  # leaves the map through a v side after cell A
            return (2 if va == 0 else 1), base, vq, iva, ivb, k, 0, step, nv
        vb = codes[np.uint64(base + ivb)]
        if va == 0:
            return 2, base, vq, iva, ivb, k, 0, step, nv
        if vb == 0:
            return 3, base, vq, iva, ivb, k, 0, step, nv
        k += 1
        iva = ivb
        if k >= n_cols:
            return 1, base, vq, iva, ivb, k, 0, step, nv
        if vb > _PLAIN_MAX:
            return 0, base, vq, iva, ivb, k, np.int64(vb), step, nv


@njit(cache=True, fastmath=_FM, inline="always")
def _ray_step(codes, base, vq, iva, k, c, step, mq, n_cols, nv):  # type: ignore[no-untyped-def]
    """Return (kind, base, vq, iva, ivb, k, c) after a skip and one column; kind 0: go on.

    State (k >= 1): ``base`` the offset of column k in ``codes`` (column 0 holds the start),
    ``vq`` v at the u-edge after column k in fixed point, ``iva`` its cell, ``c`` the
    clearance of cell (k, iva), ``k`` the columns done of ``n_cols``. Every cell the next
    s <= c - 1 columns read is within Chebyshev distance s of (k, iva) (v moves at most one
    cell per column), hence free and in the map: skip s columns (s = 0 next to an obstacle;
    no branch), then step one column as :func:`_exact_cells`. kind 1: no hit within the
    columns; 2: cell A of column k + 1; 3: cell B (rows iva, ivb).
    """
    s = min(c - 1, n_cols - k)
    base += s * step
    vq += s * mq
    iva = vq >> _FRAC_BITS
    k += s
    if k >= n_cols:
        return 1, base, vq, iva, iva, k, c
    base += step
    vq += mq
    ivb = vq >> _FRAC_BITS
    va = codes[np.uint64(base + iva)]
    if np.uint64(ivb) >= np.uint64(nv):  # leaves the map through a v side after cell A
        return (2 if va == 0 else 1), base, vq, iva, ivb, k, c
    vb = codes[np.uint64(base + ivb)]
    if va == 0:
        return 2, base, vq, iva, ivb, k, c
    if vb == 0:
        return 3, base, vq, iva, ivb, k, c
    return 0, base, vq, ivb, ivb, k + 1, np.int64(vb)


@njit(cache=True, fastmath=_FM, error_model="numpy")
def _ray_next(ints, q, n_long, ix, iy, ny):  # type: ignore[no-untyped-def]
    """Return (q, r, base, vq, iva, k, c, step, mq, n_cols, nv): the q-th ray going on.

    Past the last one, an idle ray (r = -1) that never ends: it stays in the free start cell.
    """
    if q >= n_long:
        return q, -1, ix * ny, iy << _FRAC_BITS, iy, 0, 1, 0, 0, _IDLE_COLS, ny
    r = ints[8, q]
    return (q + 1, r, ints[6, r], ints[4, r], ints[2, r], ints[9, r], ints[7, r], ints[1, r],
            ints[5, r], ints[3, r], ints[0, r])  # fmt: skip


@njit(cache=True, fastmath=_FM, inline="always")
def _exact_fan(codes, nx, ny, fx, fy, ix, iy, dxs, dys, max_t, ints, flts, out):  # type: ignore[no-untyped-def]
    """Write into ``out`` (K,) the parametric distance (cells) to the first occupied cell along
    each unit direction (dxs, dys) (K,) from (fx, fy) in the free in-map cell (ix, iy); -1.0
    where there is none before max_t. The traversal of :func:`_exact_cells`, bit for bit.

    ``codes`` is :func:`mcl.raycast.skip.clearance_both` of the map: the C-order (nx*ny,)
    Chebyshev clearance (0 = occupied) followed by that of the transpose, so that v is always
    the contiguous axis (an offset, not a choice of array: no reference counting per ray).
    ``ints`` int64 (_FAN_INTS, K) and ``flts`` float64 (4, K) are scratch. Three passes:
    every ray's setup (independent, branch-free work the CPU overlaps); its first columns, one
    at a time while next to obstacles (:func:`_ray_first`); then the rays that go on, two at
    a time in turns, one skip and column each per turn (a skip's next address depends on the
    clearance just read: the turns overlap those reads), a ray that ends replaced by the next.

    Empty-space skipping (Cohen & Sheffer 1994): from a free cell of clearance c the next
    s <= c - 1 columns read only free in-map cells; the traversal adds s steps at once to
    the column, the column count and the integer fixed-point v, which is what s single steps
    give, so every hit (its column and v cells, hence its distance) is unchanged.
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
        # Column k >= 1 is entered at t_k = (e + k - 1) / |du|; it counts while t_k < max_t.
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
    n_long = 0  # rays going on to skipping, listed in ints[8]
    for r in range(k_rays):
        kind, base, vq, iva, ivb, k, c, step, nv = _ray_first(codes, nx, ny, ix, iy, ints, flts, r)
        if kind != 0:
            out[r] = _ray_end(kind, flts, r, k, iva, ivb, max_t)
            continue
        ints[9, r] = k
        ints[0, r] = nv
        ints[1, r] = step
        ints[2, r] = iva
        ints[4, r] = vq
        ints[6, r] = base
        ints[7, r] = c
        ints[8, n_long] = r
        n_long += 1
    q = 0
    q, r0, base0, vq0, iva0, j0, c0, step0, mq0, n0, nv0 = _ray_next(ints, q, n_long, ix, iy, ny)
    q, r1, base1, vq1, iva1, j1, c1, step1, mq1, n1, nv1 = _ray_next(ints, q, n_long, ix, iy, ny)
    left = n_long
    while left > 0:
        while True:
            end0, base0, vq0, iva0, ivb0, j0, c0 = _ray_step(
                codes, base0, vq0, iva0, j0, c0, step0, mq0, n0, nv0
            )
            end1, base1, vq1, iva1, ivb1, j1, c1 = _ray_step(
                codes, base1, vq1, iva1, j1, c1, step1, mq1, n1, nv1
            )
            if (end0 | end1) != 0:
                break
        if end0 != 0:
            out[r0] = _ray_end(end0, flts, r0, j0, iva0, ivb0, max_t)
            left -= 1
            q, r0, base0, vq0, iva0, j0, c0, step0, mq0, n0, nv0 = _ray_next(
                ints, q, n_long, ix, iy, ny
            )
        if end1 != 0:
            out[r1] = _ray_end(end1, flts, r1, j1, iva1, ivb1, max_t)
            left -= 1
            q, r1, base1, vq1, iva1, j1, c1, step1, mq1, n1, nv1 = _ray_next(
                ints, q, n_long, ix, iy, ny
            )


_FAN_CHUNK = 16  # poses (cells) per task of the parallel exact kernels: scratch per task


def exact_map_args(
    occupied: NDArray[np.uint8], resolution_m: float, origin_x_m: float, origin_y_m: float
) -> tuple[object, ...]:
    """Return the map arguments of :func:`cast_exact_prepared_many` for uint8 (nx, ny) ``occupied``.

    (occupied, its :func:`~mcl.raycast.skip.clearance_both` codes, resolution, origin x, y):
    prepared once per map, not per call.
    """
    occ = np.ascontiguousarray(occupied, dtype=np.uint8)
    return (occ, clearance_both(occ), float(resolution_m), float(origin_x_m), float(origin_y_m))


@njit(cache=True, fastmath=_FM, parallel=True)
def cast_exact_prepared_many(  # type: ignore[no-untyped-def]
    occupied, codes, resolution_m, origin_x_m, origin_y_m, poses, beam_angles_rad, max_range_m
):
    """Return float32 (N, B) exact ranges for (N, 3) poses, (B,) beams (Amanatides & Woo 1987).

    Map arguments from :func:`exact_map_args`; the results of :func:`cast_exact_many`.
    """
    nx, ny = occupied.shape
    flat = occupied.reshape(nx * ny)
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
        ints = np.empty((_FAN_INTS, nb), dtype=np.int64)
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
                _exact_fan(codes, nx, ny, fx, fy, ix, iy, dxs, dys, max_t, ints, flts, ts)
                for b in range(nb):
                    out[i, b] = ts[b] * resolution_m if ts[b] >= 0.0 else cap
    return out


_SKIP_RAYS_PER_CELL = 1.0 / 32.0  # cast_exact_many prepares the clearance from these rays/cell


def cast_exact_many(
    occupied: NDArray[np.uint8],
    resolution_m: float,
    origin_x_m: float,
    origin_y_m: float,
    poses: NDArray[np.float64],
    beam_angles_rad: NDArray[np.float64],
    max_range_m: float,
) -> NDArray[np.float32]:
    """Return float32 (N, B) exact ranges for (N, 3) poses, (B,) beams (Amanatides & Woo 1987).

    Prepares the map on every call: the clearance codes (about 4 ns per cell), or for fewer
    rays than 1/32 of the cells the codes that never skip (a copy; the same results, each
    ray slower); :func:`exact_map_args` and :func:`cast_exact_prepared_many` prepare it once.
    """
    occ = np.ascontiguousarray(occupied, dtype=np.uint8)
    p = np.ascontiguousarray(poses, dtype=np.float64)
    b = np.ascontiguousarray(beam_angles_rad, dtype=np.float64)
    many = p.shape[0] * b.shape[0] >= _SKIP_RAYS_PER_CELL * occ.size
    codes = clearance_both(occ) if many else unit_clearance_both(occ)
    out: NDArray[np.float32] = cast_exact_prepared_many(
        occ, codes, float(resolution_m), float(origin_x_m), float(origin_y_m), p, b,
        float(max_range_m),
    )  # fmt: skip
    return out
