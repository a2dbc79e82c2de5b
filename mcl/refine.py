"""Local refinement of whole candidate paths: the MAP path near a traced one, map + odometry.

An ancestral path (mcl.smooth) is made of cluster means: each carries the motion noise its
particles drew and, early on, the spread of a wide cluster, so two runs that hold the same
basin trace copies of it that differ by centimetres, and a sharp end-point score (sigma 10 cm)
ranks those copies thousands of nats apart. ``refine_paths`` moves every pose of a path, a
little, to the minimum of

    E(x_0:T) = sum_t sum_k -log(z_hit N(d_tk; 0, sigma_hit) + z_rand / z_max)
             + sum_t 1/2 |x_t - f(x_t-1, u_t)|^2_Sigma_t

the end-point (likelihood-field, Thrun Table 6.3) energy of every scan plus the odometry
motion prior between consecutive scans: the negative log path posterior, up to a constant, of
a smoother (Thrun section 11.4 writes the same sum of measurement and motion terms for
GraphSLAM; here the map is given, as in scan-to-map matching, Kohlbrecher et al. 2011). The
end point's distance d_tk is its *signed* distance to the obstacles' surface, interpolated
bilinearly (mcl.distance.signed_distance_m), so that the energy varies below the cell size and
an end point that sinks into a wall is penalized as one that falls short of it: with the
plain distance to the nearest occupied cell, the best pose for a scan of a simulated log lay
6-31 cm ahead of the true one (15 scans checked), the end points of the beams ahead sunk into
the walls, and the refined path's median error was 12 cm (1.6 cm with the signed distance).

Where the traced path jumps (a relocalization in the genealogy, or a kidnapping), the prior
does not tie the two sides, and the jump is first moved to the scan where the end points
switch from the segment before to the segment after, both carried across it by the odometry:
the genealogy relocalizes only when injected particles take over, often seconds after the
robot was carried off.

The minimizer is Levenberg-Marquardt (Marquardt 1963) on the Gauss-Newton normal equations,
which are block tridiagonal (each odometry term couples two consecutive scans) and solved
exactly in O(S) by the block Thomas algorithm, so a correction anchored at a corridor's end
reaches its whole length in one step; the end-point terms are linearized by iteratively
reweighted least squares. Every per-scan term is computed in parallel and summed in scan
order, so the result is bit-identical whatever the thread count.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np
from numba import njit, prange

from mcl.distance import distance_transform_m, signed_distance_m
from mcl.motion import compose_delta, odometry_delta, wrap_angle
from mcl.sensor import laser_pose
from mcl.types import F64

__all__ = ["RefineParams", "path_energy", "refine_paths"]


@dataclass(frozen=True)
class RefineParams:
    """The end-point model, odometry prior, jumps and iterations of ``refine_paths``.

    - ``sigma_hit_m``, ``z_rand``, ``max_distance_m``, ``beam_step``: the end-point model
      (Thrun Table 6.3): std of the Gaussian on an end point's obstacle distance (m), weight of
      the uniform part (z_hit = 1 - z_rand), distance clamp (m), every beam_step-th beam.
    - ``odom_sigma_m`` + ``odom_sigma_per_m`` x distance driven: std (m) of each position
      component of a scan's pose about the odometry's prediction from the previous scan.
    - ``odom_sigma_rad`` + ``odom_sigma_per_turn`` x angle turned: std (rad) of its heading.
    - ``iterations``: at most this many Levenberg-Marquardt steps per path (count);
      ``tolerance_nats``: stop when a step lowers E by less (nats).
    - ``break_m`` / ``break_rad``: where the input path moves more than this beyond what the
      odometry explains between two scans (a relocalization in the genealogy, or a
      kidnapping), the two sides are not tied by the prior (m / rad).
    - ``move_breaks``: first move each such jump to the scan the end points choose: the
      segments on both sides are carried across it by the odometry and the jump goes where
      the scans switch from fitting one to fitting the other (bool).
    - ``move_across``: carry each segment back over earlier jumps too, from the last jump
      back (a relocalization after a kidnapping often comes as a burst of jumps) (bool).
    """

    sigma_hit_m: float = 0.1
    z_rand: float = 0.1
    max_distance_m: float = 1.0
    beam_step: int = 2
    odom_sigma_m: float = 0.002
    odom_sigma_per_m: float = 0.05
    odom_sigma_rad: float = 0.002
    odom_sigma_per_turn: float = 0.05
    iterations: int = 20
    tolerance_nats: float = 1.0
    break_m: float = 0.5
    break_rad: float = 0.5
    move_breaks: bool = True
    move_across: bool = False

    def __post_init__(self) -> None:
        if not (self.sigma_hit_m > 0 and self.max_distance_m > 0 and 0 < self.z_rand < 1):
            raise ValueError("need sigma_hit_m > 0, max_distance_m > 0 and 0 < z_rand < 1")
        if self.beam_step < 1 or self.iterations < 0:
            raise ValueError("need beam_step >= 1 and iterations >= 0")
        if not (self.odom_sigma_m > 0 and self.odom_sigma_rad > 0):
            raise ValueError("need odom_sigma_m > 0 and odom_sigma_rad > 0")
        if self.odom_sigma_per_m < 0 or self.odom_sigma_per_turn < 0:
            raise ValueError("odom_sigma_per_m and odom_sigma_per_turn must be >= 0")
        if not (self.tolerance_nats >= 0 and self.break_m > 0 and self.break_rad > 0):
            raise ValueError("need tolerance_nats >= 0, break_m > 0 and break_rad > 0")


_TABLE_STEP_M = 0.001  # resolution of the tabulated -log p(d)


def _cost_table(p: RefineParams, range_max_m: float) -> F64:
    """Return float64 (L,): -log(z_hit N(d; 0, sigma) + z_rand / z_max) at d = 0, 1 mm, ..."""
    d = np.arange(int(math.ceil(p.max_distance_m / _TABLE_STEP_M)) + 2) * _TABLE_STEP_M
    d = np.minimum(d, p.max_distance_m)
    norm = (1.0 - p.z_rand) / (p.sigma_hit_m * math.sqrt(2.0 * math.pi))
    out: F64 = -np.log(norm * np.exp(-0.5 * (d / p.sigma_hit_m) ** 2) + p.z_rand / range_max_m)
    return out


@njit(cache=True)
def _bilinear(dist, ex, ey, res, ox, oy):  # type: ignore[no-untyped-def]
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
def _map_cost(x, y, th, off, bx, by, nb, dist, res, ox, oy, table, dmax):  # type: ignore[no-untyped-def]
    """Return one pose's end-point energy: the sum over its nb laser-frame end points (bx, by)."""
    lx, ly, lt = laser_pose(x, y, th, off)
    c = math.cos(lt)
    s = math.sin(lt)
    inv = 1.0 / _TABLE_STEP_M
    e = 0.0
    for k in range(nb):
        ex = lx + c * bx[k] - s * by[k]
        ey = ly + s * bx[k] + c * by[k]
        inside, d, _, _ = _bilinear(dist, ex, ey, res, ox, oy)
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
def _odom_cost(a, b, oa, ob, sig):  # type: ignore[no-untyped-def]
    """Return 1/2 |b - f(a, oa -> ob)|^2 / sigma^2 of poses a, b (3,); sig (sigma_m, sigma_rad)."""
    pred = compose_delta(a, oa, ob)
    dx = b[0] - pred[0]
    dy = b[1] - pred[1]
    dt = wrap_angle(b[2] - pred[2])
    return 0.5 * ((dx * dx + dy * dy) / (sig[0] * sig[0]) + dt * dt / (sig[1] * sig[1]))


