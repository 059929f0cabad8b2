"""Track management over a struct of arrays: birth, confirmation, lost buffer, deletion, ids.

:class:`TrackBank` holds every live track of a tracker in parallel arrays (Kalman state ``x``
``(N, dim)`` and covariance ``P`` ``(N, dim, dim)``, counters, states) and changes them with
vectorized operations; no per-track Python object exists. Rows stay in birth order, which keeps
assignment tie-breaking identical to per-object reference trackers (SORT).

Counter semantics follow SORT (Bewley et al. 2016): ``hits`` and ``hit_streak`` count updates
*after* the birth detection; ``time_since_update`` is 0 on a frame the track was matched.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .core import Detections, Tracks, TrackState
from .motion.kalman import BoxMotionModel

# plain ints for the hot path (IntEnum attribute access costs a Python call each time)
_TENTATIVE, _CONFIRMED, _LOST = int(TrackState.TENTATIVE), int(TrackState.CONFIRMED), int(TrackState.LOST)


@dataclass
class LifecycleConfig:
    """When tracks are confirmed, kept and deleted.

    Attributes:
        min_hits: matched updates after birth before a track is confirmed.
        max_age: frames a confirmed track survives unmatched (the lost buffer; LMOT: 30).
        tentative_max_age: frames an unconfirmed track survives unmatched (0: dies on its first miss).
    """

    min_hits: int = 1
    max_age: int = 30
    tentative_max_age: int = 0


class TrackBank:
    """All live tracks of one tracker as parallel arrays, with vectorized life-cycle operations."""

    _ROW_FIELDS = ("ids", "x", "P", "classes", "scores", "hits", "hit_streak", "age",
                   "time_since_update", "state", "det_index", "det_boxes", "embeddings")

    def __init__(self, dim_x: int, embedding_dim: int | None = None, first_id: int = 1) -> None:
        self.dim_x = dim_x
        self.embedding_dim = embedding_dim
        self._next_id = first_id
        self._first_id = first_id
        self._alloc(0)

    def _alloc(self, n: int) -> None:
        self.ids = np.zeros(n, dtype=np.int64)
        self.x = np.zeros((n, self.dim_x))
        self.P = np.zeros((n, self.dim_x, self.dim_x))
        self.classes = np.zeros(n, dtype=np.int64)
        self.scores = np.zeros(n)
        self.hits = np.zeros(n, dtype=np.int64)
        self.hit_streak = np.zeros(n, dtype=np.int64)
        self.age = np.zeros(n, dtype=np.int64)
        self.time_since_update = np.zeros(n, dtype=np.int64)
        self.state = np.zeros(n, dtype=np.int8)
        self.det_index = np.full(n, -1, dtype=np.int64)
        self.det_boxes = np.zeros((n, 4))  # box of the last detection each track was updated from
        self.embeddings = None if self.embedding_dim is None else np.zeros((n, self.embedding_dim))

    def reset(self) -> None:
        self._next_id = self._first_id
        self._alloc(0)

    def __len__(self) -> int:
        return int(self.ids.shape[0])

    @property
    def confirmed(self) -> np.ndarray:
        return self.state != _TENTATIVE

    # -- the frame's operations ------------------------------------------------------------
    def predict(self, model: BoxMotionModel) -> None:
        """Advance every track one frame with the motion model; clear this frame's matches."""
        if len(self):
            self.x, self.P = model.predict(self.x, self.P)
        self.age += 1
        self.hit_streak[self.time_since_update > 0] = 0
        self.time_since_update += 1
        self.det_index[:] = -1

    def update(self, rows: np.ndarray, dets: Detections, det_rows: np.ndarray, model: BoxMotionModel,
               embedding_momentum: float | None = None) -> None:
        """Kalman-update tracks ``rows`` with detections ``det_rows`` (both int arrays)."""
        if rows.size == 0:
            return
        boxes = dets.boxes[det_rows]
        self.x[rows], self.P[rows] = model.update(self.x[rows], self.P[rows], boxes)
        self.hits[rows] += 1
        self.hit_streak[rows] += 1
        self.time_since_update[rows] = 0
        self.scores[rows] = dets.scores[det_rows]
        self.det_index[rows] = dets.index[det_rows]
        self.det_boxes[rows] = boxes
        if self.embeddings is not None and dets.embeddings is not None:
            new = _unit(dets.embeddings[det_rows])
            if embedding_momentum is None:
                self.embeddings[rows] = new
            else:
                self.embeddings[rows] = _unit(embedding_momentum * self.embeddings[rows]
                                              + (1.0 - embedding_momentum) * new)

    def spawn(self, dets: Detections, det_rows: np.ndarray, model: BoxMotionModel) -> np.ndarray:
        """Start tentative tracks from detections ``det_rows``; returns their new ids."""
        n = int(det_rows.size)
        if n == 0:
            return np.zeros(0, dtype=np.int64)
        boxes = dets.boxes[det_rows]
        x, P = model.initiate(boxes)
        ids = np.arange(self._next_id, self._next_id + n, dtype=np.int64)
        self._next_id += n
        self.ids = np.concatenate([self.ids, ids])
        self.x = np.concatenate([self.x, x])
        self.P = np.concatenate([self.P, P])
        self.classes = np.concatenate([self.classes, dets.classes[det_rows]])
        self.scores = np.concatenate([self.scores, dets.scores[det_rows]])
        zeros = np.zeros(n, dtype=np.int64)
        self.hits = np.concatenate([self.hits, zeros])
        self.hit_streak = np.concatenate([self.hit_streak, zeros])
        self.age = np.concatenate([self.age, zeros])
        self.time_since_update = np.concatenate([self.time_since_update, zeros])
        state = np.empty(n, dtype=np.int8)
        state.fill(_TENTATIVE)
        self.state = np.concatenate([self.state, state])
        self.det_index = np.concatenate([self.det_index, dets.index[det_rows]])
        self.det_boxes = np.concatenate([self.det_boxes, boxes])
        if self.embeddings is not None:
            emb = (np.zeros((n, self.embedding_dim)) if dets.embeddings is None
                   else _unit(dets.embeddings[det_rows]))
            self.embeddings = np.concatenate([self.embeddings, emb])
        return ids

    def remove(self, mask: np.ndarray) -> None:
        """Delete the tracks where ``mask`` is True (order of the others is kept)."""
        if not mask.any():
            return
        keep = ~mask
        for name in self._ROW_FIELDS:
            arr = getattr(self, name)
            if arr is not None:
                setattr(self, name, arr[keep])

    def step_states(self, cfg: LifecycleConfig) -> None:
        """Confirm, lose and delete tracks after this frame's updates (call once per frame)."""
        if not len(self):
            return
        tsu, state = self.time_since_update, self.state
        # confirmed or lost after this frame: already established, or enough hits to confirm
        established = (state != _TENTATIVE) | (self.hits >= cfg.min_hits)
        np.copyto(state, np.where(tsu == 0, _CONFIRMED, _LOST), where=established)
        dead = tsu > np.where(established, cfg.max_age, cfg.tentative_max_age)
        if dead.any():
            self.remove(dead)

    # -- reporting ---------------------------------------------------------------------------
    def report(self, model: BoxMotionModel, mask: np.ndarray, detection_boxes: bool = False) -> Tracks:
        """The tracks selected by ``mask`` as :class:`Tracks`.

        Boxes come from the filtered state, or with ``detection_boxes`` from the detection each
        matched track was updated from this frame (unmatched tracks keep the predicted box).
        """
        rows = np.nonzero(mask)[0]
        boxes = model.boxes(self.x[rows]) if rows.size else np.zeros((0, 4))
        if detection_boxes and rows.size:
            matched = self.time_since_update[rows] == 0
            boxes[matched] = self.det_boxes[rows[matched]]
        return Tracks(self.ids[rows], boxes, self.scores[rows], self.classes[rows],
                      self.state[rows], self.det_index[rows])


def _unit(v: np.ndarray) -> np.ndarray:
    norm = np.linalg.norm(v, axis=1, keepdims=True)
    return v / np.where(norm > 0, norm, 1.0)
