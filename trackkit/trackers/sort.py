"""SORT (Bewley et al., "Simple Online and Realtime Tracking", ICIP 2016), as published.

Kalman filter on ``[u, v, s, r]`` with SORT's noise settings, IoU association by JV with SORT's
shortcut (when every detection and track has at most one IoU above the threshold, those pairs are
taken directly), matches below the threshold rejected, ``max_age`` 1, ``min_hits`` 3, and SORT's
reporting rule (matched this frame and ``hit_streak >= min_hits``, or within the first
``min_hits`` frames). The output equals the reference implementation's frame by frame (tested).
"""
from __future__ import annotations

from dataclasses import dataclass

import lap
import numpy as np

from ..association.costs import check_appearance_settings, embedding_distance, fuse_appearance
from ..association.matching import _distinct
from ..association.sparse import match_sparse, sparse_iou_distance
from ..core import Detections, Tracks
from ..geometry.boxes2d import iou_matrix
from ..motion.kalman import SortBoxModel
from .base import BoxTracker


@dataclass
class SORTConfig:
    """SORT's published defaults (Bewley et al. 2016, the reference implementation's arguments).

    Attributes:
        max_age: frames a track survives unmatched before it is deleted (SORT: 1).
        min_hits: consecutive matches before a track is reported, except in the first
            ``min_hits`` frames of a sequence (SORT: 3).
        iou_threshold: matches with IoU below are rejected (SORT: 0.3).
        class_aware: only associate tracks and detections of the same class (not in SORT).
        appearance_fusion: "none" (SORT, default) | "min" | "weighted": fuse the IoU distance
            with the embedding distance of ``Detections.embeddings`` and the tracks' moving-average
            embeddings, as :class:`~trackkit.trackers.lmot.LMOTConfig` does (not in SORT; frames
            with embeddings then always take the dense path).
        appearance_weight / appearance_max_distance / appearance_iou_gate / embedding_momentum:
            as in :class:`~trackkit.trackers.lmot.LMOTConfig`.
    """

    max_age: int = 1
    min_hits: int = 3
    iou_threshold: float = 0.3
    class_aware: bool = False
    appearance_fusion: str = "none"
    appearance_weight: float = 0.5
    appearance_max_distance: float = 0.25
    appearance_iou_gate: float = 0.5
    embedding_momentum: float = 0.9

    def __post_init__(self) -> None:
        check_appearance_settings(self)


def sort_assignment(iou: np.ndarray, threshold: float) -> tuple[np.ndarray, np.ndarray]:
    """SORT's association on a ``(dets, tracks)`` IoU matrix.

    Returns accepted ``(det, track)`` pairs and the unmatched detections in SORT's order (never
    assigned first, then those whose assignment fell below the threshold), which fixes the
    order in which new ids are given out. As the reference: when every detection and track has
    at most one IoU above the threshold those pairs are taken directly, otherwise
    ``lap.lapjv(-iou, extend_cost=True)`` on the whole matrix (its tie-breaking included).
    """
    n_dets = iou.shape[0]
    if iou.size == 0:
        return np.zeros((0, 2), dtype=np.int64), np.arange(n_dets)
    above = iou > threshold
    det, trk = above.nonzero()
    assigned = np.zeros(n_dets, dtype=bool)
    if det.shape[0] and _distinct(det, trk, above):
        assigned[det] = True
        return np.array((det, trk)).T, (~assigned).nonzero()[0]
    _, x, _ = lap.lapjv(-iou, extend_cost=True)
    det = (x >= 0).nonzero()[0]
    trk = x[det]
    ok = iou[det, trk] >= threshold
    assigned[det] = True
    return np.array((det[ok], trk[ok])).T, np.concatenate(((~assigned).nonzero()[0], det[~ok]))


SPARSE_MIN_PAIRS = 4096


