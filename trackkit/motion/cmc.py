"""Camera-motion compensation (CMC): a global image transform between adjacent frames.

Beyond UAVMOT (seed ``004_1cca9724dae8e470.txt`` §3.3 handles camera motion only by switching to
the local relation filter): estimating the global motion and warping every Kalman state before
association keeps IoU association and the velocity estimates valid through abrupt camera motion.

Every estimator returns a ``(2, 3)`` affine ``A`` that maps *previous*-frame pixel coordinates to
*current*-frame coordinates (``x_t = A[:, :2] @ x_{t-1} + A[:, 2]``); apply it to a bank of
states with the box model's ``warp(x, P, A)`` (:mod:`trackkit.motion.kalman`). Warping and the
constant-velocity prediction commute, so it may be applied before or after ``predict``.

Sources:

* frames, OpenCV ECC (``cv2.findTransformECC``, dense, accurate for moderate motion);
* frames, ORB features + RANSAC (``cv2.ORB_create``, ``cv2.estimateAffine2D``; robust to large
  motion);
* detections alone (no frames): putative correspondences from the relative relation vectors
  (:mod:`trackkit.geometry.layout`, camera-motion invariant) and appearance, then a RANSAC
  similarity fit (:func:`estimate_from_detections`).

Layering: this module imports only :mod:`trackkit.geometry` (and ``errors``), never
:mod:`trackkit.association`; the relation *association* stages live in
:mod:`trackkit.association.adaptive`.

A homography model is estimated as such and then reduced to the affine that best fits it over
the image (:func:`homography_to_affine`), since states are warped with one affine.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Literal, Protocol

import cv2
import numpy as np

from ..errors import InputError
from ..geometry.layout import box_scale, cosine_similarity, layout_similarity

__all__ = [
    "IDENTITY",
    "CMCConfig",
    "CameraMotionCompensator",
    "CorrespondenceConfig",
    "CorrespondenceSettings",
    "apply_to_boxes",
    "apply_to_points",
    "compose",
    "estimate_ecc",
    "estimate_from_detections",
    "estimate_orb",
    "fit_transform",
    "homography_to_affine",
]

Model = Literal["translation", "similarity", "affine", "homography"]

IDENTITY = np.array([[1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])


class CorrespondenceSettings(Protocol):
    """What :func:`estimate_from_detections` reads of a relation config (duck-typed, so
    :class:`trackkit.association.relation.RelationConfig` fits without motion/ importing it)."""

    radius: float | None
    radius_scale: float
    center: bool
    relation_weight: float
    min_appearance: float


@dataclass(frozen=True)
class CorrespondenceConfig:
    """Default correspondence settings: the same values as ``RelationConfig()``'s."""

    radius: float | None = None
    radius_scale: float = 8.0
    center: bool = True
    normalize: bool = True
    relation_weight: float = 0.5
    min_appearance: float = 0.5


def apply_to_points(A: np.ndarray, pts: np.ndarray) -> np.ndarray:
    """``(N, 2)`` points mapped by the affine ``A (2, 3)``."""
    pts = np.asarray(pts, dtype=np.float64).reshape(-1, 2)
    return pts @ A[:, :2].T + A[:, 2]


def apply_to_boxes(A: np.ndarray, boxes: np.ndarray) -> np.ndarray:
    """xyxy boxes moved by ``A``: centre mapped, size scaled by ``sqrt|det M|`` (as ``warp`` does)."""
    boxes = np.asarray(boxes, dtype=np.float64).reshape(-1, 4)
    c = apply_to_points(A, (boxes[:, :2] + boxes[:, 2:]) / 2.0)
    half = (boxes[:, 2:] - boxes[:, :2]) / 2.0 * np.sqrt(abs(np.linalg.det(A[:, :2])))
    return np.concatenate([c - half, c + half], axis=1)


def compose(A2: np.ndarray, A1: np.ndarray) -> np.ndarray:
    """The affine ``A2 o A1`` (first ``A1``, then ``A2``)."""
    return np.column_stack([A2[:, :2] @ A1[:, :2], A2[:, :2] @ A1[:, 2] + A2[:, 2]])


