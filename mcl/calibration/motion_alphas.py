"""Learn the odometry noise from data: ML of the alphas of Thrun Table 5.6 (no I/O).

Maximum likelihood of the alphas of the rot1-trans-rot2 model (Probabilistic Robotics, Thrun,
Burgard, Fox 2005, Table 5.6, as sampled by
:func:`mcl.motion.odometry.sample_odometry_motion`) from the residuals between the odometry's
motion and a trajectory's motion over the filter's update segments (the motion gate composes
odometry across scans until the robot has moved, as the filter does). The variances use the
odometry deltas, with rotations folded by ``min(|r|, pi - |r|)`` as the sampler does. Where the
translation is too short for its bearing to be observable the two rotation residuals are
combined into one (their sum, variance the sum of both).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit

from mcl.geometry import odometry_delta, wrap_angle, wrap_angles
from mcl.motion.odometry import OdometryMotionParams
from mcl.types import B1, F64, I64

__all__ = [
    "AlphaFit",
    "MotionResiduals",
    "fit_motion_alphas",
    "motion_residuals",
    "motion_segments",
    "sample_motion_residuals",
]


@dataclass(frozen=True)
class MotionResiduals:
    """Odometry deltas and residuals per motion segment, float64 (M,) each (Thrun 5.5/5.6).

    ``rot1_rad``, ``trans_m``, ``rot2_rad``: the odometry's rot1-trans-rot2 motion;
    ``e_rot1_rad``, ``e_trans_m``, ``e_rot2_rad``: odometry minus trajectory motion;
    ``split``: bool (M,), the translation is long enough (both) for rot1 and rot2 to be
    observed separately; ``start``, ``stop``: int64 (M,) scan indices of each segment.
    """

    rot1_rad: F64
    trans_m: F64
    rot2_rad: F64
    e_rot1_rad: F64
    e_trans_m: F64
    e_rot2_rad: F64
    split: B1
    start: I64
    stop: I64

    def __len__(self) -> int:
        return int(self.trans_m.shape[0])


@dataclass(frozen=True)
class AlphaFit:
    """Outcome of :func:`fit_motion_alphas`.

    - ``params``: ``base`` OdometryMotionParams with the ML alphas (Thrun Table 5.6, SI).
    - ``floor_rot_rad2``, ``floor_trans_m2``: constant variance per residual absorbing the
      trajectory's own noise (0 unless fitted); not part of the motion model.
    - ``log_likelihood``: of the residuals at the optimum (nats); ``iterations``;
      ``n_segments``: motion segments used.
    """

    params: OdometryMotionParams
    floor_rot_rad2: float
    floor_trans_m2: float
    log_likelihood: float
    iterations: int
    n_segments: int
    n_outliers_rot: int = 0
    n_outliers_trans: int = 0


@njit(cache=True)
def _gate_indices(odom: F64, min_d: float, min_a: float) -> I64:
    """Return int64 indices of the scans where the filter's motion gate lets an update through."""
    s = odom.shape[0]
    out = np.empty(s, dtype=np.int64)
    if s == 0:
        return out[:0]
    out[0] = 0
    k = 1
    ref = 0
    for i in range(1, s):
        _, trans, _ = odometry_delta(odom[ref], odom[i])
        dth = abs(wrap_angle(odom[i, 2] - odom[ref, 2]))
        if trans >= min_d or dth >= min_a:
            out[k] = i
            k += 1
            ref = i
    return out[:k]


