"""Side-by-side tracking: many independent sequences through one tracker, for offline throughput.

At a few boxes per frame (MOT15, KITTI) a frame costs NumPy's fixed per-call overhead, not
arithmetic, so step ``t`` of every sequence goes through the tracker as *one* frame: each
detection's class becomes the key ``sequence * stride + class``. Per sequence the result is
exactly the ``[Tracks]`` of a fresh tracker run on it alone (tested bit for bit, and file for file
on MOT15 through ``trackkit batch --side-by-side``):

* prediction, update, birth and the life cycle are per track (:class:`~trackkit.lifecycle.TrackBank`);
  tracks stay in birth order within a sequence, as in the lone run;
* association never pairs sequences: the 3D trackers associate per class key
  (:meth:`~trackkit.trackers.ab3d.Tracker3D._pairs`); the 2D trackers that declare
  ``side_by_side`` (``sort``, ``lmot``) solve each sequence's assignment on its own rows
  (``BoxTracker.group_stride``; :func:`sort_groups`, :func:`two_stage_groups`), so the same
  solver sees the same matrix, ties and shortcuts included; the frame-counter rules (SORT's
  start-up reporting) agree because every sequence starts at step 0;
* ids are renumbered per sequence in birth order, as a fresh tracker numbers them.

Refused, because their state is scene-global: trackers whose class does not itself declare
``side_by_side`` (``amf`` and ``lmot+cmc`` warp every track with one camera-motion estimate and
switch one motion mode per frame; ``botsort`` is camera-motion compensated; ``bytetrack`` removes
duplicates across all tracks), and 2D inputs with ``embeddings`` or ``previous_boxes`` (whether a
frame carries them switches frame-wide paths).
"""
from __future__ import annotations

import time
from collections.abc import Callable, Sequence

import numpy as np

from ..core import Detections, Tracks
from ..errors import InputError

__all__ = ["check_side_by_side", "sort_groups", "stage_groups", "track_side_by_side", "two_stage_groups"]

_FIELDS = ("boxes", "scores", "states", "det_index", "boxes3d", "velocities")


def check_side_by_side(tracker) -> bool:
    """True for a 3D tracker, False for a 2D one that can track side by side; else InputError."""
    from .ab3d import Tracker3D
    from .base import BoxTracker

    if isinstance(tracker, Tracker3D):
        return True
    if isinstance(tracker, BoxTracker) and type(tracker).__dict__.get("side_by_side", False):
        return False
    raise InputError(f"{type(tracker).__name__} cannot track sequences side by side (its state is not per "
                     "track: camera motion, mode switch or cross-track pruning); side by side takes sort, "
                     "lmot and the 3D trackers", field="tracker")


#: side by side, one merged tracks x detections matrix per stage up to this many entries (else one
#: association call per group): the matrix grows with the square of the number of groups
MERGED_MAX_PAIRS = 1 << 16


def _flag(n_groups: int, *groups: np.ndarray) -> np.ndarray:
    """Boolean per group: True for every group listed in ``groups``."""
    out = np.zeros(n_groups, dtype=bool)
    for g in groups:
        out[g] = True
    return out


def _repeated(idx: np.ndarray, n: int) -> np.ndarray:
    """Mask of the entries of ``idx`` whose value occurs more than once."""
    return np.bincount(idx, minlength=n)[idx] > 1


def _one_group(a: np.ndarray, b: np.ndarray) -> bool:
    """All entries of ``a`` and ``b`` in one group (or none at all): the lone tracker's code applies."""
    if not a.size or not b.size:
        return True
    lo = a[0]
    return bool(a.min() == lo == a.max() == b.min() == b.max())