@njit(cache=True, parallel=True)
def _energy_terms(path, odom, sig, off, bx, by, nb, dist, res, ox, oy, table, dmax):  # type: ignore[no-untyped-def]
    """Return float64 (S,): scan t's end-point energy plus its odometry term from t - 1."""
    s = path.shape[0]
    out = np.empty(s)
    for t in prange(s):
        e = _map_cost(path[t, 0], path[t, 1], path[t, 2], off[t], bx[t], by[t], nb[t], dist, res,
                      ox, oy, table, dmax)  # fmt: skip
        if t > 0:
            e += _odom_cost(path[t - 1], path[t], odom[t - 1], odom[t], sig[t])
        out[t] = e
    return out


@njit(cache=True)
def _sum_ordered(a):  # type: ignore[no-untyped-def]
    """Return the sum of (S,) in index order (the same bits whatever the thread count)."""
    e = 0.0
    for v in a:
        e += v
    return e


@njit(cache=True, parallel=True)
def _normal_blocks(path, odom, sig, off, bx, by, nb, dist, res, ox, oy, sigma, z_rand, range_max):  # type: ignore[no-untyped-def]
    """Return (diag (S, 3, 3), lower (S, 3, 3), gradient (S, 3)) of the Gauss-Newton system.

    The end-point terms are linearized by iteratively reweighted least squares: a beam whose
    end point lies d from an obstacle contributes weight r(d) / sigma^2 to the residual d,
    r(d) its Gaussian responsibility against the uniform part (the exact gradient of
    -log(z_hit N + z_rand / z_max)). ``lower[t]`` couples scan t to scan t - 1.
    """
    s = path.shape[0]
    diag = np.zeros((s, 3, 3))
    lower = np.zeros((s, 3, 3))
    grad = np.zeros((s, 3))
    odo = np.zeros((s, 7))  # per odometry term t: residual (3), F's f02, f12, w_xy, w_theta
    norm = (1.0 - z_rand) / (sigma * math.sqrt(2.0 * math.pi))
    floor = z_rand / range_max
    inv_s2 = 1.0 / (sigma * sigma)
    for t in prange(s):
        x = path[t, 0]
        y = path[t, 1]
        th = path[t, 2]
        lx, ly, lt = laser_pose(x, y, th, off[t])
        c = math.cos(lt)
        sn = math.sin(lt)
        h = np.zeros((3, 3))
        g = np.zeros(3)
        for k in range(nb[t]):
            ex = lx + c * bx[t, k] - sn * by[t, k]
            ey = ly + sn * bx[t, k] + c * by[t, k]
            inside, d, gx, gy = _bilinear(dist, ex, ey, res, ox, oy)
            if not inside:
                continue
            pg = norm * math.exp(-0.5 * d * d * inv_s2)
            w = pg / (pg + floor) * inv_s2
            j_x = gx
            j_y = gy
            j_t = gx * -(ey - y) + gy * (ex - x)
            jj = (j_x, j_y, j_t)
            for a in range(3):
                g[a] += w * d * jj[a]
                for b in range(3):
                    h[a, b] += w * jj[a] * jj[b]
        if t > 0:  # odometry term t: r = p_t - f(p_t-1), dr/dp_t = I, dr/dp_t-1 = -F
            a_pose = path[t - 1]
            pred = compose_delta(a_pose, odom[t - 1], odom[t])
            r0 = x - pred[0]
            r1 = y - pred[1]
            r2 = wrap_angle(th - pred[2])
            wxy = 1.0 / (sig[t, 0] * sig[t, 0])
            wth = 1.0 / (sig[t, 1] * sig[t, 1])
            h[0, 0] += wxy
            h[1, 1] += wxy
            h[2, 2] += wth
            g[0] += wxy * r0
            g[1] += wxy * r1
            g[2] += wth * r2
            # F = [[1, 0, -(pred_y - y_a)], [0, 1, pred_x - x_a], [0, 0, 1]]
            f02 = -(pred[1] - a_pose[1])
            f12 = pred[0] - a_pose[0]
            odo[t, 0] = r0
            odo[t, 1] = r1
            odo[t, 2] = r2
            odo[t, 3] = f02
            odo[t, 4] = f12
            odo[t, 5] = wxy
            odo[t, 6] = wth
            # lower[t] = -W F (block row t, column t - 1)
            lower[t, 0, 0] = -wxy
            lower[t, 0, 2] = -wxy * f02
            lower[t, 1, 1] = -wxy
            lower[t, 1, 2] = -wxy * f12
            lower[t, 2, 2] = -wth
        for a in range(3):
            grad[t, a] = g[a]
            for b in range(3):
                diag[t, a, b] = h[a, b]
    # The odometry terms' share of scan t - 1: F^T W F in its block, -F^T W r in its gradient.
    for t in range(1, s):
        r0, r1, r2 = odo[t, 0], odo[t, 1], odo[t, 2]
        f02, f12, wxy, wth = odo[t, 3], odo[t, 4], odo[t, 5], odo[t, 6]
        diag[t - 1, 0, 0] += wxy
        diag[t - 1, 1, 1] += wxy
        diag[t - 1, 0, 2] += wxy * f02
        diag[t - 1, 2, 0] += wxy * f02
        diag[t - 1, 1, 2] += wxy * f12
        diag[t - 1, 2, 1] += wxy * f12
        diag[t - 1, 2, 2] += wxy * (f02 * f02 + f12 * f12) + wth
        grad[t - 1, 0] -= wxy * r0
        grad[t - 1, 1] -= wxy * r1
        grad[t - 1, 2] -= wxy * (f02 * r0 + f12 * r1) + wth * r2
    return diag, lower, grad


