"""UAVMOT's adaptive motion filter as association stages (seed ``004_1cca9724dae8e470.txt`` §3.3, Alg. 1 l. 5-10).

Each frame the tracks are Kalman-predicted and IoU-matched. If the matches reach ``p`` (0.6)
as a ratio of the tracks that were seen in the previous frame, the camera moved smoothly
(*normal* mode) and the IoU association stands; otherwise (*abnormal* mode: the UAV rotated,
climbed or turned suddenly) the local relation filter decides instead
(:func:`trackkit.association.relation.relation_association`).

:func:`relation_stage` is that abnormal-mode stage as a reusable function over a
:class:`~trackkit.lifecycle.TrackBank`, so any 2D tracker can call it. Beyond the seed, with
``consistency=True`` the relation matches are checked for one global camera motion: a RANSAC
similarity fit to the relation filter's one-to-one matches, and one to the top-k relation /
appearance candidates of every detection (:func:`trackkit.motion.cmc.estimate_from_detections`,
more robust with few objects; dense over all pairs, so skipped in a crowd, above
``RelationConfig.dense_max_pairs`` reference-track x detection pairs); the hypothesis under which more detections overlap a warped
track wins. When one is found, every track state is warped by it (camera-motion compensation
from the detections alone) and the IoU association is redone on the compensated predictions,
which also keeps the Kalman velocities sane. When none is found the IoU matches stand and the
relation filter decides only among what they left. Tracks matched by the relation filter alone
restart their motion state at their detection (their prediction was wrong).

:func:`refine_global_motion` is the normal-mode counterpart: a global motion fitted to the IoU
matches (a steadily rotating or zooming camera leaves the objects far from the image centre
unmatched), applied when it is not negligible.

These stages were ``trackkit.motion.adaptive`` (still importable there, deprecated): they match
tracks to detections, so they belong to association/, which may use motion/, not the reverse.
"""
from __future__ import annotations

from dataclasses import dataclass
from enum import IntEnum

import numpy as np

from ..core import Detections
from ..geometry.boxes2d import iou_matrix
from ..motion.cmc import apply_to_boxes, estimate_from_detections, fit_transform
from .appearance import cosine_similarity
from .cascade import Association, associate
from .matching import Method, match
from .relation import RelationConfig, box_scale, relation_association
from .sparse import match_sparse, radius_pairs

__all__ = [
    "ModeConfig",
    "MotionMode",
    "RelationStageResult",
    "appearance_stage",
    "reacquire_stage",
    "refine_global_motion",
    "relation_stage",
    "select_mode",
]


class MotionMode(IntEnum):
    NORMAL = 0
    ABNORMAL = 1


@dataclass(frozen=True)
class ModeConfig:
    """Mode selection: ``threshold`` = the seed's ``p`` as a ratio of tracks; with fewer than
    ``min_tracks`` reference tracks the ratio means little and the frame counts as normal."""

    threshold: float = 0.6
    min_tracks: int = 3


def select_mode(n_matched: int, n_tracks: int, config: ModeConfig = ModeConfig()) -> MotionMode:
    """Normal when ``n_matched >= threshold * n_tracks`` (or too few tracks to judge)."""
    if n_tracks < config.min_tracks:
        return MotionMode.NORMAL
    return MotionMode.NORMAL if n_matched >= config.threshold * n_tracks else MotionMode.ABNORMAL


@dataclass
class RelationStageResult:
    """What :func:`relation_stage` decided: the association, and the warp applied (or None)."""

    association: Association
    warp: np.ndarray | None


