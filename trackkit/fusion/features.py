"""Bounding-box context features of tracker output boxes (Breuers et al., seed
``003_dfee718529244d9b.txt`` §3, Fig. 2).

Four features per output box, computed only from the boxes a tracker reports (its internal
state is not needed, so this works on any tracker's result file):

``height``
    Box height in pixels: a proxy for the camera-object distance (small, far objects are hard).
``overlap``
    Overlap-area ratio with the other boxes of the same frame: the largest fraction of the box's own
    area covered by one other box (``max_j |b ∩ b_j| / |b|``). It does not ask who occludes whom,
    as §3 says ("disregarding the exact role of the occlusion"). The seed gives no formula; the
    max-over-others intersection-over-own-area is our reading (bounded to ``[0, 1]``).
``crowdedness``
    Sum over the *other* boxes ``j`` of the frame of an (unnormalised) isotropic Gaussian centred on
    box ``j`` evaluated at this box's centre: ``sum_j exp(-|c - c_j|^2 / (2 s_j^2))``. §3 says "with
    the doubled width as variance"; taken literally (``s^2 = 2 w`` px) the units do not match and the
    weight vanishes for neighbours a few pixels apart, so we use a spread of the doubled width,
    ``s_j = 2 w_j`` (``sigma_scale=2``, configurable). This gives the 0–2.5 range of the seed's Fig. 4.
``support``
    1 if some input detection of the frame has IoU > 0.5 with the box, else 0 (§3, "detection
    support"). Omitted when no detections are given.

Two options beyond the seed, off by default (``FeatureConfig``), both still computed from boxes and
input detections only:

* ``height="relative"``: the height divided by the median height of the sequence's output boxes.
  Pixel heights do not transfer between cameras (MOT15 mixes 480p and 1080p sequences: with
  leave-one-sequence-out training the SVM meets heights it never saw); the ratio does.
* ``det_score=True``: adds ``det_score``, the highest score among the supporting detections
  (0 when unsupported; the binary ``support`` column tells the two apart). Trackers that copy a
  detection's box inherit its false alarms, and the detector's confidence is the best single cue
  for those.

A third option, also off by default, uses the *track* context of the same output file (the rows that
share the box's track id); it needs the track ids and the output scores:

* ``track=True``: adds ``track_length``, the log of the number of rows of the box's track in the file,
  and ``track_score``, the mean output score over those rows. A tracker that starts tracks on a
  detector's false alarms produces short, low-confidence tracks; true objects persist with
  consistently high scores. Both are computed from the finished result file (fusion runs offline on
  complete results, as the seed's does), so they are not causal: a box early in a long track already
  sees the track's full length. The seed's §3 features stop at one frame's boxes; its crowdedness
  argument does appeal to "the tracking history", and the tracker's output file is all this uses.

Everything is vectorized over the boxes of many frames at once: within-frame pairs are enumerated
with array arithmetic (``sum_f n_f^2`` pairs), never with a per-box Python loop, in blocks of whole
frames of at most ``PAIR_BLOCK`` pairs (:func:`frame_blocks`), so the temporary memory does not grow
with the length of the sequence; the result is bit-identical to one batch over all frames.
"""
from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass, field

import numpy as np

from ..errors import InputError, check_range

__all__ = [
    "FEATURE_NAMES",
    "TRACK_FEATURE_NAMES",
    "FeatureConfig",
    "SequenceContext",
    "SequenceContextBuilder",
    "context_features",
    "feature_names",
    "frame_blocks",
    "frame_pairs",
    "pairwise_iou_rows",
    "track_context",
]

FEATURE_NAMES = ("height", "overlap", "crowdedness", "support")
TRACK_FEATURE_NAMES = ("track_length", "track_score")


