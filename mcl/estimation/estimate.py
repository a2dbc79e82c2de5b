"""Pose estimation from a weighted particle set: weighted mean and the heaviest cluster.

The weighted mean uses the circular mean for heading (Mardia & Jupp 2000, 2.2.4); the cluster
estimator groups particles on a coarse (x, y, theta) grid into connected components, as AMCL's
pf_cluster_stats does with its kd-tree, and reports the mean of the heaviest one so that a
two-mode cloud does not report a pose between its modes.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit

from mcl.geometry import compose_delta, wrap_angle
from mcl.params import param
from mcl.types import F64

__all__ = [
    "Estimate",
    "EstimatorParams",
    "cluster_labels",
    "estimate_pose",
    "estimate_pose_labelled",
    "weighted_mean_cov",
]


@dataclass(frozen=True)
class EstimatorParams:
    """Clustering and convergence settings of the pose estimate."""

    cell_m: float = param(
        0.5, "Cluster grid cell size in position (AMCL uses 0.5). The estimate is the mean of "
        "the heaviest cluster.", unit="m", source="AMCL pf_cluster_stats",
    )  # fmt: skip
    cell_rad: float = param(math.radians(30.0), "Cluster grid cell size in heading.", unit="rad")
    converged_weight: float = param(
        0.8, "Converged needs the heaviest cluster to hold at least this share of the "
        "weight...", unit="share 0..1",
    )  # fmt: skip
    converged_spread_m: float = param(
        0.5, "...and its position spread (sqrt of the largest eigenvalue of its xy "
        "covariance) to be below this.", unit="m",
    )  # fmt: skip


@dataclass(frozen=True)
class Estimate:
    """A pose estimate: ``pose`` (3,) x_m, y_m, theta_rad; ``cov`` (3, 3) in m^2, m rad, rad^2.

    ``mean_pose``/``mean_cov`` are the all-particle weighted mean; ``pose``/``cov`` the heaviest
    cluster's. ``cluster_weight`` is its share of the weight and ``n_clusters`` their number.
    """

    pose: F64
    cov: F64
    mean_pose: F64
    mean_cov: F64
    cluster_weight: float
    n_clusters: int
    converged: bool

    @property
    def spread_m(self) -> float:
        """Return the cluster's position spread: sqrt of the largest eigenvalue of its xy cov."""
        ev = np.linalg.eigvalsh(self.cov[:2, :2])
        return float(math.sqrt(max(float(ev[-1]), 0.0)))

    def moved(self, odom_from: F64, odom_to: F64) -> Estimate:
        """Return this estimate moved by the noise-free odometry motion between poses (3,)."""
        return Estimate(
            compose_delta(self.pose, odom_from, odom_to), self.cov,
            compose_delta(self.mean_pose, odom_from, odom_to), self.mean_cov,
            self.cluster_weight, self.n_clusters, self.converged,
        )  # fmt: skip


@njit(cache=True)
def weighted_mean_cov(
    x: F64, y: F64, theta: F64, w: F64, mask: np.ndarray
) -> tuple[F64, F64, float]:
    """Return (mean (3,), covariance (3, 3), weight sum) of masked particles, circular heading."""
    sw = 0.0
    mx = 0.0
    my = 0.0
    mc = 0.0
    ms = 0.0
    n = x.shape[0]
    for i in range(n):
        if mask[i]:
            wi = w[i]
            sw += wi
            mx += wi * x[i]
            my += wi * y[i]
            mc += wi * math.cos(theta[i])
            ms += wi * math.sin(theta[i])
    mean = np.zeros(3)
    cov = np.zeros((3, 3))
    if sw <= 0.0:
        return mean, cov, 0.0
    mean[0] = mx / sw
    mean[1] = my / sw
    mean[2] = math.atan2(ms, mc)
    for i in range(n):
        if mask[i]:
            wi = w[i] / sw
            d0 = x[i] - mean[0]
            d1 = y[i] - mean[1]
            d2 = wrap_angle(theta[i] - mean[2])
            cov[0, 0] += wi * d0 * d0
            cov[0, 1] += wi * d0 * d1
            cov[0, 2] += wi * d0 * d2
            cov[1, 1] += wi * d1 * d1
            cov[1, 2] += wi * d1 * d2
            cov[2, 2] += wi * d2 * d2
    cov[1, 0] = cov[0, 1]
    cov[2, 0] = cov[0, 2]
    cov[2, 1] = cov[1, 2]
    return mean, cov, sw