def appearance_stage(bank, predicted: np.ndarray, dets: Detections, track_rows: np.ndarray,
                     det_rows: np.ndarray, limit: float = 0.4, gate: float | None = None,
                     class_aware: bool = False, method: Method = "jv") -> Association:
    """Algorithm 1 line 4, "finish the feature association": match by embeddings before the mode check.

    Cost ``1 - cos(F_t, F_{t-1})`` of detection and track embeddings, JV under ``limit``
    (interpretation: the seed gives no value; 0.4 is FairMOT's embedding-distance limit, the code
    base UAVMOT builds on). ``gate`` (interpretation, seed silent): pairs whose centres are
    farther apart than ``gate`` x the predicted box size are forbidden (None: ungated, literal).
    Without embeddings on either side nothing is matched.
    """
    empty = Association(np.zeros((0, 2), dtype=np.int64), track_rows, det_rows)
    if (bank.embeddings is None or dets.embeddings is None or not track_rows.size or not det_rows.size
            or bank.embeddings.shape[1] != dets.embeddings.shape[1]):
        return empty
    cost = 1.0 - cosine_similarity(bank.embeddings[track_rows], dets.embeddings[det_rows])
    if gate is not None:
        pb, db = predicted[track_rows], dets.boxes[det_rows]
        pc, dc = (pb[:, :2] + pb[:, 2:]) / 2.0, (db[:, :2] + db[:, 2:]) / 2.0
        dist = np.sqrt(((pc[:, None, :] - dc[None, :, :]) ** 2).sum(-1))
        cost[dist > gate * np.maximum(box_scale(pb), 1.0)[:, None]] = np.inf
    if class_aware:
        cost[bank.classes[track_rows][:, None] != dets.classes[det_rows][None, :]] = np.inf
    pairs, ut, ud = match(cost, limit, method)
    return Association(np.column_stack([track_rows[pairs[:, 0]], det_rows[pairs[:, 1]]]).astype(np.int64),
                       track_rows[ut], det_rows[ud])


def reacquire_stage(predicted: np.ndarray, dets: Detections, track_rows: np.ndarray, det_rows: np.ndarray,
                    gate: float = 1.5, track_embeddings: np.ndarray | None = None,
                    min_appearance: float = 0.5, method: Method = "jv") -> Association:
    """Lost tracks x unclaimed detections by centre distance in box sizes (beyond the seed).

    A track lost for a while (e.g. out of view, issue 15) comes back with its prediction a box
    size or so off; for small boxes that is no overlap, so the IoU stages leave it and the
    detection would start a new identity. Cost = centre distance / (gate x predicted box size),
    JV under 1; with embeddings on both sides pairs below ``min_appearance`` are forbidden.
    """
    empty = Association(np.zeros((0, 2), dtype=np.int64), track_rows, det_rows)
    if not track_rows.size or not det_rows.size:
        return empty
    if track_rows.size * det_rows.size > REACQUIRE_DENSE_MAX_PAIRS and method in ("jv", "hungarian"):
        return _reacquire_pairs(predicted, dets, track_rows, det_rows, gate, track_embeddings, min_appearance)
    pb, db = predicted[track_rows], dets.boxes[det_rows]
    pc, dc = (pb[:, :2] + pb[:, 2:]) / 2.0, (db[:, :2] + db[:, 2:]) / 2.0
    dist = np.sqrt(((pc[:, None, :] - dc[None, :, :]) ** 2).sum(-1))
    sp, sd = box_scale(pb), box_scale(db)
    size = np.maximum(np.maximum(sp[:, None], sd[None, :]), 1.0)
    cost = dist / (gate * size)
    if not (cost <= 1.0).any():  # the common calm-frame case: nothing in reach
        return empty
    ratio = sd[None, :] / np.maximum(sp[:, None], 1e-9)
    cost[(ratio > 2.0) | (ratio < 0.5)] = np.inf
    if track_embeddings is not None and dets.embeddings is not None \
            and track_embeddings.shape[1] == dets.embeddings.shape[1]:
        app = cosine_similarity(track_embeddings[track_rows], dets.embeddings[det_rows])
        cost[(app < min_appearance) & (np.abs(track_embeddings[track_rows]).sum(1) > 0)[:, None]] = np.inf
    pairs, ut, ud = match(cost, 1.0, method)
    return Association(np.column_stack([track_rows[pairs[:, 0]], det_rows[pairs[:, 1]]]).astype(np.int64),
                       track_rows[ut], det_rows[ud])


REACQUIRE_DENSE_MAX_PAIRS = 250_000  # reacquire_stage: candidate pairs from a grid beyond this


