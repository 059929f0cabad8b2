"""KITTI tracking evaluation (2D and 3D) with the devkit's per-class rules and AB3DMOT's sAMOTA.

Per class, per frame, gt and predictions are matched by a minimum-cost assignment on ``1 - IoU``
(3D IoU from :func:`trackkit.geometry.boxes3d.iou3d_matrix`, or 2D box IoU) gated at the
threshold (pairs with ``1 - IoU > 1 - thr`` never match). Then the KITTI devkit's rules:

* loaded gt: the class plus its neighbour class (Car + Van, Pedestrian + Person_sitting); gt rows
  of the neighbour class, with occlusion > 2 or truncation > 0 are *ignored* (a match on them is
  neither TP nor FN; unmatched they are not FN);
* an unmatched prediction is ignored (not FP) if it is of the neighbour class, its 2D box is at
  most 25 px high, or more than half of its 2D box lies in a ``DontCare`` region;
* MOTA = 1 - (FN + FP + IDS) / (TP + FN); MOTP = mean IoU of matches; ID switches, fragments and
  MT / PT / ML from each gt trajectory (devkit definitions: a switch needs the previous appearance
  tracked too; ignored frames reset the "last id").

AB3DMOT's recall sweep (Weng et al., "3D Multi-Object Tracking: A Baseline and New Evaluation
Metrics", IROS 2020): every track is scored by the mean score of its rows; the scores of the
matched predictions of an unthresholded pass pick 40 thresholds at recalls r = 1/40 .. 1;
each threshold drops the tracks whose mean score is below it, and
``sMOTA_r = clip(1 - (FP + FN + IDS - (1 - r) GT) / (r GT), 0, 1)``; sAMOTA / AMOTA / AMOTP are the
sums of sMOTA_r / MOTA_r / MOTP_r over the reached recall points divided by 40 (unreached points
count 0). The reported MOTA, MOTP, counts, MT / ML are those of the best-MOTA threshold.

Quirks of AB3DMOT's evaluator reproduced on purpose (so numbers match its published tables):

1. A prediction's "valid" flag (set when it is matched) is never reset between threshold passes:
   once matched in any earlier pass (the first pass keeps every track) it can never be ignored
   later, so an unmatched prediction inside a DontCare region or of the neighbour class counts as
   FP in later passes. We carry the same sticky flag through the passes in the same order
   (unthresholded, then thresholds by increasing recall, then the best threshold).
2. MOTP's numerator includes the IoU of matches on ignored gt while its denominator (TP) does not.
3. The gt count of the recall sweep (``GT``) is TP + FN of the unthresholded pass.
4. MT / PT / ML are fractions of all loaded gt trajectories (neighbour class included) minus the
   fully ignored ones; a trajectory whose first appearance is tracked counts it as tracked even if
   that appearance is ignored.
5. The first recall point (recall 0) is dropped; a best MOTA <= 0 keeps every track.
6. DontCare regions are tested with the 2D box also in 3D evaluation (KITTI has no 3D DontCare).
7. Each track's mean score is recomputed in every pass from the previous pass's means
   (``sum([m] * n) / n``), so it drifts by a few ulps per pass. Every recall threshold *is* some
   track's mean, so a long track whose mean drifts below its own value is dropped at its own
   threshold and the recall points it spans score 0 (several sAMOTA points on PointRCNN
   Pedestrian / Cyclist). ``KittiConfig(track_means="exact")`` (``trackkit eval --format kitti
   --exact-means``) computes each mean once instead: a stable diagnostic, not AB3DMOT's number.

Deliberate differences: the sequence length is the last frame of gt *or* predictions (AB3DMOT
reads it from a seqmap and silently skips predictions past the end); Hungarian ties are broken
by scipy rather than the ``munkres`` package (identical optimum, rarely a different pairing).
"""
from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from scipy.optimize import linear_sum_assignment

from ..errors import InputError

NEIGHBOUR = {"car": "van", "pedestrian": "person_sitting"}
CLASS_NAMES = {"car": "Car", "pedestrian": "Pedestrian", "cyclist": "Cyclist"}
NUM_RECALL_POINTS = 40
_MAX_COST = 1e9