@njit(cache=True)
def cluster_labels(
    x: F64, y: F64, theta: F64, cell_m: float, cell_rad: float
) -> tuple[np.ndarray, int]:
    """Return (int64 (N,) labels, number of clusters): 26-connected components of occupied cells.

    Particles are binned on an (x, y, theta) grid of ``cell_m`` and ``cell_rad`` (theta wraps);
    cells holding particles are joined with their 26 neighbours by union-find.
    """
    n = x.shape[0]
    n_t = max(1, int(round(2.0 * math.pi / cell_rad)))
    keys = np.empty(n, dtype=np.int64)
    x0 = x.min()
    y0 = y.min()
    span_y = int((y.max() - y0) / cell_m) + 3
    for i in range(n):
        cx = int((x[i] - x0) / cell_m) + 1
        cy = int((y[i] - y0) / cell_m) + 1
        ct = int(((theta[i] + math.pi) % (2.0 * math.pi)) / (2.0 * math.pi) * n_t) % n_t
        keys[i] = (cx * span_y + cy) * n_t + ct
    order = np.argsort(keys, kind="mergesort")
    # unique cells
    ucount = 0
    cell_of = np.empty(n, dtype=np.int64)
    ukeys = np.empty(n, dtype=np.int64)
    prev = -1
    for r in range(n):
        k = keys[order[r]]
        if r == 0 or k != prev:
            ukeys[ucount] = k
            ucount += 1
            prev = k
        cell_of[order[r]] = ucount - 1
    ukeys = ukeys[:ucount]
    parent = np.arange(ucount)
    for c in range(ucount):
        k = ukeys[c]
        ct = k % n_t
        cxy = k // n_t
        cy = cxy % span_y
        cx = cxy // span_y
        for dx in range(-1, 2):
            for dy in range(-1, 2):
                for dt in range(-1, 2):
                    if dx == 0 and dy == 0 and dt == 0:
                        continue
                    nk = ((cx + dx) * span_y + (cy + dy)) * n_t + (ct + dt) % n_t
                    # binary search in sorted ukeys
                    lo = 0
                    hi = ucount
                    while lo < hi:
                        mid = (lo + hi) // 2
                        if ukeys[mid] < nk:
                            lo = mid + 1
                        else:
                            hi = mid
                    if lo < ucount and ukeys[lo] == nk:
                        a = c
                        while parent[a] != a:
                            parent[a] = parent[parent[a]]
                            a = parent[a]
                        b = lo
                        while parent[b] != b:
                            parent[b] = parent[parent[b]]
                            b = parent[b]
                        if a != b:
                            if a < b:
                                parent[b] = a
                            else:
                                parent[a] = b
    root_label = np.full(ucount, -1, dtype=np.int64)
    n_labels = 0
    labels = np.empty(n, dtype=np.int64)
    for c in range(ucount):
        a = c
        while parent[a] != a:
            a = parent[a]
        if root_label[a] < 0:
            root_label[a] = n_labels
            n_labels += 1
        root_label[c] = root_label[a]
    for i in range(n):
        labels[i] = root_label[cell_of[i]]
    return labels, n_labels


def estimate_pose(x: F64, y: F64, theta: F64, w: F64, params: EstimatorParams) -> Estimate:
    """Return the weighted-mean and heaviest-cluster estimates of particles (N,) with weights w."""
    return estimate_pose_labelled(x, y, theta, w, params)[0]


def estimate_pose_labelled(
    x: F64, y: F64, theta: F64, w: F64, params: EstimatorParams
) -> tuple[Estimate, np.ndarray, int]:
    """Return (estimate_pose's Estimate, int64 (N,) cluster labels, number of clusters)."""
    all_mask = np.ones(x.shape[0], dtype=np.bool_)
    mean, cov, _ = weighted_mean_cov(x, y, theta, w, all_mask)
    labels, n_labels = cluster_labels(x, y, theta, params.cell_m, params.cell_rad)
    sums = np.bincount(labels, weights=w, minlength=n_labels)
    best = int(np.argmax(sums))
    c_mean, c_cov, c_w = weighted_mean_cov(x, y, theta, w, labels == best)
    share = float(c_w / max(float(w.sum()), 1e-300))
    ev = np.linalg.eigvalsh(c_cov[:2, :2])
    spread = math.sqrt(max(float(ev[-1]), 0.0))
    converged = share >= params.converged_weight and spread <= params.converged_spread_m
    est = Estimate(c_mean, c_cov, mean, cov, share, int(n_labels), bool(converged))
    return est, labels, int(n_labels)