def _reacquire_pairs(predicted: np.ndarray, dets: Detections, track_rows: np.ndarray, det_rows: np.ndarray,
                     gate: float, track_embeddings: np.ndarray | None, min_appearance: float) -> Association:
    """:func:`reacquire_stage` on the pairs within reach only (a crowd): the same costs, gates and
    optimum (:func:`.sparse.match_sparse`), candidates from a grid (:func:`.sparse.radius_pairs`)."""
    pb, db = predicted[track_rows], dets.boxes[det_rows]
    pc, dc = (pb[:, :2] + pb[:, 2:]) / 2.0, (db[:, :2] + db[:, 2:]) / 2.0
    sp, sd = box_scale(pb), box_scale(db)
    reach = gate * max(float(sp.max()), float(sd.max()), 1.0)
    i, j = radius_pairs(pc, dc, reach)
    dist = np.sqrt(((pc[i] - dc[j]) ** 2).sum(-1))
    cost = dist / (gate * np.maximum(np.maximum(sp[i], sd[j]), 1.0))
    ratio = sd[j] / np.maximum(sp[i], 1e-9)
    ok = (cost <= 1.0) & (ratio <= 2.0) & (ratio >= 0.5)
    if track_embeddings is not None and dets.embeddings is not None \
            and track_embeddings.shape[1] == dets.embeddings.shape[1]:
        te, de = track_embeddings[track_rows], dets.embeddings[det_rows]
        tn = np.linalg.norm(te, axis=1)
        dn = np.linalg.norm(de, axis=1)
        with np.errstate(invalid="ignore", divide="ignore"):
            app = np.nan_to_num((te[i] * de[j]).sum(1) / (tn[i] * dn[j]), nan=0.0)
        ok &= ~((app < min_appearance) & (np.abs(te).sum(1) > 0)[i])
    i, j, cost = i[ok], j[ok], cost[ok]
    pairs, ut, ud = match_sparse(i, j, cost, track_rows.size, det_rows.size, 1.0)
    return Association(np.column_stack([track_rows[pairs[:, 0]], det_rows[pairs[:, 1]]]).astype(np.int64),
                       track_rows[ut], det_rows[ud])


def refine_global_motion(bank, model, predicted: np.ndarray, dets: Detections, assoc: Association,
                         track_rows: np.ndarray, det_rows: np.ndarray, make_cost, iou_limit: float,
                         min_inliers: int = 4, threshold_scale: float = 0.5,
                         min_shift: float = 0.1, prepare_warp=None) -> RelationStageResult | None:
    """Normal-mode refinement (beyond the seed): fit one global motion to the IoU matches.

    A camera that rotates or zooms steadily leaves IoU matches near the image centre but loses the
    objects far from it. The matched pairs' predicted -> detected centres are fitted with a RANSAC
    similarity; if it moves some matched box by more than ``min_shift`` of the median box size,
    all states are warped by it and the IoU stage is redone. Returns None when nothing changed.
    """
    if len(assoc.pairs) < min_inliers:
        return None
    src = predicted[assoc.pairs[:, 0]]
    dst = dets.boxes[assoc.pairs[:, 1]]
    size = _median(box_scale(dst))
    cs, cd = (src[:, :2] + src[:, 2:]) / 2.0, (dst[:, :2] + dst[:, 2:]) / 2.0
    thr = max(threshold_scale * size, 1.0)
    if _calm(cs, cd, thr, min_shift * size):
        return None
    A, _ = fit_transform(cs, cd, "similarity", threshold=thr, min_inliers=min_inliers)
    if A is None:
        return None
    shift = np.linalg.norm(cs @ A[:, :2].T + A[:, 2] - cs, axis=1)
    if shift.max(initial=0.0) <= min_shift * size:
        return None
    bank = _prepared(bank, prepare_warp)
    bank.x, bank.P = model.warp(bank.x, bank.P, A)
    redone = associate(make_cost(model.boxes(bank.x)), track_rows, det_rows, iou_limit)
    return RelationStageResult(redone, A)