def homography_to_affine(H: np.ndarray, width: float, height: float, n: int = 8,
                         origin=(0.0, 0.0)) -> np.ndarray:
    """Least-squares affine fit of the homography ``H`` on an ``n x n`` grid over the image."""
    xs, ys = np.meshgrid(origin[0] + np.linspace(0, width, n), origin[1] + np.linspace(0, height, n))
    src = np.column_stack([xs.ravel(), ys.ravel(), np.ones(n * n)])
    dst = src @ np.asarray(H, dtype=np.float64).T
    dst = dst[:, :2] / dst[:, 2:3]
    sol, *_ = np.linalg.lstsq(src, dst, rcond=None)
    return sol.T


def fit_transform(src: np.ndarray, dst: np.ndarray, model: Model = "similarity",
                  threshold: float = 3.0, min_inliers: int = 3, max_iters: int = 2000):
    """Robust (RANSAC) fit of ``dst ~ A src``; returns ``(A (2, 3) or None, inlier mask)``.

    ``None`` when fewer than ``min_inliers`` correspondences agree. ``translation`` uses an
    exhaustive consensus over the candidate displacements (vectorized ``K x K``).
    """
    src = np.asarray(src, dtype=np.float64).reshape(-1, 2)
    dst = np.asarray(dst, dtype=np.float64).reshape(-1, 2)
    k = src.shape[0]
    none = (None, np.zeros(k, dtype=bool))
    if k < max(min_inliers, 1 if model == "translation" else 2 if model == "similarity" else 3):
        return none
    if model == "translation":
        d = dst - src
        close = np.linalg.norm(d[:, None, :] - d[None, :, :], axis=-1) <= threshold
        best = int(close.sum(axis=1).argmax())
        inl = close[best]
        A = IDENTITY.copy()
        A[:, 2] = d[inl].mean(axis=0)
    elif model in ("similarity", "affine"):
        fn = cv2.estimateAffinePartial2D if model == "similarity" else cv2.estimateAffine2D
        A, inl = fn(src.astype(np.float32), dst.astype(np.float32), method=cv2.RANSAC,
                    ransacReprojThreshold=float(threshold), maxIters=int(max_iters), confidence=0.995)
        if A is None:
            return none
        inl = inl.ravel().astype(bool)
    elif model == "homography":
        if k < 4:
            return none
        H, inl = cv2.findHomography(src.astype(np.float32), dst.astype(np.float32), cv2.RANSAC,
                                    float(threshold), maxIters=int(max_iters))
        if H is None:
            return none
        inl = inl.ravel().astype(bool)
        # best affine over the extent of the correspondences
        lo, hi = src.min(axis=0), src.max(axis=0)
        A = homography_to_affine(H, hi[0] - lo[0], hi[1] - lo[1], origin=lo)
    else:
        raise ValueError(f"unknown model {model!r}")
    if int(inl.sum()) < min_inliers:
        return none
    return np.asarray(A, dtype=np.float64), inl


def _gray(frame: np.ndarray, scale: float) -> np.ndarray:
    frame = np.asarray(frame)
    if frame.dtype != np.uint8 or frame.ndim not in (2, 3):
        raise InputError(f"expected a uint8 (H, W[, 3]) image, got {frame.dtype} {frame.shape}", field="frame")
    g = frame if frame.ndim == 2 else cv2.cvtColor(np.ascontiguousarray(frame[..., :3]), cv2.COLOR_BGR2GRAY)
    if scale != 1.0:
        g = cv2.resize(g, (max(8, round(g.shape[1] * scale)), max(8, round(g.shape[0] * scale))),
                       interpolation=cv2.INTER_AREA)
    return g


