"""Paths as growing line strips: at each recorded step the path so far, broken at jumps."""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from mcl.types import F32, F64, I64

__all__ = ["growing_strips", "jump_breaks"]

MAX_POINTS = 400  # per drawn path; longer paths are decimated
MAX_ROWS = 400  # path snapshots; longer runs update the path every few steps


def jump_breaks(jump_m: F64, threshold_m: float) -> NDArray[np.bool_]:
    """Return bool (S,): True at i where the path is broken between poses i - 1 and i."""
    out: NDArray[np.bool_] = np.nan_to_num(np.asarray(jump_m, dtype=np.float64)) > threshold_m
    return out


def _pieces(xy: F32, breaks: NDArray[np.bool_], stride: int) -> list[F32]:
    """Return the runs of ``xy`` (N, 2) between breaks (N,), decimated by ``stride``."""
    cut = np.flatnonzero(breaks[1:]) + 1
    out = []
    for seg in np.split(xy, cut):
        if seg.shape[0] < 2:
            continue
        if stride > 1:
            seg = np.concatenate([seg[::stride], seg[-1:]])
        out.append(seg)
    return out


def growing_strips(
    xy: F64, lo: int, hi: int, breaks: NDArray[np.bool_]
) -> tuple[I64, list[F32], I64]:
    """Return (rows, strips, counts): at each row step r the path xy[lo:r + 1] (N, 2) as strips.

    The path is broken where ``breaks`` (S,) holds; ``counts`` (len(rows),) says how many of
    ``strips`` (float32 (n, 2) each, in row order) belong to each row.
    """
    stride_rows = max(1, math.ceil((hi - lo) / MAX_ROWS))
    rows = np.arange(lo, hi, stride_rows, dtype=np.int64)
    if rows.size and rows[-1] != hi - 1:
        rows = np.append(rows, hi - 1)
    xy32 = np.ascontiguousarray(xy[:, :2], dtype=np.float32)
    stride = max(1, math.ceil((hi - lo) / MAX_POINTS))
    strips: list[F32] = []
    counts = np.zeros(rows.size, dtype=np.int64)
    for k, r in enumerate(rows.tolist()):
        pieces = _pieces(xy32[lo : r + 1], breaks[lo : r + 1], stride)
        strips += pieces
        counts[k] = len(pieces)
    return rows, strips, counts
