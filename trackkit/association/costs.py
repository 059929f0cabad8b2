"""Cost matrices between tracks (rows) and detections (columns).

All costs are distances (lower is better) so every matcher in :mod:`.matching` takes them as-is.
"""
from __future__ import annotations

import numpy as np

from ..geometry.boxes2d import diou_matrix, giou_matrix, iou_matrix


def iou_distance(track_boxes: np.ndarray, det_boxes: np.ndarray) -> np.ndarray:
    """``1 - IoU`` (LMOT's association cost, seed ``002_…`` §III-E)."""
    return 1.0 - iou_matrix(track_boxes, det_boxes)


def giou_distance(track_boxes: np.ndarray, det_boxes: np.ndarray) -> np.ndarray:
    """``(1 - GIoU) / 2`` in ``[0, 1]``."""
    return (1.0 - giou_matrix(track_boxes, det_boxes)) / 2.0


def diou_distance(track_boxes: np.ndarray, det_boxes: np.ndarray) -> np.ndarray:
    """``(1 - DIoU) / 2`` in ``[0, 1]``."""
    return (1.0 - diou_matrix(track_boxes, det_boxes)) / 2.0


COST_FUNCTIONS = {"iou": iou_distance, "giou": giou_distance, "diou": diou_distance}


def fuse_score(cost: np.ndarray, det_scores: np.ndarray) -> np.ndarray:
    """Weight the similarity ``1 - cost`` by detection confidence (ByteTrack's score fusion)."""
    return 1.0 - (1.0 - cost) * det_scores[None, :]


def gate_classes(cost: np.ndarray, track_classes: np.ndarray, det_classes: np.ndarray) -> np.ndarray:
    """Forbid (``inf``) pairs of different classes: class-aware association."""
    return np.where(track_classes[:, None] == det_classes[None, :], cost, np.inf)


def cosine_distance(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """``1 - cos`` between row-embeddings ``a (M, C)`` and ``b (N, C)``, in ``[0, 2]``."""
    an = a / np.maximum(np.linalg.norm(a, axis=1, keepdims=True), 1e-12)
    bn = b / np.maximum(np.linalg.norm(b, axis=1, keepdims=True), 1e-12)
    return 1.0 - an @ bn.T