@dataclass(frozen=True)
class FeatureConfig:
    """Feature parameters (seed ``003`` §3 defaults).

    Attributes:
        sigma_scale: Gaussian spread of the crowdedness window in units of the box width (2 = "doubled
            width").
        support_iou: IoU a detection must exceed to support a box (0.5 in §3).
        height: ``"pixels"`` (§3) or ``"relative"`` (over the sequence's median output height).
        det_score: add the best supporting detection's score as a fifth feature (not in §3).
        track: add ``track_length`` (log rows of the box's track) and ``track_score`` (mean output score
            of the track) from the same result file (not in §3; needs ``ids`` and ``scores``).
    """

    sigma_scale: float = 2.0
    support_iou: float = 0.5
    height: str = "pixels"
    det_score: bool = False
    track: bool = False

    def __post_init__(self) -> None:
        check_range(self.sigma_scale, "sigma_scale", 0, 100, lo_open=True)
        check_range(self.support_iou, "support_iou", 0, 1, hi_open=True)
        if self.height not in ("pixels", "relative"):
            raise InputError(f"height must be 'pixels' or 'relative', got {self.height!r}", field="height")


def feature_names(config: FeatureConfig = FeatureConfig(), with_dets: bool = True) -> tuple[str, ...]:
    """Column names of :func:`context_features` for this configuration."""
    names = FEATURE_NAMES if with_dets else FEATURE_NAMES[:3]
    names = names + (("det_score",) if with_dets and config.det_score else ())
    return names + (TRACK_FEATURE_NAMES if config.track else ())


def _check_boxes(frames: np.ndarray, boxes: np.ndarray, what: str) -> tuple[np.ndarray, np.ndarray]:
    frames = np.asarray(frames).astype(np.int64, copy=False).reshape(-1)
    boxes = np.asarray(boxes, dtype=np.float64)
    if boxes.size == 0:
        boxes = boxes.reshape(0, 4)
    if boxes.ndim != 2 or boxes.shape[1] != 4:
        raise InputError(f"expected (N, 4) xyxy boxes, got shape {boxes.shape}", field=what)
    if boxes.shape[0] != frames.shape[0]:
        raise InputError(f"{frames.shape[0]} frames for {boxes.shape[0]} boxes", field=what)
    if boxes.size and not np.isfinite(boxes).all():
        row = int(np.nonzero(~np.isfinite(boxes).all(axis=1))[0][0])
        raise InputError(f"non-finite box in row {row}", field=what)
    return frames, boxes


def frame_pairs(frames: np.ndarray, other_frames: np.ndarray | None = None
                ) -> tuple[np.ndarray, np.ndarray]:
    """All ``(i, j)`` index pairs with ``frames[i] == other_frames[j]`` (``other`` defaults to ``frames``).

    Vectorized: rows of ``other`` are sorted by frame once and every row ``i`` is paired with the
    contiguous block of its frame. Returns two int64 arrays of equal length ``sum_f n_f * m_f``.
    """
    frames = np.asarray(frames, dtype=np.int64).reshape(-1)
    other = frames if other_frames is None else np.asarray(other_frames, dtype=np.int64).reshape(-1)
    order = np.argsort(other, kind="stable")
    sorted_other = other[order]
    start = np.searchsorted(sorted_other, frames, side="left")
    stop = np.searchsorted(sorted_other, frames, side="right")
    counts = stop - start
    total = int(counts.sum())
    rows = np.repeat(np.arange(frames.shape[0], dtype=np.int64), counts)
    if total == 0:
        return rows, np.zeros(0, dtype=np.int64)
    # position inside each row's block: 0..count-1
    offsets = np.arange(total, dtype=np.int64) - np.repeat(np.cumsum(counts) - counts, counts)
    cols = order[np.repeat(start, counts) + offsets]
    return rows, cols


