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

import numpy as np

from ..geometry.boxes2d import _safe_div
from .matching import _distinct_minima, _finish, _lapjv, admissible_mask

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
    Pairs whose row and column appear once are taken directly; the rest form a dense block over
    the rows and columns they touch, solved by :func:`.matching.match`'s exact paths (distinct
    minima, else ``lap.lapjv``).
    """
    keep = admissible_mask(cost, limit)
    rows, cols, cost = rows[keep], cols[keep], cost[keep]
    if rows.size == 0:
        return np.zeros((0, 2), dtype=np.int64), np.arange(n_rows), np.arange(n_cols)
    single = (np.bincount(rows, minlength=n_rows)[rows] == 1) & (np.bincount(cols, minlength=n_cols)[cols] == 1)
    rest = ~single
    if not np.count_nonzero(rest):
        return _finish(rows, cols, n_rows, n_cols)
    rr, cc = rows[rest], cols[rest]
    ur, uc = _present(rr, n_rows), _present(cc, n_cols)
    block = np.empty((ur.size, uc.size))
    block.fill(np.inf)
    block[ur.searchsorted(rr), uc.searchsorted(cc)] = cost[rest]
    admissible = block <= limit
    best = _distinct_minima(block, admissible)
    if best is None:
        best = _lapjv(block, admissible, limit).T
    pr = np.concatenate((rows[single], ur[best[0]]))
    pc = np.concatenate((cols[single], uc[best[1]]))
    order = pr.argsort()
    return _finish(pr[order], pc[order], n_rows, n_cols)


def _present(idx: np.ndarray, n: int) -> np.ndarray:
    """The distinct values of ``idx`` (ints in ``[0, n)``), sorted."""
    seen = np.zeros(n, dtype=bool)
    seen[idx] = True
    return seen.nonzero()[0]


def sparse_iou_distance(a: np.ndarray, b: np.ndarray):
    """``(rows, cols, 1 - IoU)`` over the overlapping pairs of ``a`` x ``b``."""
    rows, cols = overlap_pairs(a, b)
    return rows, cols, 1.0 - pair_iou(a, b, rows, cols)