@dataclass
class KittiConfig:
    """Devkit defaults: 3D IoU 0.25 (AB3DMOT) / 2D IoU 0.5, truncation 0, occlusion 2, 25 px."""

    similarity: str = "iou3d"            # "iou3d" | "iou2d" | "bev"
    threshold: float | None = None       # default 0.25 for 3D / BEV, 0.5 for 2D
    max_truncation: int = 0
    max_occlusion: int = 2
    min_height: float = 25.0
    recall_points: int = NUM_RECALL_POINTS
    track_means: str = "ab3dmot"         # "ab3dmot" (quirk 7: recomputed, drifting) | "exact" (computed once)

    def __post_init__(self) -> None:
        if self.track_means not in ("ab3dmot", "exact"):
            raise InputError(f"track_means must be ab3dmot or exact, got {self.track_means!r}", field="track_means")
        if self.similarity not in ("iou3d", "iou2d", "bev"):
            raise InputError(f"similarity must be iou3d, iou2d or bev, got {self.similarity!r}", field="similarity")
        if self.threshold is not None and not (0.0 < float(self.threshold) <= 1.0):
            raise InputError(f"IoU threshold must be in (0, 1], got {self.threshold}", field="threshold")
        if self.recall_points < 1:
            raise InputError(f"recall_points must be >= 1, got {self.recall_points}", field="recall_points")
        if self.min_height < 0:
            raise InputError(f"min_height must be >= 0, got {self.min_height}", field="min_height")

    def min_overlap(self) -> float:
        if self.threshold is not None:
            return float(self.threshold)
        return 0.5 if self.similarity == "iou2d" else 0.25


@dataclass
class _Seq:
    """One sequence, one class, flattened per frame (frame f = list index)."""

    name: str
    gt_ids: list[np.ndarray]
    gt_ign: list[np.ndarray]              # devkit ignore rule (neighbour / occlusion / truncation)
    tr_ids: list[np.ndarray]
    tr_rows: list[np.ndarray]             # global prediction row index (into the sticky flags)
    tr_soft_ign: list[np.ndarray]         # neighbour class / height / DontCare (only if never matched)
    sim: list[np.ndarray]
    tr_track_rows: dict[int, list]        # raw scores of each track's rows, in frame order
    n_gt_tracks: int
    cache: dict = field(default_factory=dict)
    flat: dict = field(default_factory=dict)

    def finish(self) -> None:
        """Flat per-row arrays used by the passes (gt rows and prediction rows in frame order)."""
        def cat(xs, dt):
            return np.concatenate(xs).astype(dt) if xs else np.zeros(0, dt)

        g_id, p_id = cat(self.gt_ids, np.int64), cat(self.tr_ids, np.int64)
        tracks = np.array(sorted(self.tr_track_rows), dtype=np.int64)
        order = np.argsort(g_id, kind="stable")
        _, first = np.unique(g_id[order], return_index=True)
        bounds = np.append(first, len(order))
        self.flat = {
            "g_id": g_id, "g_ign": cat(self.gt_ign, bool), "p_id": p_id, "p_row": cat(self.tr_rows, np.int64),
            "p_soft": cat(self.tr_soft_ign, bool), "tracks": tracks, "p_track": np.searchsorted(tracks, p_id),
            "g_start": np.cumsum([0] + [len(x) for x in self.gt_ids]),
            "p_start": np.cumsum([0] + [len(x) for x in self.tr_ids]),
            "active": [f for f in range(len(self.gt_ids)) if len(self.gt_ids[f]) and len(self.tr_ids[f])],
            "traj_order": order, "traj_bounds": list(zip(bounds[:-1].tolist(), bounds[1:].tolist()))}


def _ioa(a: np.ndarray, regions: np.ndarray) -> np.ndarray:
    """Intersection over the area of each ``a`` box, against each region (devkit ``criterion='a'``)."""
    if len(a) == 0 or len(regions) == 0:
        return np.zeros((len(a), len(regions)))
    iw = np.minimum(a[:, None, 2], regions[None, :, 2]) - np.maximum(a[:, None, 0], regions[None, :, 0])
    ih = np.minimum(a[:, None, 3], regions[None, :, 3]) - np.maximum(a[:, None, 1], regions[None, :, 1])
    inter = np.where((iw > 0) & (ih > 0), iw * ih, 0.0)
    area = ((a[:, 2] - a[:, 0]) * (a[:, 3] - a[:, 1]))[:, None]
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(inter > 0, inter / area, 0.0)


