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


def _finish(pairs: np.ndarray, n_rows: int, n_cols: int):
    pairs = pairs.astype(np.int64, copy=False).reshape(-1, 2)
    row_used = np.zeros(n_rows, dtype=bool)
    col_used = np.zeros(n_cols, dtype=bool)
    row_used[pairs[:, 0]] = True
    col_used[pairs[:, 1]] = True
    return pairs, np.nonzero(~row_used)[0], np.nonzero(~col_used)[0]


def one_to_one(pairs: np.ndarray, mask: np.ndarray) -> bool:
    """No row and no column repeats among ``pairs = np.argwhere(mask)`` (i.e. every row and
    column of ``mask`` has at most one True)."""
    k = pairs.shape[0]
    if k <= 64:  # the usual frame: a Python set beats four reductions over the matrix
        return len(set(pairs[:, 0].tolist())) == k and len(set(pairs[:, 1].tolist())) == k
    return bool(mask.sum(axis=0).max() <= 1 and mask.sum(axis=1).max() <= 1)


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
    admissible = np.isfinite(cost) & (cost <= limit)
    candidates = np.argwhere(admissible)
    if candidates.shape[0] == 0:
        return _EMPTY_PAIRS.copy(), np.arange(n_rows), np.arange(n_cols)
    if method == "greedy":
        return _finish(_greedy(cost, admissible), n_rows, n_cols)
    if one_to_one(candidates, admissible):
        # every row and column has at most one admissible partner: the components are single
        # pairs, which any optimal assignment takes (exact; skips the solver on most frames)
        return _finish(candidates, n_rows, n_cols)
    if method == "jv":
        pairs = _lapjv(cost, admissible, limit)
    elif method == "hungarian":
        pairs = _hungarian(cost, admissible, limit)
    else:
        raise ValueError(f"unknown matching method {method!r}")
    return _finish(pairs, n_rows, n_cols)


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
    rows = np.flatnonzero(x >= 0)
    cols = x[rows]
    keep = admissible[rows, cols]
    return np.stack([rows[keep], cols[keep]], axis=1)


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


def _greedy(cost: np.ndarray, admissible: np.ndarray) -> np.ndarray:
    rr, cc = np.nonzero(admissible)
    order = np.argsort(cost[rr, cc], kind="stable")
    row_used = np.zeros(cost.shape[0], dtype=bool)
    col_used = np.zeros(cost.shape[1], dtype=bool)
    out = []
    for i in order:  # O(#admissible); only admissible pairs are visited
        r, c = rr[i], cc[i]
        if not row_used[r] and not col_used[c]:
            row_used[r] = col_used[c] = True
            out.append((r, c))
    pairs = np.asarray(out, dtype=np.int64).reshape(-1, 2)
    return pairs[np.argsort(pairs[:, 0], kind="stable")]
