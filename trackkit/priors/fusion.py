"""Prior/detection fusion: the classical form of PC-Track's similarity-weighted aggregation.

Seed ``/work/shared/seeds/000_cfec5edbbe82154e.txt`` §III-A1, eq. 4:
``Q_fused = alpha * Q_det + beta * sim(Q_det, Q_prior) * Q_prior``. The seed fuses decoder queries with
a learned cosine similarity; here the fused quantity is the 3D box itself and ``sim`` is a
hand-designed agreement in ``[0, 1]`` (:func:`prior_similarity`):

``sim_ij = exp(-d_ij^2 / (2 s_ij^2)) * class_ij * size_ij``

* ``d_ij``: ground-plane distance of detection ``i`` and prior ``j`` (bottom centres, the plane of
  :func:`trackkit.priors.objects.ground_axes`);
* ``s_ij^2 = sigma_j^2 + sigma_det_i^2 + (size_tol * r_j)^2``: the prior's stated std, the
  detector's std (``det_sigma + det_sigma_rel * range_i``: range errors grow with distance) and a
  tolerance proportional to the prior's half BEV diagonal ``r_j`` (a box-sized slack: a 0.5 m
  offset is large for a pedestrian, small for a car);
* ``class_ij``: 1 for equal classes, ``class_mismatch`` otherwise (POLG relabels 30% of the
  objects, seed §IV-B1, so a class disagreement weakens but does not veto a match);
* ``size_ij = exp(-sum_k |log(s_ik / s_jk)| / size_scale)`` over length, width, height.

Detections and priors are paired one-to-one by JV on ``1 - sim`` (pairs with ``sim >= gate``);
a paired detection becomes ``w_d * det + w_p * prior`` with the normalised inverse-variance
weights ``w_d ∝ alpha / sigma_det^2`` and ``w_p ∝ beta * sim / max(sigma_j, sigma_floor)^2`` (eq. 4
with the learnable scalars replaced by the two sources' stated uncertainties; yaw is averaged on
the circle after resolving the box's pi ambiguity). The detection's score is kept, plus
``score_boost * sim`` (scores stay in the detector's units).

Priors that no detection explains (best ``sim < explain``) become *candidates* when their
reliability ``rho_j = exp(-sigma_j / reliability_sigma) * exp(-age_j / reliability_age) * h_j`` is at
least ``min_reliability``. The first two factors are what the source states (its sigma in metres,
grown by propagation, and the age of the list); a size-relative sigma scale was tried and cost
Pedestrian sAMOTA on the training sequences; ``h_j = 1 - exp(-hits_j / agree_tau)`` is the *agreement
history* of the prior's source id: ``hits_j`` counts the earlier frames in which a prior with that
id was paired with a detection (:class:`AgreementHistory`; without one, ``h = 1``). A source that
sends confident false positives or random boxes (fresh ids, or ids that never agree with the
detector) therefore gets neither candidates nor fusion weight: ``h_j`` also multiplies ``beta``
in the fusion weight. Candidates get the low score ``prior_score``: in a
score-cascade tracker (LMOT3D/PC-Track, ``high_score`` 0 on PointRCNN logits) they can extend an
existing track the detector lost this frame but never start one, so the priors' false
positives are not adopted. Nothing is ever dropped: output row ``k < N`` is input detection ``k``.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.optimize import linear_sum_assignment

from ..core import Detections
from ..errors import InputError
from .objects import ObjectList, ground_axes

__all__ = [
    "SOURCE_BOTH",
    "SOURCE_DETECTION",
    "SOURCE_PRIOR",
    "AgreementHistory",
    "FusedDetections",
    "PriorFusionConfig",
    "fuse_priors",
    "prior_reliability",
    "prior_similarity",
]

SOURCE_DETECTION, SOURCE_PRIOR, SOURCE_BOTH = 0, 1, 2


@dataclass(frozen=True)
class PriorFusionConfig:
    """Settings of :func:`prior_similarity` / :func:`fuse_priors` (see the module docstring).

    Attributes:
        det_sigma, det_sigma_rel: detector position std in metres, ``det_sigma + det_sigma_rel * range``.
        size_tol: tolerance per metre of the prior's half BEV diagonal, added to the scale.
        class_mismatch: similarity factor for different classes (0: never fuse across classes).
        size_scale: size-agreement scale (sum of absolute log ratios of l, w, h).
        gate: minimum similarity of a fused pair.
        alpha, beta: eq. 4 weights of the detection and of ``sim * prior`` (before the
            inverse-variance normalisation).
        sigma_floor: smallest prior std used in the weights (a stated sigma of 0 is not trusted blindly).
        score_boost: added to a fused detection's score per unit similarity (detector units).
        explain: a prior whose best similarity to any detection is below this is "unexplained".
        candidates: emit candidates from unexplained priors.
        reliability_sigma, reliability_age, min_reliability: candidate gate (module docstring).
        agree_tau: hits of a source id for an agreement factor of ``1 - 1/e``.
        prior_score: score of a candidate (below the tracker's ``high_score``: extend, never start).
        frame: "camera" (KITTI) or "lidar".
    """

    det_sigma: float = 0.15
    det_sigma_rel: float = 0.02
    size_tol: float = 0.25
    class_mismatch: float = 0.5
    size_scale: float = 1.0
    gate: float = 0.1
    alpha: float = 1.0
    beta: float = 1.0
    sigma_floor: float = 0.05
    score_boost: float = 0.0
    explain: float = 0.05
    candidates: bool = True
    reliability_sigma: float = 1.0
    reliability_age: float = 5.0
    min_reliability: float = 0.3
    prior_score: float = -1.0
    agree_tau: float = 2.0
    frame: str = "camera"


class AgreementHistory:
    """Per source id, the number of frames a prior with that id was paired with a detection.

    Sorted id / count arrays (``np.searchsorted`` look-ups, one merge per frame); ids < 0 never
    accumulate. :meth:`factor` gives ``1 - exp(-hits / tau)`` per prior.
    """

    def __init__(self) -> None:
        self.ids = np.zeros(0, dtype=np.int64)
        self.hits = np.zeros(0, dtype=np.int64)

    def reset(self) -> None:
        self.__init__()

    def lookup(self, ids: np.ndarray) -> np.ndarray:
        ids = np.asarray(ids, dtype=np.int64)
        if len(self.ids) == 0 or len(ids) == 0:
            return np.zeros(len(ids), dtype=np.int64)
        k = np.minimum(np.searchsorted(self.ids, ids), len(self.ids) - 1)
        return np.where((self.ids[k] == ids) & (ids >= 0), self.hits[k], 0)

    def factor(self, ids: np.ndarray, tau: float) -> np.ndarray:
        return 1.0 - np.exp(-self.lookup(ids) / tau)

    def add(self, ids: np.ndarray) -> None:
        """One more hit for each (distinct, >= 0) id in ``ids``."""
        ids = np.unique(np.asarray(ids, dtype=np.int64))
        ids = ids[ids >= 0]
        if len(ids) == 0:
            return
        k = np.minimum(np.searchsorted(self.ids, ids), max(len(self.ids) - 1, 0))
        known = (self.ids[k] == ids) if len(self.ids) else np.zeros(len(ids), dtype=bool)
        self.hits[k[known]] += 1
        new = ids[~known]
        if len(new):
            all_ids = np.concatenate([self.ids, new])
            order = np.argsort(all_ids, kind="stable")
            self.ids = all_ids[order]
            self.hits = np.concatenate([self.hits, np.ones(len(new), dtype=np.int64)])[order]


@dataclass(frozen=True)
class FusedDetections:
    """Fused detections and where each row came from.

    Attributes:
        dets: the fused :class:`~trackkit.core.Detections`; rows ``0..N-1`` are the input
            detections in input order (never dropped), the remaining rows prior candidates.
            ``dets.index`` keeps the input index for detection rows and is ``-2 - j`` for a
            candidate from prior ``j`` (so ``Tracks.det_index <= -2`` means "updated from a prior").
        source: ``(K,)`` int8, :data:`SOURCE_DETECTION` 0, :data:`SOURCE_PRIOR` 1, :data:`SOURCE_BOTH` 2.
        det_row: ``(K,)`` input detection row, -1 for candidates.
        prior_index: ``(K,)`` row of the prior list, -1 when none.
        prior_ids: ``(K,)`` the source's object id of that prior (-1: none or unknown).
        similarity: ``(K,)`` similarity to the paired prior (0 when none, 1 for candidates).
        reliability: ``(K,)`` reliability of the paired prior (0 when none).
        velocities: ``(K, 2)`` the prior's ground-plane velocity (m/frame), NaN when no prior.
        agreement: ``(K,)`` agreement-history factor of the paired prior's source id (1 without a
            history, 0 when no prior).
    """

    dets: Detections
    source: np.ndarray
    det_row: np.ndarray
    prior_index: np.ndarray
    prior_ids: np.ndarray
    similarity: np.ndarray
    reliability: np.ndarray
    velocities: np.ndarray
    agreement: np.ndarray | None = None

    def __len__(self) -> int:
        return len(self.dets)

    @classmethod
    def passthrough(cls, dets: Detections) -> FusedDetections:
        """Detections without priors (every row ``source == 0``)."""
        n = len(dets)
        return cls(dets, np.zeros(n, dtype=np.int8), np.arange(n, dtype=np.int64), np.full(n, -1, dtype=np.int64),
                   np.full(n, -1, dtype=np.int64), np.zeros(n), np.zeros(n), np.full((n, 2), np.nan), np.zeros(n))


def _wrap(a: np.ndarray) -> np.ndarray:
    return (a + np.pi) % (2.0 * np.pi) - np.pi


def _det_sigma(boxes: np.ndarray, cfg: PriorFusionConfig) -> np.ndarray:
    a, b = ground_axes(cfg.frame)
    rng = np.hypot(boxes[:, a], boxes[:, b])
    return cfg.det_sigma + cfg.det_sigma_rel * rng


def prior_similarity(dets_boxes: np.ndarray, dets_classes: np.ndarray, priors: ObjectList,
                     cfg: PriorFusionConfig | None = None) -> np.ndarray:
    """``(N, M)`` similarity in ``[0, 1]`` of detections ``(N, 7)`` and priors (module docstring)."""
    cfg = cfg or PriorFusionConfig()
    d = np.asarray(dets_boxes, dtype=np.float64).reshape(-1, 7)
    dc = np.asarray(dets_classes).reshape(-1)
    n, m = len(d), len(priors)
    if n == 0 or m == 0:
        return np.zeros((n, m))
    p = priors.boxes3d
    a, b = ground_axes(cfg.frame)
    d2 = (d[:, None, a] - p[None, :, a]) ** 2 + (d[:, None, b] - p[None, :, b]) ** 2
    half_diag = 0.5 * np.hypot(p[:, 3], p[:, 4])
    s2 = (priors.sigma ** 2 + (cfg.size_tol * half_diag) ** 2)[None, :] + (_det_sigma(d, cfg) ** 2)[:, None]
    sim = np.exp(-0.5 * d2 / np.maximum(s2, 1e-12))
    if cfg.class_mismatch != 1.0:
        sim *= np.where(dc[:, None] == priors.classes[None, :], 1.0, cfg.class_mismatch)
    ld, lp = np.log(np.maximum(d[:, 3:6], 1e-6)), np.log(np.maximum(p[:, 3:6], 1e-6))
    logr = (np.abs(ld[:, None, 0] - lp[None, :, 0]) + np.abs(ld[:, None, 1] - lp[None, :, 1])
            + np.abs(ld[:, None, 2] - lp[None, :, 2]))
    sim *= np.exp(-logr / cfg.size_scale)
    return sim


def prior_reliability(priors: ObjectList, cfg: PriorFusionConfig | None = None) -> np.ndarray:
    """``(M,)`` detection-independent reliability ``exp(-sigma / reliability_sigma) * exp(-age / reliability_age)``
    (without the agreement history)."""
    cfg = cfg or PriorFusionConfig()
    r = np.exp(-priors.sigma / cfg.reliability_sigma)
    if priors.age and cfg.reliability_age > 0:
        r = r * np.exp(-abs(priors.age) / cfg.reliability_age)
    return r


def _new_detections(boxes, scores, classes, embeddings, boxes3d, index, has_2d) -> Detections:
    """Detections from arrays already checked (fusion output of validated inputs), without re-validation."""
    det = object.__new__(Detections)
    det.__dict__.update(boxes=boxes, scores=scores, classes=classes, embeddings=embeddings, boxes3d=boxes3d,
                        index=index, has_2d=has_2d)
    return det


def _assign(sim: np.ndarray, gate: float) -> tuple[np.ndarray, np.ndarray]:
    """One-to-one pairs with ``sim >= gate`` maximising the total similarity (JV; skipped when the
    admissible pairs do not conflict, the common case)."""
    ok = sim >= gate
    r, c = ok.nonzero()
    if len(r) == 0:
        return r, c
    if len(np.unique(r)) == len(r) and len(np.unique(c)) == len(c):
        return r, c
    rows, cols = np.unique(r), np.unique(c)
    sub = sim[np.ix_(rows, cols)]
    a, b = linear_sum_assignment(1.0 - sub)
    keep = sub[a, b] >= gate
    return rows[a[keep]], cols[b[keep]]


def fuse_priors(dets: Detections, priors: ObjectList | None, cfg: PriorFusionConfig | None = None,
                classes: np.ndarray | None = None, history: AgreementHistory | None = None) -> FusedDetections:
    """Fuse one frame's detections with one object list (seed 000 eq. 4; module docstring).

    ``classes`` (optional ids) restricts the candidates from unexplained priors to those classes
    (e.g. the class a per-class tracker follows); fusion with detections is not restricted.
    ``history``: the agreement history of the source (read, then updated with this frame's pairs).
    """
    cfg = cfg or PriorFusionConfig()
    if dets.boxes3d is None:
        raise InputError("fusion needs Detections.boxes3d", field="boxes3d")
    if priors is None or len(priors) == 0:
        return FusedDetections.passthrough(dets)
    if priors.frame != cfg.frame:
        raise InputError(f"priors are in frame {priors.frame!r}, fusion config in {cfg.frame!r}", field="frame")
    n, m = len(dets), len(priors)
    sim = prior_similarity(dets.boxes3d, dets.classes, priors, cfg)
    rel = prior_reliability(priors, cfg)
    agree = None if history is None else history.factor(priors.ids, cfg.agree_tau)
    if agree is not None:
        rel = rel * agree
    p_idx = np.full(n, -1, dtype=np.int64)
    boxes = dets.boxes3d
    scores = dets.scores
    simil = np.zeros(n)
    reli = np.zeros(n)
    agr = np.zeros(n)
    agree_all = np.ones(m) if agree is None else agree
    r, c = _assign(sim, cfg.gate) if n else (np.zeros(0, dtype=np.int64),) * 2
    if len(r):
        boxes = boxes.copy()
        s = sim[r, c]
        pb = priors.boxes3d[c]
        db = boxes[r]
        wd = cfg.alpha / _det_sigma(db, cfg) ** 2
        wp = cfg.beta * s / np.maximum(priors.sigma[c], cfg.sigma_floor) ** 2
        if agree is not None:
            wp = wp * agree[c]
        w = (wp / (wd + wp))[:, None]
        fused = db.copy()
        fused[:, :6] = (1.0 - w) * db[:, :6] + w * pb[:, :6]
        dyaw = _wrap(pb[:, 6] - db[:, 6])
        dyaw = np.where(np.abs(dyaw) > np.pi / 2, _wrap(dyaw - np.pi), dyaw)  # boxes are pi-symmetric
        fused[:, 6] = _wrap(db[:, 6] + w[:, 0] * dyaw)
        boxes[r] = fused
        if cfg.score_boost:
            scores = scores.copy()
            scores[r] += cfg.score_boost * s
        p_idx[r] = c
        simil[r] = s
        reli[r] = rel[c]
        agr[r] = agree_all[c]
    if history is not None and len(r):
        history.add(priors.ids[c])
    source = np.where(p_idx >= 0, SOURCE_BOTH, SOURCE_DETECTION).astype(np.int8)
    cand = np.zeros(0, dtype=np.int64)
    if cfg.candidates:
        keep = rel >= cfg.min_reliability
        if n:
            keep &= sim.max(axis=0) < cfg.explain
        keep[c] = False
        if classes is not None:
            cl = np.asarray(classes, dtype=np.int64).reshape(-1)
            keep &= (priors.classes[:, None] == cl[None, :]).any(axis=1)
        cand = keep.nonzero()[0]
    k = len(cand)
    vel = np.full((n + k, 2), np.nan)
    vel[r] = priors.velocities[c]
    all_idx = np.concatenate([p_idx, cand])
    pids = np.full(n + k, -1, dtype=np.int64)
    pids[r] = priors.ids[c]
    if k:
        vel[n:] = priors.velocities[cand]
        pids[n:] = priors.ids[cand]
        out = _new_detections(np.concatenate([dets.boxes, np.zeros((k, 4))]),
                              np.concatenate([scores, np.full(k, cfg.prior_score)]),
                              np.concatenate([dets.classes, priors.classes[cand]]),
                              None if dets.embeddings is None else np.concatenate(
                                  [dets.embeddings, np.zeros((k, dets.embeddings.shape[1]))]),
                              np.concatenate([boxes, priors.boxes3d[cand]]),
                              np.concatenate([dets.index, -2 - cand]), dets.has_2d)
        source = np.concatenate([source, np.full(k, SOURCE_PRIOR, dtype=np.int8)])
        det_row = np.concatenate([np.arange(n, dtype=np.int64), np.full(k, -1, dtype=np.int64)])
        simil = np.concatenate([simil, np.ones(k)])
        reli = np.concatenate([reli, rel[cand]])
        agr = np.concatenate([agr, agree_all[cand]])
    else:
        out = dets if boxes is dets.boxes3d and scores is dets.scores else _new_detections(
            dets.boxes, scores, dets.classes, dets.embeddings, boxes, dets.index, dets.has_2d)
        det_row = np.arange(n, dtype=np.int64)
    return FusedDetections(out, source, det_row, all_idx, pids, simil, reli, vel, agr)