def _frame_similarities(kind: str, gt, pred, g_by: list, p_by: list) -> list[np.ndarray]:
    """``(n_gt, n_pred)`` IoU of every frame, computed for all same-frame pairs in one batch."""
    shapes = [(len(g), len(p)) for g, p in zip(g_by, p_by)]
    I = np.concatenate([np.repeat(g, len(p)) for g, p in zip(g_by, p_by)] + [np.zeros(0, np.int64)])
    J = np.concatenate([np.tile(p, len(g)) for g, p in zip(g_by, p_by)] + [np.zeros(0, np.int64)])
    val = np.zeros(len(I))
    if kind == "iou2d":
        a, b = gt.boxes2d[I], pred.boxes2d[J]
        iw = np.minimum(a[:, 2], b[:, 2]) - np.maximum(a[:, 0], b[:, 0])
        ih = np.minimum(a[:, 3], b[:, 3]) - np.maximum(a[:, 1], b[:, 1])
        inter = np.where((iw > 0) & (ih > 0), iw * ih, 0.0)
        union = ((a[:, 2] - a[:, 0]) * (a[:, 3] - a[:, 1]) + (b[:, 2] - b[:, 0]) * (b[:, 3] - b[:, 1]) - inter)
        ok = inter > 0
        val[ok] = inter[ok] / union[ok]
    elif kind in ("iou3d", "bev"):
        from ..geometry import boxes3d

        ga, pa = boxes3d.bev_aabb(gt.boxes3d), boxes3d.bev_aabb(pred.boxes3d)
        near = np.nonzero((np.minimum(ga[I, 2], pa[J, 2]) > np.maximum(ga[I, 0], pa[J, 0]))
                          & (np.minimum(ga[I, 3], pa[J, 3]) > np.maximum(ga[I, 1], pa[J, 1])))[0]
        if len(near):
            if kind == "iou3d":
                _, _, v = boxes3d.iou3d_pairs(gt.boxes3d, pred.boxes3d, "camera", I[near], J[near])
            else:
                inter = boxes3d.bev_intersection_pairs(gt.boxes3d, pred.boxes3d, I[near], J[near])
                union = (gt.boxes3d[I[near], 3] * gt.boxes3d[I[near], 4]
                         + pred.boxes3d[J[near], 3] * pred.boxes3d[J[near], 4] - inter)
                v = np.where(union > 0, inter / np.where(union > 0, union, 1.0), 0.0)
            val[near] = v
    else:
        raise InputError(f"unknown KITTI similarity {kind!r} (iou3d, bev or iou2d)", field="similarity")
    out, start = [], 0
    for n_g, n_p in shapes:
        out.append(val[start:start + n_g * n_p].reshape(n_g, n_p))
        start += n_g * n_p
    return out


