"""Uniform-grid candidate search: pairs of a query window and a point, linear at a fixed density.

A sort-and-sweep along one axis visits a strip whose population grows with the scene (``N``
boxes on a ``sqrt(N) x sqrt(N)`` area: ``N^1.5`` candidates); a grid whose cells are about the
window size visits only the few cells a window reaches. Shared by the 2D overlap pairs and the
relation filter's radius pairs (:mod:`trackkit.association.sparse`) and the 3D candidate pairs
(:func:`trackkit.geometry.boxes3d.candidate_pairs`).
"""
from __future__ import annotations

import numpy as np

__all__ = ["window_pairs"]

_EMPTY = np.zeros(0, dtype=np.int64)


def window_pairs(lo: np.ndarray, hi: np.ndarray, points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(rows, cols)``: a superset of the pairs with ``lo[i] <= points[j] <= hi[i]`` (both axes).

    ``lo``, ``hi``: ``(N, 2)`` query windows; ``points``: ``(M, 2)``. Cells are half the largest
    window side (so a window reaches at most 3 x 3 cells) and never more than ``N + M`` cells;
    every point of every reached cell is listed (the caller applies its exact test). Pairs come
    grouped by row, in no particular order within a row. Non-finite windows are not supported.
    """
    lo = np.asarray(lo, dtype=np.float64).reshape(-1, 2)
    hi = np.asarray(hi, dtype=np.float64).reshape(-1, 2)
    p = np.asarray(points, dtype=np.float64).reshape(-1, 2)
    n, m = lo.shape[0], p.shape[0]
    if n == 0 or m == 0:
        return _EMPTY, _EMPTY
    origin = np.minimum(lo.min(axis=0), p.min(axis=0))
    extent = np.maximum(hi.max(axis=0), p.max(axis=0)) - origin
    side = float(np.max(hi - lo)) / 2.0
    cell = max(side, float(np.sqrt(extent[0] * extent[1] / (n + m))), 1e-12)
    if not np.isfinite(cell):
        raise ValueError("window_pairs needs finite windows and points")
    gp = np.floor((p - origin) / cell).astype(np.int64)
    glo = np.floor((lo - origin) / cell).astype(np.int64)
    ghi = np.minimum(np.floor((hi - origin) / cell).astype(np.int64), glo + 2)
    nx = int(max(gp[:, 0].max(), ghi[:, 0].max())) + 1
    span = int(max(gp[:, 1].max(), ghi[:, 1].max())) + 1
    key = gp[:, 0] * span + gp[:, 1]
    order = np.argsort(key, kind="stable")
    start = np.zeros(nx * span + 1, dtype=np.int64)
    np.cumsum(np.bincount(key, minlength=nx * span), out=start[1:])
    ylo = np.clip(glo[:, 1], 0, span - 1)
    yhi = np.clip(ghi[:, 1], -1, span - 1)
    lo_parts, cnt_parts = [], []
    for dx in range(3):  # a column's cells are one contiguous range of the table
        col = glo[:, 0] + dx
        ok = (col <= ghi[:, 0]) & (col >= 0) & (col < nx) & (yhi >= ylo)
        base = np.clip(col, 0, nx - 1) * span
        first = start[base + ylo]
        lo_parts.append(first)
        cnt_parts.append(np.where(ok, start[base + np.maximum(yhi, ylo) + 1] - first, 0))
    first = np.stack(lo_parts, axis=1).ravel()
    counts = np.stack(cnt_parts, axis=1).ravel()
    total = int(counts.sum())
    rows = np.repeat(np.repeat(np.arange(n), 3), counts)
    starts = np.cumsum(counts) - counts
    return rows, order[np.arange(total) - np.repeat(starts - first, counts)]