def _box_mask(shape: tuple[int, int], boxes: np.ndarray | None, scale: float) -> np.ndarray | None:
    """uint8 mask, 0 inside ``boxes`` (moving objects) and 255 elsewhere."""
    if boxes is None or len(boxes) == 0:
        return None
    h, w = shape
    b = np.round(np.asarray(boxes, dtype=np.float64).reshape(-1, 4) * scale).astype(np.int64)
    b[:, [0, 2]] = np.clip(b[:, [0, 2]], 0, w)
    b[:, [1, 3]] = np.clip(b[:, [1, 3]], 0, h)
    # 2D difference array: +1/-1 at the corners, cumulative sums give box coverage (no loop)
    diff = np.zeros((h + 1, w + 1), dtype=np.int32)
    np.add.at(diff, (b[:, 1], b[:, 0]), 1)
    np.add.at(diff, (b[:, 1], b[:, 2]), -1)
    np.add.at(diff, (b[:, 3], b[:, 0]), -1)
    np.add.at(diff, (b[:, 3], b[:, 2]), 1)
    cover = diff.cumsum(axis=0).cumsum(axis=1)[:h, :w]
    return np.where(cover > 0, 0, 255).astype(np.uint8)


def _rescale(A: np.ndarray, scale: float) -> np.ndarray:
    A = A.copy()
    A[:, 2] /= scale
    return A


def estimate_ecc(prev: np.ndarray, cur: np.ndarray, model: Model = "affine", scale: float = 0.5,
                 max_iter: int = 100, eps: float = 1e-5, mask_boxes: np.ndarray | None = None,
                 init: np.ndarray | None = None, return_cc: bool = False):
    """ECC alignment (``cv2.findTransformECC``) of ``cur`` to ``prev``; ``A`` prev -> cur, or None.

    ``scale`` downsizes both frames first (speed); ``mask_boxes`` (current-frame xyxy) are left out
    of the fit (moving objects). ``init`` is an initial prev -> cur guess (full resolution).
    With ``return_cc`` returns ``(A, cc)``: ECC's final correlation coefficient (1 = perfect
    alignment; a low value flags a failed alignment, e.g. a jump too large for ECC).
    """
    A, cc = _ecc(prev, cur, model, scale, max_iter, eps, mask_boxes, init)
    return (A, cc) if return_cc else A


def _ecc(prev, cur, model, scale, max_iter, eps, mask_boxes, init):
    g0, g1 = _gray(prev, scale), _gray(cur, scale)
    motion = {"translation": cv2.MOTION_TRANSLATION, "similarity": cv2.MOTION_EUCLIDEAN,
              "affine": cv2.MOTION_AFFINE, "homography": cv2.MOTION_HOMOGRAPHY}[model]
    if model == "homography":
        W = np.eye(3, dtype=np.float32)
        if init is not None:
            W[:2] = init
            W[:2, 2] *= scale
    else:
        W = (IDENTITY if init is None else np.asarray(init, dtype=np.float64)).astype(np.float32).copy()
        W[:, 2] *= scale
    mask = _box_mask(g1.shape, mask_boxes, scale)
    criteria = (cv2.TERM_CRITERIA_EPS | cv2.TERM_CRITERIA_COUNT, int(max_iter), float(eps))
    try:
        # template = prev, input = cur: prev(x) ~ cur(W x), so W maps prev -> cur
        cc, W = cv2.findTransformECC(g0, g1, W, motion, criteria, mask, 5)
    except cv2.error:
        return None, 0.0
    if model == "homography":
        S = np.diag([scale, scale, 1.0])
        Hf = np.linalg.inv(S) @ W.astype(np.float64) @ S
        return homography_to_affine(Hf, prev.shape[1], prev.shape[0]), float(cc)
    return _rescale(W.astype(np.float64), scale), float(cc)