def _prepare(name: str, gt, pred, cls: str, cfg: KittiConfig, row_offset: int) -> _Seq:
    cls = cls.lower()
    neighbour = NEIGHBOUR.get(cls)
    wanted = {cls} | ({neighbour} if neighbour else set())
    g_types = np.array([str(t).lower() for t in gt.types], dtype=object)
    p_types = np.array([str(t).lower() for t in pred.types], dtype=object)
    g_sel = np.isin(g_types, list(wanted)) & (np.asarray(gt.ids) != -1)
    dc_sel = g_types == "dontcare"
    p_sel = np.isin(p_types, list(wanted))
    n_frames = int(max(np.max(gt.frames, initial=-1), np.max(pred.frames, initial=-1))) + 1
    g_fr, p_fr, d_fr = np.asarray(gt.frames), np.asarray(pred.frames), np.asarray(gt.frames)
    trunc = np.trunc(np.asarray(gt.truncated, float))
    g_ign_all = ((np.asarray(gt.occluded) > cfg.max_occlusion) | (trunc > cfg.max_truncation)
                 | (g_types == neighbour))
    height = np.abs(pred.boxes2d[:, 3] - pred.boxes2d[:, 1])
    p_soft_all = (p_types == neighbour) | (height <= cfg.min_height)
    scores = np.asarray(pred.scores, float)
    scores = np.where(np.isnan(scores), -1.0, scores)      # AB3DMOT: a result without score has -1
    p_ids = np.asarray(pred.ids)
    order = np.argsort(np.asarray(pred.frames), kind="stable")
    track_rows: dict[int, list] = {}
    for k in order[p_sel[order]].tolist():
        track_rows.setdefault(int(p_ids[k]), []).append(float(scores[k]))
    g_by = _by_frame(g_fr, g_sel, n_frames)
    p_by = _by_frame(p_fr, p_sel, n_frames)
    d_by = _by_frame(d_fr, dc_sel, n_frames)
    seq = _Seq(name, [], [], [], [], [], [], track_rows, len(np.unique(np.asarray(gt.ids)[g_sel])))
    for f in range(n_frames):
        gi, pi, di = g_by[f], p_by[f], d_by[f]
        seq.gt_ids.append(np.asarray(gt.ids)[gi].astype(np.int64))
        seq.gt_ign.append(g_ign_all[gi])
        seq.tr_ids.append(p_ids[pi].astype(np.int64))
        seq.tr_rows.append(pi + row_offset)
        in_dc = (_ioa(pred.boxes2d[pi], gt.boxes2d[di]) > 0.5).any(1) if len(di) else np.zeros(len(pi), bool)
        seq.tr_soft_ign.append(p_soft_all[pi] | in_dc)
    seq.sim = _frame_similarities(cfg.similarity, gt, pred, g_by, p_by)
    seq.finish()
    return seq


def _by_frame(frames: np.ndarray, sel: np.ndarray, n: int) -> list[np.ndarray]:
    idx = np.nonzero(sel)[0]
    idx = idx[np.argsort(frames[idx], kind="stable")]
    edges = np.searchsorted(frames[idx], np.arange(n + 1))
    return [idx[edges[k]:edges[k + 1]] for k in range(n)]


def _match(seq: _Seq, f: int, keep: np.ndarray, min_overlap: float):
    """Assignment in frame ``f`` among the kept predictions (cached: passes share most frames)."""
    key = (f, keep.tobytes())
    hit = seq.cache.get(key)
    if hit is not None:
        return hit
    cost = 1.0 - seq.sim[f][:, keep]
    cost = np.where(cost <= 1.0 - min_overlap, cost, _MAX_COST)
    rows, cols = linear_sum_assignment(cost) if cost.size else (np.zeros(0, int), np.zeros(0, int))
    ok = cost[rows, cols] < _MAX_COST
    out = (rows[ok], np.nonzero(keep)[0][cols[ok]], 1.0 - cost[rows[ok], cols[ok]])
    seq.cache[key] = out
    return out


@dataclass
class PassResult:
    tp: int = 0
    fn: int = 0
    fp: int = 0
    ids: int = 0
    frag: int = 0
    n_gt: int = 0
    total_iou: float = 0.0
    mt: float = 0.0
    pt: float = 0.0
    ml: float = 0.0
    scores: list = field(default_factory=list)

    def metrics(self, recall: float = 1.0) -> dict:
        n_gt = self.n_gt
        mota = 1 - (self.fn + self.fp + self.ids) / n_gt if n_gt else -np.inf
        moda = 1 - (self.fn + self.fp) / n_gt if n_gt else -np.inf
        smota = min(1.0, max(0.0, 1 - (self.fn + self.fp + self.ids - (1 - recall) * n_gt) / (recall * n_gt))) \
            if n_gt else -np.inf
        motp = self.total_iou / self.tp if self.tp else 0.0
        if self.tp + self.fp == 0 or self.tp + self.fn == 0:
            rec = prec = 0.0
        else:
            rec, prec = self.tp / (self.tp + self.fn), self.tp / (self.tp + self.fp)
        f1 = 2 * prec * rec / (prec + rec) if prec + rec else 0.0
        return {"MOTA": mota, "MODA": moda, "sMOTA": smota, "MOTP": motp, "Recall": rec, "Precision": prec, "F1": f1,
                    "TP": self.tp, "FP": self.fp, "FN": self.fn, "IDS": self.ids, "FRAG": self.frag,
                    "MT": self.mt, "PT": self.pt, "ML": self.ml}