def motion_segments(
    odom: F64, valid: B1 | None = None, params: OdometryMotionParams | None = None
) -> tuple[I64, I64]:
    """Return (start, stop) int64 (M,) scan indices of the filter's update segments.

    The motion gate of ``params`` (update_min_d_m / update_min_a_rad) composes odometry
    (S, 3) across scans from scan 0 until the robot has moved, as
    ``mcl.filter.ParticleFilter.update`` does, so the segments end on the scans the filter
    updated on. Only segments whose both ends are ``valid`` (bool (S,); default all) are kept.
    """
    p = params if params is not None else OdometryMotionParams()
    od = np.ascontiguousarray(odom, dtype=np.float64)
    idx = _gate_indices(od, p.update_min_d_m, p.update_min_a_rad)
    start, stop = idx[:-1], idx[1:]
    if valid is not None:
        ok = np.asarray(valid, dtype=bool)
        keep = ok[start] & ok[stop]
        start, stop = start[keep], stop[keep]
    return start.astype(np.int64), stop.astype(np.int64)


@njit(cache=True)
def _deltas(poses: F64, start: I64, stop: I64) -> F64:
    """Return float64 (M, 3) rot1, trans, rot2 from poses[start] to poses[stop]."""
    m = start.shape[0]
    out = np.empty((m, 3))
    for k in range(m):
        r1, t, r2 = odometry_delta(poses[start[k]], poses[stop[k]])
        out[k, 0] = r1
        out[k, 1] = t
        out[k, 2] = r2
    return out


def motion_residuals(
    odom: F64, pose: F64, start: I64, stop: I64, bearing_min_trans_m: float = math.inf
) -> MotionResiduals:
    """Return the residuals of odometry (S, 3) against trajectory poses (S, 3) per segment.

    Residuals are odometry minus trajectory rot1, trans, rot2 (angles wrapped), with the
    trajectory's motion read as reversed (rot1 + pi, -trans, rot2 - pi) where that gives the
    smaller rotation residuals; a segment is ``split`` when both translations are at least
    ``bearing_min_trans_m``. By default none is: a trajectory estimated by a filter jitters by
    centimetres, which turns the bearing of a 5 cm step (rot1 against rot2) into noise, while
    their sum (the heading change) stays sharp; ground-truth trajectories may split.
    """
    od = np.ascontiguousarray(odom, dtype=np.float64)
    ps = np.ascontiguousarray(pose, dtype=np.float64)
    a = np.ascontiguousarray(start, dtype=np.int64)
    b = np.ascontiguousarray(stop, dtype=np.int64)
    u = _deltas(od, a, b)
    x = _deltas(ps, a, b)
    split = (u[:, 1] >= bearing_min_trans_m) & (x[:, 1] >= bearing_min_trans_m)
    # A pose change (rot1, trans, rot2) is also (rot1 + pi, -trans, rot2 - pi): the noise may
    # have reversed a short translation. Take the reading with the smaller rotation residuals.
    e1, e3 = wrap_angles(u[:, 0] - x[:, 0]), wrap_angles(u[:, 2] - x[:, 2])
    f1, f3 = wrap_angles(u[:, 0] - x[:, 0] - np.pi), wrap_angles(u[:, 2] - x[:, 2] + np.pi)
    flip = np.abs(f1) + np.abs(f3) < np.abs(e1) + np.abs(e3)
    return MotionResiduals(
        rot1_rad=u[:, 0], trans_m=u[:, 1], rot2_rad=u[:, 2],
        e_rot1_rad=np.where(flip, f1, e1), e_trans_m=u[:, 1] - np.where(flip, -x[:, 1], x[:, 1]),
        e_rot2_rad=np.where(flip, f3, e3), split=split, start=a, stop=b,
    )  # fmt: skip


def _fold(r: F64) -> F64:
    """Return min(|r|, pi - |r|) of wrapped angles (mcl.motion.odometry._min_turn, vectorized)."""
    a = np.abs(wrap_angles(r))
    return np.minimum(a, np.pi - a)


