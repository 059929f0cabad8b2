"""One matching interface over Jonker-Volgenant (``lap``), scipy's Hungarian and greedy.

``match(cost, limit, method)`` returns ``(pairs (K, 2), unmatched_rows, unmatched_cols)`` and
never returns a pair whose cost exceeds ``limit``. LMOT (seed ``002_4e0012e449358679.txt``
§III-E, §IV-C) uses JV with limits 0.8 / 0.7 on IoU distance.
"""
from __future__ import annotations

from typing import Literal

import lap
import numpy as np
from scipy.optimize import linear_sum_assignment

Method = Literal["jv", "hungarian", "greedy"]

_EMPTY_PAIRS = np.zeros((0, 2), dtype=np.int64)


def _finish(rows: np.ndarray, cols: np.ndarray, n_rows: int, n_cols: int):
    """``(pairs (K, 2), unmatched rows, unmatched cols)`` from matched row and column indices."""
    row_used = np.zeros(n_rows, dtype=bool)
    col_used = np.zeros(n_cols, dtype=bool)
    row_used[rows] = True
    col_used[cols] = True
    pairs = np.array((rows, cols), dtype=np.int64).T.reshape(-1, 2)  # (np.stack costs more calls)
    return pairs, (~row_used).nonzero()[0], (~col_used).nonzero()[0]


def admissible_mask(cost: np.ndarray, limit: float) -> np.ndarray:
    """Entries a matching may use: finite and at most ``limit`` (NaN never)."""
    mask = cost <= limit  # False for NaN
    if not np.isfinite(limit):
        mask &= np.isfinite(cost)
    return mask


def _distinct(rows: np.ndarray, cols: np.ndarray, mask: np.ndarray) -> bool:
    """No row and no column repeats among the True entries ``(rows, cols)`` of ``mask``."""
    k = rows.shape[0]
    if k <= 64:  # the usual frame: a Python set beats four reductions over the matrix
        return len(set(rows.tolist())) == k == len(set(cols.tolist()))
    return bool(mask.sum(axis=0).max() <= 1 and mask.sum(axis=1).max() <= 1)


def _distinct_minima(cost: np.ndarray, admissible: np.ndarray):
    """Matched ``(rows, cols)`` when the cheapest admissible column of every row is a different
    column, or the same holds with rows and columns swapped; else None.

    Then that choice is optimal, for any limit: each matched pair contributes ``cost - limit``
    against leaving both ends unmatched, and no assignment can give a row a cheaper partner than
    its own minimum. (With tied minima another optimum exists; a solver may return either.)
    """
    masked = np.where(admissible, cost, np.inf)
    for axis in (1, 0):
        best = masked.argmin(axis)
        if axis == 1:
            rows = admissible.any(1).nonzero()[0]
            cols = best[rows]
        else:
            cols = admissible.any(0).nonzero()[0]
            rows = best[cols]
        other = cols if axis == 1 else rows
        if len(set(other.tolist())) == other.shape[0]:
            if axis == 0:
                order = rows.argsort()
                rows, cols = rows[order], cols[order]
            return rows, cols
    return None