def _track_scores(seq: _Seq, state: dict, means: str = "ab3dmot") -> dict[int, float]:
    """Each track's mean score *as AB3DMOT recomputes it in every pass* (quirk 7): the first pass
    averages the raw scores and overwrites every row with the mean; later passes average those
    overwritten rows again, so ``sum([m] * n) / n`` drifts from ``m`` by a few ulps per pass.
    ``means="exact"``: the first pass's means, kept for every pass (no drift)."""
    prev = state.get(seq.name)
    if prev is not None and means == "exact":
        return prev
    if prev is None:
        cur = {t: sum(v) / float(len(v)) for t, v in seq.tr_track_rows.items()}
    else:
        cur = {t: sum([prev[t]] * len(v)) / float(len(v)) for t, v in seq.tr_track_rows.items()}
    state[seq.name] = cur
    return cur


def _run_pass(seqs: Sequence[_Seq], valid: np.ndarray, cfg: KittiConfig, threshold: float,
              state: dict) -> PassResult:
    """One evaluation pass at a track-score threshold; ``valid`` (sticky match flags) and
    ``state`` (the drifting track means) carry over to the next pass, as in AB3DMOT."""
    r = PassResult()
    min_overlap = cfg.min_overlap()
    n_ignored_tracks = n_tracks = 0
    mt = pt = ml = 0
    for seq in seqs:
        fl = seq.flat
        cur = _track_scores(seq, state, cfg.track_means)
        track_score = np.array([cur[t] for t in fl["tracks"].tolist()])
        keep = ~(track_score[fl["p_track"]] < threshold)
        g_start, p_start = fl["g_start"], fl["p_start"]
        mg, mp, mi = [], [], []
        for f in fl["active"]:
            rows, cols, ious = _match(seq, f, keep[p_start[f]:p_start[f + 1]], min_overlap)
            if len(rows):
                mg.append(rows + g_start[f])
                mp.append(cols + p_start[f])
                mi.append(ious)
        mg = np.concatenate(mg) if mg else np.zeros(0, np.int64)
        mp = np.concatenate(mp) if mp else np.zeros(0, np.int64)
        valid[fl["p_row"][mp]] = True
        r.total_iou += float(sum(np.concatenate(mi).tolist())) if mi else 0.0
        r.scores.extend(track_score[fl["p_track"][mp]].tolist())
        g_ign = fl["g_ign"]
        matched = np.full(len(g_ign), -1, np.int64)
        matched[mg] = fl["p_id"][mp]
        n_match = len(mg)
        ign_tp = int(np.count_nonzero(g_ign[mg]))
        ign_fn = int(np.count_nonzero(g_ign & (matched < 0)))
        # predictions ignored: never matched so far and neighbour class / small / in DontCare
        n_ign_tr = int(np.count_nonzero(keep & fl["p_soft"] & ~valid[fl["p_row"]]))
        r.tp += n_match            # quirk: matches on ignored gt stay in TP (not in n_gt)
        r.fn += len(g_ign) - n_match - ign_fn
        r.fp += int(keep.sum()) - n_match - n_ign_tr
        r.n_gt += len(g_ign) - ign_fn - ign_tp
        n_tracks += seq.n_gt_tracks
        tids = matched[fl["traj_order"]].tolist()
        igns = g_ign[fl["traj_order"]].tolist()
        for lo, hi in fl["traj_bounds"]:
            g, ign_g = tids[lo:hi], igns[lo:hi]
            if all(ign_g):
                n_ignored_tracks += 1
                continue
            if all(x == -1 for x in g):
                ml += 1
                continue
            ids, frag, tracked = _trajectory(g, ign_g)
            r.ids += ids
            r.frag += frag
            ratio = tracked / float(len(g) - sum(ign_g))
            if ratio > 0.8:
                mt += 1
            elif ratio < 0.2:
                ml += 1
            else:
                pt += 1
    denom = n_tracks - n_ignored_tracks
    if denom:
        r.mt, r.pt, r.ml = mt / denom, pt / denom, ml / denom
    return r