def estimate_orb(prev: np.ndarray, cur: np.ndarray, model: Model = "affine", scale: float = 0.5,
                 n_features: int = 1000, ratio: float = 0.8, threshold: float = 3.0,
                 mask_boxes_prev: np.ndarray | None = None,
                 mask_boxes_cur: np.ndarray | None = None) -> np.ndarray | None:
    """ORB keypoints + ratio-test matches + RANSAC fit; ``A`` prev -> cur, or None."""
    g0, g1 = _gray(prev, scale), _gray(cur, scale)
    orb = cv2.ORB_create(nfeatures=int(n_features))
    k0, d0 = orb.detectAndCompute(g0, _box_mask(g0.shape, mask_boxes_prev, scale))
    k1, d1 = orb.detectAndCompute(g1, _box_mask(g1.shape, mask_boxes_cur, scale))
    if d0 is None or d1 is None or len(k0) < 4 or len(k1) < 4:
        return None
    knn = cv2.BFMatcher(cv2.NORM_HAMMING).knnMatch(d0, d1, k=2)
    good = [m[0] for m in knn if len(m) == 2 and m[0].distance < ratio * m[1].distance]
    if len(good) < 4:
        return None
    p0 = np.array([k0[m.queryIdx].pt for m in good], dtype=np.float64) / scale
    p1 = np.array([k1[m.trainIdx].pt for m in good], dtype=np.float64) / scale
    A, _ = fit_transform(p0, p1, model, threshold=threshold / scale, min_inliers=6)
    return A


def estimate_from_detections(prev_boxes: np.ndarray, cur_boxes: np.ndarray,
                             prev_embeddings: np.ndarray | None = None,
                             cur_embeddings: np.ndarray | None = None,
                             model: Model = "similarity", top_k: int = 5, threshold_scale: float = 0.5,
                             min_inliers: int = 4, relation: CorrespondenceSettings | None = None,
                             prev_neighbours: np.ndarray | None = None):
    """Global motion from two detection sets alone (no frames); ``(A or None, pairs (K, 2))``.

    Each current box proposes its ``top_k`` most similar previous boxes by the fused relation /
    appearance similarity (relation vectors of :mod:`trackkit.geometry.layout`, invariant to the
    camera motion we are estimating; ``relation`` gives radius, centring and the fusion weights,
    default :class:`CorrespondenceConfig`), restricted to a plausible size ratio; a RANSAC similarity (or ``model``)
    fit with threshold ``threshold_scale * median box size`` keeps the consistent ones. The
    returned ``pairs`` are (cur, prev) inlier correspondences, one per current box at most.
    """
    relation = relation or CorrespondenceConfig()
    prev_boxes = np.asarray(prev_boxes, dtype=np.float64).reshape(-1, 4)
    cur_boxes = np.asarray(cur_boxes, dtype=np.float64).reshape(-1, 4)
    m, n = cur_boxes.shape[0], prev_boxes.shape[0]
    empty = np.zeros((0, 2), dtype=np.int64)
    if m < 2 or n < 2:
        return None, empty
    sim = layout_similarity(cur_boxes, prev_boxes, relation.radius, relation.radius_scale, relation.center,
                            prev_neighbours, getattr(relation, "normalize", True))
    if prev_embeddings is not None and cur_embeddings is not None:
        app = cosine_similarity(cur_embeddings, prev_embeddings)
        sim = relation.relation_weight * sim + (1.0 - relation.relation_weight) * app
        sim[app < relation.min_appearance] = -np.inf
    s_cur, s_prev = box_scale(cur_boxes), box_scale(prev_boxes)
    ratio = s_cur[:, None] / np.maximum(s_prev[None, :], 1e-9)
    sim[(ratio > 3.0) | (ratio < 1.0 / 3.0)] = -np.inf
    k = min(top_k, n)
    cand = np.argpartition(-sim, k - 1, axis=1)[:, :k]  # (m, k) relation/appearance candidates
    # plus the k spatially nearest previous boxes (right whenever the motion is small)
    cc = (cur_boxes[:, :2] + cur_boxes[:, 2:]) / 2.0
    pc = (prev_boxes[:, :2] + prev_boxes[:, 2:]) / 2.0
    dist = ((cc[:, None, :] - pc[None, :, :]) ** 2).sum(-1)
    near = np.argpartition(dist, k - 1, axis=1)[:, :k]
    cand = np.concatenate([cand, near], axis=1)
    rows = np.repeat(np.arange(m), cand.shape[1])
    cols = cand.ravel()
    keep = np.isfinite(sim[rows, cols])
    rows, cols = rows[keep], cols[keep]
    src = (prev_boxes[cols, :2] + prev_boxes[cols, 2:]) / 2.0
    dst = (cur_boxes[rows, :2] + cur_boxes[rows, 2:]) / 2.0
    thr = max(threshold_scale * float(np.median(s_cur)), 1.0)
    if model == "similarity":
        A, inl = _grouped_ransac_similarity(src, dst, rows, thr, min_inliers)
    else:
        A, inl = fit_transform(src, dst, model, threshold=thr, min_inliers=min_inliers)
    if A is None:
        return None, empty
    # one correspondence per current box: the inlier closest to the fitted motion
    err = np.linalg.norm(apply_to_points(A, src) - dst, axis=1)
    err[~inl] = np.inf
    order = np.lexsort((err, rows))
    r_s, c_s, e_s = rows[order], cols[order], err[order]
    first = np.ones(len(r_s), dtype=bool)
    first[1:] = r_s[1:] != r_s[:-1]
    sel = first & np.isfinite(e_s)
    pairs = np.column_stack([r_s[sel], c_s[sel]]).astype(np.int64)
    return A, pairs