@njit(cache=True)
def _inv3_into(m, out):  # type: ignore[no-untyped-def]
    """Write the inverse of the (3, 3) matrix m into out (3, 3), by cofactors."""
    a, b, c = m[0, 0], m[0, 1], m[0, 2]
    d, e, f = m[1, 0], m[1, 1], m[1, 2]
    g, h, i = m[2, 0], m[2, 1], m[2, 2]
    co0 = e * i - f * h
    co1 = f * g - d * i
    co2 = d * h - e * g
    det = a * co0 + b * co1 + c * co2
    out[0, 0] = co0 / det
    out[1, 0] = co1 / det
    out[2, 0] = co2 / det
    out[0, 1] = (c * h - b * i) / det
    out[1, 1] = (a * i - c * g) / det
    out[2, 1] = (b * g - a * h) / det
    out[0, 2] = (b * f - c * e) / det
    out[1, 2] = (c * d - a * f) / det
    out[2, 2] = (a * e - b * d) / det


@njit(cache=True)
def _solve_block_tridiagonal(diag, lower, rhs, damping):  # type: ignore[no-untyped-def]
    """Return x (S, 3) solving the symmetric block-tridiagonal system (block Thomas algorithm).

    Block row t is lower[t] x[t-1] + (diag[t] + damping diag(diag[t])) x[t] + lower[t+1]^T
    x[t+1] = rhs[t]; the Levenberg-Marquardt damping scales the diagonal (Marquardt 1963).
    The 3 x 3 products are written out, without temporaries (5x faster than with them).
    """
    s = diag.shape[0]
    inv = np.empty((s, 3, 3))
    dprime = np.empty((s, 3))
    m = np.empty((3, 3))
    f = np.empty((3, 3))
    r = np.empty(3)
    for t in range(s):
        for i in range(3):
            for j in range(3):
                m[i, j] = diag[t, i, j]
            m[i, i] += damping * diag[t, i, i] + 1e-9
            r[i] = rhs[t, i]
        if t > 0:  # eliminate x[t-1]: f = lower[t] inv[t-1], m -= f lower[t]^T, r -= f d'[t-1]
            for i in range(3):
                for j in range(3):
                    acc = 0.0
                    for k in range(3):
                        acc += lower[t, i, k] * inv[t - 1, k, j]
                    f[i, j] = acc
            for i in range(3):
                for j in range(3):
                    acc = 0.0
                    for k in range(3):
                        acc += f[i, k] * lower[t, j, k]
                    m[i, j] -= acc
            for i in range(3):
                acc = 0.0
                for k in range(3):
                    acc += f[i, k] * dprime[t - 1, k]
                r[i] -= acc
        _inv3_into(m, inv[t])
        for i in range(3):
            dprime[t, i] = r[i]
    x = np.empty((s, 3))
    for i in range(3):
        acc = 0.0
        for k in range(3):
            acc += inv[s - 1, i, k] * dprime[s - 1, k]
        x[s - 1, i] = acc
    v = np.empty(3)
    for t in range(s - 2, -1, -1):  # back substitution: x[t] = inv[t] (d'[t] - lower[t+1]^T x[t+1])
        for i in range(3):
            acc = 0.0
            for k in range(3):
                acc += lower[t + 1, k, i] * x[t + 1, k]
            v[i] = dprime[t, i] - acc
        for i in range(3):
            acc = 0.0
            for k in range(3):
                acc += inv[t, i, k] * v[k]
            x[t, i] = acc
    return x