def _design(res: MotionResiduals, fit_floor: bool) -> tuple[F64, F64, F64, F64]:
    """Return (y_rot, X_rot, y_trans, X_trans): residuals and variance regressors.

    Rotation rows: [r^2, t^2 (, 1)] per split rot1/rot2, [r1^2 + r2^2, 2 t^2 (, 2)] for the
    combined rotation of an unsplit segment. Translation rows: [t^2, r1^2 + r2^2 (, 1)].
    """
    r1 = _fold(res.rot1_rad) ** 2
    r2 = _fold(res.rot2_rad) ** 2
    t2 = res.trans_m**2
    s = res.split
    y_rot = np.concatenate([res.e_rot1_rad[s], res.e_rot2_rad[s],
                            wrap_angles(res.e_rot1_rad[~s] + res.e_rot2_rad[~s])])  # fmt: skip
    cols = [
        np.concatenate([r1[s], r2[s], r1[~s] + r2[~s]]),
        np.concatenate([t2[s], t2[s], 2.0 * t2[~s]]),
    ]
    if fit_floor:
        cols.append(np.concatenate([np.ones(2 * int(s.sum())), np.full(int((~s).sum()), 2.0)]))
    x_rot = np.stack(cols, axis=1)
    cols_t = [t2, r1 + r2] + ([np.ones_like(t2)] if fit_floor else [])
    return y_rot, x_rot, res.e_trans_m.copy(), np.stack(cols_t, axis=1)


def _gauss_ll(y2: F64, v: F64) -> float:
    """Return sum log N(y; 0, v) given y^2 and variances v."""
    return float(-0.5 * np.sum(np.log(2.0 * np.pi * v) + y2 / v))


def _nnls_small(a: F64, b: F64) -> F64:
    """Return argmin ||a theta - b|| over theta >= 0 for a few columns (active-set search)."""
    p = a.shape[1]
    best = np.zeros(p)
    best_r = float(np.sum(b * b))
    for mask in range(1, 1 << p):
        cols = [j for j in range(p) if mask >> j & 1]
        sol, *_ = np.linalg.lstsq(a[:, cols], b, rcond=None)
        if np.any(sol < 0):
            continue
        theta = np.zeros(p)
        theta[cols] = sol
        r = float(np.sum((a @ theta - b) ** 2))
        if r < best_r:
            best, best_r = theta, r
    return best


def _fit_variance_components(
    y: F64, x: F64, min_var: float, max_iterations: int, tol: float
) -> tuple[F64, float, int]:
    """Return (theta >= 0, log-lik, iterations) maximizing sum log N(y_j; 0, x_j . theta).

    Fisher scoring: each step is the non-negative weighted least squares fit of y^2 on x with
    weights 1 / v^2 at the current variances, followed by a backtracking line search so that
    the log-likelihood never decreases.
    """
    y2 = y * y
    if y.size == 0:
        return np.zeros(x.shape[1]), 0.0, 0
    scale = np.maximum(np.abs(x).max(axis=0), 1e-300)
    xs = x / scale  # well-conditioned columns; theta is scaled back at the end
    theta = _nnls_small(xs, y2)
    theta = np.maximum(theta, 1e-6 * max(float(y2.mean()), min_var))

    def ll(th: F64) -> float:
        return _gauss_ll(y2, np.maximum(xs @ th, min_var))

    cur = ll(theta)
    it = 0
    while it < max_iterations:
        it += 1
        v = np.maximum(xs @ theta, min_var)
        w = 1.0 / v
        prop = _nnls_small(xs * w[:, None], y2 * w)
        step = 1.0
        new_ll = ll(prop)
        while new_ll < cur and step > 1e-6:
            step *= 0.5
            new_ll = ll(theta + step * (prop - theta))
        if new_ll < cur:
            break
        new_theta = theta + step * (prop - theta)
        done = new_ll - cur <= tol * max(1.0, abs(cur))
        theta, cur = new_theta, new_ll
        if done:
            break
    return theta / scale, cur, it