def stage_groups(cost_fn, track_rows: np.ndarray, det_rows: np.ndarray, track_groups: np.ndarray,
                 det_groups: np.ndarray, limit: float, method: str):
    """:func:`~trackkit.association.cascade.associate` of every group on its own rows, in one pass.

    ``track_groups`` / ``det_groups``: the group (small int >= 0) of each entry of ``track_rows`` /
    ``det_rows`` (rows in a lone tracker's order within a group). One merged cost matrix settles the
    groups :func:`~trackkit.association.matching.match` settles without a solver: admissible pairs
    distinct (any method), else distinct row minima, else distinct column minima (jv, hungarian),
    each decided per group as ``match`` decides it alone, ties resolved the same (first minimum in
    the group's order). Every other group is solved by ``match`` on its block of the merged matrix
    (entry for entry its own matrix: a pair's cost does not depend on the other pairs), or by
    ``associate`` on its own rows where alone it takes the sparse path or the merged matrix would
    be large. Returns ``(pairs, unmatched track rows, unmatched det rows)`` (pairs unordered).
    """
    from ..association.cascade import SPARSE_MIN_PAIRS, associate
    from ..association.matching import admissible_mask, match

    nt, nd = track_rows.size, det_rows.size
    if nt == 0 or nd == 0:
        return np.zeros((0, 2), dtype=np.int64), track_rows, det_rows
    n_groups = int(max(track_groups.max(), det_groups.max())) + 1
    parts = []
    merged = nt * nd <= MERGED_MAX_PAIRS
    if not merged:
        slow = np.ones(n_groups, dtype=bool)
    else:
        cost = cost_fn(track_rows, det_rows)
        adm = admissible_mask(cost, limit)
        adm &= track_groups[:, None] == det_groups[None, :]
        r, c = adm.nonzero()
        slow = np.zeros(n_groups, dtype=bool)
        sparse = np.zeros(n_groups, dtype=bool)
        if getattr(cost_fn, "sparse", None) is not None and method == "jv" and limit < 1.0:
            sparse = (np.bincount(track_groups, minlength=n_groups) * np.bincount(det_groups, minlength=n_groups)
                      >= SPARSE_MIN_PAIRS)  # alone, these take the sparse path
            slow |= sparse
        conflict = _flag(n_groups, track_groups[r[_repeated(r, nt)]], det_groups[c[_repeated(c, nd)]])
        done = ~conflict & ~slow
        keep = done[track_groups[r]]
        parts.append((track_rows[r[keep]], det_rows[c[keep]]))
        todo = conflict & ~slow
        if todo.any() and method in ("jv", "hungarian"):
            masked = np.where(adm, cost, np.inf)
            rows = adm.any(axis=1).nonzero()[0]  # distinct minima per row, else per column
            rows = rows[todo[track_groups[rows]]]
            best = masked[rows].argmin(axis=1)
            by_row = todo & ~_flag(n_groups, track_groups[rows[_repeated(best, nd)]])
            keep = by_row[track_groups[rows]]
            parts.append((track_rows[rows[keep]], det_rows[best[keep]]))
            todo &= ~by_row
            if todo.any():
                cols = adm.any(axis=0).nonzero()[0]
                cols = cols[todo[det_groups[cols]]]
                best = masked[:, cols].argmin(axis=0)
                by_col = todo & ~_flag(n_groups, det_groups[cols[_repeated(best, nt)]])
                keep = by_col[det_groups[cols]]
                parts.append((track_rows[best[keep]], det_rows[cols[keep]]))
                todo &= ~by_col
        slow |= todo
    for g in slow.nonzero()[0].tolist():
        ti, di = (track_groups == g).nonzero()[0], (det_groups == g).nonzero()[0]
        if merged and not sparse[g] and ti.size and di.size:  # its block of the merged matrix, as alone
            p, _, _ = match(cost[ti[:, None], di], limit, method)  # type: ignore[arg-type]
            parts.append((track_rows[ti[p[:, 0]]], det_rows[di[p[:, 1]]]))
        else:
            a = associate(cost_fn, track_rows[ti], det_rows[di], limit, method)  # type: ignore[arg-type]
            parts.append((a.pairs[:, 0], a.pairs[:, 1]))
    pairs = np.empty((sum(len(t) for t, _ in parts), 2), dtype=np.int64)
    pairs[:, 0] = np.concatenate([t for t, _ in parts])
    pairs[:, 1] = np.concatenate([d for _, d in parts])
    used_t = np.zeros(int(track_rows.max()) + 1, dtype=bool)
    used_t[pairs[:, 0]] = True
    used_d = np.zeros(int(det_rows.max()) + 1, dtype=bool)
    used_d[pairs[:, 1]] = True
    return pairs, track_rows[~used_t[track_rows]], det_rows[~used_d[det_rows]]


def two_stage_groups(cost_fn, cost_fn_low, track_groups: np.ndarray, det_groups: np.ndarray,
                     high_rows: np.ndarray, low_rows: np.ndarray, limit_high: float, limit_low: float,
                     method: str):
    """LMOT's cascade (:func:`~trackkit.association.cascade.two_stage`) of every group on its own
    rows (``track_groups``: group of each bank row, ``det_groups``: of each detection), with
    :func:`stage_groups`; the matched pairs of each stage equal the lone tracker's."""
    from ..association.cascade import Association, two_stage

    tracks = np.arange(track_groups.size)
    if _one_group(track_groups, det_groups):  # e.g. the tail of the longest sequence
        return two_stage(cost_fn, tracks, high_rows, low_rows, limit_high, limit_low, method,  # type: ignore[arg-type]
                         cost_fn_low=cost_fn_low)
    p1, ut, ud = stage_groups(cost_fn, tracks, high_rows, track_groups, det_groups[high_rows], limit_high, method)
    pool = np.concatenate([low_rows, ud])  # per group: its low rows, then its unmatched high ones (as alone)
    p2, ut2, ud2 = stage_groups(cost_fn_low, ut, pool, track_groups[ut], det_groups[pool], limit_low, method)
    return Association(p1, ut, ud), Association(p2, ut2, ud2)


