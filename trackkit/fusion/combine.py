"""Combination of several trackers' outputs: Union, Intersection and SVM-Union (Breuers et al., seed
``003_dfee718529244d9b.txt`` §4, Algorithm 1, Fig. 3).

Per frame, the boxes of the trackers are grouped greedily (Algorithm 1, lines 4–13): trackers are
visited in the given order and their boxes in input row order; each still-unassigned box ``b`` opens
a group and pulls in, from every other tracker, that tracker's remaining box of highest IoU with
``b`` if that IoU exceeds 0.5. A group becomes one output box whose position and size are the
average of its members (line 15; averaging ``x1, y1, x2, y2`` equals averaging centre, width and
height). Union keeps every group, Intersection only groups with a box from every tracker (§4.1),
and SVM-Union first drops each tracker's boxes its FP-SVM classifies as FP, then takes the Union
(§4.2). Beyond the seed, ``combine(..., margins=...)`` keeps a group when its members' mean FP-SVM margin
is positive instead of when any member is kept (``svm_union(..., rule="mean")``).

Identities (§4.1, Algorithm 1 line 14): a map remembers, for every ``(tracker, member id)``, the
combined id it last contributed to. A group reuses a combined id as long as at least one member
still carries an id that maps to it; only when all members' ids are new to the map (all trackers
changed their id) is a new combined id issued. When members point to different combined ids the
one with most members wins, ties going to the older (smaller) id; a combined id is used at most
once per frame (a group that loses it falls back to its next candidate, else a new id). The map
is then updated so every member id points to the group's combined id.

The grouping is a sequential greedy choice (each box's pick changes what later boxes can take),
so it loops over the boxes of a frame on precomputed NumPy IoU matrices; everything else is
array code.
"""
from __future__ import annotations

from collections.abc import Iterable, Iterator, Sequence
from dataclasses import dataclass
from typing import Literal, Protocol

import numpy as np

from ..errors import InputError
from ..geometry.boxes2d import iou_matrix

__all__ = [
    "METHODS",
    "Fused",
    "Method",
    "ResultTable",
    "combine",
    "combine_stream",
    "group_frame",
    "intersection",
    "svm_union",
    "union",
]

Method = Literal["union", "intersection", "svm-union"]
METHODS: tuple[str, ...] = ("union", "intersection", "svm-union")


class ResultLike(Protocol):
    frames: np.ndarray
    ids: np.ndarray
    boxes: np.ndarray


@dataclass(frozen=True)
class ResultTable:
    """A tracker's output as arrays: ``frames (N,)``, ``ids (N,)``, ``boxes (N, 4)`` xyxy, ``scores (N,)``.

    :class:`trackkit.io.mot.MotTable` has the same attributes and can be passed wherever this is.
    """

    frames: np.ndarray
    ids: np.ndarray
    boxes: np.ndarray
    scores: np.ndarray | None = None

    def subset(self, sel) -> ResultTable:
        return ResultTable(self.frames[sel], self.ids[sel], self.boxes[sel],
                           None if self.scores is None else self.scores[sel])


@dataclass(frozen=True)
class Fused:
    """The combined result.

    Attributes:
        frames, ids, boxes, scores: the output rows (frames ascending, then group order).
        members: ``(N, K)`` id of the member box of each tracker in the group, 0 where the tracker
            contributed no box.
        member_rows: ``(N, K)`` input row of each member (-1 where absent), to trace every output box.
    """

    frames: np.ndarray
    ids: np.ndarray
    boxes: np.ndarray
    scores: np.ndarray
    members: np.ndarray
    member_rows: np.ndarray

    @property
    def support(self) -> np.ndarray:
        """Number of trackers that contributed to each output box."""
        return (self.member_rows >= 0).sum(axis=1)

    def __len__(self) -> int:
        return int(self.frames.shape[0])


def _arrays(res: ResultLike, k: int):
    frames = np.asarray(res.frames).astype(np.int64, copy=False).reshape(-1)
    ids = np.asarray(res.ids).astype(np.int64, copy=False).reshape(-1)
    boxes = np.asarray(res.boxes, dtype=np.float64).reshape(-1, 4)
    scores = getattr(res, "scores", None)
    scores = np.ones(frames.shape[0]) if scores is None else np.asarray(scores, dtype=np.float64).reshape(-1)
    if not (frames.shape[0] == ids.shape[0] == boxes.shape[0] == scores.shape[0]):
        raise InputError(f"tracker {k}: frames/ids/boxes/scores lengths differ "
                         f"({frames.shape[0]}, {ids.shape[0]}, {boxes.shape[0]}, {scores.shape[0]})",
                         path=getattr(res, "path", None))
    return frames, ids, boxes, scores


