"""Exact ray casting: Amanatides & Woo (1987) voxel traversal, exact up to float64 rounding.

"A Fast Voxel Traversal Algorithm for Ray Tracing", Eurographics 1987. A scalar kernel
(:func:`cast_exact`) and a parallel one (:func:`cast_exact_many`): map arrays, poses (N, 3)
``x_m, y_m, theta_rad`` of the laser, beam angles (B,) relative to theta, max range ->
float32 (N, B). Semantics as in :mod:`mcl.raycast.ray_map`.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

from mcl.raycast.ray_map import KERNEL_FASTMATH as _FM

__all__ = ["cast_exact", "cast_exact_many"]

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