def sort_groups(tracker, dets: Detections, predicted: np.ndarray, emb: np.ndarray | None,
                track_emb: np.ndarray | None) -> tuple[np.ndarray, np.ndarray]:
    """SORT's association (``SORT._assign``) of every group on its own rows: ``(det, track)`` pairs
    and the unmatched detections, each group's in its lone order (the order births take).

    One merged IoU matrix settles the groups whose pairs above the threshold are distinct (SORT's
    shortcut) and those with no pair reaching it where every detection has a track to be solved
    against (the solver then rejects all, in detection order); every other group is solved alone
    by :func:`~trackkit.trackers.sort.sort_assignment` on its block of the merged matrix (equal
    entry for entry to its own matrix), or by ``_assign``, the lone tracker's code, where that takes
    the sparse path or the merged matrix would be large.
    """
    from ..geometry.boxes2d import iou_matrix
    from .sort import SPARSE_MIN_PAIRS, sort_assignment

    cfg, bank, s = tracker.config, tracker.bank, tracker.group_stride
    nd, nt = len(dets), len(predicted)
    if nd == 0:
        return np.zeros((0, 2), dtype=np.int64), np.zeros(0, dtype=np.int64)
    if nt == 0:
        return np.zeros((0, 2), dtype=np.int64), np.arange(nd)
    dg, tg = dets.classes // s, bank.classes // s
    if _one_group(dg, tg):  # e.g. the tail of the longest sequence
        return tracker._assign(dets.boxes, predicted, dets.classes, bank.classes, emb, track_emb)
    n_groups = int(max(dg.max(), tg.max())) + 1
    parts = []
    merged = emb is None and nd * nt <= MERGED_MAX_PAIRS
    if not merged:
        slow = np.ones(n_groups, dtype=bool)
    else:
        iou = iou_matrix(dets.boxes, predicted)
        if cfg.class_aware:
            iou = np.where(dets.classes[:, None] == bank.classes[None, :], iou, 0.0)
        same = dg[:, None] == tg[None, :]
        above = (iou > cfg.iou_threshold) & same
        r, c = above.nonzero()
        n_d, n_t = np.bincount(dg, minlength=n_groups), np.bincount(tg, minlength=n_groups)
        # alone, the solver runs when pairs above conflict, or when none is above but a detection
        # may stay unassigned (more detections than tracks) or a pair reaches the threshold exactly
        none_above = ~_flag(n_groups, dg[r]) & (n_d > 0) & (n_t > 0)
        reach = _flag(n_groups, dg[((iou >= cfg.iou_threshold) & same).any(axis=1)])
        slow = _flag(n_groups, dg[r[_repeated(r, nd)]], tg[c[_repeated(c, nt)]])
        slow |= none_above & ((n_d > n_t) | reach)
        if not cfg.class_aware:
            slow |= n_d * n_t >= SPARSE_MIN_PAIRS  # alone, these take the sparse path
        keep = ~slow[dg[r]]
        parts.append((np.stack([r[keep], c[keep]], axis=1), np.zeros(0, dtype=np.int64)))
        fast_unmatched = ~slow[dg]
        fast_unmatched[r[keep]] = False
        parts.append((np.zeros((0, 2), dtype=np.int64), fast_unmatched.nonzero()[0]))
        sparse = n_d * n_t >= SPARSE_MIN_PAIRS
    for g in slow.nonzero()[0].tolist():
        d, t = (dg == g).nonzero()[0], (tg == g).nonzero()[0]
        if not len(d):
            continue
        if merged and (cfg.class_aware or not sparse[g]):  # the merged matrix holds this group's, bit for bit
            p, u = sort_assignment(iou[d[:, None], t], cfg.iou_threshold)
        else:
            p, u = tracker._assign(dets.boxes[d], predicted[t], dets.classes[d], bank.classes[t],
                                   None if emb is None else emb[d], None if emb is None else track_emb[t])
        parts.append((np.stack([d[p[:, 0]], t[p[:, 1]]], axis=1), d[u]))
    return np.concatenate([p for p, _ in parts]), np.concatenate([u for _, u in parts])