@dataclass(frozen=True)
class _Problem:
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


def _problem(
    odom: F64, laser_offset: F64, ranges_m: F64, beam_angles_rad: F64, range_max_m: float,
    occupied: np.ndarray, resolution_m: float, origin_x_m: float, origin_y_m: float,
    p: RefineParams, signed: bool = True,
) -> _Problem:  # fmt: skip
    r = np.asarray(ranges_m, dtype=np.float64)[:, :: p.beam_step]
    a = np.asarray(beam_angles_rad, dtype=np.float64)[:: p.beam_step]
    valid = r < range_max_m
    order = np.argsort(~valid, axis=1, kind="stable")  # valid beams first, in beam order
    rs = np.take_along_axis(r, order, axis=1)
    as_ = a[order]
    bx = np.ascontiguousarray(np.where(np.take_along_axis(valid, order, 1), rs * np.cos(as_), 0.0))
    by = np.ascontiguousarray(np.where(np.take_along_axis(valid, order, 1), rs * np.sin(as_), 0.0))
    o = np.ascontiguousarray(odom, dtype=np.float64)
    d = np.zeros(o.shape[0])
    turn = np.zeros(o.shape[0])
    d[1:] = np.hypot(np.diff(o[:, 0]), np.diff(o[:, 1]))
    turn[1:] = np.abs((np.diff(o[:, 2]) + math.pi) % (2.0 * math.pi) - math.pi)
    sig = np.stack(
        [p.odom_sigma_m + p.odom_sigma_per_m * d, p.odom_sigma_rad + p.odom_sigma_per_turn * turn],
        axis=1,
    )
    if signed:
        sdf = signed_distance_m(occupied, resolution_m)
    else:  # to the nearest obstacle cell's edge, 0 inside: max(distance to its centre - half, 0)
        sdf = np.maximum(distance_transform_m(occupied, resolution_m) - 0.5 * resolution_m, 0.0)
    dist = np.ascontiguousarray(np.clip(sdf, -p.max_distance_m, p.max_distance_m))
    return _Problem(
        o, np.ascontiguousarray(sig), np.ascontiguousarray(laser_offset, dtype=np.float64), bx,
        by, valid.sum(axis=1).astype(np.int64), dist, float(resolution_m), float(origin_x_m),
        float(origin_y_m), _cost_table(p, range_max_m), float(p.max_distance_m),
    )  # fmt: skip