def sort_assignment_sparse(dets: np.ndarray, tracks: np.ndarray, threshold: float):
    """SORT's association for large frames: the same maximum-total-IoU assignment, solved on the
    overlapping pairs only (``1 - IoU`` under a limit just below 1 equals maximising total IoU)."""
    i, j, c = sparse_iou_distance(dets, tracks)
    pairs, _, _ = match_sparse(i, j, c, len(dets), len(tracks), np.nextafter(1.0, 0.0))
    ok = c_of(pairs, i, j, c, len(tracks)) <= 1.0 - threshold
    assigned = np.zeros(len(dets), dtype=bool)
    assigned[pairs[:, 0]] = True
    return pairs[ok], np.concatenate([(~assigned).nonzero()[0], pairs[~ok, 0]])


def c_of(pairs: np.ndarray, i: np.ndarray, j: np.ndarray, c: np.ndarray, n_cols: int) -> np.ndarray:
    """Look up the sparse costs of ``pairs`` (all of which are listed in ``(i, j)``)."""
    keys = i * n_cols + j
    order = np.argsort(keys)
    pos = np.searchsorted(keys[order], pairs[:, 0] * n_cols + pairs[:, 1])
    return c[order[pos]]


class SORT(BoxTracker):
    """SORT: the classic baseline, reproducible against published numbers."""

    side_by_side = True  # all state is per track: groups never interact (trackkit.trackers.batched)

    def __init__(self, config: SORTConfig | None = None) -> None:
        super().__init__(SortBoxModel())
        self.config = config or SORTConfig()

    def _assign(self, boxes: np.ndarray, predicted: np.ndarray, classes: np.ndarray, track_classes: np.ndarray,
                emb: np.ndarray | None, track_emb: np.ndarray | None) -> tuple[np.ndarray, np.ndarray]:
        """SORT's association of these detections with these tracks: ``(det, track)`` pairs and the
        unmatched detections in birth order (``emb``: embeddings when appearance is on)."""
        cfg = self.config
        if len(boxes) * len(predicted) >= SPARSE_MIN_PAIRS and not cfg.class_aware and emb is None:
            return sort_assignment_sparse(boxes, predicted, cfg.iou_threshold)
        iou = iou_matrix(boxes, predicted)
        if emb is not None and iou.size:  # as a similarity: 1 - the fused distance (forbidden: -1)
            dist, valid = embedding_distance(emb, track_emb)
            fused = fuse_appearance(1.0 - iou, 1.0 - iou, dist, valid, cfg.appearance_fusion,
                                    cfg.appearance_weight, cfg.appearance_max_distance, cfg.appearance_iou_gate)
            iou = np.where(np.isfinite(fused), 1.0 - fused, -1.0)
        if cfg.class_aware:
            iou = np.where(classes[:, None] == track_classes[None, :], iou, 0.0)
        return sort_assignment(iou, cfg.iou_threshold)

    def _step(self, dets: Detections, frame: np.ndarray | None) -> Tracks:
        cfg, bank = self.config, self.bank
        predicted = self.predict_tracks()
        appearance = cfg.appearance_fusion != "none" and dets.embeddings is not None
        if appearance:
            bank.ensure_embeddings(dets.embeddings.shape[1])
        emb, track_emb = (dets.embeddings, bank.embeddings) if appearance else (None, None)
        if self.group_stride is None:
            pairs, unmatched = self._assign(dets.boxes, predicted, dets.classes, bank.classes, emb, track_emb)
        else:  # side by side: each group as alone, births in each group's own order
            from .batched import sort_groups

            pairs, unmatched = sort_groups(self, dets, predicted, emb, track_emb)
        bank.update(pairs[:, 1], dets, pairs[:, 0], self.model,
                    embedding_momentum=cfg.embedding_momentum if appearance else None)
        bank.spawn(dets, unmatched, self.model)
        report = (bank.time_since_update < 1) & (
            (bank.hit_streak >= cfg.min_hits) | (self.frame_count <= cfg.min_hits))
        tracks = bank.report(self.model, report)
        bank.remove(bank.time_since_update > cfg.max_age)
        return tracks
