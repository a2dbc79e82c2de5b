"""Genealogy of the filter's clusters and the ancestral path of a final hypothesis.

A particle filter's resampling ancestry approximates the *path* posterior p(x_0:T | z_1:T)
(Kitagawa 1996; Doucet and Johansen 2009, section 4.1: the genealogical tree), so an offline
run can report, at every scan, where the hypothesis that wins at the end of the log was at that
time, instead of whichever cluster happened to be heaviest then. In aliased corridors the
heaviest cluster can trade places with a kept rival many times (each trade is a jump of the
online estimate by the corridor's period); the ancestral path of the final winner does not.

The filter records, at every update, its clusters' weighted means and weights and each
cluster's *parent*: the cluster of the previous update that holds most of the weight of its
particles' ancestors. ``smoothed_poses`` follows the parents back from the heaviest cluster of
the last update. A cluster whose particles were all injected (augmented MCL) has no parent:
the path then continues from the heaviest cluster of the previous update (a relocalization).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from mcl.geometry import compose_delta, wrap_angles
from mcl.types import F64, I64

__all__ = [
    "GenealogyStep",
    "cluster_means",
    "cluster_parents",
    "final_candidates",
    "smoothed_poses",
]


@dataclass(frozen=True)
class GenealogyStep:
    """One filter update's clusters: ``scan`` index, ``means`` (K, 3) x_m, y_m, theta_rad,
    ``weights`` (K,) summed normalized weights, ``parents`` (K,) cluster indices at the
    previous recorded update (-1: none)."""

    scan: int
    means: F64
    weights: F64
    parents: I64


def cluster_means(
    x: F64, y: F64, theta: F64, w: F64, labels: I64, n_labels: int
) -> tuple[F64, F64]:
    """Return (means (K, 3) with circular heading, summed weights (K,)) of labelled particles."""
    sw: F64 = np.bincount(labels, weights=w, minlength=n_labels).astype(np.float64)
    cnt = np.bincount(labels, minlength=n_labels).astype(np.float64)
    # Clusters whose weights all underflowed are averaged unweighted.
    use_w = sw > 0.0
    ww = np.where(use_w[labels], w, 1.0)
    den = np.where(use_w, sw, cnt)
    den = np.where(den > 0.0, den, 1.0)
    means = np.empty((n_labels, 3))
    means[:, 0] = np.bincount(labels, weights=ww * x, minlength=n_labels) / den
    means[:, 1] = np.bincount(labels, weights=ww * y, minlength=n_labels) / den
    c = np.bincount(labels, weights=ww * np.cos(theta), minlength=n_labels)
    s = np.bincount(labels, weights=ww * np.sin(theta), minlength=n_labels)
    means[:, 2] = np.arctan2(s, c)
    return means, sw


def cluster_parents(labels: I64, ancestor_labels: I64, w: F64, n_labels: int) -> I64:
    """Return int64 (K,): for each cluster, the previous cluster holding most of its weight.

    ``labels`` (N,) are the particles' clusters now, ``ancestor_labels`` (N,) the clusters
    their ancestors had at the previous update (-1: injected, no ancestor). Ties and
    underflowed weights fall back to particle counts. A cluster whose particles all have -1
    gets -1.
    """
    anc = np.asarray(ancestor_labels, dtype=np.int64)
    lab = np.asarray(labels, dtype=np.int64)
    m = int(anc.max()) + 2 if anc.size else 1
    key = lab * m + (anc + 1)
    if n_labels * m <= 4 * key.shape[0] + 4096:  # dense table (the usual, converged case)
        dense_w = np.bincount(key, weights=w, minlength=n_labels * m)
        dense_n = np.bincount(key, minlength=n_labels * m)
        uniq = np.flatnonzero(dense_n)
        score = dense_w[uniq]
        count = dense_n[uniq].astype(np.float64)
    else:
        uniq, inv = np.unique(key, return_inverse=True)
        score = np.bincount(inv, weights=w, minlength=uniq.shape[0])
        count = np.bincount(inv, minlength=uniq.shape[0]).astype(np.float64)
    u_lab = uniq // m
    u_anc = uniq % m - 1
    real = u_anc >= 0
    # Order by cluster, then real ancestors first, then weight, then count (descending).
    order = np.lexsort((-count, -score, ~real, u_lab))
    first = np.ones(order.shape[0], dtype=np.bool_)
    first[1:] = u_lab[order][1:] != u_lab[order][:-1]
    pick = order[first]
    parents = np.full(n_labels, -1, dtype=np.int64)
    parents[u_lab[pick]] = np.where(real[pick], u_anc[pick], -1)
    return parents


def smoothed_poses(
    steps: list[GenealogyStep], odom: F64, n_scans: int, final_cluster: int | None = None
) -> F64:
    """Return float64 (S, 3): the ancestral path of a cluster of the last update.

    ``steps`` are the recorded updates in scan order, ``odom`` (S, 3) the odometry poses of
    the scans, ``final_cluster`` the cluster of the last update to trace back (default: the
    heaviest). A scan without an update carries the previous scan's pose moved by the
    odometry between them (as the online estimate does). Scans before the first update, if
    any, take its pose.
    """
    out = np.full((n_scans, 3), np.nan)
    if not steps:
        return out
    c = int(np.argmax(steps[-1].weights)) if final_cluster is None else int(final_cluster)
    at = np.full(n_scans, -1, dtype=np.int64)
    for k in range(len(steps) - 1, -1, -1):
        st = steps[k]
        out[st.scan] = st.means[c]
        at[st.scan] = k
        if k > 0:
            parent = int(st.parents[c])
            c = parent if parent >= 0 else int(np.argmax(steps[k - 1].weights))
    first = steps[0].scan
    out[:first] = out[first]
    for i in range(first + 1, n_scans):
        if at[i] < 0:
            out[i] = compose_delta(out[i - 1], odom[i - 1], odom[i])
    out[:, 2] = wrap_angles(out[:, 2])
    return out


def final_candidates(steps: list[GenealogyStep], k: int) -> I64:
    """Return int64 (<= k,): the last update's k heaviest clusters with weight > 0."""
    if not steps:
        return np.zeros(0, dtype=np.int64)
    w = steps[-1].weights
    order = np.argsort(-w, kind="stable")[:k]
    picked: I64 = order[w[order] > 0.0].astype(np.int64)
    return picked