def _merge(sequences: Sequence[Sequence[Detections]], stride: int, with_3d: bool) -> list[Detections]:
    """Step ``t`` of every sequence as one :class:`Detections`, classes keyed by sequence."""
    steps = max(len(seq) for seq in sequences)
    merged = []
    names = ("boxes", "scores", "boxes3d", "index") if with_3d else ("boxes", "scores", "index")
    for t in range(steps):
        parts = [(s, seq[t]) for s, seq in enumerate(sequences) if t < len(seq) and len(seq[t])]
        if not parts:
            merged.append(Detections.empty(with_3d=with_3d))
            continue
        cat = {f: np.concatenate([getattr(d, f) for _, d in parts]) for f in names}
        keys = np.concatenate([d.classes + s * stride for s, d in parts])
        if with_3d:
            merged.append(Detections(cat["boxes"], cat["scores"], keys, boxes3d=cat["boxes3d"], index=cat["index"],
                                     has_2d=all(d.has_2d for _, d in parts)))
        else:
            merged.append(Detections(cat["boxes"], cat["scores"], keys, index=cat["index"], validate=False))
    return merged


def track_side_by_side(tracker, sequences: Sequence[Sequence[Detections]], timer: list[float] | None = None,
                       clock: Callable[[], float] = time.perf_counter) -> list[list[Tracks]]:
    """Track independent sequences side by side with one tracker; per sequence, the same
    ``[Tracks]`` as tracking it alone from a fresh tracker (module docstring: how, and what is refused).

    ``tracker`` must start empty (as after ``reset()``); ``sequences[s][t]`` are the detections of
    step ``t`` of sequence ``s`` (sequences may differ in length; each has its own frame numbers,
    the caller's). ``timer`` receives the ``clock`` seconds spent tracking and splitting the
    outputs (building the merged inputs is excluded, like file parsing in ``track_mot_file``).
    """
    is_3d = check_side_by_side(tracker)
    n_seq = len(sequences)
    if n_seq == 0:
        return []
    if len(tracker.bank):
        raise InputError("side-by-side tracking needs an empty tracker (call reset() first)", field="tracker")
    frames = [d for seq in sequences for d in seq if len(d)]
    if any(int(d.classes.min()) < 0 for d in frames):
        raise InputError("class ids must be >= 0 for batched tracking", field="classes")
    if not is_3d and any(d.embeddings is not None or d.previous_boxes is not None for d in frames):
        raise InputError("2D side-by-side tracking takes no embeddings or previous_boxes (frame-wide switches)",
                         field="detections")
    stride = 1 + max((int(d.classes.max()) for d in frames), default=0)
    merged = _merge(sequences, stride, is_3d)
    out: list[list[Tracks]] = [[] for _ in range(n_seq)]
    lengths = np.array([len(seq) for seq in sequences])
    local_of = np.zeros(1024, dtype=np.int64)  # global id -> id within its sequence
    born = np.zeros(n_seq, dtype=np.int64)
    bank = tracker.bank
    if not is_3d:
        tracker.group_stride = stride
    try:
        t0 = clock()
        for t, dets in enumerate(merged):
            first_id = bank.next_id
            res = tracker.update(dets)
            n_new = bank.next_id - first_id
            if n_new:
                if is_3d:
                    ids, seq_of = tracker.born_ids, dets.classes[tracker.born_rows] // stride
                else:  # born tracks are the bank's tail (appended in birth order, none removed yet)
                    ids, seq_of = bank.ids[len(bank) - n_new:], bank.classes[len(bank) - n_new:] // stride
                    if len(bank) < n_new or ids[0] != first_id:
                        raise InputError("a track died in the frame it was born (max_age < 0?): "
                                         "side-by-side ids cannot be numbered", field="max_age")
                order = np.argsort(seq_of, kind="stable")  # birth order within each sequence
                ranked = seq_of[order]
                rank = np.empty(n_new, dtype=np.int64)
                rank[order] = np.arange(n_new) - np.searchsorted(ranked, ranked)
                if ids[-1] >= len(local_of):
                    local_of = np.concatenate([local_of, np.zeros(max(len(local_of), int(ids[-1]) + 1), np.int64)])
                local_of[ids] = born[seq_of] + rank + 1
                born += np.bincount(seq_of, minlength=n_seq)
            seq_of = res.classes // stride
            order = np.argsort(seq_of, kind="stable")  # bank order kept within each sequence
            bounds = np.searchsorted(seq_of[order], np.arange(n_seq + 1)).tolist()
            ids, classes = local_of[res.ids[order]], res.classes[order] % stride
            fields = [None if getattr(res, f) is None else getattr(res, f)[order] for f in _FIELDS]
            for s in (t < lengths).nonzero()[0].tolist():
                a, b = bounds[s], bounds[s + 1]
                boxes, scores, states, det_index, b3, vel = (None if f is None else f[a:b] for f in fields)
                out[s].append(Tracks(ids[a:b], boxes, scores, classes[a:b], states, det_index, b3, vel))
        if timer is not None:
            timer.append(clock() - t0)
    finally:
        if not is_3d:
            tracker.group_stride = None
    return out