def group_frame(boxes_per_tracker: Sequence[np.ndarray], iou_threshold: float = 0.5) -> np.ndarray:
    """Greedy cross-tracker grouping of one frame (Algorithm 1, lines 5–13).

    Args:
        boxes_per_tracker: K arrays ``(n_k, 4)`` xyxy.

    Returns:
        ``(G, K)`` int64: for each group, the row (within its tracker's array) of each member, -1
        where the tracker has none. Groups are in creation order.
    """
    K = len(boxes_per_tracker)
    counts = [int(np.asarray(b).reshape(-1, 4).shape[0]) for b in boxes_per_tracker]
    # IoU matrices between every ordered pair of trackers, as nested Python lists for the loop
    ious = {}
    for k in range(K):
        for m in range(k + 1, K):
            if counts[k] and counts[m]:
                ious[k, m] = iou_matrix(boxes_per_tracker[k], boxes_per_tracker[m])
    free = [np.ones(n, dtype=bool) for n in counts]
    groups = []
    for k in range(K):
        for i in range(counts[k]):
            if not free[k][i]:
                continue
            free[k][i] = False
            row = [-1] * K
            row[k] = i
            for m in range(K):
                if m == k or not counts[m] or not free[m].any():
                    continue
                iou = ious[k, m][i] if k < m else ious[m, k][:, i]
                cand = np.where(free[m], iou, -1.0)
                j = int(np.argmax(cand))
                if cand[j] > iou_threshold:
                    row[m] = j
                    free[m][j] = False
            groups.append(row)
    return np.asarray(groups, dtype=np.int64).reshape(-1, K)


class _IdMap:
    """The combined-id map of §4.1: ``(tracker, member id) -> combined id``."""

    def __init__(self, K: int) -> None:
        self.owner: list[dict[int, int]] = [{} for _ in range(K)]
        self.next_id = 1

    def assign(self, member_ids: np.ndarray) -> np.ndarray:
        """Combined ids for the groups of one frame; ``member_ids`` ``(G, K)`` with 0 = no member."""
        G, K = member_ids.shape
        out = np.zeros(G, dtype=np.int64)
        used: set[int] = set()
        for g in range(G):
            votes: dict[int, int] = {}
            for k in range(K):
                mid = int(member_ids[g, k])
                if mid:
                    c = self.owner[k].get(mid)
                    if c is not None:
                        votes[c] = votes.get(c, 0) + 1
            chosen = 0
            for c in sorted(votes, key=lambda c: (-votes[c], c)):
                if c not in used:
                    chosen = c
                    break
            if not chosen:
                chosen = self.next_id
                self.next_id += 1
            used.add(chosen)
            out[g] = chosen
            for k in range(K):
                mid = int(member_ids[g, k])
                if mid:
                    self.owner[k][mid] = chosen
        return out


