"""The Gauss-Newton normal equations of the path energy and their block-tridiagonal solve.

The end-point terms are linearized by iteratively reweighted least squares; each odometry term
couples two consecutive scans, so the normal equations are block tridiagonal (3 x 3 blocks) and
are solved exactly in O(S) by the block Thomas algorithm, with the Levenberg-Marquardt damping
on the diagonal (Marquardt 1963).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

from mcl.geometry import compose_delta, laser_pose, wrap_angle
from mcl.offline.energy import bilinear

__all__ = ["normal_blocks", "solve_block_tridiagonal"]


@njit(cache=True, parallel=True)
def normal_blocks(path, odom, sig, off, bx, by, nb, dist, res, ox, oy, sigma, z_rand, range_max):  # type: ignore[no-untyped-def]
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
            inside, d, gx, gy = bilinear(dist, ex, ey, res, ox, oy)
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
def solve_block_tridiagonal(diag, lower, rhs, damping):  # type: ignore[no-untyped-def]
    """Return x (S, 3) solving the symmetric block-tridiagonal system (block Thomas algorithm).

    Block row t is lower[t] x[t-1] + (diag[t] + damping diag(diag[t])) x[t] + lower[t+1]^T
    x[t+1] = rhs[t]; the Levenberg-Marquardt damping scales the diagonal (Marquardt 1963).
    The 3 x 3 products are written out, without temporaries.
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
