"""The original SORT algorithm as published, one filterpy ``KalmanFilter`` per track.

This is the *reference behaviour* that ``trackkit.trackers.SORT`` claims to reproduce (parity test)
and the "original SORT" peer of ``benchmarks/speed_2d.py``. It is written from the description in
Bewley et al., "Simple Online and Realtime Tracking" (ICIP 2016, §3.2 "Estimation Model", §3.3
"Data Association", §3.4 "Creation and Deletion of Track Identities"; not among the seeds) and the
published configuration of its public release (GPL, not copied); it
deliberately keeps that release's per-object Python structure (one filter object per track, Python
loops) because that structure is what is being benchmarked.

Published behaviour reproduced exactly (each point is observable in the output):

* State ``[u, v, s, r, u', v', s']`` (centre, area, aspect ratio, velocities; constant ``r``),
  constant-velocity ``F``, ``H`` observing the first four; filterpy defaults scaled as
  ``R[2:, 2:] *= 10``, ``P[4:, 4:] *= 1000`` then ``P *= 10``, ``Q[-1, -1] *= 0.01``,
  ``Q[4:, 4:] *= 0.01``.
* Before each predict, if ``s' + s <= 0`` the area velocity is zeroed (keeps the area positive).
* Association on IoU (threshold 0.3): if every row and every column of ``IoU > 0.3`` has at most one
  entry the matches are read off directly, else ``lap.lapjv(-IoU, extend_cost=True)``; assigned
  pairs with ``IoU < 0.3`` are dropped (their detection and track become unmatched, in that order
  after the never-assigned ones).
* Tracks whose prediction is non-finite are removed before association.
* New tracks from unmatched detections in order; ``max_age = 1``, ``min_hits = 3``; a track is
  output when ``time_since_update < 1`` and (``hit_streak >= min_hits`` or
  ``frame_count <= min_hits``), with its posterior box, in reverse creation order; ids are a
  per-tracker counter + 1.

Input per frame: ``(N, >=4)`` array ``x1, y1, x2, y2[, score, ...]`` (extra columns are ignored);
output: ``(M, 5)`` ``x1, y1, x2, y2, id``.
"""
from __future__ import annotations

import numpy as np
from filterpy.kalman import KalmanFilter

__all__ = ["ReferenceBoxTracker", "SortReference", "associate", "iou_batch"]


def iou_batch(boxes_a: np.ndarray, boxes_b: np.ndarray) -> np.ndarray:
    """``(N, M)`` IoU of ``xyxy`` boxes (no +1 pixel convention)."""
    a = boxes_a[:, None, :4]
    b = boxes_b[None, :, :4]
    w = np.maximum(0.0, np.minimum(a[..., 2], b[..., 2]) - np.maximum(a[..., 0], b[..., 0]))
    h = np.maximum(0.0, np.minimum(a[..., 3], b[..., 3]) - np.maximum(a[..., 1], b[..., 1]))
    inter = w * h
    area_a = (a[..., 2] - a[..., 0]) * (a[..., 3] - a[..., 1])
    area_b = (b[..., 2] - b[..., 0]) * (b[..., 3] - b[..., 1])
    return inter / (area_a + area_b - inter)


def _box_to_z(box: np.ndarray) -> np.ndarray:
    """``xyxy`` -> column ``[u, v, s, r]``."""
    w = box[2] - box[0]
    h = box[3] - box[1]
    return np.array([box[0] + w / 2.0, box[1] + h / 2.0, w * h, w / float(h)]).reshape((4, 1))


def _x_to_box(x: np.ndarray) -> np.ndarray:
    """State ``[u, v, s, r, ...]`` -> ``xyxy`` (NaN when ``s * r < 0``, as in the original)."""
    w = np.sqrt(x[2] * x[3])
    h = x[2] / w
    return np.array([x[0] - w / 2.0, x[1] - h / 2.0, x[0] + w / 2.0, x[1] + h / 2.0]).reshape((1, 4))


