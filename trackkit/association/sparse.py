"""Sparse association for large scenes: candidate pairs, IoU on pairs, exact sparse matching.

At 1,000 objects a frame a dense IoU matrix and a dense JV solve cost tens of milliseconds, yet
each box overlaps only a handful of others. This module keeps the same answers while touching
only overlapping pairs:

* :func:`overlap_pairs` — every pair of boxes with a positive intersection, by a sort-and-sweep
  along x (vectorized; no Python loop over boxes).
* :func:`match_sparse` — the cost-limit assignment of :func:`.matching.match` on a sparse set of
  admissible pairs. Isolated pairs (a row and a column that only have each other) are matched
  directly; the rest is solved with JV on the dense block of the remaining rows and columns.
  Both steps are exact: connected components of the bipartite graph are independent problems.
"""
from __future__ import annotations

import lap
import numpy as np

from ..geometry.boxes2d import _safe_div

_EMPTY = np.zeros(0, dtype=np.int64)


def overlap_pairs(a: np.ndarray, b: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(rows, cols)`` of all pairs ``a[i]``, ``b[j]`` (``xyxy``) whose intersection area is positive."""
    a = np.asarray(a, dtype=np.float64).reshape(-1, 4)
    b = np.asarray(b, dtype=np.float64).reshape(-1, 4)
    if len(a) == 0 or len(b) == 0:
        return _EMPTY, _EMPTY
    order = np.argsort(b[:, 0], kind="stable")
    bx1 = b[order, 0]
    max_w = float((b[:, 2] - b[:, 0]).max())
    # b[j] can overlap a[i] only if a.x1 - max_w < b.x1 < a.x2
    lo = np.searchsorted(bx1, a[:, 0] - max_w, side="right")
    hi = np.searchsorted(bx1, a[:, 2], side="left")
    counts = np.maximum(hi - lo, 0)
    total = int(counts.sum())
    if total == 0:
        return _EMPTY, _EMPTY
    rows = np.repeat(np.arange(len(a)), counts)
    starts = np.cumsum(counts) - counts
    cols = order[np.arange(total) - np.repeat(starts - lo, counts)]
    ar, bc = a[rows], b[cols]
    keep = ((np.minimum(ar[:, 2], bc[:, 2]) > np.maximum(ar[:, 0], bc[:, 0]))
            & (np.minimum(ar[:, 3], bc[:, 3]) > np.maximum(ar[:, 1], bc[:, 1])))
    return rows[keep], cols[keep]


def pair_iou(a: np.ndarray, b: np.ndarray, rows: np.ndarray, cols: np.ndarray) -> np.ndarray:
    """IoU of the pairs ``(a[rows[k]], b[cols[k]])``."""
    ar, bc = a[rows], b[cols]
    iw = np.maximum(np.minimum(ar[:, 2], bc[:, 2]) - np.maximum(ar[:, 0], bc[:, 0]), 0.0)
    ih = np.maximum(np.minimum(ar[:, 3], bc[:, 3]) - np.maximum(ar[:, 1], bc[:, 1]), 0.0)
    inter = iw * ih
    union = ((ar[:, 2] - ar[:, 0]) * (ar[:, 3] - ar[:, 1]) + (bc[:, 2] - bc[:, 0]) * (bc[:, 3] - bc[:, 1])
             - inter)
    return _safe_div(inter, union)


def match_sparse(rows: np.ndarray, cols: np.ndarray, cost: np.ndarray, n_rows: int, n_cols: int,
                 limit: float):
    """Cost-limit assignment over the listed pairs only (all others forbidden).

    Same optimum as ``match(dense, limit, "jv")`` where the dense matrix holds ``cost`` at the
    listed pairs and ``inf`` elsewhere. Returns ``(pairs, unmatched_rows, unmatched_cols)``.
    """
    keep = np.isfinite(cost) & (cost <= limit)
    rows, cols, cost = rows[keep], cols[keep], cost[keep]
    row_used = np.zeros(n_rows, dtype=bool)
    col_used = np.zeros(n_cols, dtype=bool)
    out = []
    if rows.size:
        row_deg = np.bincount(rows, minlength=n_rows)
        col_deg = np.bincount(cols, minlength=n_cols)
        single = (row_deg[rows] == 1) & (col_deg[cols] == 1)
        out.append(np.stack([rows[single], cols[single]], axis=1))
        rest = ~single
        if rest.any():
            rr, cc, c = rows[rest], cols[rest], cost[rest]
            ur, r_local = np.unique(rr, return_inverse=True)
            uc, c_local = np.unique(cc, return_inverse=True)
            block = np.full((ur.size, uc.size), limit + 1.0)
            block[r_local, c_local] = c
            _, x, _ = lap.lapjv(block, extend_cost=True, cost_limit=float(limit) + 1e-12)
            sel = (x >= 0).nonzero()[0]
            ok = block[sel, x[sel]] <= limit
            out.append(np.stack([ur[sel[ok]], uc[x[sel[ok]]]], axis=1))
    pairs = np.concatenate(out).astype(np.int64) if out else np.zeros((0, 2), dtype=np.int64)
    pairs = pairs[np.argsort(pairs[:, 0], kind="stable")]
    row_used[pairs[:, 0]] = True
    col_used[pairs[:, 1]] = True
    return pairs, (~row_used).nonzero()[0], (~col_used).nonzero()[0]


def sparse_iou_distance(a: np.ndarray, b: np.ndarray):
    """``(rows, cols, 1 - IoU)`` over the overlapping pairs of ``a`` x ``b``."""
    rows, cols = overlap_pairs(a, b)
    return rows, cols, 1.0 - pair_iou(a, b, rows, cols)