def _check(paths: F64, odom: F64) -> F64:
    arr = np.ascontiguousarray(paths, dtype=np.float64)
    if arr.ndim != 3 or arr.shape[2] != 3 or arr.shape[1] != np.asarray(odom).shape[0]:
        raise ValueError(f"paths must be (C, S, 3) with S = {np.asarray(odom).shape[0]} scans")
    if not np.all(np.isfinite(arr)):
        raise ValueError("paths must be finite")
    return arr


@njit(cache=True)
def _unlink_jumps(path, odom, sig, break_m, break_rad):  # type: ignore[no-untyped-def]
    """Return sig (S, 2) with inf where path (S, 3) jumps against the odometry (no prior)."""
    out = sig.copy()
    for t in range(1, path.shape[0]):
        if _is_break(path, odom, t, break_m, break_rad):
            out[t, 0] = np.inf
            out[t, 1] = np.inf
    return out


@njit(cache=True)
def _undo_delta(pose, prev, cur):  # type: ignore[no-untyped-def]
    """Return the pose (3,) that the noise-free odometry motion prev -> cur takes to ``pose``."""
    rot1, trans, rot2 = odometry_delta(prev, cur)
    heading = pose[2] - rot2
    out = np.empty(3)
    out[0] = pose[0] - trans * math.cos(heading)
    out[1] = pose[1] - trans * math.sin(heading)
    out[2] = wrap_angle(heading - rot1)
    return out