def combine(results: Sequence[ResultLike], method: Method = "union", keep: Sequence[np.ndarray] | None = None,
            iou_threshold: float = 0.5, margins: Sequence[np.ndarray] | None = None) -> Fused:
    """Combine K trackers' results of one sequence (seed ``003`` §4, Algorithm 1).

    Args:
        results: K tables with ``frames``, ``ids``, ``boxes`` (xyxy) and optionally ``scores``.
        method: ``"union"`` (all groups), ``"intersection"`` (groups with every tracker present) or
            ``"svm-union"`` (Union of the rows selected by ``keep``).
        keep: for ``"svm-union"``, one boolean mask per tracker (True = the FP-SVM keeps the box);
            see :func:`svm_union` to compute them from models.
        iou_threshold: grouping IoU (0.5 in the seed).
        margins: for ``"svm-union"`` instead of ``keep`` (not in the seed): one array per tracker of the
            FP-SVM's decision value minus its threshold. All boxes are grouped, and a group is kept when
            the *mean* margin of its members is positive, so a box one FP-SVM keeps narrowly is dropped
            when the other trackers' FP-SVMs reject their boxes of the same object, and a lone box is
            kept by its own FP-SVM as in the Union of kept boxes. ``keep`` = ``margins > 0`` is the
            seed's rule (a group survives if any member is kept).

    Returns:
        :class:`Fused`, frames ascending.
    """
    if method not in METHODS:
        raise InputError(f"unknown fusion method {method!r} (choose from {', '.join(METHODS)})",
                         field="method")
    K = len(results)
    if K == 0:
        raise InputError("need at least one tracker result", field="results")
    tables = [_arrays(r, k) for k, r in enumerate(results)]
    margin_arrays = None
    if margins is not None and method != "svm-union":
        raise InputError(f"margins are only used by svm-union, not {method}", field="margins")
    if method == "svm-union" and margins is not None:
        if keep is not None:
            raise InputError("give svm-union either keep masks or margins, not both", field="margins")
        if len(margins) != K:
            raise InputError(f"{len(margins)} margin arrays for {K} trackers", field="margins")
        margin_arrays = [np.asarray(m, dtype=np.float64).reshape(-1) for m in margins]
        for k, (m, t) in enumerate(zip(margin_arrays, tables)):
            if m.shape[0] != t[0].shape[0] or not np.isfinite(m).all():
                raise InputError(f"tracker {k}: margins must be {t[0].shape[0]} finite values", field="margins")
        masks = [np.ones(t[0].shape[0], dtype=bool) for t in tables]
    elif method == "svm-union":
        if keep is None or len(keep) != K:
            raise InputError("svm-union needs one keep mask per tracker (the FP-SVM's decisions)",
                             field="keep")
        masks = [np.asarray(m, dtype=bool).reshape(-1) for m in keep]
        for k, (m, t) in enumerate(zip(masks, tables)):
            if m.shape[0] != t[0].shape[0]:
                raise InputError(f"tracker {k}: keep mask has {m.shape[0]} rows, result {t[0].shape[0]}",
                                 field="keep")
    else:
        masks = [np.ones(t[0].shape[0], dtype=bool) for t in tables]
    rows_kept = [np.nonzero(m)[0] for m in masks]
    # rows of each tracker sorted by frame (stable: input order inside a frame)
    order = [r[np.argsort(t[0][r], kind="stable")] for r, t in zip(rows_kept, tables)]
    all_frames = np.unique(np.concatenate([t[0][o] for t, o in zip(tables, order)]))
    bounds = [(np.searchsorted(t[0][o], all_frames, "left"), np.searchsorted(t[0][o], all_frames, "right"))
              for t, o in zip(tables, order)]
    idmap = _IdMap(K)
    out_frames, out_ids, out_rows = [], [], []
    for fi, f in enumerate(all_frames):
        rows_f = [o[b[0][fi]:b[1][fi]] for o, b in zip(order, bounds)]
        groups, ids_f = _fuse_frame([t[2][r] for t, r in zip(tables, rows_f)], [t[1][r] for t, r in zip(tables, rows_f)],
                                    method, iou_threshold, idmap,
                                    None if margin_arrays is None else [m[r] for m, r in zip(margin_arrays, rows_f)])
        if not groups.shape[0]:
            continue
        # map within-frame rows to input rows (-1 stays -1)
        g_rows = np.full(groups.shape, -1, dtype=np.int64)
        for k in range(K):
            present = groups[:, k] >= 0
            g_rows[present, k] = rows_f[k][groups[present, k]]
        out_ids.append(ids_f)
        out_frames.append(np.full(g_rows.shape[0], f, dtype=np.int64))
        out_rows.append(g_rows)
    if not out_rows:
        z = np.zeros(0, dtype=np.int64)
        return Fused(z, z.copy(), np.zeros((0, 4)), np.zeros(0), np.zeros((0, K), dtype=np.int64),
                     np.zeros((0, K), dtype=np.int64))
    member_rows = np.concatenate(out_rows)
    present = member_rows >= 0
    box_sum = np.zeros((member_rows.shape[0], 4))
    score_sum = np.zeros(member_rows.shape[0])
    members = np.zeros(member_rows.shape, dtype=np.int64)
    for k, (_, ids, boxes, scores) in enumerate(tables):
        p = present[:, k]
        box_sum[p] += boxes[member_rows[p, k]]
        score_sum[p] += scores[member_rows[p, k]]
        members[p, k] = ids[member_rows[p, k]]
    n = present.sum(axis=1)
    return Fused(np.concatenate(out_frames), np.concatenate(out_ids), box_sum / n[:, None], score_sum / n,
                 members, member_rows)


def _fuse_frame(boxes: Sequence[np.ndarray], ids: Sequence[np.ndarray], method: str, iou_threshold: float,
                idmap: _IdMap, margins: Sequence[np.ndarray] | None = None) -> tuple[np.ndarray, np.ndarray]:
    """One frame of Algorithm 1: the kept groups ``(G, K)`` (each tracker's row within the frame, -1
    where absent) and their combined ids (the id map is updated)."""
    groups = group_frame(boxes, iou_threshold)
    if groups.shape[0] and method == "intersection":
        groups = groups[(groups >= 0).all(axis=1)]
    elif groups.shape[0] and margins is not None:
        total = np.zeros(groups.shape[0])
        for k, m in enumerate(margins):
            present = groups[:, k] >= 0
            total[present] += m[groups[present, k]]
        groups = groups[total / (groups >= 0).sum(axis=1) > 0]
    if not groups.shape[0]:
        return groups, np.zeros(0, dtype=np.int64)
    member_ids = np.zeros(groups.shape, dtype=np.int64)
    for k, i in enumerate(ids):
        present = groups[:, k] >= 0
        member_ids[present, k] = i[groups[present, k]]
    return groups, idmap.assign(member_ids)