def pairwise_iou_rows(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """IoU of row pairs ``a[k]``, ``b[k]`` (both ``(P, 4)`` xyxy), 0 where the union is empty."""
    iw = np.minimum(a[:, 2], b[:, 2]) - np.maximum(a[:, 0], b[:, 0])
    ih = np.minimum(a[:, 3], b[:, 3]) - np.maximum(a[:, 1], b[:, 1])
    inter = np.clip(iw, 0.0, None) * np.clip(ih, 0.0, None)
    union = ((a[:, 2] - a[:, 0]) * (a[:, 3] - a[:, 1]) + (b[:, 2] - b[:, 0]) * (b[:, 3] - b[:, 1])
             - inter)
    with np.errstate(divide="ignore", invalid="ignore"):
        out = inter / union
    out[~(union > 0)] = 0.0
    return out


def track_context(ids, scores) -> tuple[np.ndarray, np.ndarray]:
    """Per row: ``log`` of the number of rows with the same track id, and the mean score of those rows.

    ``ids``, ``scores``: ``(N,)`` track id and output score of every row of one sequence's result.
    """
    ids = np.asarray(ids).reshape(-1)
    scores = np.asarray(scores, dtype=np.float64).reshape(-1)
    if ids.shape[0] != scores.shape[0]:
        raise InputError(f"{ids.shape[0]} track ids for {scores.shape[0]} scores", field="scores")
    if scores.size and not np.isfinite(scores).all():
        row = int(np.nonzero(~np.isfinite(scores))[0][0])
        raise InputError(f"non-finite output score in row {row}", field="scores")
    if not ids.size:
        return np.zeros(0), np.zeros(0)
    _, inv, counts = np.unique(ids, return_inverse=True, return_counts=True)
    mean = np.bincount(inv, weights=scores) / counts
    return np.log(counts[inv].astype(np.float64)), mean[inv]


@dataclass(frozen=True)
class SequenceContext:
    """The whole-sequence quantities behind the two non-per-frame features, so a sequence's features can be
    computed a block of frames at a time (issue 17): the median output box height (``height="relative"``)
    and, per track id, the row count and the sequential score sum (``track=True``, :func:`track_context`).

    Built by one streaming pass (:class:`SequenceContextBuilder`); with it, :func:`context_features` of any
    block of whole frames gives exactly (bit for bit) the block's rows of the features of the whole sequence.
    """

    median_height: float | None = None
    track_ids: np.ndarray | None = None      # sorted unique ids
    track_counts: np.ndarray | None = None   # rows per id
    track_sums: np.ndarray | None = None     # score sum per id, accumulated in row order

    def track_features(self, ids) -> tuple[np.ndarray, np.ndarray]:
        """``track_length`` (log rows of the id) and ``track_score`` (mean score of the id) of each row."""
        if self.track_ids is None:
            raise InputError("this sequence context has no track statistics", field="context")
        ids = np.asarray(ids).astype(np.int64, copy=False).reshape(-1)
        slot = np.searchsorted(self.track_ids, ids)
        if ids.size and (slot.max() >= len(self.track_ids) or np.any(self.track_ids[slot] != ids)):
            raise InputError("a track id missing from the sequence context", field="ids")
        mean = self.track_sums / self.track_counts
        return np.log(self.track_counts[slot].astype(np.float64)), mean[slot]


@dataclass
class SequenceContextBuilder:
    """Accumulates a :class:`SequenceContext` over the blocks of one sequence in row order.

    Memory: one float64 height per row when ``config.height == "relative"`` (the exact median needs
    them all; 8 bytes a row against ~90 of a read table), and three numbers per track id with
    ``config.track``. The score sums are accumulated row by row (``np.add.at``), the order of
    ``np.bincount`` in :func:`track_context`, so the means are bit-identical.
    """

    config: FeatureConfig
    _heights: list = field(default_factory=list)
    _ids: np.ndarray = field(default_factory=lambda: np.zeros(0, np.int64))
    _counts: np.ndarray = field(default_factory=lambda: np.zeros(0, np.int64))
    _sums: np.ndarray = field(default_factory=lambda: np.zeros(0))

    def add(self, boxes, ids=None, scores=None) -> None:
        """The next rows of the sequence: ``(n, 4)`` xyxy boxes, their track ids and output scores."""
        if self.config.height == "relative":
            b = np.asarray(boxes, dtype=np.float64).reshape(-1, 4)
            self._heights.append(b[:, 3] - b[:, 1])
        if self.config.track:
            if ids is None or scores is None:
                raise InputError("track features need the track ids and output scores of the boxes",
                                 field="ids" if ids is None else "scores")
            ids = np.asarray(ids).astype(np.int64, copy=False).reshape(-1)
            scores = np.asarray(scores, dtype=np.float64).reshape(-1)
            if ids.shape[0] != scores.shape[0]:
                raise InputError(f"{ids.shape[0]} track ids for {scores.shape[0]} scores", field="scores")
            if scores.size and not np.isfinite(scores).all():
                raise InputError("non-finite output score", field="scores")
            new = np.setdiff1d(ids, self._ids)
            if new.size:
                merged = np.union1d(self._ids, new)
                at = np.searchsorted(merged, self._ids)
                counts, sums = np.zeros(len(merged), np.int64), np.zeros(len(merged))
                counts[at], sums[at] = self._counts, self._sums
                self._ids, self._counts, self._sums = merged, counts, sums
            slot = np.searchsorted(self._ids, ids)
            np.add.at(self._counts, slot, 1)
            np.add.at(self._sums, slot, scores)

    def build(self) -> SequenceContext:
        med = None
        if self.config.height == "relative":
            h = np.concatenate(self._heights) if self._heights else np.zeros(0)
            med = float(np.median(h)) if h.size else None
        if not self.config.track:
            return SequenceContext(med)
        return SequenceContext(med, self._ids.copy(), self._counts.copy(), self._sums.copy())


#: same-frame pairs (box-box plus box-detection) computed in one batch by :func:`context_features`
PAIR_BLOCK = 1 << 16


def frame_blocks(frames: np.ndarray, det_frames: np.ndarray | None = None, max_pairs: int = PAIR_BLOCK
                 ) -> Iterator[tuple[np.ndarray, np.ndarray]]:
    """Consecutive groups of whole frames with at most ``max_pairs`` same-frame pairs each (a frame
    with more is a group alone): per group ``(rows of frames, rows of det_frames)``, each sorted by
    frame and, within a frame, by row (stable), so pairs come in the order of one batch over all."""
    if max_pairs < 1:
        raise InputError(f"max_pairs must be >= 1, got {max_pairs}", field="max_pairs")
    order = np.argsort(frames, kind="stable")
    uniq, start, counts = np.unique(frames[order], return_index=True, return_counts=True)
    cost = counts * counts
    if det_frames is not None:
        d_order = np.argsort(det_frames, kind="stable")
        d_sorted = det_frames[d_order]
        d_lo, d_hi = np.searchsorted(d_sorted, uniq, "left"), np.searchsorted(d_sorted, uniq, "right")
        cost = cost + counts * (d_hi - d_lo)
    cum = np.cumsum(cost)
    i = 0
    while i < len(uniq):
        j = max(i + 1, int(np.searchsorted(cum, cum[i] - cost[i] + max_pairs, "right")))
        rows = order[start[i]:start[j - 1] + counts[j - 1]]
        dets = d_order[d_lo[i]:d_hi[j - 1]] if det_frames is not None else np.zeros(0, np.int64)
        yield rows, dets
        i = j


def context_features(frames, boxes, det_frames=None, det_boxes=None,
                     config: FeatureConfig = FeatureConfig(), det_scores=None,
                     ids=None, scores=None, max_pairs: int = PAIR_BLOCK,
                     context: SequenceContext | None = None) -> np.ndarray:
    """Context features of tracker output boxes (seed ``003`` §3).

    Args:
        frames: ``(N,)`` frame of each output box.
        boxes: ``(N, 4)`` xyxy output boxes (all frames of one sequence, any order).
        det_frames, det_boxes: the tracker's input detections ``(D,)``, ``(D, 4)`` xyxy; when both are
            None the ``support`` column is left out.
        config: :class:`FeatureConfig`.
        det_scores: ``(D,)`` detection scores, needed with ``config.det_score``.
        ids, scores: ``(N,)`` track id and output score of every box, needed with ``config.track``.
        max_pairs: same-frame pairs computed in one batch (:func:`frame_blocks`). The result does not
            depend on it (bit for bit: every box's pairs are in one block, in the same order); it
            bounds the temporary memory, which a single batch over a long sequence would grow with
            the number of frames (issue 17).
        context: the whole sequence's :class:`SequenceContext`, when ``frames`` are only a block of whole
            frames of it: the relative height and the track features then come from it (``scores`` is
            not needed), so the rows equal those of one call on the whole sequence, bit for bit.

    Returns:
        ``(N, F)`` float64 in input row order, columns :func:`feature_names` (``height, overlap,
        crowdedness, support`` by default; no ``support`` without detections).
    """
    frames, boxes = _check_boxes(frames, boxes, "boxes")
    with_dets = det_frames is not None or det_boxes is not None
    if with_dets and (det_frames is None or det_boxes is None):
        raise InputError("give both det_frames and det_boxes, or neither", field="dets")
    n = boxes.shape[0]
    if with_dets:
        det_frames, det_boxes = _check_boxes(det_frames, det_boxes, "det_boxes")
        if config.det_score:
            if det_scores is None:
                raise InputError("det_score feature needs the detection scores", field="det_scores")
            det_scores = np.asarray(det_scores, dtype=np.float64).reshape(-1)
            if det_scores.shape[0] != det_boxes.shape[0]:
                raise InputError(f"{det_scores.shape[0]} scores for {det_boxes.shape[0]} detections",
                                 field="det_scores")
    if config.track:
        if ids is None or (scores is None and context is None):
            raise InputError("track features need the track ids and output scores of the boxes",
                             field="ids" if ids is None else "scores")
        if np.asarray(ids).reshape(-1).shape[0] != n:
            raise InputError(f"{np.asarray(ids).reshape(-1).shape[0]} track ids for {n} boxes", field="ids")
    h = boxes[:, 3] - boxes[:, 1]
    overlap, crowd = np.zeros(n), np.zeros(n)
    support = np.zeros(n) if with_dets else None
    best = np.zeros(n) if with_dets and config.det_score else None
    for rows, drows in frame_blocks(frames, det_frames if with_dets else None, max_pairs):
        part = _frame_context(frames[rows], boxes[rows], config,
                              (det_frames[drows], det_boxes[drows],
                               det_scores[drows] if best is not None else None) if with_dets else None)
        overlap[rows], crowd[rows] = part[0], part[1]
        if with_dets:
            support[rows] = part[2]
            if best is not None:
                best[rows] = part[3]
    if config.height == "relative" and n:
        med = float(np.median(h)) if context is None else context.median_height
        h = h / med if med is not None and med > 0 else h
    columns = [h, overlap, crowd] + ([support] if with_dets else []) + ([best] if best is not None else [])
    if config.track:
        columns.extend(track_context(ids, scores) if context is None else context.track_features(ids))
    return np.column_stack(columns) if n else np.zeros((0, len(columns)))


def _frame_context(frames: np.ndarray, boxes: np.ndarray, config: FeatureConfig,
                   dets: tuple[np.ndarray, np.ndarray, np.ndarray | None] | None) -> list[np.ndarray]:
    """``overlap``, ``crowdedness`` (and ``support``, ``det_score`` with ``dets = (frames, boxes,
    scores or None)``) of the boxes of a group of whole frames, every same-frame pair in one batch."""
    n = boxes.shape[0]
    w = boxes[:, 2] - boxes[:, 0]
    h = boxes[:, 3] - boxes[:, 1]
    area = w * h
    c = (boxes[:, :2] + boxes[:, 2:]) / 2.0

    rows, cols = frame_pairs(frames)
    keep = rows != cols
    rows, cols = rows[keep], cols[keep]
    a, b = boxes[rows], boxes[cols]
    iw = np.clip(np.minimum(a[:, 2], b[:, 2]) - np.maximum(a[:, 0], b[:, 0]), 0.0, None)
    ih = np.clip(np.minimum(a[:, 3], b[:, 3]) - np.maximum(a[:, 1], b[:, 1]), 0.0, None)
    with np.errstate(divide="ignore", invalid="ignore"):
        ioa = np.where(area[rows] > 0, iw * ih / area[rows], 0.0)
    overlap = np.zeros(n)
    np.maximum.at(overlap, rows, ioa)

    sigma = config.sigma_scale * w[cols]
    d2 = ((c[rows] - c[cols]) ** 2).sum(axis=1)
    with np.errstate(divide="ignore", invalid="ignore"):
        weight = np.where(sigma > 0, np.exp(-d2 / (2.0 * sigma ** 2)), (d2 == 0).astype(np.float64))
    out = [overlap, np.bincount(rows, weights=weight, minlength=n)]
    if dets is not None:
        det_frames, det_boxes, det_scores = dets
        r, q = frame_pairs(frames, det_frames)
        iou = pairwise_iou_rows(boxes[r], det_boxes[q])
        ok = iou > config.support_iou
        support = np.zeros(n)
        support[r[ok]] = 1.0
        out.append(support)
        if det_scores is not None:
            best = np.full(n, -np.inf)
            np.maximum.at(best, r[ok], det_scores[q[ok]])
            out.append(np.where(support > 0, best, 0.0))
    return out