def _trajectory(g: list, ign_g: list) -> tuple[int, int, int]:
    """Devkit ID switches, fragmentations and tracked count of one gt trajectory (its appearances:
    matched tracker id or -1, ignored flags)."""
    ids = frag = 0
    last_id = g[0]
    tracked = 1 if g[0] >= 0 else 0
    f = 0
    for f in range(1, len(g)):
        if ign_g[f]:
            last_id = -1
            continue
        if last_id != g[f] and last_id != -1 and g[f] != -1 and g[f - 1] != -1:
            ids += 1
        if f < len(g) - 1 and g[f - 1] != g[f] and last_id != -1 and g[f] != -1 and g[f + 1] != -1:
            frag += 1
        if g[f] != -1:
            tracked += 1
            last_id = g[f]
    if len(g) > 1 and g[f - 1] != g[f] and last_id != -1 and g[f] != -1 and not ign_g[f]:
        frag += 1
    return ids, frag, tracked


def recall_thresholds(scores: Iterable[float], num_gt: int, points: int = NUM_RECALL_POINTS):
    """AB3DMOT's choice of score thresholds for recalls 1/points, 2/points, ... (as reached).

    Walk the matched scores from high to low; a score becomes the threshold of the current recall
    point when the recall after it is no nearer to the point than the recall at it.
    """
    s = np.sort(np.asarray(list(scores), float))[::-1]
    current = 0.0
    thresholds, recalls = [], []
    for i, score in enumerate(s.tolist()):
        left = (i + 1) / float(num_gt)
        right = (i + 2) / float(num_gt) if i < len(s) - 1 else left
        if (right - current) < (current - left) and i < len(s) - 1:
            continue
        thresholds.append(score)
        recalls.append(current)
        current += 1 / float(points)
    return thresholds[1:], recalls[1:]


def evaluate_kitti_class(seqs: Sequence[_Seq], cfg: KittiConfig) -> dict:
    """sAMOTA / AMOTA / AMOTP and the best-threshold CLEAR numbers of one class (percent)."""
    n_rows = 1 + max((int(r.max()) for s in seqs for r in s.tr_rows if len(r)), default=-1)
    valid = np.zeros(n_rows, bool)
    state: dict = {}
    first = _run_pass(seqs, valid, cfg, -np.inf, state)
    num_gt = first.tp + first.fn
    curve = {"recall": [], "sMOTA": [], "MOTA": [], "MOTP": [], "threshold": []}
    best_mota, best_thr = 0.0, -np.inf
    if num_gt > 0 and first.scores:
        thresholds, recalls = recall_thresholds(first.scores, num_gt, cfg.recall_points)
        for thr, rec in zip(thresholds, recalls):
            m = _run_pass(seqs, valid, cfg, thr, state).metrics(rec)
            for k in ("sMOTA", "MOTA", "MOTP"):
                curve[k].append(m[k])
            curve["recall"].append(rec)
            curve["threshold"].append(thr)
            if m["MOTA"] > best_mota:
                best_mota, best_thr = m["MOTA"], thr
    best = _run_pass(seqs, valid, cfg, best_thr, state).metrics(1.0)
    n = float(cfg.recall_points)
    out = {"sAMOTA": 100 * sum(curve["sMOTA"]) / n, "AMOTA": 100 * sum(curve["MOTA"]) / n,
           "AMOTP": 100 * sum(curve["MOTP"]) / n}
    for k in ("MOTA", "MOTP", "MODA", "Recall", "Precision", "F1", "MT", "PT", "ML"):
        out[k] = 100 * float(best[k])
    for k in ("TP", "FP", "FN"):
        out[k] = int(best[k])
    out["IDs"] = int(best["IDS"])
    out["Frag"] = int(best["FRAG"])
    out["GT"] = int(num_gt)
    out["best_threshold"] = float(best_thr) if np.isfinite(best_thr) else None
    out["curve"] = curve
    return out