def _grouped_ransac_similarity(src: np.ndarray, dst: np.ndarray, group: np.ndarray, threshold: float,
                               min_inliers: int, n_hypotheses: int = 768, scale_range=(0.4, 2.5)):
    """2-point RANSAC for a similarity where each *group* (one current box with its several
    candidate partners) counts at most once as an inlier, so a degenerate transform that maps many
    candidates onto one box cannot win. All hypotheses are scored at once (``H x K``)."""
    k = src.shape[0]
    if k < 2:
        return None, np.zeros(k, dtype=bool)
    rng = np.random.default_rng(0)  # deterministic: same input, same estimate
    i = rng.integers(0, k, n_hypotheses)
    j = rng.integers(0, k, n_hypotheses)
    z, w = src[:, 0] + 1j * src[:, 1], dst[:, 0] + 1j * dst[:, 1]
    ok = (group[i] != group[j]) & (np.abs(z[i] - z[j]) > threshold)
    i, j = i[ok], j[ok]
    if i.size == 0:
        return None, np.zeros(k, dtype=bool)
    a = (w[i] - w[j]) / (z[i] - z[j])  # w = a z + b
    b = w[i] - a * z[i]
    good = (np.abs(a) > scale_range[0]) & (np.abs(a) < scale_range[1])
    a, b = a[good], b[good]
    if a.size == 0:
        return None, np.zeros(k, dtype=bool)
    inl = np.abs(a[:, None] * z[None, :] + b[:, None] - w[None, :]) <= threshold  # (H, K)
    n_groups = int(group.max()) + 1
    hit = np.zeros((a.size, n_groups), dtype=bool)
    hh, kk = np.nonzero(inl)
    hit[hh, group[kk]] = True
    score = hit.sum(axis=1)
    best = int(score.argmax())
    if score[best] < min_inliers:
        return None, np.zeros(k, dtype=bool)
    mask = inl[best]
    # least-squares similarity on the inliers (complex linear regression w = a z + b)
    zi, wi = z[mask], w[mask]
    zc, wc = zi - zi.mean(), wi - wi.mean()
    a_ls = (np.conj(zc) @ wc) / max(float(np.real(np.conj(zc) @ zc)), 1e-12)
    b_ls = wi.mean() - a_ls * zi.mean()
    A = np.array([[a_ls.real, -a_ls.imag, b_ls.real], [a_ls.imag, a_ls.real, b_ls.imag]])
    mask = np.abs(a_ls * z + b_ls - w) <= threshold
    return A, mask


@dataclass(frozen=True)
class CMCConfig:
    """Camera-motion compensation settings.

    ``method``: ``"ecc"`` / ``"orb"`` use frames (fall back to detections when a call has no
    frame), ``"detections"`` never looks at frames. ``scale`` downsizes frames for speed.
    ``max_translation`` (fraction of the image diagonal) rejects implausible frame estimates.
    ECC results with a correlation below ``ecc_retry_cc`` are retried from an ORB initial guess;
    below ``ecc_min_cc`` the frame estimate is dropped (the detection-based estimate is used).
    """

    method: Literal["ecc", "orb", "detections"] = "ecc"
    model: Model = "affine"
    scale: float = 0.5
    ecc_iterations: int = 100
    orb_features: int = 1000
    mask_objects: bool = True
    detection_model: Model = "similarity"
    detection_top_k: int = 5
    ecc_retry_cc: float = 0.9
    ecc_min_cc: float = 0.6
    max_translation: float = 0.5


