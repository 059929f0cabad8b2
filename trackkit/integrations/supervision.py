"""Roboflow ``supervision`` bridge: ``sv.Detections`` in, ``sv.Detections`` with ``tracker_id`` out.

Install with the extra: ``pip install "trackkit[supervision]"``. Three entry points:

* :func:`from_supervision` — ``sv.Detections`` -> :class:`~trackkit.core.Detections` (``xyxy``,
  ``confidence`` (1 when absent), ``class_id`` (0 when absent), optional embeddings from
  ``data[embedding_key]``; ``index`` is the row in the input).
* :func:`to_supervision` — :class:`~trackkit.core.Tracks` -> ``sv.Detections`` with the tracks' boxes,
  ``tracker_id``, ``class_id``, ``confidence`` and, in ``data``, ``det_index`` (input row, -1 for a
  track reported from prediction) and ``track_state`` (:class:`~trackkit.core.TrackState` values).
* :func:`update_with_detections` (also ``tracker.update_with_detections``) — the shape supervision's
  own ``ByteTrack.update_with_detections`` has: the input detections that belong to a reported track,
  in the order of the tracks, each with its ``tracker_id``; masks and ``data`` of those rows are kept
  (``sv.Detections`` indexing). Tracks reported from prediction only (``report_lost``) have no input
  row and are left out, as in supervision; ask :func:`to_supervision` for them.
"""
from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np

from ..core import Detections, Tracks
from ..errors import InputError

if TYPE_CHECKING:  # pragma: no cover
    import supervision as sv

__all__ = ["from_supervision", "to_supervision", "update_with_detections"]


def _sv():
    try:
        import supervision
    except ImportError as exc:  # pragma: no cover - exercised only without the extra
        raise ImportError('the supervision bridge needs the extra: pip install "trackkit[supervision]"') from exc
    return supervision


def from_supervision(detections: sv.Detections, embedding_key: str | None = "embeddings") -> Detections:
    """trackkit detections of one frame from ``sv.Detections`` (see the module docstring)."""
    n = len(detections)
    boxes = np.asarray(detections.xyxy, dtype=np.float64).reshape(n, 4)
    scores = None if detections.confidence is None else np.asarray(detections.confidence, dtype=np.float64)
    classes = None if detections.class_id is None else np.asarray(detections.class_id, dtype=np.int64)
    emb = None
    if embedding_key is not None and embedding_key in detections.data:
        emb = np.asarray(detections.data[embedding_key], dtype=np.float64).reshape(n, -1)
    try:
        return Detections(boxes, scores, classes, embeddings=emb)
    except InputError as exc:
        raise InputError(f"sv.Detections: {exc}") from None


def to_supervision(tracks: Tracks) -> sv.Detections:
    """``sv.Detections`` of the reported tracks (boxes are the tracker's, see the module docstring)."""
    sv = _sv()
    return sv.Detections(xyxy=np.asarray(tracks.boxes, dtype=np.float32).reshape(-1, 4),
                         confidence=np.asarray(tracks.scores, dtype=np.float32),
                         class_id=np.asarray(tracks.classes, dtype=np.int64),
                         tracker_id=np.asarray(tracks.ids, dtype=np.int64),
                         data={"det_index": np.asarray(tracks.det_index, dtype=np.int64),
                               "track_state": np.asarray(tracks.states, dtype=np.int64)})


def update_with_detections(tracker: Any, detections: sv.Detections, frame: np.ndarray | None = None) -> sv.Detections:
    """Advance ``tracker`` one frame with ``detections``; the tracked input rows with ``tracker_id``."""
    tracks = tracker.update(from_supervision(detections), frame)
    rows = tracks.det_index[tracks.det_index >= 0]
    ids = tracks.ids[tracks.det_index >= 0]
    if len(rows) == 0:
        out = _sv().Detections.empty()
        out.tracker_id = np.zeros(0, dtype=np.int64)
        return out
    out = detections[rows]
    out.tracker_id = ids.astype(np.int64)
    return out