def match(cost: np.ndarray, limit: float = np.inf, method: Method = "jv"):
    """Minimum-cost assignment with pairs above ``limit`` forbidden.

    Args:
        cost: ``(R, C)`` float matrix; ``inf``/NaN entries are never matched.
        limit: largest admissible cost (inclusive).
        method: ``"jv"`` (lap.lapjv, the fast default), ``"hungarian"`` (scipy) or ``"greedy"``
            (cheapest admissible pair first: not optimal, but what several trackers use).

    Returns:
        ``pairs`` ``(K, 2)`` int64 row/col indices sorted by row, ``unmatched_rows``, ``unmatched_cols``.
    """
    cost = np.asarray(cost, dtype=np.float64)
    n_rows, n_cols = cost.shape
    if n_rows == 0 or n_cols == 0:
        return _EMPTY_PAIRS.copy(), np.arange(n_rows), np.arange(n_cols)
    admissible = admissible_mask(cost, limit)
    rows, cols = admissible.nonzero()
    if rows.shape[0] == 0:
        return _EMPTY_PAIRS.copy(), np.arange(n_rows), np.arange(n_cols)
    if method == "greedy":
        pairs = _greedy(cost, rows, cols, n_rows, n_cols)
    elif _distinct(rows, cols, admissible):
        # every row and column has at most one admissible partner: the components are single
        # pairs, which any optimal assignment takes (exact; skips the solver on most frames)
        return _finish(rows, cols, n_rows, n_cols)
    elif method in ("jv", "hungarian") and (best := _distinct_minima(cost, admissible)) is not None:
        return _finish(*best, n_rows, n_cols)
    elif method == "jv":
        pairs = _lapjv(cost, admissible, limit)
    elif method == "hungarian":
        pairs = _hungarian(cost, admissible, limit)
    else:
        raise ValueError(f"unknown matching method {method!r}")
    return _finish(pairs[:, 0], pairs[:, 1], n_rows, n_cols)


def _lapjv(cost: np.ndarray, admissible: np.ndarray, limit: float) -> np.ndarray:
    if np.isfinite(limit):
        # lapjv's cost_limit adds dummy rows/cols of cost limit/2: same optimum as forbidding
        # pairs above the limit. Inadmissible entries are lifted above the limit first.
        c = np.where(admissible, cost, limit + 1.0)
        _, x, _ = lap.lapjv(c, extend_cost=True, cost_limit=float(limit) + 1e-12)
    else:
        big = np.abs(cost[admissible]).max() * 4.0 + 1.0
        c = np.where(admissible, cost, big)
        _, x, _ = lap.lapjv(c, extend_cost=True)
    rows = (x >= 0).nonzero()[0]
    cols = x[rows]
    keep = admissible[rows, cols]
    return np.array((rows[keep], cols[keep])).T


def _hungarian(cost: np.ndarray, admissible: np.ndarray, limit: float) -> np.ndarray:
    # Forbidden pairs get a cost so high that any admissible matching of larger cardinality wins.
    # Same model as lapjv's cost_limit: every row and column may stay unmatched at cost
    # limit / 2 (a dummy partner of its own); forbidden pairs cost more than any dummy.
    n_rows, n_cols = cost.shape
    finite = cost[admissible]
    half = (limit / 2.0 if np.isfinite(limit)
            else (np.abs(finite).max() + 1.0) * (min(n_rows, n_cols) + 1))
    big = 4.0 * (abs(half) + np.abs(finite).max() + 1.0)
    padded = np.zeros((n_rows + n_cols, n_cols + n_rows))
    padded[:n_rows, :n_cols] = np.where(admissible, cost, big)
    padded[:n_rows, n_cols:] = np.where(np.eye(n_rows, dtype=bool), half, big)
    padded[n_rows:, :n_cols] = np.where(np.eye(n_cols, dtype=bool), half, big)
    r, k = linear_sum_assignment(padded)
    sel = (r < n_rows) & (k < n_cols)
    pairs = np.column_stack([r[sel], k[sel]])
    return pairs[admissible[pairs[:, 0], pairs[:, 1]]]


def _greedy(cost: np.ndarray, rr: np.ndarray, cc: np.ndarray, n_rows: int, n_cols: int) -> np.ndarray:
    """Cheapest admissible pair first over the admissible entries ``(rr, cc)``."""
    order = np.argsort(cost[rr, cc], kind="stable")
    row_used = np.zeros(n_rows, dtype=bool)
    col_used = np.zeros(n_cols, dtype=bool)
    out = []
    for i in order:  # O(#admissible); only admissible pairs are visited
        r, c = rr[i], cc[i]
        if not row_used[r] and not col_used[c]:
            row_used[r] = col_used[c] = True
            out.append((r, c))
    pairs = np.asarray(out, dtype=np.int64).reshape(-1, 2)
    return pairs[np.argsort(pairs[:, 0], kind="stable")]
