"""Keep several pose hypotheses alive through resampling (clustered particle filtering).

In Wean's long corridors the first tens of scans fit several places about equally; plain
resampling lets the cloud collapse onto whichever basin is slightly ahead, and once the right
basin holds no particles no later evidence can bring it back. Following Milstein, Sanchez and
Williamson (2002, "Robust global localization using clustered particle filtering"), the K
heaviest clusters keep at least ``min_particles`` each through resampling, and each keeps its
exact share of the weight: its particles carry log(W_c / n_c) instead of the equal weight of
proportional resampling. The sample stays a properly weighted importance sample of the same
posterior (a non-proportional allocation), so the estimate still follows the evidence and a
kept basin takes over as soon as the scans favour it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from mcl.params import param
from mcl.resampling.resamplers import Resampler
from mcl.types import F64, I64


@dataclass(frozen=True)
class HypothesisParams:
    """Settings of hypothesis keeping (Milstein et al. 2002)."""

    enabled: bool = param(
        True, "Keep the heaviest clusters alive through resampling.", unit="bool",
        source="Milstein et al. 2002",
    )  # fmt: skip
    max_hypotheses: int = param(24, "How many of the heaviest clusters (K) are kept.", unit="count")
    min_particles: int = param(
        100, "Particles each kept cluster holds at least after resampling.", unit="count"
    )
    max_deficit_nats: float = param(
        1000.0, "A cluster whose log weight is this far below the heaviest one is no longer "
        "kept (it then gets its proportional share, usually none).", unit="nats",
    )  # fmt: skip

    def __post_init__(self) -> None:
        if self.max_hypotheses < 1 or self.min_particles < 1:
            raise ValueError("max_hypotheses and min_particles must be >= 1")
        if not self.max_deficit_nats > 0:
            raise ValueError("max_deficit_nats must be > 0")


def cluster_log_weights(log_w: F64, labels: I64, n_labels: int) -> F64:
    """Return float64 (C,) log of each cluster's summed weight, from log weights (N,), stably."""
    mx = np.full(n_labels, -np.inf)
    np.maximum.at(mx, labels, log_w)
    safe = np.where(np.isfinite(mx), mx, 0.0)
    s = np.bincount(labels, weights=np.exp(log_w - safe[labels]), minlength=n_labels)
    with np.errstate(divide="ignore"):
        out: F64 = safe + np.log(s)
    return np.where(np.isfinite(mx), out, -np.inf)


def keep_hypotheses(
    ancestors: I64,
    log_w: F64,
    labels: I64,
    n_labels: int,
    params: HypothesisParams,
    resampler: Resampler,
    rng: np.random.Generator,
) -> tuple[I64, F64]:
    """Return (ancestor indices (M,), normalized log weights (M,)) with the K heaviest kept.

    ``ancestors`` (n,) is a proportional resample of the particles with log weights ``log_w``
    (N,) and cluster ``labels`` (N,) in [0, n_labels). Each of the K heaviest clusters with
    fewer than ``min_particles`` ancestors is topped up from its own particles (drawn by
    ``resampler`` on its normalized in-cluster weights) and all its particles then carry
    log(W_c / n_c); every other particle keeps the equal weight 1 / n.
    """
    n = ancestors.shape[0]
    lwc = cluster_log_weights(log_w, labels, n_labels)
    lwc = lwc - np.logaddexp.reduce(lwc[np.isfinite(lwc)])
    order = np.argsort(-lwc, kind="stable")[: params.max_hypotheses]
    best = lwc[order[0]]
    counts = np.bincount(labels[ancestors], minlength=n_labels)
    extra: list[I64] = []
    topped: list[int] = []
    for c in order:
        if not np.isfinite(lwc[c]) or best - lwc[c] > params.max_deficit_nats:
            continue
        if counts[c] >= params.min_particles:
            continue
        members = np.nonzero(labels == c)[0]
        lw = log_w[members]
        wc = np.exp(lw - lw.max())
        wc /= wc.sum()
        draw = members[resampler(wc, params.min_particles - int(counts[c]), rng)]
        extra.append(draw.astype(np.int64))
        topped.append(int(c))
    if not extra:
        return ancestors, np.full(n, -np.log(n))
    idx = np.concatenate([ancestors, *extra])
    lab = labels[idx]
    out = np.full(idx.shape[0], -np.log(n))
    is_topped = np.zeros(n_labels, dtype=np.bool_)
    is_topped[topped] = True
    new_counts = np.bincount(lab, minlength=n_labels)
    sel = is_topped[lab]
    out[sel] = lwc[lab[sel]] - np.log(new_counts[lab[sel]])
    out -= np.logaddexp.reduce(out)
    return idx, out


__all__ = ["HypothesisParams", "cluster_log_weights", "keep_hypotheses"]