def _fit_clipped(
    y: F64, x: F64, min_var: float, max_iterations: int, tol: float, outlier_sigma: float
) -> tuple[F64, float, int, int]:
    """Return (theta, log-lik, iterations, outliers): the fit without rows beyond k sigma.

    Refits until the set of rows with |y| <= outlier_sigma * sqrt(x . theta) is stable (at
    most 20 rounds); inf keeps every row.
    """
    keep = np.ones(y.shape[0], dtype=bool)
    theta, ll, it = _fit_variance_components(y, x, min_var, max_iterations, tol)
    for _ in range(20):
        if not math.isfinite(outlier_sigma):
            break
        v = np.maximum(x @ theta, min_var)
        new_keep = y * y <= outlier_sigma**2 * v
        if np.array_equal(new_keep, keep) or not new_keep.any():
            break
        keep = new_keep
        theta, ll, k = _fit_variance_components(y[keep], x[keep], min_var, max_iterations, tol)
        it += k
    return theta, ll, it, int((~keep).sum())


def fit_motion_alphas(
    res: MotionResiduals,
    base: OdometryMotionParams | None = None,
    *,
    fit_floor: bool = False,
    outlier_sigma: float = 4.0,
    max_iterations: int = 500,
    tolerance: float = 1e-12,
    min_var: float = 1e-14,
) -> AlphaFit:
    """Return the ML alphas (Thrun Table 5.6, the sampler's variances) of motion residuals.

    The rotation alphas (alpha1, alpha2) and the translation alphas (alpha3, alpha4) separate
    into two independent variance-component problems; with ``fit_floor`` each also gets a
    constant variance (the trajectory's own noise), reported but not part of the model.
    Residuals beyond ``outlier_sigma`` standard deviations of the fit (a filter estimate that
    jumped) are left out and the fit repeated (a 4-sigma cut biases Gaussian variances by
    about 0.1%).
    """
    b = base if base is not None else OdometryMotionParams()
    if len(res) == 0:
        raise ValueError("no motion segments to fit")
    y_r, x_r, y_t, x_t = _design(res, fit_floor)
    th_r, ll_r, it_r, out_r = _fit_clipped(
        y_r, x_r, min_var, max_iterations, tolerance, outlier_sigma
    )
    th_t, ll_t, it_t, out_t = _fit_clipped(
        y_t, x_t, min_var, max_iterations, tolerance, outlier_sigma
    )
    params = OdometryMotionParams(
        alpha1=float(th_r[0]), alpha2=float(th_r[1]), alpha3=float(th_t[0]),
        alpha4=float(th_t[1]), update_min_d_m=b.update_min_d_m,
        update_min_a_rad=b.update_min_a_rad,
    )  # fmt: skip
    return AlphaFit(
        params=params,
        floor_rot_rad2=float(th_r[2]) if fit_floor else 0.0,
        floor_trans_m2=float(th_t[2]) if fit_floor else 0.0,
        log_likelihood=ll_r + ll_t,
        iterations=max(it_r, it_t),
        n_segments=len(res),
        n_outliers_rot=out_r,
        n_outliers_trans=out_t,
    )


def sample_motion_residuals(
    odom: F64, start: I64, stop: I64, params: OdometryMotionParams, rng: np.random.Generator
) -> F64:
    """Return float64 (M, 3) rot1, trans, rot2 of true motions drawn for odometry segments.

    The draw is that of :func:`mcl.motion.odometry.sample_odometry_motion`: hat = odometry
    delta minus Gaussian noise with that sampler's variances. For tests and benchmarks of the
    alpha fit.
    """
    u = _deltas(np.ascontiguousarray(odom, dtype=np.float64), start, stop)
    r1 = _fold(u[:, 0])
    r2 = _fold(u[:, 2])
    t = u[:, 1]
    a1, a2, a3, a4 = params.as_array()
    sd = np.stack(
        [
            np.sqrt(a1 * r1**2 + a2 * t**2),
            np.sqrt(a3 * t**2 + a4 * (r1**2 + r2**2)),
            np.sqrt(a1 * r2**2 + a2 * t**2),
        ],
        axis=1,
    )
    out: F64 = u - sd * rng.standard_normal(u.shape)
    return out