class ReferenceBoxTracker:
    """One track: a 7-state filterpy Kalman filter plus the SORT counters."""

    def __init__(self, box: np.ndarray, track_id: int) -> None:
        kf = KalmanFilter(dim_x=7, dim_z=4)
        kf.F = np.array([[1, 0, 0, 0, 1, 0, 0],
                         [0, 1, 0, 0, 0, 1, 0],
                         [0, 0, 1, 0, 0, 0, 1],
                         [0, 0, 0, 1, 0, 0, 0],
                         [0, 0, 0, 0, 1, 0, 0],
                         [0, 0, 0, 0, 0, 1, 0],
                         [0, 0, 0, 0, 0, 0, 1]], dtype=float)
        kf.H = np.array([[1, 0, 0, 0, 0, 0, 0],
                         [0, 1, 0, 0, 0, 0, 0],
                         [0, 0, 1, 0, 0, 0, 0],
                         [0, 0, 0, 1, 0, 0, 0]], dtype=float)
        kf.R[2:, 2:] *= 10.0
        kf.P[4:, 4:] *= 1000.0  # unobserved initial velocities: high uncertainty
        kf.P *= 10.0
        kf.Q[-1, -1] *= 0.01
        kf.Q[4:, 4:] *= 0.01
        kf.x[:4] = _box_to_z(box)
        self.kf = kf
        self.id = track_id
        self.time_since_update = 0
        self.hits = 0
        self.hit_streak = 0
        self.age = 0

    def predict(self) -> np.ndarray:
        if self.kf.x[6] + self.kf.x[2] <= 0:
            self.kf.x[6] *= 0.0
        self.kf.predict()
        self.age += 1
        if self.time_since_update > 0:
            self.hit_streak = 0
        self.time_since_update += 1
        return _x_to_box(self.kf.x)

    def update(self, box: np.ndarray) -> None:
        self.time_since_update = 0
        self.hits += 1
        self.hit_streak += 1
        self.kf.update(_box_to_z(box))

    def state_box(self) -> np.ndarray:
        return _x_to_box(self.kf.x)


def _linear_assignment(cost: np.ndarray) -> np.ndarray:
    import lap

    _, x, y = lap.lapjv(cost, extend_cost=True)
    return np.array([[y[i], i] for i in x if i >= 0], dtype=int).reshape(-1, 2)


def associate(dets: np.ndarray, trks: np.ndarray, iou_threshold: float = 0.3):
    """SORT's association: ``(matches (K, 2) det,trk; unmatched_dets; unmatched_trks)``."""
    if len(trks) == 0:
        return np.empty((0, 2), dtype=int), np.arange(len(dets)), np.empty((0,), dtype=int)
    iou = iou_batch(dets, trks)
    if min(iou.shape) > 0:
        above = (iou > iou_threshold).astype(np.int32)
        if above.sum(1).max() == 1 and above.sum(0).max() == 1:
            pairs = np.stack(np.where(above), axis=1)
        else:
            pairs = _linear_assignment(-iou)
    else:
        pairs = np.empty((0, 2), dtype=int)
    unmatched_dets = [d for d in range(len(dets)) if d not in pairs[:, 0]]
    unmatched_trks = [t for t in range(len(trks)) if t not in pairs[:, 1]]
    matches = []
    for d, t in pairs:
        if iou[d, t] < iou_threshold:
            unmatched_dets.append(d)
            unmatched_trks.append(t)
        else:
            matches.append((d, t))
    matches_arr = np.array(matches, dtype=int).reshape(-1, 2)
    return matches_arr, np.array(unmatched_dets, dtype=int), np.array(unmatched_trks, dtype=int)


class SortReference:
    """The published SORT tracker: ``update(dets (N, >=4)) -> (M, 5) x1, y1, x2, y2, id``.

    Call ``update`` once per frame, also for frames without detections (pass an empty array).
    """

    def __init__(self, max_age: int = 1, min_hits: int = 3, iou_threshold: float = 0.3) -> None:
        self.max_age = max_age
        self.min_hits = min_hits
        self.iou_threshold = iou_threshold
        self.reset()

    def reset(self) -> None:
        self.trackers: list[ReferenceBoxTracker] = []
        self.frame_count = 0
        self._next_id = 0

    def update(self, dets: np.ndarray) -> np.ndarray:
        dets = np.asarray(dets, dtype=np.float64).reshape(-1, np.shape(dets)[-1] if np.size(dets) else 5)
        self.frame_count += 1
        trks = np.zeros((len(self.trackers), 5))
        to_del = []
        for t, row in enumerate(trks):
            pos = self.trackers[t].predict()[0]
            row[:] = [pos[0], pos[1], pos[2], pos[3], 0]
            if np.any(np.isnan(pos)):
                to_del.append(t)
        trks = np.ma.compress_rows(np.ma.masked_invalid(trks))
        for t in reversed(to_del):
            self.trackers.pop(t)
        matched, unmatched_dets, _ = associate(dets, trks, self.iou_threshold)
        for d, t in matched:
            self.trackers[t].update(dets[d, :])
        for d in unmatched_dets:
            self.trackers.append(ReferenceBoxTracker(dets[d, :], self._next_id))
            self._next_id += 1
        out = []
        i = len(self.trackers)
        for trk in reversed(self.trackers):
            box = trk.state_box()[0]
            if trk.time_since_update < 1 and (trk.hit_streak >= self.min_hits
                                              or self.frame_count <= self.min_hits):
                out.append(np.concatenate((box, [trk.id + 1])).reshape(1, -1))
            i -= 1
            if trk.time_since_update > self.max_age:
                self.trackers.pop(i)
        if out:
            return np.concatenate(out)
        return np.empty((0, 5))