@njit(cache=True)
def _is_break(path, odom, t, break_m, break_rad):  # type: ignore[no-untyped-def]
    """Return whether path (S, 3) jumps against the odometry between scans t - 1 and t."""
    pred = compose_delta(path[t - 1], odom[t - 1], odom[t])
    jump = math.hypot(path[t, 0] - pred[0], path[t, 1] - pred[1])
    return jump > break_m or abs(wrap_angle(path[t, 2] - pred[2])) > break_rad


@njit(cache=True)
def _best_change(out, lo, b, odom, off, bx, by, nb, dist, res, ox, oy, table, dmax):  # type: ignore[no-untyped-def]
    """Return (s, carried-back poses (b - lo, 3)): where in lo < s <= b the jump at b belongs.

    The segment from b is carried back by the noise-free odometry to scan lo; s minimizes the
    end-point energy of the path's own poses before s plus the carried-back poses from s (a
    single change point; ties keep b; the path keeps its pose at lo).
    """
    n = b - lo
    back = np.empty((n, 3))
    nxt = out[b]
    for t in range(b - 1, lo - 1, -1):
        nxt = _undo_delta(nxt, odom[t], odom[t + 1])
        back[t - lo] = nxt
    own = np.empty(n)
    bk = np.empty(n)
    for i in range(n):
        t = lo + i
        own[i] = _map_cost(out[t, 0], out[t, 1], out[t, 2], off[t], bx[t], by[t], nb[t], dist,
                           res, ox, oy, table, dmax)  # fmt: skip
        bk[i] = _map_cost(back[i, 0], back[i, 1], back[i, 2], off[t], bx[t], by[t], nb[t], dist,
                          res, ox, oy, table, dmax)  # fmt: skip
    energy = 0.0
    for i in range(n):
        energy += bk[i]
    at = np.empty(n + 1)  # at[i]: the energy with the jump at lo + i
    at[0] = energy
    for i in range(n):
        energy += own[i] - bk[i]
        at[i + 1] = energy
    best = n  # keep b unless moving the jump lowers the energy
    for i in range(1, n):
        if at[i] < at[best]:
            best = i
    return lo + best, back


@njit(cache=True)
def _move_breaks(  # type: ignore[no-untyped-def]
    path, odom, off, bx, by, nb, dist, res, ox, oy, table, dmax, break_m, break_rad, across
):  # fmt: skip
    """Return a copy of path (S, 3) with each jump moved back to the scan the end points choose.

    Where the path jumps between scans b - 1 and b (a relocalization: the genealogy continues
    from the heaviest earlier cluster until injected particles take over, often seconds after
    the robot was kidnapped), the segment after is carried back by the noise-free odometry,
    and the jump moves to the scan that the end points choose (``_best_change``). A jump only
    moves earlier: the genealogy relocalizes late, never early, and carrying a segment forward
    by dead reckoning would compare it with the raw cluster means of a filter that has just
    converged. The segment is carried back to the previous jump, or with ``across`` over
    earlier jumps to the start of the log, the jumps taken from the last one back: after a
    kidnapping the genealogy often relocalizes in a burst of jumps between short-lived
    clusters of injected particles, and only the last segment is the robot.
    """
    s_n = path.shape[0]
    out = path.copy()
    breaks = [t for t in range(1, s_n) if _is_break(path, odom, t, break_m, break_rad)]
    if across:
        limit = s_n  # jumps at or after limit were overwritten by a carried-back segment
        for k in range(len(breaks) - 1, -1, -1):
            b = breaks[k]
            if b >= limit:
                continue
            s, back = _best_change(out, 0, b, odom, off, bx, by, nb, dist, res, ox, oy, table,
                                   dmax)  # fmt: skip
            out[s:b] = back[s:]
            limit = s
        return out
    lo = 0  # where the segment before begins: the previous jump, as moved
    for b in breaks:
        s, back = _best_change(out, lo, b, odom, off, bx, by, nb, dist, res, ox, oy, table, dmax)
        out[s:b] = back[s - lo :]
        lo = s
    return out


