"""Two-stage (score cascade) association, LMOT seed ``002_4e0012e449358679.txt`` §III-E.

Stage 1 matches high-confidence detections against *all* tracks (active and lost); stage 2
matches the low-confidence detections together with the high ones left unmatched against the
tracks left unmatched. Each stage is one cost matrix and one call of :func:`.matching.match`.
The cost function is a parameter, so the same cascade serves 2D IoU, 3D IoU or fused costs.
"""
from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from .matching import Method, match
from .sparse import match_sparse

# cost(track_rows, det_rows) -> (len(track_rows), len(det_rows)) matrix. A cost function may also
# carry ``.sparse(track_rows, det_rows) -> (i, j, cost)`` listing every pair whose cost can be
# within any limit below 1 (e.g. the overlapping pairs for IoU distance); large problems use it.
CostFn = Callable[[np.ndarray, np.ndarray], np.ndarray]

SPARSE_MIN_PAIRS = 4096  # track x detection pairs from which the sparse path is used


@dataclass
class Association:
    """Result of an association: ``pairs`` of (track row, detection row) and the leftovers."""

    pairs: np.ndarray
    unmatched_tracks: np.ndarray
    unmatched_dets: np.ndarray


def associate(cost_fn: CostFn, track_rows: np.ndarray, det_rows: np.ndarray, limit: float,
              method: Method = "jv") -> Association:
    """One stage: match ``track_rows`` x ``det_rows`` with ``cost_fn`` under ``limit``."""
    if track_rows.size == 0 or det_rows.size == 0:
        return Association(np.zeros((0, 2), dtype=np.int64), track_rows, det_rows)
    sparse = getattr(cost_fn, "sparse", None)
    if (sparse is not None and method == "jv" and limit < 1.0
            and track_rows.size * det_rows.size >= SPARSE_MIN_PAIRS):
        i, j, c = sparse(track_rows, det_rows)
        pairs, ut, ud = match_sparse(i, j, c, track_rows.size, det_rows.size, limit)
    else:
        pairs, ut, ud = match(cost_fn(track_rows, det_rows), limit, method)
    out = np.empty((pairs.shape[0], 2), dtype=np.int64)  # (np.stack costs more calls)
    out[:, 0] = track_rows[pairs[:, 0]]
    out[:, 1] = det_rows[pairs[:, 1]]
    return Association(out, track_rows[ut], det_rows[ud])


def two_stage(cost_fn: CostFn, track_rows: np.ndarray, high_rows: np.ndarray, low_rows: np.ndarray,
              limit_high: float = 0.8, limit_low: float = 0.7, method: Method = "jv",
              cost_fn_low: CostFn | None = None) -> tuple[Association, Association]:
    """LMOT's cascade; returns the two stages' results (stage 2's leftovers are final)."""
    first = associate(cost_fn, track_rows, high_rows, limit_high, method)
    pool = np.concatenate([low_rows, first.unmatched_dets])
    second = associate(cost_fn_low or cost_fn, first.unmatched_tracks, pool, limit_low, method)
    return first, second