def relation_stage(bank, model, predicted: np.ndarray, dets: Detections, track_rows: np.ndarray,
                   det_rows: np.ndarray, relation: RelationConfig, reference: np.ndarray,
                   iou_limit: float = 0.8, consistency: bool = True,
                   consistency_scale: float = 0.5, min_inliers: int = 4,
                   make_cost=None, iou_first: Association | None = None,
                   layout: tuple[np.ndarray, np.ndarray] | None = None,
                   prepare_warp=None) -> RelationStageResult:
    """The abnormal-mode association over ``track_rows`` x ``det_rows`` of a track bank.

    Without ``consistency`` the relation filter decides alone (the seed) and the matched tracks
    restart their motion state at their detection. With it, a global
    motion consistent with the relation matches is looked for: found, the states are warped and
    IoU re-associates; not found, the IoU matches ``iou_first`` stand and the relation filter
    decides only among the tracks and detections they left unmatched.

    Args:
        bank, model: the tracker's :class:`~trackkit.lifecycle.TrackBank` and box model (states are
            warped in place when a global motion is found).
        predicted: ``(len(bank), 4)`` predicted boxes.
        reference: ``(len(bank),)`` bool, tracks whose layout the detections can reproduce (seen in
            the previous frame): the neighbours of the relation vectors.
        make_cost: ``predicted -> CostFn`` building the IoU cost on compensated predictions
            (required with ``consistency``).
        layout: ``(track rows, det rows)`` supersets whose boxes define the relation vectors
            (without ``consistency``): only ``track_rows`` x ``det_rows`` pairs compete, but every
            box of the layout counts as a neighbour (default: the competing rows only).
        prepare_warp: optional ``() -> bank`` called before the states are warped (the tracker
            may switch its bank to dense covariances then) and returning the bank to warp.
    """
    if layout is not None and not consistency:
        lt, ld = layout
        allowed = np.isin(ld, det_rows)[:, None] & np.isin(lt, track_rows)[None, :]
        a = _relation_match(bank, predicted, dets, lt, ld, relation, reference, allowed)
        _restart(bank, model, dets, a)
        return RelationStageResult(Association(a.pairs, np.setdiff1d(track_rows, a.pairs[:, 0]),
                                               np.setdiff1d(det_rows, a.pairs[:, 1])), None)
    assoc = _relation_match(bank, predicted, dets, track_rows, det_rows, relation, reference)
    pairs = assoc.pairs
    emb_t = None if bank.embeddings is None else bank.embeddings[track_rows]
    emb_d = None if dets.embeddings is None else dets.embeddings[det_rows]
    if emb_t is not None and emb_d is not None and emb_t.shape[1] != emb_d.shape[1]:
        emb_t = emb_d = None
    if not consistency or make_cost is None:
        _restart(bank, model, dets, assoc)
        return RelationStageResult(assoc, None)
    # candidate global motions: from the relation filter's one-to-one matches, and from the
    # top-k relation/appearance candidates of every detection (more robust with few objects)
    hypotheses = []
    if len(pairs) >= min_inliers:
        src = predicted[assoc.pairs[:, 0]]
        dst = dets.boxes[assoc.pairs[:, 1]]
        thr = consistency_scale * float(np.median(box_scale(dst)))
        A, _ = fit_transform((src[:, :2] + src[:, 2:]) / 2.0, (dst[:, :2] + dst[:, 2:]) / 2.0, "similarity",
                             threshold=max(thr, 1.0), min_inliers=min_inliers)
        hypotheses.append(A)
    ref = track_rows[reference[track_rows]]
    if len(ref) * len(det_rows) <= relation.dense_max_pairs:  # a crowd: the one-to-one matches suffice
        hypotheses.append(estimate_from_detections(
            predicted[ref], dets.boxes[det_rows], None if emb_t is None else bank.embeddings[ref], emb_d,
            relation=relation, min_inliers=min_inliers)[0])
    A = _best_by_overlap([h for h in hypotheses if h is not None], predicted[track_rows],
                         dets.boxes[det_rows], iou_limit)
    if A is None:
        if iou_first is None or not len(iou_first.pairs):
            _restart(bank, model, dets, assoc)
            return RelationStageResult(assoc, None)
        rest = relation_stage(bank, model, predicted, dets, iou_first.unmatched_tracks,
                              iou_first.unmatched_dets, relation, reference, consistency=False)
        a = rest.association
        return RelationStageResult(Association(np.concatenate([iou_first.pairs, a.pairs]),
                                               a.unmatched_tracks, a.unmatched_dets), None)
    bank = _prepared(bank, prepare_warp)
    bank.x, bank.P = model.warp(bank.x, bank.P, A)
    predicted = model.boxes(bank.x)
    return RelationStageResult(associate(make_cost(predicted), track_rows, det_rows, iou_limit), A)