def _lm_refine(path: F64, pr: _Problem, p: RefineParams, range_max_m: float) -> tuple[F64, float]:
    """Return (the Levenberg-Marquardt minimum of E from path (S, 3), its energy)."""
    cur = path.copy()
    if p.move_breaks:
        cur = _move_breaks(cur, pr.odom, pr.off, pr.bx, pr.by, pr.nb, pr.dist, pr.res, pr.ox,
                           pr.oy, pr.table, pr.dmax, p.break_m, p.break_rad,
                           p.move_across)  # fmt: skip
    pr = replace(pr, sig=_unlink_jumps(cur, pr.odom, pr.sig, p.break_m, p.break_rad))
    e_cur = float(_sum_ordered(_energy_terms(cur, *pr.args())))
    damping = 1e-3
    for _ in range(p.iterations):
        diag, lower, grad = _normal_blocks(
            cur, pr.odom, pr.sig, pr.off, pr.bx, pr.by, pr.nb, pr.dist, pr.res, pr.ox, pr.oy,
            p.sigma_hit_m, p.z_rand, range_max_m,
        )  # fmt: skip
        improved = False
        while damping < 1e6:
            step = _solve_block_tridiagonal(diag, lower, -grad, damping)
            trial = cur + step
            trial[:, 2] = (trial[:, 2] + math.pi) % (2.0 * math.pi) - math.pi
            e_trial = float(_sum_ordered(_energy_terms(trial, *pr.args())))
            if e_trial < e_cur:
                improved = True
                break
            damping *= 10.0
        if not improved:
            break
        gain = e_cur - e_trial
        cur, e_cur = trial, e_trial
        damping = max(damping / 10.0, 1e-6)
        if gain < p.tolerance_nats:
            break
    return cur, e_cur


def refine_paths(
    paths: F64, odom: F64, laser_offset: F64, ranges_m: F64, beam_angles_rad: F64,
    range_max_m: float, occupied: np.ndarray, resolution_m: float, origin_x_m: float,
    origin_y_m: float, params: RefineParams,
) -> tuple[F64, F64]:  # fmt: skip
    """Return (refined paths (C, S, 3), their energies E (C,) in nats); inputs are not changed.

    ``paths`` (C, S, 3) x_m, y_m, theta_rad per scan; ``odom`` (S, 3) the scans' odometry
    poses, ``laser_offset`` (S, 3), ``ranges_m`` (S, B) with ``beam_angles_rad`` (B,);
    ``occupied`` uint8 (nx, ny) the obstacle cells, on the grid of ``resolution_m`` and
    origin; an end point's distance is to the obstacles' surface, signed
    (mcl.distance.signed_distance_m). Max-range readings are skipped.
    """
    arr = _check(paths, odom)
    pr = _problem(odom, laser_offset, ranges_m, beam_angles_rad, range_max_m, occupied,
                  resolution_m, origin_x_m, origin_y_m, params)  # fmt: skip
    out = np.empty_like(arr)
    energy = np.empty(arr.shape[0])
    for c in range(arr.shape[0]):
        out[c], energy[c] = _lm_refine(arr[c], pr, params, float(range_max_m))
    return out, energy


def path_energy(
    paths: F64, odom: F64, laser_offset: F64, ranges_m: F64, beam_angles_rad: F64,
    range_max_m: float, occupied: np.ndarray, resolution_m: float, origin_x_m: float,
    origin_y_m: float, params: RefineParams, *, signed: bool = True,
) -> F64:  # fmt: skip
    """Return float64 (C,): the energy E (nats) of each path (C, S, 3), as ``refine_paths``.

    ``signed=False`` measures each end point's distance to the nearest obstacle cell instead
    (0 anywhere inside an obstacle, as the filter's likelihood field and the scan agreement
    count it): the robust choice for ranking whole paths on a real map, where beams pass
    into walls drawn thicker than they are, through glass and open doors drawn shut.
    """
    arr = _check(paths, odom)
    pr = _problem(odom, laser_offset, ranges_m, beam_angles_rad, range_max_m, occupied,
                  resolution_m, origin_x_m, origin_y_m, params, signed=signed)  # fmt: skip
    out = np.empty(arr.shape[0])
    for c in range(arr.shape[0]):
        sig = _unlink_jumps(arr[c], pr.odom, pr.sig, params.break_m, params.break_rad)
        out[c] = _sum_ordered(_energy_terms(arr[c], *replace(pr, sig=sig).args()))
    return out