def combine_stream(frames: Iterable[tuple[int, Sequence[ResultLike]]], method: Method = "union",
                   iou_threshold: float = 0.5) -> Iterator[tuple[int, np.ndarray, np.ndarray, np.ndarray]]:
    """:func:`combine` frame by frame, for ``union`` / ``intersection`` (issue 17: memory bounded by
    ids, not frames): ``frames`` yields ``(frame, [K per-frame tables])`` in increasing frame order
    (rows in input order); yields ``(frame, ids, boxes, scores)`` of each frame's output, the same
    rows and values as :func:`combine`. ``svm-union`` needs whole-sequence features: use :func:`combine`."""
    if method not in ("union", "intersection"):
        raise InputError(f"combine_stream does {method!r} not: only union and intersection", field="method")
    idmap: _IdMap | None = None
    for f, parts in frames:
        tables = [_arrays(r, k) for k, r in enumerate(parts)]
        if idmap is None:
            idmap = _IdMap(len(tables))
        groups, ids = _fuse_frame([t[2] for t in tables], [t[1] for t in tables], method, iou_threshold, idmap)
        if not groups.shape[0]:
            continue
        box_sum = np.zeros((groups.shape[0], 4))
        score_sum = np.zeros(groups.shape[0])
        for k, (_, _, boxes, scores) in enumerate(tables):
            p = groups[:, k] >= 0
            box_sum[p] += boxes[groups[p, k]]
            score_sum[p] += scores[groups[p, k]]
        n = (groups >= 0).sum(axis=1)
        yield int(f), ids, box_sum / n[:, None], score_sum / n


def union(results: Sequence[ResultLike], iou_threshold: float = 0.5) -> Fused:
    """Union baseline (§4.1): every group of the greedy cross-tracker grouping."""
    return combine(results, "union", iou_threshold=iou_threshold)


def intersection(results: Sequence[ResultLike], iou_threshold: float = 0.5) -> Fused:
    """Intersection baseline (§4.1): only groups with a box from every tracker."""
    return combine(results, "intersection", iou_threshold=iou_threshold)


def svm_union(results: Sequence[ResultLike], models, detections=None, iou_threshold: float = 0.5,
              rule: str = "any") -> Fused:
    """SVM-Union (§4.2, Algorithm 1): prune each tracker with its FP-SVM, then take the Union.

    Args:
        results: K result tables.
        models: K :class:`~trackkit.fusion.classifier.FPModel` (one per tracker, seed §3 trains them
            individually), or one model used for all.
        detections: None, or K entries ``(det_frames, det_boxes xyxy[, det_scores])`` (or None), one
            per tracker: the detections each tracker ran on; needed when the models use detection
            support (scores too for the ``det_score`` feature).
        rule: ``"any"`` (seed: Union of the boxes each FP-SVM keeps) or ``"mean"`` (group all boxes, keep
            a group when its members' mean decision margin is positive; see :func:`combine`).
    """
    if rule not in ("any", "mean"):
        raise InputError(f"rule must be 'any' or 'mean', got {rule!r}", field="rule")
    K = len(results)
    models = list(models) if isinstance(models, (list, tuple)) else [models]
    if len(models) == 1 and K > 1:
        models = models * K
    if len(models) != K:
        raise InputError(f"{len(models)} FP models for {K} trackers", field="model")
    dets = [None] * K if detections is None else list(detections)
    if len(dets) != K:
        raise InputError(f"{len(dets)} detection sets for {K} trackers", field="dets")
    dets = [(None, None, None) if d is None else (tuple(d) + (None,))[:3] for d in dets]
    keep = []
    for res, model, (df, db, ds) in zip(results, models, dets):
        frames, ids, boxes, scores = _arrays(res, 0)
        keep.append(model.decision_function(model.features(frames, boxes, df, db, ds, ids, scores))
                    - model.threshold)
    if rule == "mean":
        return combine(results, "svm-union", iou_threshold=iou_threshold, margins=keep)
    return combine(results, "svm-union", keep=[m > 0 for m in keep], iou_threshold=iou_threshold)