def _median(x: np.ndarray) -> float:
    """``np.median`` of a small 1-D array, bitwise (sort + middle pair mean), without its overhead."""
    s = np.sort(x)
    n = s.size
    return float(s[n // 2]) if n % 2 else float((s[n // 2 - 1] + s[n // 2]) / 2.0)


def _calm(src: np.ndarray, dst: np.ndarray, threshold: float, min_shift: float) -> bool:
    """Cheap pre-test of :func:`refine_global_motion` (calm frames, issue 15): True when the fit
    could not pass the shift test.

    The least-squares similarity of all pairs is closed-form (``w = a z + b`` in complex
    numbers). When it leaves every pair within half the RANSAC threshold, a model with every pair
    as inlier exists and RANSAC's refinement on all pairs ends on that same least-squares fit;
    True when it moves no pair by more than half of ``min_shift`` (the margins cover RANSAC's
    sampling and the iterative refinement's tolerance).
    """
    z, w = src[:, 0] + 1j * src[:, 1], dst[:, 0] + 1j * dst[:, 1]
    zm, wm = z.mean(), w.mean()
    zc = z - zm
    den = float(np.real(np.vdot(zc, zc)))
    if den <= 1e-12:
        return False
    a = np.vdot(zc, w - wm) / den
    fit = a * zc + wm  # = a z + b
    if float(np.abs(fit - w).max()) > 0.5 * threshold:
        return False
    return bool(np.abs(fit - z).max() <= 0.5 * min_shift)


def _prepared(bank, prepare_warp):
    return bank if prepare_warp is None else prepare_warp()


def _relation_match(bank, predicted: np.ndarray, dets: Detections, track_rows: np.ndarray,
                    det_rows: np.ndarray, relation: RelationConfig, reference: np.ndarray,
                    allowed: np.ndarray | None = None) -> Association:
    """The relation filter (``M_L`` fused with ``M_F``, JV) over ``track_rows`` x ``det_rows``."""
    emb_t = None if bank.embeddings is None else bank.embeddings[track_rows]
    emb_d = None if dets.embeddings is None else dets.embeddings[det_rows]
    if emb_t is not None and emb_d is not None and emb_t.shape[1] != emb_d.shape[1]:
        emb_t = emb_d = None
    pairs, ud, ut, _ = relation_association(
        dets.boxes[det_rows], predicted[track_rows], emb_d, emb_t, dets.classes[det_rows],
        bank.classes[track_rows], relation, trk_neighbours=reference[track_rows], allowed=allowed)
    return Association(np.column_stack([track_rows[pairs[:, 1]], det_rows[pairs[:, 0]]]).astype(np.int64),
                       track_rows[ut], det_rows[ud])


def _restart(bank, model, dets: Detections, assoc: Association) -> None:
    """Tracks matched by the relation filter alone restart their motion state at the detection.

    Their prediction is known to be wrong (that is why the frame is abnormal); a Kalman update
    with such an innovation would leave the box between prediction and detection and the velocity
    corrupted. Identity, counters and appearance are kept.
    """
    if len(assoc.pairs):
        rows, det_rows = assoc.pairs[:, 0], assoc.pairs[:, 1]
        if getattr(bank, "cov_width", None):  # compact covariance rows (bitwise the dense ones)
            bank.x[rows], bank.P[rows] = model.initiate_compact(dets.boxes[det_rows])
        else:
            bank.x[rows], bank.P[rows] = model.initiate(dets.boxes[det_rows])


def _best_by_overlap(hypotheses: list[np.ndarray], track_boxes: np.ndarray, det_boxes: np.ndarray,
                     iou_limit: float) -> np.ndarray | None:
    """The warp under which most detections overlap a warped track (IoU above ``1 - iou_limit``)."""
    if not hypotheses:
        return None
    if len(hypotheses) == 1:
        return hypotheses[0]
    score = [int((iou_matrix(apply_to_boxes(A, track_boxes), det_boxes).max(axis=0, initial=0.0)
                  > 1.0 - iou_limit).sum()) for A in hypotheses]  # a handful of hypotheses
    return hypotheses[int(np.argmax(score))]
