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
  When that block is too large for a dense matrix (a crowd where every box has many admissible
  partners, e.g. the relation filter's similarities), a sparse exact solver takes it
  (:func:`_sparse_assignment`).
* :func:`radius_pairs` — every pair of points within a radius, by a uniform grid (vectorized,
  linear in the number of points at a fixed density): the spatial gate of the relation filter.
"""
from __future__ import annotations

import lap
import numpy as np

from ..geometry.boxes2d import _safe_div
from ..geometry.grid import window_pairs
from .matching import _distinct_minima, _finish, _lapjv, admissible_mask

_EMPTY = np.zeros(0, dtype=np.int64)
# largest dense block (cells) match_sparse solves with JV; beyond it the sparse solver
DENSE_BLOCK_CELLS = 1_000_000
# above this many boxes on a side overlap_pairs uses a grid (the sweep below stays bitwise as it was)
GRID_MIN_BOXES = 2048


def overlap_pairs(a: np.ndarray, b: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(rows, cols)`` of all pairs ``a[i]``, ``b[j]`` (``xyxy``) whose intersection area is positive.

    Pairs come sorted by row, each row's columns in the order of ``b``'s ``x1`` (stable). Small
    sets: a sort-and-sweep along x. Large sets (more than :data:`GRID_MIN_BOXES` boxes on
    either side): a uniform grid whose cell is the largest box side, so each box looks at the few
    cells it can reach and the work stays linear at a fixed density (a sweep along x alone visits
    a strip whose population grows with the scene).
    """
    a = np.asarray(a, dtype=np.float64).reshape(-1, 4)
    b = np.asarray(b, dtype=np.float64).reshape(-1, 4)
    if len(a) == 0 or len(b) == 0:
        return _EMPTY, _EMPTY
    order = np.argsort(b[:, 0], kind="stable")
    if max(len(a), len(b)) > GRID_MIN_BOXES:
        return _overlap_pairs_grid(a, b, order)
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
    keep = _overlapping(a[rows], b[cols])
    return rows[keep], cols[keep]


def _overlapping(ar: np.ndarray, bc: np.ndarray) -> np.ndarray:
    return ((np.minimum(ar[:, 2], bc[:, 2]) > np.maximum(ar[:, 0], bc[:, 0]))
            & (np.minimum(ar[:, 3], bc[:, 3]) > np.maximum(ar[:, 1], bc[:, 1])))


def _overlap_pairs_grid(a: np.ndarray, b: np.ndarray, order: np.ndarray):
    """:func:`overlap_pairs` on a grid of ``b``'s top-left corners (same pairs, same order)."""
    wh = np.max(b[:, 2:] - b[:, :2], axis=0)
    # b[j] overlaps a[i] only if a.x1 - wb < b.x1 < a.x2 (same in y)
    rows, cols = window_pairs(a[:, :2] - wh, a[:, 2:], b[:, :2])
    keep = _overlapping(a[rows], b[cols])
    rows, cols = rows[keep], cols[keep]
    rank = np.empty(len(b), dtype=np.int64)
    rank[order] = np.arange(len(b))
    o = np.lexsort((rank[cols], rows))  # the sweep's order: by row, then by b.x1
    return rows[o], cols[o]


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
                 limit: float, dense_block_cells: int | None = None):
    """Cost-limit assignment over the listed pairs only (all others forbidden).

    Same optimum as ``match(dense, limit, "jv")`` where the dense matrix holds ``cost`` at the
    listed pairs and ``inf`` elsewhere. Returns ``(pairs, unmatched_rows, unmatched_cols)``.
    Pairs whose row and column appear once are taken directly; the rest form a dense block over
    the rows and columns they touch, solved by :func:`.matching.match`'s exact paths (distinct
    minima, else ``lap.lapjv``) when it has at most ``dense_block_cells`` cells (default
    :data:`DENSE_BLOCK_CELLS`), else by the sparse solver :func:`_sparse_assignment`.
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
    if ur.size * uc.size > (DENSE_BLOCK_CELLS if dense_block_cells is None else dense_block_cells):
        rest_cost = cost[rest]
        br, bc = _sparse_assignment(ur.searchsorted(rr), uc.searchsorted(cc), rest_cost, ur.size, uc.size,
                                    limit)
        pr = np.concatenate((rows[single], ur[br]))
        pc = np.concatenate((cols[single], uc[bc]))
        order = pr.argsort()
        return _finish(pr[order], pc[order], n_rows, n_cols)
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


def _sparse_assignment(rows: np.ndarray, cols: np.ndarray, cost: np.ndarray, n_rows: int, n_cols: int,
                       limit: float) -> tuple[np.ndarray, np.ndarray]:
    """Exact cost-limit assignment on admissible pairs, without a dense matrix.

    The model of ``lap.lapjv(..., cost_limit=limit)``: every row may stay unmatched at cost
    ``limit / 2`` (a dummy column of its own), every column likewise (a dummy row); a dummy row
    and a dummy column pair up at cost 0 when their real partners are matched to each other, so a
    perfect matching of the ``(R + C) x (C + R)`` sparse graph always exists and its minimum is
    the cost-limit optimum. Solved by sparse Jonker-Volgenant (``lap.lapmod``, the sparse sibling of
    the ``lap.lapjv`` the dense path uses). With ``limit`` infinite, unmatched ends cost more than
    any pair. Returns matched ``(rows, cols)``.
    """
    cost = np.asarray(cost, dtype=np.float64)
    half = limit / 2.0 if np.isfinite(limit) else (np.abs(cost).max(initial=0.0) + 1.0) * (min(n_rows, n_cols) + 1)
    k = rows.size
    rid, cid = np.arange(n_rows), np.arange(n_cols)
    # real pairs | row -> its dummy column | dummy row -> its column | dummy row (col j) x dummy col (row i)
    r = np.concatenate((rows, rid, n_rows + cid, n_rows + cols))
    c = np.concatenate((cols, n_cols + rid, cid, n_cols + rows))
    w = np.concatenate((cost, np.full(n_rows + n_cols, half), np.zeros(k)))
    order = np.lexsort((c, r))  # CSR: by row, columns ascending
    size = n_rows + n_cols
    indptr = np.zeros(size + 1, dtype=np.int64)
    np.cumsum(np.bincount(r, minlength=size), out=indptr[1:])
    x, _ = lap.lapmod(size, w[order], indptr, c[order].astype(np.int64), return_cost=False)  # (its cost sum is Python)
    x = np.asarray(x[:n_rows])
    real = (x >= 0) & (x < n_cols)
    return rid[real], x[real].astype(np.int64)


def _present(idx: np.ndarray, n: int) -> np.ndarray:
    """The distinct values of ``idx`` (ints in ``[0, n)``), sorted."""
    seen = np.zeros(n, dtype=bool)
    seen[idx] = True
    return seen.nonzero()[0]


def sparse_iou_distance(a: np.ndarray, b: np.ndarray):
    """``(rows, cols, 1 - IoU)`` over the overlapping pairs of ``a`` x ``b``."""
    rows, cols = overlap_pairs(a, b)
    return rows, cols, 1.0 - pair_iou(a, b, rows, cols)


def radius_pairs(a: np.ndarray, b: np.ndarray, radius: float, exclude_self: bool = False, sort: bool = True):
    """``(rows, cols)`` of all pairs of points ``a[i]``, ``b[j]`` (``(N, 2)``) at most ``radius`` apart.

    A uniform grid (:func:`trackkit.geometry.grid.window_pairs`), so the work is linear in the
    points and in the pairs found. The distance test is ``|a - b|^2 <= radius^2 (1 + 1e-9) + 1e-9``
    (the tolerance of :func:`trackkit.geometry.layout.relation_vectors`). ``exclude_self`` drops
    ``i == j`` (``a`` and ``b`` the same set). Pairs come sorted by row, then column (``sort=False``:
    grouped by ascending row, columns in no particular order; saves a sort).
    """
    a = np.asarray(a, dtype=np.float64).reshape(-1, 2)
    b = np.asarray(b, dtype=np.float64).reshape(-1, 2)
    if len(a) == 0 or len(b) == 0 or not radius > 0:
        return _EMPTY, _EMPTY
    r = float(radius)
    rows, cols = window_pairs(a - r * (1.0 + 1e-6) - 1e-6, a + r * (1.0 + 1e-6) + 1e-6, b)
    d = a[rows] - b[cols]
    keep = (d * d).sum(axis=1) <= r * r * (1 + 1e-9) + 1e-9
    if exclude_self:
        keep &= rows != cols
    rows, cols = rows[keep], cols[keep]
    if not sort:
        return rows, cols
    o = np.lexsort((cols, rows))
    return rows[o], cols[o]
