"""The types everything shares: :class:`Detections` and :class:`Tracks` (struct of arrays).

Conventions (see README "Conventions"):

* 2D boxes are float64 ``(N, 4)`` arrays in ``x1, y1, x2, y2`` pixels; convert at the edges.
* 3D boxes are float64 ``(N, 7)`` arrays ``x, y, z, l, w, h, yaw``; the frame (KITTI camera or
  LiDAR/ego) is stated by :mod:`trackkit.geometry.boxes3d`, not stored per row.
* ``index`` maps every row back to the caller's input (file row, detector output row) so a
  track can always say which input detection it was updated from.
* Track ids are positive ints, stable for a track's whole life.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from enum import IntEnum

import numpy as np

from .errors import InputError

__all__ = ["Detections", "TrackState", "Tracks"]


class TrackState(IntEnum):
    """Life-cycle state of a track."""

    TENTATIVE = 0
    CONFIRMED = 1
    LOST = 2
    DELETED = 3


def _refuse_masked(name: str, value) -> None:
    """``numpy.ma`` input is refused, not silently unmasked (``np.asarray`` drops the mask, so the
    masked-out values would be used): fill (``.filled()``) or drop (``.compressed()``) them first."""
    if isinstance(value, np.ma.MaskedArray):
        raise InputError("masked arrays are not accepted (the mask would be ignored): pass "
                         "a.filled(value) or drop the masked rows", field=name)


def _as_float(name: str, value, shape_tail: tuple[int, ...], n: int | None) -> np.ndarray:
    _refuse_masked(name, value)
    arr = np.asarray(value, dtype=np.float64)
    if arr.ndim == 1 and shape_tail and arr.size == 0:
        arr = arr.reshape((0, *shape_tail))
    if arr.ndim != 1 + len(shape_tail) or (shape_tail and arr.shape[1:] != shape_tail):
        raise InputError(f"expected shape (N, {', '.join(map(str, shape_tail))}), got {arr.shape}",
                         field=name)
    if n is not None and arr.shape[0] != n:
        raise InputError(f"has {arr.shape[0]} rows, boxes have {n}", field=name)
    return arr


def _as_int(name: str, value, n: int) -> np.ndarray:
    """``(n,)`` int64 from integer or integral float input; NaN, inf or a fraction is an error
    (a NaN cast to int64 becomes -9223372036854775808)."""
    _refuse_masked(name, value)
    arr = np.asarray(value).reshape(-1)
    if arr.dtype.kind == "f":
        bad = ~np.isfinite(arr) | (arr != np.round(arr))
        if bad.any():
            row = int(np.nonzero(bad)[0][0])
            raise InputError(f"expected integers, got {arr[row]!r} in row {row}", field=name)
    elif arr.dtype.kind not in "iub":
        try:
            arr = arr.astype(np.int64)
        except (TypeError, ValueError):
            raise InputError(f"expected integers, got dtype {arr.dtype}", field=name) from None
    arr = arr.astype(np.int64, copy=False)
    if arr.shape[0] != n:
        raise InputError(f"has {arr.shape[0]} rows, boxes have {n}", field=name)
    return arr


def _check_finite(name: str, arr: np.ndarray) -> None:
    if arr.size and not np.isfinite(arr).all():
        row = int(np.nonzero(~np.isfinite(arr).reshape(arr.shape[0], -1).all(axis=1))[0][0])
        raise InputError(f"non-finite value in row {row}", field=name)


@dataclass(frozen=True)
class Detections:
    """Detections of one frame as a struct of arrays, validated once at construction.

    Attributes:
        boxes: ``(N, 4)`` float64 ``x1, y1, x2, y2``. For 3D-only sources (no image box) pass
            NaN-free zeros and set ``boxes3d``; ``has_2d`` is then False.
        scores: ``(N,)`` confidence.
        classes: ``(N,)`` int64 class ids (0 where the source has none).
        embeddings: optional ``(N, C)`` float appearance features (detector heads, histograms).
        boxes3d: optional ``(N, 7)`` ``x, y, z, l, w, h, yaw``.
        index: ``(N,)`` int64 row of each detection in the caller's input (default ``arange(N)``).
        previous_boxes: optional ``(N, 4)`` each box moved back to the previous frame by a
            detector's motion head (LMOT/CenterTrack ``tracking`` displacement); trackers may
            associate with it (``LMOTConfig.motion_cue="displacement"``).
    """

    boxes: np.ndarray
    scores: np.ndarray
    classes: np.ndarray
    embeddings: np.ndarray | None = None
    boxes3d: np.ndarray | None = None
    index: np.ndarray = field(default=None)  # type: ignore[assignment]
    has_2d: bool = True
    previous_boxes: np.ndarray | None = None

    def __init__(self, boxes, scores=None, classes=None, embeddings=None, boxes3d=None, index=None,
                 has_2d: bool = True, validate: bool = True, previous_boxes=None) -> None:
        boxes = _as_float("boxes", boxes, (4,), None)
        n = boxes.shape[0]
        scores = np.ones(n) if scores is None else _as_float("scores", scores, (), n)
        classes = np.zeros(n, dtype=np.int64) if classes is None else _as_int("classes", classes, n)
        if embeddings is not None:
            _refuse_masked("embeddings", embeddings)
            embeddings = np.asarray(embeddings, dtype=np.float64)
            if embeddings.ndim != 2 or embeddings.shape[0] != n:
                raise InputError(f"expected shape ({n}, C), got {embeddings.shape}", field="embeddings")
        if boxes3d is not None:
            boxes3d = _as_float("boxes3d", boxes3d, (7,), n)
        index = np.arange(n, dtype=np.int64) if index is None else _as_int("index", index, n)
        if previous_boxes is not None:
            previous_boxes = _as_float("previous_boxes", previous_boxes, (4,), n)
            if validate:
                _check_finite("previous_boxes", previous_boxes)
        if validate:
            _check_finite("boxes", boxes)
            _check_finite("scores", scores)
            if embeddings is not None:
                _check_finite("embeddings", embeddings)
            if boxes3d is not None:
                _check_finite("boxes3d", boxes3d)
                if n and (boxes3d[:, 3:6] < 0).any():
                    row = int(np.nonzero((boxes3d[:, 3:6] < 0).any(axis=1))[0][0])
                    raise InputError(f"negative size (l, w, h) in row {row}", field="boxes3d")
            if has_2d and n:
                bad = (boxes[:, 2] < boxes[:, 0]) | (boxes[:, 3] < boxes[:, 1])
                if bad.any():
                    row = int(np.nonzero(bad)[0][0])
                    raise InputError(f"x2 < x1 or y2 < y1 in row {row}: {boxes[row].tolist()}",
                                     field="boxes")
        object.__setattr__(self, "boxes", boxes)
        object.__setattr__(self, "scores", scores)
        object.__setattr__(self, "classes", classes)
        object.__setattr__(self, "embeddings", embeddings)
        object.__setattr__(self, "boxes3d", boxes3d)
        object.__setattr__(self, "index", index)
        object.__setattr__(self, "has_2d", bool(has_2d))
        object.__setattr__(self, "previous_boxes", previous_boxes)

    def __len__(self) -> int:
        return int(self.boxes.shape[0])

    @property
    def boxes_t(self) -> np.ndarray:
        """``boxes`` field-major, ``(4, N)`` contiguous (the trackers' layout; computed once)."""
        cached = self.__dict__.get("_boxes_t")
        if cached is None:
            cached = np.ascontiguousarray(self.boxes.T)
            object.__setattr__(self, "_boxes_t", cached)
        return cached

    @classmethod
    def empty(cls, embedding_dim: int | None = None, with_3d: bool = False) -> Detections:
        return cls(np.zeros((0, 4)), np.zeros(0), np.zeros(0, dtype=np.int64),
                   embeddings=None if embedding_dim is None else np.zeros((0, embedding_dim)),
                   boxes3d=np.zeros((0, 7)) if with_3d else None)

    @classmethod
    def from_array(cls, arr, index=None) -> Detections:
        """From the common ``(N, 6)`` ``x1, y1, x2, y2, score, class`` (or ``(N, 5)``) array."""
        _refuse_masked("dets", arr)
        arr = np.asarray(arr, dtype=np.float64)
        if arr.size == 0:
            return cls.empty()
        if arr.ndim != 2 or arr.shape[1] not in (5, 6):
            raise InputError(f"expected (N, 6) x1,y1,x2,y2,score,class or (N, 5), got {arr.shape}",
                             field="dets")
        if index is None and arr.shape[1] == 6:
            # the common valid case in few calls (the per-field path below names errors): a NaN or
            # inf anywhere makes the sum non-finite, a NaN or negative width or height the minimum
            cols = np.ascontiguousarray(arr.T)
            if (math.isfinite(cols.sum()) and (cols[2:4] - cols[0:2]).min() >= 0
                    and (cols[5] == np.floor(cols[5])).all()):
                det = object.__new__(cls)
                det.__dict__.update(boxes=arr[:, :4], scores=cols[4], classes=cols[5].astype(np.int64),
                                    embeddings=None, boxes3d=None,
                                    index=np.arange(arr.shape[0], dtype=np.int64), has_2d=True,
                                    previous_boxes=None, _boxes_t=cols[:4])
                return det
        classes = arr[:, 5] if arr.shape[1] == 6 else None
        return cls(arr[:, :4], arr[:, 4], classes, index=index)

    @classmethod
    def from_xywh(cls, xywh, scores=None, classes=None, **kw) -> Detections:
        from .geometry.boxes2d import xywh_to_xyxy

        return cls(xywh_to_xyxy(np.asarray(xywh, dtype=np.float64)), scores, classes, **kw)

    def subset(self, sel) -> Detections:
        """Rows ``sel`` (bool mask or integer indices); ``index`` keeps pointing at the input."""
        return Detections(self.boxes[sel], self.scores[sel], self.classes[sel],
                          None if self.embeddings is None else self.embeddings[sel],
                          None if self.boxes3d is None else self.boxes3d[sel],
                          self.index[sel], has_2d=self.has_2d, validate=False,
                          previous_boxes=None if self.previous_boxes is None else self.previous_boxes[sel])

    def to_array(self) -> np.ndarray:
        """``(N, 6)`` ``x1, y1, x2, y2, score, class``."""
        return np.column_stack([self.boxes, self.scores, self.classes.astype(np.float64)])


@dataclass(frozen=True)
class Tracks:
    """The tracks a tracker reports for one frame (struct of arrays).

    ``det_index`` is the caller's input index of the detection each track was updated from this
    frame, or -1 for tracks reported from prediction only (lost tracks, when asked for).
    ``boxes`` are the filtered boxes for matched tracks and the predicted boxes otherwise.
    """

    ids: np.ndarray
    boxes: np.ndarray
    scores: np.ndarray
    classes: np.ndarray
    states: np.ndarray
    det_index: np.ndarray
    boxes3d: np.ndarray | None = None
    velocities: np.ndarray | None = None

    def __len__(self) -> int:
        return int(self.ids.shape[0])

    @classmethod
    def empty(cls, with_3d: bool = False) -> Tracks:
        return cls(np.zeros(0, dtype=np.int64), np.zeros((0, 4)), np.zeros(0),
                   np.zeros(0, dtype=np.int64), np.zeros(0, dtype=np.int8),
                   np.zeros(0, dtype=np.int64), np.zeros((0, 7)) if with_3d else None)

    @property
    def matched(self) -> np.ndarray:
        """Mask of tracks updated from a detection this frame."""
        return self.det_index >= 0

    def subset(self, sel) -> Tracks:
        return Tracks(self.ids[sel], self.boxes[sel], self.scores[sel], self.classes[sel],
                      self.states[sel], self.det_index[sel],
                      None if self.boxes3d is None else self.boxes3d[sel],
                      None if self.velocities is None else self.velocities[sel])

    def to_array(self) -> np.ndarray:
        """``(M, 8)`` ``x1, y1, x2, y2, id, score, class, det_index`` (the common tracker output)."""
        out = np.empty((self.ids.shape[0], 8))
        out[:, :4] = self.boxes
        out[:, 4] = self.ids
        out[:, 5] = self.scores
        out[:, 6] = self.classes
        out[:, 7] = self.det_index
        return out
