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


APPEARANCE_FUSIONS = ("none", "min", "weighted")


def check_appearance_settings(cfg) -> None:
    """Validate a tracker config's ``appearance_fusion`` / ``embedding_momentum`` (raises InputError)."""
    from ..errors import InputError

    if cfg.appearance_fusion not in APPEARANCE_FUSIONS:
        raise InputError(f"appearance_fusion must be one of {', '.join(APPEARANCE_FUSIONS)}, "
                         f"got {cfg.appearance_fusion!r}", field="appearance_fusion")
    if not 0.0 <= cfg.embedding_momentum <= 1.0:
        raise InputError(f"embedding_momentum must be in [0, 1], got {cfg.embedding_momentum}",
                         field="embedding_momentum")


def embedding_distance(track_emb: np.ndarray, det_emb: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``((1 - cos) / 2, valid)``: embedding distance in ``[0, 1]`` (the IoU distance's range) of
    every track x detection pair, and where both embeddings are non-zero (a zero row means "no
    look yet": a track born in a frame without embeddings, a crop outside the image)."""
    valid = ((np.abs(track_emb).sum(axis=1) > 0)[:, None]
             & (np.abs(det_emb).sum(axis=1) > 0)[None, :])
    return cosine_distance(track_emb, det_emb) / 2.0, valid


def pair_embedding_distance(track_emb: np.ndarray, det_emb: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """:func:`embedding_distance` of row-aligned pairs ``track_emb[k]``, ``det_emb[k]`` (sparse costs)."""
    na = np.linalg.norm(track_emb, axis=1)
    nb = np.linalg.norm(det_emb, axis=1)
    cos = (track_emb * det_emb).sum(axis=1) / np.maximum(na * nb, 1e-24)
    return (1.0 - cos) / 2.0, (na > 0) & (nb > 0)


def fuse_appearance(cost: np.ndarray, iou_cost: np.ndarray, emb: np.ndarray, valid: np.ndarray,
                    fusion: str, weight: float = 0.5, max_distance: float = 0.25,
                    iou_gate: float = 0.5) -> np.ndarray:
    """Fuse a motion cost with the embedding distance ``emb`` (same shape), gated by IoU.

    ``cost`` is the motion cost (possibly score-fused), ``iou_cost`` the plain IoU-family
    distance used for the gate: appearance is consulted only for pairs with ``iou_cost <=
    iou_gate`` and ``valid`` embeddings; elsewhere ``cost`` is kept.

    ``fusion``: ``"min"`` (BoT-SORT): ``min(cost, emb)`` where ``emb <= max_distance`` (appearance
    can only make a close pair cheaper); ``"weighted"``: ``(1 - weight) cost + weight emb``, and
    pairs with ``emb > max_distance`` are forbidden (``inf``: the looks say "another object").
    """
    use = valid & (iou_cost <= iou_gate)
    if fusion == "min":
        return np.where(use & (emb <= max_distance), np.minimum(cost, emb), cost)
    if fusion == "weighted":
        fused = np.where(emb <= max_distance, (1.0 - weight) * cost + weight * emb, np.inf)
        return np.where(use, fused, cost)
    return cost
