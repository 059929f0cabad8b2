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

*Calibration* (``calibrate``, with a history): the source's ``kappa`` is the decayed mean of the
paired priors' normalised residuals ``d^2 / (2 (sigma_det^2 + max(sigma_j, sigma_floor)^2))`` (1 for
a source whose stated sigma is right), with ``calib_prior`` pseudo-pairs at 1. When ``kappa > 1``
(the source under-states its error) the prior variance in the fusion weight is multiplied by
``kappa`` and the candidate reliability uses ``sqrt(kappa) * sigma``. On the KITTI training runs
``kappa`` stayed below 1 (the detector sigmas are conservative and the gate truncates large
residuals), so it has not changed a result there; it guards against sources that lie about sigma.

Speed: the similarity is computed densely only for the centre distance and the scale; class and
size agreement only for the pairs that pass the pre-gate ``d^2 <= -2 ln(min(gate, explain)) s^2``
(every other factor is <= 1, so no pair outside it can reach either threshold: outputs equal the
dense computation's). JV runs on the exact dense block of the conflicting rows and columns; without
conflicts (the common case) the chosen pairs' similarity and distance are the pre-gated ones, not
recomputed. At KITTI sizes (a handful of boxes) the cost is NumPy's fixed cost per call, so the hot
path avoids reductions (``any``/``min``/``max``: ``np.count_nonzero`` instead), ``np.full`` and 2D fancy
indexing; every such replacement is exact (the PC-Track outputs are bit-identical).
"""
from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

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
        fuse_stale: move detections towards priors measured before this frame (``age > 0``: delayed
            lists propagated by their velocities). True (default); False pairs a stale prior (its id,
            velocity and agreement still inform the association) without fusion weight. Off cost
            12 sAMOTA on weak-detector Car at delay 2 (the propagated list is still far better than
            a weak depth estimate), so it stays on.
        calibrate: scale the priors' stated variance by the source's calibration ``kappa``
            (module docstring; needs a history).
        calib_prior, calib_decay, calib_clip: pseudo-pairs at ``kappa = 1``, per-frame decay of
            the residual sums, and the largest normalised residual one pair contributes.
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
    calibrate: bool = True
    fuse_stale: bool = True
    calib_prior: float = 5.0
    calib_decay: float = 0.95
    calib_clip: float = 50.0
    frame: str = "camera"


class AgreementHistory:
    """Per source id, the number of frames a prior with that id was paired with a detection.

    Ids ``0 <= id < DENSE_MAX`` (sources number their objects densely: track ids, POLG's fresh
    false-positive ids) are counted in a dense array (one fancy-index per frame); larger ids in
    sorted id / count arrays (``np.searchsorted`` look-ups, one merge per frame); ids < 0 never
    accumulate. :meth:`factor` gives ``1 - exp(-hits / tau)`` per prior.
    """

    DENSE_MAX = 1 << 20

    def __init__(self) -> None:
        self._dense = np.zeros(0, dtype=np.int64)
        self._ids = np.zeros(0, dtype=np.int64)
        self._hits = np.zeros(0, dtype=np.int64)
        self.res_sum = 0.0  # decayed sum of the normalised residuals of paired priors
        self.res_n = 0.0  # decayed number of pairs

    def calibration(self, prior_pairs: float) -> float:
        """``kappa``: observed / stated variance of the source's paired priors, ``(n0 + S) / (n0 + N)``
        (1 without evidence; ``n0 = prior_pairs`` pseudo-pairs at 1)."""
        return (prior_pairs + self.res_sum) / (prior_pairs + self.res_n)

    def add_residuals(self, e: np.ndarray, decay: float) -> None:
        """Decay the residual sums by ``decay`` (one frame) and add this frame's normalised residuals."""
        self.res_sum = decay * self.res_sum + float(np.add.reduce(e))  # np.sum's value without its wrapper
        self.res_n = decay * self.res_n + len(e)

    def reset(self) -> None:
        self.__init__()

    @property
    def ids(self) -> np.ndarray:
        """Sorted ids with at least one hit."""
        dense = self._dense.nonzero()[0].astype(np.int64)
        return np.concatenate([dense, self._ids]) if len(self._ids) else dense

    @property
    def hits(self) -> np.ndarray:
        """Hits of :attr:`ids`."""
        dense = self._dense[self._dense > 0]
        return np.concatenate([dense, self._hits]) if len(self._hits) else dense

    def lookup(self, ids: np.ndarray) -> np.ndarray:
        ids = np.asarray(ids, dtype=np.int64)
        nd = len(self._dense)
        if len(ids) == 0 or (nd == 0 and len(self._ids) == 0):
            return np.zeros(len(ids), dtype=np.int64)
        inside = ids.astype(np.uint64) < nd  # 0 <= id < nd (negative ids wrap to large unsigned values)
        if np.count_nonzero(inside) == len(ids):  # the usual case: every id in the dense range
            out = self._dense[ids]
        else:
            out = np.where(inside, self._dense[np.where(inside, ids, 0)], 0) if nd else np.zeros(len(ids), dtype=np.int64)
        if len(self._ids):
            k = np.minimum(np.searchsorted(self._ids, ids), len(self._ids) - 1)
            out = np.where(self._ids[k] == ids, self._hits[k], out)
        return out

    def factor(self, ids: np.ndarray, tau: float) -> np.ndarray:
        return 1.0 - np.exp(-self.lookup(ids) / tau)

    def add(self, ids: np.ndarray) -> None:
        """One more hit for each (distinct, >= 0) id in ``ids``."""
        ids = np.asarray(ids, dtype=np.int64)
        if len(ids) == 0:
            return
        if np.count_nonzero(ids.astype(np.uint64) < min(len(self._dense), self.DENSE_MAX)) == len(ids):  # no growth
            self._dense[ids] += 1  # buffered: a repeated id counts once
            return
        lo, hi = ids.min(), ids.max()
        if lo >= 0 and hi < self.DENSE_MAX:
            if hi >= len(self._dense):
                grown = np.zeros(max(int(hi) + 1, 2 * len(self._dense)), dtype=np.int64)
                grown[:len(self._dense)] = self._dense
                self._dense = grown
            self._dense[ids] += 1  # buffered: a repeated id counts once
            return
        ids = ids[ids >= 0]
        small = ids < self.DENSE_MAX
        if small.any():
            self.add(ids[small])
        self._add_sorted(np.unique(ids[~small]))

    def _add_sorted(self, ids: np.ndarray) -> None:
        if len(ids) == 0:
            return
        k = np.minimum(np.searchsorted(self._ids, ids), max(len(self._ids) - 1, 0))
        known = (self._ids[k] == ids) if len(self._ids) else np.zeros(len(ids), dtype=bool)
        self._hits[k[known]] += 1
        new = ids[~known]
        if len(new):
            all_ids = np.concatenate([self._ids, new])
            order = np.argsort(all_ids, kind="stable")
            self._ids = all_ids[order]
            self._hits = np.concatenate([self._hits, np.ones(len(new), dtype=np.int64)])[order]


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


def _scales(d: np.ndarray, p: np.ndarray, psigma: np.ndarray, cfg: PriorFusionConfig) -> tuple[np.ndarray, np.ndarray]:
    """Per-detection (sigma_det^2) and per-prior (sigma^2 + (size_tol * r)^2) terms of ``s^2``."""
    half_diag = 0.5 * np.hypot(p[:, 3], p[:, 4])
    return _det_sigma(d, cfg) ** 2, psigma ** 2 + (cfg.size_tol * half_diag) ** 2


def _pair_sim(d2: np.ndarray, s2: np.ndarray, dcls: np.ndarray, pcls: np.ndarray, dsize: np.ndarray,
              psize: np.ndarray, cfg: PriorFusionConfig) -> np.ndarray:
    """Similarity of pairs (elementwise over broadcast operands; sizes ``(..., 3)``), module docstring."""
    sim = np.exp(-0.5 * d2 / np.maximum(s2, 1e-12))
    if cfg.class_mismatch != 1.0:
        sim *= np.where(dcls == pcls, 1.0, cfg.class_mismatch)
    x = np.abs(np.log(np.maximum(dsize, 1e-6)) - np.log(np.maximum(psize, 1e-6)))
    logr = x[..., 0] + x[..., 1] + x[..., 2]  # explicit left-to-right sum (a reduction may associate differently)
    sim *= np.exp(-logr / cfg.size_scale)
    return sim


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
    sd, sp = _scales(d, p, priors.sigma, cfg)
    return _pair_sim(d2, sp[None, :] + sd[:, None], dc[:, None], priors.classes[None, :], d[:, None, 3:6],
                     p[None, :, 3:6], cfg)


def _gated_similarity(d: np.ndarray, dc: np.ndarray, priors: ObjectList, cfg: PriorFusionConfig, floor: float):
    """The pairs whose similarity can reach ``floor`` and their exact similarity.

    Pre-gate: every factor of ``sim`` but the Gaussian is <= 1, so ``sim >= floor`` needs
    ``d^2 <= -2 ln(floor) s^2`` (one dense distance test, with a margin against rounding); class and
    size agreement are computed for the gated pairs only. Returns ``(rows, cols, sim, d2, s2, sigma_det^2,
    d2 of the gated pairs)`` (``d2``/``s2`` dense, for the JV block).
    """
    p = priors.boxes3d
    a, b = ground_axes(cfg.frame)
    dx = d[:, a, None] - p[:, a]
    dz = d[:, b, None] - p[:, b]
    d2 = dx * dx + dz * dz
    sd, sp = _scales(d, p, priors.sigma, cfg)
    s2 = sd[:, None] + sp
    # flat indices (row-major, as nonzero) and 1D takes: cheaper than 2D fancy indexing at these sizes
    k = (d2 <= _gate_factor(floor) * np.maximum(s2, 1e-12)).ravel().nonzero()[0] if floor > 0 else np.arange(d2.size)
    r = k // d2.shape[1]
    c = k - r * d2.shape[1]
    d2k = d2.take(k)
    sim = _pair_sim(d2k, s2.take(k), dc[r], priors.classes[c], d[r, 3:6], p[c, 3:6], cfg)
    return r, c, sim, d2, s2, sd, d2k


@lru_cache(maxsize=32)
def _gate_factor(floor: float) -> float:
    """``-2 ln(floor)`` with the pre-gate's rounding margin (cached: one value per config)."""
    return -2.0 * np.log(floor) * (1.0 + 1e-9)


def prior_reliability(priors: ObjectList, cfg: PriorFusionConfig | None = None, kappa: float = 1.0) -> np.ndarray:
    """``(M,)`` detection-independent reliability ``exp(-sqrt(kappa) sigma / reliability_sigma) *
    exp(-age / reliability_age)`` (without the agreement history; ``kappa``: the source's calibration)."""
    cfg = cfg or PriorFusionConfig()
    r = np.exp(-(priors.sigma if kappa == 1.0 else np.sqrt(kappa) * priors.sigma) / cfg.reliability_sigma)
    if priors.age and cfg.reliability_age > 0:
        r = r * np.exp(-abs(priors.age) / cfg.reliability_age)
    return r


def _filled(shape, value, dtype) -> np.ndarray:
    """``np.full`` without its Python-level overhead (a measurable cost per call at these sizes)."""
    a = np.empty(shape, dtype=dtype)
    a.fill(value)
    return a


def _new_detections(boxes, scores, classes, embeddings, boxes3d, index, has_2d) -> Detections:
    """Detections from arrays already checked (fusion output of validated inputs), without re-validation."""
    det = object.__new__(Detections)
    det.__dict__.update(boxes=boxes, scores=scores, classes=classes, embeddings=embeddings, boxes3d=boxes3d,
                        index=index, has_2d=has_2d)
    return det


def _assign(r: np.ndarray, c: np.ndarray, s: np.ndarray, gate: float, block
            ) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
    """One-to-one pairs with ``sim >= gate`` maximising the total similarity (JV on the dense block of the
    rows and columns of the admissible pairs, ``block(rows, cols)``; skipped when the admissible pairs
    do not conflict, the common case). Returns ``(rows, cols, sel)``: ``sel`` the mask of the chosen
    pairs among the inputs when no JV ran, else None (the caller recomputes their similarity)."""
    ok = s >= gate
    r, c = r[ok], c[ok]
    if len(r) < 2:
        return r, c, ok
    if np.count_nonzero(np.bincount(r)) == len(r) and np.count_nonzero(np.bincount(c)) == len(c):  # all distinct
        return r, c, ok
    rows, cols = np.unique(r), np.unique(c)
    sub = block(rows, cols)
    a, b = linear_sum_assignment(1.0 - sub)
    keep = sub[a, b] >= gate
    return rows[a[keep]], cols[b[keep]], None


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
    d, dc = dets.boxes3d, dets.classes
    floor = min(cfg.gate, cfg.explain) if cfg.candidates else cfg.gate
    e = np.zeros(0, dtype=np.int64)
    if n:
        gr, gc, gs, d2, s2, sdet2, gd2 = _gated_similarity(d, dc, priors, cfg, floor)
    else:
        gr, gc, gs = e, e, np.zeros(0)
    p = priors.boxes3d

    def block(rows, cols):  # exact dense similarity of a block (JV on conflicting pairs)
        ix = np.ix_(rows, cols)
        return _pair_sim(d2[ix], s2[ix], dc[rows][:, None], priors.classes[cols][None, :], d[rows][:, None, 3:6],
                         p[cols][None, :, 3:6], cfg)

    kappa = max(1.0, history.calibration(cfg.calib_prior)) if history is not None and cfg.calibrate else 1.0
    rel = prior_reliability(priors, cfg, kappa)
    agree = None if history is None else history.factor(priors.ids, cfg.agree_tau)
    if agree is not None:
        rel = rel * agree
    p_idx = _filled(n, -1, np.int64)
    boxes = d
    scores = dets.scores
    simil = np.zeros(n)
    reli = np.zeros(n)
    agr = np.zeros(n)
    agree_all = np.ones(m) if agree is None else agree
    r, c, sel = _assign(gr, gc, gs, cfg.gate, block) if len(gr) else (e, e, None)
    if len(r):
        boxes = boxes.copy()
        if sel is None:  # JV ran: the exact similarity of the chosen pairs
            s = _pair_sim(d2[r, c], s2[r, c], dc[r], priors.classes[c], d[r, 3:6], p[c, 3:6], cfg)
            d2rc = d2[r, c]
        else:  # no conflicts: the chosen pairs are gated pairs, their similarity is already known
            s, d2rc = gs[sel], gd2[sel]
        pb = p[c]
        db = boxes[r]
        wd = cfg.alpha / sdet2[r]
        var_p = np.maximum(priors.sigma[c], cfg.sigma_floor) ** 2
        wp = cfg.beta * s / (var_p * kappa) if kappa != 1.0 else cfg.beta * s / var_p
        if priors.age and not cfg.fuse_stale:
            wp = wp * 0.0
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
        if cfg.calibrate:
            history.add_residuals(np.minimum(d2rc / (2.0 * (sdet2[r] + var_p)), cfg.calib_clip), cfg.calib_decay)
    elif history is not None and cfg.calibrate:
        history.add_residuals(np.zeros(0), cfg.calib_decay)
    source = np.zeros(n, dtype=np.int8)  # SOURCE_DETECTION
    source[r] = SOURCE_BOTH
    cand = np.zeros(0, dtype=np.int64)
    if cfg.candidates:
        keep = rel >= cfg.min_reliability
        keep[gc[gs >= cfg.explain]] = False  # explained: some detection has sim >= explain
        keep[c] = False
        cand = keep.nonzero()[0]
        if classes is not None and len(cand):  # the class filter on the (few) candidates only
            cl = np.asarray(classes, dtype=np.int64).reshape(-1)
            cand = cand[(priors.classes[cand][:, None] == cl[None, :]).any(axis=1)]
    k = len(cand)
    vel = _filled((n + k, 2), np.nan, np.float64)
    vel[r] = priors.velocities[c]
    all_idx = np.concatenate([p_idx, cand])
    pids = _filled(n + k, -1, np.int64)
    pids[r] = priors.ids[c]
    if k:
        vel[n:] = priors.velocities[cand]
        pids[n:] = priors.ids[cand]
        out = _new_detections(np.concatenate([dets.boxes, np.zeros((k, 4))]),
                              np.concatenate([scores, _filled(k, cfg.prior_score, np.float64)]),
                              np.concatenate([dets.classes, priors.classes[cand]]),
                              None if dets.embeddings is None else np.concatenate(
                                  [dets.embeddings, np.zeros((k, dets.embeddings.shape[1]))]),
                              np.concatenate([boxes, priors.boxes3d[cand]]),
                              np.concatenate([dets.index, -2 - cand]), dets.has_2d)
        source = np.concatenate([source, _filled(k, SOURCE_PRIOR, np.int8)])
        det_row = np.concatenate([np.arange(n, dtype=np.int64), _filled(k, -1, np.int64)])
        simil = np.concatenate([simil, np.ones(k)])
        reli = np.concatenate([reli, rel[cand]])
        agr = np.concatenate([agr, agree_all[cand]])
    else:
        out = dets if boxes is dets.boxes3d and scores is dets.scores else _new_detections(
            dets.boxes, scores, dets.classes, dets.embeddings, boxes, dets.index, dets.has_2d)
        det_row = np.arange(n, dtype=np.int64)
    return FusedDetections(out, source, det_row, all_idx, pids, simil, reli, vel, agr)