class CameraMotionCompensator:
    """Stateful estimator: call :meth:`estimate` once per frame, get ``A`` prev -> current.

    With frames it remembers the previous frame (and its detection boxes for masking); without
    a frame it matches ``prev_boxes`` (typically the trackers' predicted boxes) to ``cur_boxes``.
    The identity is returned for the first frame or whenever no estimate is trustworthy.
    """

    def __init__(self, config: CMCConfig = CMCConfig()) -> None:
        self.config = config
        self.reset()

    def reset(self) -> None:
        self._prev_frame: np.ndarray | None = None
        self._prev_boxes: np.ndarray | None = None
        self.last: np.ndarray = IDENTITY.copy()
        self.last_source: str = "none"

    def estimate(self, frame: np.ndarray | None = None, cur_boxes: np.ndarray | None = None,
                 prev_boxes: np.ndarray | None = None, cur_embeddings: np.ndarray | None = None,
                 prev_embeddings: np.ndarray | None = None,
                 prev_neighbours: np.ndarray | None = None) -> np.ndarray:
        cfg = self.config
        A = None
        source = "none"
        if frame is not None and cfg.method in ("ecc", "orb"):
            if self._prev_frame is not None and self._prev_frame.shape == frame.shape:
                mask = cur_boxes if cfg.mask_objects else None
                if cfg.method == "ecc":
                    A, cc = estimate_ecc(self._prev_frame, frame, cfg.model, cfg.scale, cfg.ecc_iterations,
                                         mask_boxes=mask, return_cc=True)
                    if A is None or cc < cfg.ecc_retry_cc or not self._plausible(A, frame.shape):
                        # ECC fails on large motion: retry from an ORB initial guess, keep the better
                        A0 = estimate_orb(self._prev_frame, frame, "similarity", cfg.scale,
                                          cfg.orb_features, mask_boxes_prev=self._prev_boxes,
                                          mask_boxes_cur=mask)
                        if A0 is not None:
                            A1, cc1 = estimate_ecc(self._prev_frame, frame, cfg.model, cfg.scale,
                                                   cfg.ecc_iterations, mask_boxes=mask, init=A0,
                                                   return_cc=True)
                            A, cc = (A1, cc1) if A1 is not None and cc1 > cc else (A, cc)
                    if cc < cfg.ecc_min_cc:
                        A = None  # no trustworthy frame estimate: the detections decide below
                else:
                    A = estimate_orb(self._prev_frame, frame, cfg.model, cfg.scale, cfg.orb_features,
                                     mask_boxes_prev=self._prev_boxes if cfg.mask_objects else None,
                                     mask_boxes_cur=mask)
                source = cfg.method
                if A is not None and not self._plausible(A, frame.shape):
                    A = None
            self._prev_frame = np.ascontiguousarray(frame)
            self._prev_boxes = None if cur_boxes is None else np.asarray(cur_boxes, dtype=np.float64)
        if A is None and prev_boxes is not None and cur_boxes is not None:
            A, _ = estimate_from_detections(prev_boxes, cur_boxes, prev_embeddings, cur_embeddings,
                                            cfg.detection_model, cfg.detection_top_k,
                                            prev_neighbours=prev_neighbours)
            source = "detections"
        if A is None:
            A, source = IDENTITY.copy(), "none"
        self.last, self.last_source = A, source
        return A

    def _plausible(self, A: np.ndarray, shape) -> bool:
        diag = float(np.hypot(shape[0], shape[1]))
        s = np.sqrt(abs(np.linalg.det(A[:, :2])))
        return bool(np.isfinite(A).all() and 0.5 < s < 2.0
                    and np.linalg.norm(A[:, 2]) < self.config.max_translation * diag * max(1.0, s))