def check_unique_kitti_ids(table) -> None:
    """One box per (frame, track id) and type, as MOT (``DontCare`` rows, id -1, aside): a repeated
    id is an :class:`InputError` with file:line and the frame number (issue 17 case 9). Ids are
    checked per type, since AB3DMOT-style result files number each class's tracks separately."""
    from ..io.limits import check_unique_ids

    types = np.asarray(table.types, dtype=object)
    ids = np.asarray(table.ids)
    for t in np.unique(types[ids >= 0]) if len(ids) else ():
        check_unique_ids(table.frames, ids, table.lines, table.path, field="track_id", care=(types == t) & (ids >= 0))


def _classes(classes: str | Iterable[str]) -> list[str]:
    if isinstance(classes, str):
        classes = [c for c in classes.split(",") if c.strip()]
    out = []
    for c in classes:
        key = c.strip().lower()
        if key not in CLASS_NAMES:
            raise InputError(f"unknown KITTI class {c!r} (Car, Pedestrian, Cyclist)", field="classes")
        out.append(key)
    return out


def kitti_sequence_names(gt_dir: str | Path, pred_dir: str | Path | None = None) -> list[str]:
    """Sequence names: the ``NNNN.txt`` files of the label folder."""
    gt_dir = Path(gt_dir)
    if not gt_dir.is_dir():
        raise InputError("KITTI label folder not found", path=gt_dir)
    return sorted(p.stem for p in gt_dir.glob("*.txt"))


def evaluate_kitti(gt_dir: str | Path, pred_dir: str | Path, classes: str | Iterable[str] = "Car,Pedestrian,Cyclist",
                   seqs: Sequence[str] | None = None, config: KittiConfig | None = None,
                   per_sequence: bool = True) -> dict:
    """Dataset mode: ``{"sequences": {SEQ: {Class: {...}}}, "combined": {Class: {...}}}`` (percent).

    ``gt_dir`` / ``pred_dir`` may also be one label file and one result file. ``gt_dir`` holds KITTI ``label_02`` files ``NNNN.txt``; ``pred_dir`` result files of the same
    names (all classes in one file, score in the 18th column). A missing result file is an error.
    """
    from ..io.kitti import read_kitti_labels

    cfg = config or KittiConfig()
    gt_dir, pred_dir = Path(gt_dir), Path(pred_dir)
    if gt_dir.is_file():                      # file mode: one sequence
        names, files = [gt_dir.stem], {gt_dir.stem: (gt_dir, pred_dir)}
    else:
        names = list(seqs) if seqs is not None else kitti_sequence_names(gt_dir)
        files = {s: (gt_dir / f"{s}.txt", pred_dir / f"{s}.txt") for s in names}
    if not names:
        raise InputError("no KITTI label files found", path=gt_dir)
    if seqs is None and not gt_dir.is_file():
        absent = [s for s in names if not files[s][1].is_file()]
        if absent and len(absent) < len(names):
            raise InputError(f"no result file for {len(absent)} of the {len(names)} labelled sequences "
                             f"({', '.join(absent)}); to score only the sequences that were tracked, pass "
                             f"--seqs {','.join(s for s in names if s not in absent)}", path=pred_dir)
    tables = {}
    for s in names:
        g, p = files[s]
        if not g.is_file():
            raise InputError(f"no label file for sequence {s!r}", path=g)
        if not p.is_file():
            raise InputError(f"no result file for sequence {s!r}", path=p)
        tables[s] = (read_kitti_labels(g), read_kitti_labels(p))
        for t in tables[s]:
            check_unique_kitti_ids(t)
    combined, per_seq = {}, {s: {} for s in names}
    for cls in _classes(classes):
        seq_data, offset = [], 0
        for s in names:
            g, p = tables[s]
            seq_data.append(_prepare(s, g, p, cls, cfg, offset))
            offset += len(p.ids)
        label = CLASS_NAMES[cls]
        combined[label] = evaluate_kitti_class(seq_data, cfg)
        if per_sequence:
            for sd in seq_data:
                per_seq[sd.name][label] = evaluate_kitti_class([sd], cfg)
    return {"sequences": per_seq if per_sequence else {}, "combined": combined}
