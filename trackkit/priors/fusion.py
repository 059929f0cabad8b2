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
``score_boost * sim`` (scores stay in the detector's units), plus — with ``score_evidence`` set to the
detector's score space — the prior's evidence ``sim * max(0, logit(rho_j))`` in log-odds: a detection
that a reliable source confirms is more likely real than one the detector alone reports, and scores
are what a score-ordered evaluation (AB3DMOT's sAMOTA recall sweep) ranks tracks by.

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
path avoids reductions (``any``/``min``/``max``: ``np.count_nonzero`` or a Python set of a few ints
instead), ``np.full`` and 2D fancy indexing, and runs field-major: the detections are transposed once,
the priors' fields (box, velocity, variance, reliability) are rows of the per-list table
(:func:`prior_table`, a whole stream at once by :func:`stream_tables`), so every operand is a contiguous
row (an operation on a strided column view costs several times one on a contiguous row) and the chosen
pairs' prior fields are one gather. A dense similarity of every pair was measured slower (it
evaluates ``exp`` / ``log`` on N x M elements). Every replacement is exact: the per-element operations
are those of the row-major formulas (``tests/test_priors_fast_paths.py``; PC-Track's KITTI outputs are
bit-identical).
"""
from __future__ import annotations

from dataclasses import dataclass, fields
from functools import lru_cache

import numpy as np
from scipy.optimize import linear_sum_assignment

from ..core import Detections
from ..errors import InputError
from .objects import FRAMES, ObjectList, ground_axes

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
    "prior_table",
    "stream_tables",
]

SOURCE_DETECTION, SOURCE_PRIOR, SOURCE_BOTH = 0, 1, 2


@dataclass(frozen=True)
class PriorFusionConfig:
    """Settings of :func:`prior_similarity` / :func:`fuse_priors` (see the module docstring).

    Attributes:
        det_sigma, det_sigma_rel: detector position std in metres, ``det_sigma + det_sigma_rel * range``
            (along the viewing ray when ``det_sigma_lateral`` is set).
        det_sigma_lateral: detector position std perpendicular to the viewing ray (metres), for detectors
            whose error is mostly depth (a camera). None (default): ``det_sigma + det_sigma_rel * range`` in
            every direction. When set, a fused pair's ground-plane position takes the inverse-variance
            weight of each direction of the ray frame (``w`` along the ray, ``w_p / (alpha /
            det_sigma_lateral^2 + w_p)`` across it, :func:`_fuse_boxes`); the other fields, the similarity
            and the calibration keep the along-ray variance.
        size_tol: tolerance per metre of the prior's half BEV diagonal, added to the scale.
        class_mismatch: similarity factor for different classes (0: never fuse across classes).
        size_scale: size-agreement scale (sum of absolute log ratios of l, w, h).
        gate: minimum similarity of a fused pair.
        alpha, beta: eq. 4 weights of the detection and of ``sim * prior`` (before the
            inverse-variance normalisation).
        sigma_floor: smallest prior std used in the weights (a stated sigma of 0 is not trusted blindly).
        score_boost: added to a fused detection's score per unit similarity (detector units).
        score_evidence: ``"none"``, ``"logit"`` or ``"probability"`` — the space of the detector's
            scores; unless ``"none"``, a detection paired with a prior of reliability ``rho`` adds the
            prior's evidence ``sim * max(0, logit(rho))`` to its log-odds (:func:`_with_evidence`), so
            the tracker's track scores (and an evaluator's score-ordered recall sweep) rank objects
            that a reliable source confirms above those only the detector reports.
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
    det_sigma_lateral: float | None = None
    size_tol: float = 0.25
    class_mismatch: float = 0.5
    size_scale: float = 1.0
    gate: float = 0.1
    alpha: float = 1.0
    beta: float = 1.0
    sigma_floor: float = 0.05
    score_boost: float = 0.0
    score_evidence: str = "none"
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

    def __post_init__(self) -> None:
        for f in fields(self):  # the type of the default: numbers are numbers, switches are bools
            v, default = getattr(self, f.name), f.default
            if isinstance(default, bool) and not isinstance(v, (bool, np.bool_)):
                raise InputError(f"must be true or false, got {v!r}", field=f.name)
            if isinstance(default, float) and (isinstance(v, bool) or not isinstance(v, (int, float, np.number))):
                raise InputError(f"must be a number, got {v!r}", field=f.name)
        for name in ("gate", "explain", "min_reliability", "class_mismatch", "calib_decay"):
            if not 0.0 <= getattr(self, name) <= 1.0:
                raise InputError(f"must be in [0, 1], got {getattr(self, name)}", field=name)
        for name in ("det_sigma", "det_sigma_rel", "size_tol", "beta", "reliability_age"):
            if not getattr(self, name) >= 0.0:
                raise InputError(f"must be >= 0, got {getattr(self, name)}", field=name)
        # > 0: sigma_floor divides the prior's weight (a stated sigma of 0), calib_prior the calibration's 0 / 0
        for name in ("alpha", "size_scale", "reliability_sigma", "agree_tau", "calib_clip", "sigma_floor", "calib_prior"):
            if not getattr(self, name) > 0.0:
                raise InputError(f"must be > 0, got {getattr(self, name)}", field=name)
        for name in ("score_boost", "prior_score"):  # any value, never NaN (prior_score may be -inf)
            if getattr(self, name) != getattr(self, name):
                raise InputError("must be a number, got nan", field=name)
        if self.frame not in FRAMES:
            raise InputError(f"frame must be one of {', '.join(FRAMES)}, got {self.frame!r}", field="frame")
        if self.det_sigma_lateral is not None and not self.det_sigma_lateral > 0:
            raise InputError(f"must be > 0 (or None), got {self.det_sigma_lateral}", field="det_sigma_lateral")
        if self.score_evidence not in ("none", "logit", "probability"):
            raise InputError(f"unknown score_evidence {self.score_evidence!r}; choose none, logit or probability",
                             field="score_evidence")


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
        # factor table [0, f(0), ..., f(nd - 1), 0] of the dense ids for one tau (None: rebuild)
        self._fac: np.ndarray | None = None
        self._fac_tau = 0.0
        self._hf: np.ndarray | None = None  # per-hit-count factors of _fac_tau (_hit_factors)
        self._hf_tau = 0.0

    def calibration(self, prior_pairs: float) -> float:
        """``kappa``: observed / stated variance of the source's paired priors, ``(n0 + S) / (n0 + N)``
        (1 without evidence; ``n0 = prior_pairs`` pseudo-pairs at 1)."""
        return (prior_pairs + self.res_sum) / (prior_pairs + self.res_n)

    def add_residuals(self, e: np.ndarray, decay: float) -> None:
        """Decay the residual sums by ``decay`` (one frame) and add this frame's normalised residuals."""
        self.res_sum = decay * self.res_sum + float(np.add.reduce(e))  # np.sum's value without its wrapper
        self.res_n = decay * self.res_n + len(e)

    def decay_residuals(self, decay: float) -> None:
        """:meth:`add_residuals` of a frame without pairs (the same values, no array)."""
        self.res_sum = decay * self.res_sum + 0.0
        self.res_n = decay * self.res_n + 0

    def reset(self) -> None:
        self.__init__()

    def reserve(self, max_id: int) -> None:
        """Grow the dense store to hold ids ``0 .. max_id`` now (e.g. a stream's largest id) rather than
        while tracking; counts are unchanged."""
        n = min(int(max_id) + 1, self.DENSE_MAX)
        if n > len(self._dense):
            grown = np.zeros(n, dtype=np.int64)
            grown[:len(self._dense)] = self._dense
            self._dense = grown
            self._fac = None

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

    def factor(self, ids: np.ndarray, tau: float, out: np.ndarray | None = None) -> np.ndarray:
        """``1 - exp(-hits / tau)`` per id (:meth:`lookup`'s values): one clipped take of ``ids + 1`` from
        a cached table with a 0 at both ends (negative and not yet seen ids read a 0), kept in step by
        :meth:`add`; ids beyond ``DENSE_MAX`` from the sorted store. ``out``: write the factors there."""
        if self._fac is None or self._fac_tau != tau:
            fac = np.zeros(len(self._dense) + 2)
            fac[1:-1] = 1.0 - np.exp(-self._dense / tau)
            self._fac, self._fac_tau = fac, tau
        ids = np.asarray(ids, dtype=np.int64)
        res = self._fac.take(ids + 1, mode="clip", out=out)
        if len(self._ids):
            k = np.minimum(np.searchsorted(self._ids, ids), len(self._ids) - 1)
            res = np.where(self._ids[k] == ids, 1.0 - np.exp(-self._hits[k] / tau), res)
            if out is not None:
                out[...] = res
                res = out
        return res

    def _hit_factors(self, tau: float) -> np.ndarray:
        """``1 - exp(-h / tau)`` for ``h = 0, 1, ...`` up to the first ``h`` whose value is exactly 1.0 (every
        larger ``h`` rounds to 1.0 too): a clipped take of it equals the formula for any hit count."""
        if self._hf is None or self._hf_tau != tau:
            n = 64
            while True:
                hf = 1.0 - np.exp(-np.arange(n) / tau)
                if hf[-1] == 1.0:
                    break
                n *= 2
            self._hf, self._hf_tau = hf[:int(np.argmax(hf == 1.0)) + 1], tau
        return self._hf

    def add(self, ids: np.ndarray) -> None:
        """One more hit for each (distinct, >= 0) id in ``ids``."""
        ids = np.asarray(ids, dtype=np.int64)
        if len(ids) == 0:
            return
        nd = min(len(self._dense), self.DENSE_MAX)
        if len(ids) <= 64:  # a few ids: their range from Python ints (cheaper than two reductions)
            lst = ids.tolist()
            inside = min(lst) >= 0 and max(lst) < nd
        else:
            inside = np.count_nonzero(ids.view(np.uint64) < nd) == len(ids)
        if inside:  # no growth
            h = self._dense.take(ids)
            h += 1
            self._dense.put(ids, h)  # buffered: a repeated id counts once
            if self._fac is not None:  # the factor of the new counts from the per-count table (the same values)
                self._fac.put(ids + 1, self._hit_factors(self._fac_tau).take(h, mode="clip"))
            return
        lo, hi = ids.min(), ids.max()
        if lo >= 0 and hi < self.DENSE_MAX:
            if hi >= len(self._dense):
                grown = np.zeros(max(int(hi) + 1, 2 * len(self._dense)), dtype=np.int64)
                grown[:len(self._dense)] = self._dense
                self._dense = grown
                self._fac = None
            self._dense[ids] += 1  # buffered: a repeated id counts once
            if self._fac is not None:
                self._fac[ids + 1] = 1.0 - np.exp(-self._dense[ids] / self._fac_tau)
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


_HALF_PI = 0.5 * np.pi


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


@lru_cache(maxsize=32)
def _class_factors(mismatch: float) -> np.ndarray:
    """``[class_mismatch, 1.0]``: the class factor indexed by ``class equal`` (a take, not a ``where``)."""
    return np.array([mismatch, 1.0])


def _pair_sim_log(d2: np.ndarray, s2: np.ndarray, dcls: np.ndarray, pcls: np.ndarray, dlog: np.ndarray,
                  plog: np.ndarray, cfg: PriorFusionConfig) -> np.ndarray:
    """:func:`_pair_sim` of ``K`` pairs from log sizes already taken: ``dlog``, ``plog`` ``(K, 3)`` (the
    prior's from its :func:`prior_table`); the same operations, so the same bits (``max(s2, 1e-12)`` is
    ``s2`` when ``det_sigma >= 1e-6``: every ``s2`` includes ``det_sigma^2``)."""
    sim = np.exp(-0.5 * d2 / (s2 if cfg.det_sigma >= 1e-6 else np.maximum(s2, 1e-12)))  # s2 >= det_sigma^2
    if cfg.class_mismatch != 1.0:
        sim *= _class_factors(cfg.class_mismatch).take((dcls == pcls).view(np.int8))  # where(==, 1, mismatch)
    x = np.abs(dlog - plog)
    logr = x[:, 0] + x[:, 1] + x[:, 2]  # explicit left-to-right sum, as _pair_sim
    sim *= np.exp(-logr if cfg.size_scale == 1.0 else -logr / cfg.size_scale)  # x / 1.0 is x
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


# rows of a prior table (:func:`prior_table`): detection-independent terms of the fusion of one list, then
# the rows a chosen pair gathers in one take (velocity, fusion variance) and two per-frame scratch rows
# (reliability with the agreement factor, the agreement factor) that fuse_priors fills before that take
_T_SP, _T_LOG, _T_REL, _T_VX, _T_VY, _T_VARP, _T_RELA, _T_AGREE = 0, slice(1, 4), 4, 5, 6, 7, 8, 9
_T_PAIR = slice(5, 10)  # vx, vy, var_p, rel * agree, agree: the rows of a pair's provenance block
_T_BOX0 = 10  # the 7 box fields, field-major (contiguous rows: strided column views cost several times more);
# after the pair rows, so that one take gathers both
_T_BOX = slice(_T_BOX0, _T_BOX0 + 7)
TABLE_ROWS = 17


def _table(boxes: np.ndarray, sigma: np.ndarray, age, cfg: PriorFusionConfig, vel: np.ndarray | None = None
           ) -> np.ndarray:
    t = np.empty((TABLE_ROWS, len(sigma)))
    t[_T_SP] = sigma ** 2 + (cfg.size_tol * (0.5 * np.hypot(boxes[:, 3], boxes[:, 4]))) ** 2  # as in _scales
    t[_T_LOG] = np.log(np.maximum(boxes[:, 3:6], 1e-6)).T
    r = np.exp(-sigma / cfg.reliability_sigma)
    if cfg.reliability_age > 0:  # exp(-0) = 1: unpropagated rows keep prior_reliability's value exactly
        r = r * np.exp(-np.abs(age) / cfg.reliability_age)
    t[_T_REL] = r
    t[_T_VARP] = np.maximum(sigma, cfg.sigma_floor) ** 2
    t[_T_VX:_T_VY + 1] = 0.0 if vel is None else vel.T
    t[_T_RELA:_T_AGREE + 1] = 0.0
    t[_T_BOX] = boxes.T
    return t


def prior_table(priors: ObjectList, cfg: PriorFusionConfig | None = None) -> np.ndarray:
    """``(TABLE_ROWS, M)`` field-major table of the detection-independent terms :func:`fuse_priors` needs
    for ``priors``: the prior part of the scale ``sigma^2 + (size_tol r)^2``, the log sizes (3 rows), the
    reliability without history or calibration, the velocity (2 rows), the fusion variance
    ``max(sigma, sigma_floor)^2``, two rows of scratch space that :func:`fuse_priors` overwrites every
    frame (the reliability with the agreement factor, and the factor: the provenance of the chosen pairs
    is then one gather) and the 7 box fields (field-major: contiguous rows).

    Computed once per list (:func:`stream_tables` does a whole stream in one pass) instead of once
    per frame: at KITTI sizes the cost of fusion is the number of NumPy calls, not their size.
    """
    cfg = cfg or PriorFusionConfig()
    return _table(priors.boxes3d, priors.sigma, priors.age, cfg, priors.velocities)


def stream_tables(lists, cfg: PriorFusionConfig | None = None) -> list[np.ndarray]:
    """:func:`prior_table` of every list of ``lists`` (e.g. an ``ObjectListStream``, in its order),
    computed in one vectorised pass over the concatenated objects; item ``k`` is a view."""
    cfg = cfg or PriorFusionConfig()
    lists = list(lists)
    if not lists:
        return []
    sizes = [lst.sigma.shape[0] for lst in lists]  # len(lst) without the Python-level __len__ per list
    boxes = np.concatenate([lst.boxes3d for lst in lists])
    sigma = np.concatenate([lst.sigma for lst in lists])
    vel = np.concatenate([lst.velocities for lst in lists])
    age = np.repeat(np.array([lst.age for lst in lists], dtype=np.float64), sizes)
    t = _table(boxes, sigma, age, cfg, vel)
    ends = np.cumsum(sizes).tolist()
    return [t[:, e - s:e] for s, e in zip(sizes, ends)]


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


@lru_cache(maxsize=256)
def _unpaired(n: int) -> tuple[np.ndarray, ...]:
    """Read-only provenance arrays of ``n`` detections without a prior (shared between frames: a frame
    whose detections no prior explains, the common case, allocates nothing)."""
    out = (np.zeros(n, dtype=np.int8), np.arange(n, dtype=np.int64), _filled(n, -1, np.int64),
           _filled(n, -1, np.int64), np.zeros(n), np.zeros(n), _filled((n, 2), np.nan, np.float64), np.zeros(n))
    for a in out:
        a.flags.writeable = False
    return out


def _new_detections(boxes, scores, classes, embeddings, boxes3d, index, has_2d) -> Detections:
    """Detections from arrays already checked (fusion output of validated inputs), without re-validation."""
    det = object.__new__(Detections)
    det.__dict__.update(boxes=boxes, scores=scores, classes=classes, embeddings=embeddings, boxes3d=boxes3d,
                        index=index, has_2d=has_2d)
    return det


def _fused(dets, source, det_row, prior_index, prior_ids, similarity, reliability, velocities, agreement):
    """:class:`FusedDetections` without the frozen dataclass's per-field ``object.__setattr__``."""
    f = object.__new__(FusedDetections)
    f.__dict__.update(dets=dets, source=source, det_row=det_row, prior_index=prior_index, prior_ids=prior_ids,
                      similarity=similarity, reliability=reliability, velocities=velocities, agreement=agreement)
    return f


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
    if len(r) <= 64:  # all distinct: a set of a few Python ints is cheaper than bincount + count_nonzero
        if len(set(r.tolist())) == len(r) and len(set(c.tolist())) == len(c):
            return r, c, ok
    elif np.count_nonzero(np.bincount(r)) == len(r) and np.count_nonzero(np.bincount(c)) == len(c):
        return r, c, ok
    rows, cols = np.unique(r), np.unique(c)
    sub = block(rows, cols)
    a, b = linear_sum_assignment(1.0 - sub)
    keep = sub[a, b] >= gate
    return rows[a[keep]], cols[b[keep]], None


def _with_evidence(scores: np.ndarray, sim: np.ndarray, rel: np.ndarray, space: str) -> np.ndarray:
    """Scores of detections confirmed by a prior: the detector's log-odds plus the prior's,
    ``sim * max(0, logit(rho))`` (independent evidence adds in log-odds; a prior no better than
    chance, ``rho <= 1/2``, adds nothing, so a confirmed detection never scores lower than alone).
    ``space``: ``"logit"`` (scores are log-odds, e.g. PointRCNN) or ``"probability"`` (``[0, 1]``)."""
    # <= 1/2 adds nothing; a reliability of 1 is not infinite evidence (np.clip's values, without its wrapper)
    rho = np.minimum(np.maximum(rel, 0.5), 1.0 - 1e-9)
    ev = sim * np.log(rho / (1.0 - rho))
    if space == "logit":
        return scores + ev
    p = np.clip(scores, 1e-9, 1.0 - 1e-9)
    return 1.0 / (1.0 + np.exp(-(np.log(p / (1.0 - p)) + ev)))


@lru_cache(maxsize=256)
def _blank(n: int) -> tuple[np.ndarray, np.ndarray]:
    """Read-only templates of ``n`` rows without a prior: the int rows (prior index, id) ``-1`` and the
    float rows (velocity x, y NaN; similarity, reliability, agreement 0) of :func:`fuse_priors`'s output."""
    ints = _filled((2, n), -1, np.int64)
    floats = np.zeros((5, n))
    floats[:2] = np.nan
    ints.flags.writeable = floats.flags.writeable = False
    return ints, floats


def _det_variance(dt: np.ndarray, cfg: PriorFusionConfig) -> np.ndarray:
    """``sigma_det^2`` of field-major detections ``(7, N)``: ``(det_sigma + det_sigma_rel * range)^2``
    (:func:`_det_sigma` squared, on contiguous rows)."""
    a, b = ground_axes(cfg.frame)
    return (cfg.det_sigma + cfg.det_sigma_rel * np.hypot(dt[a], dt[b])) ** 2


def _pregate(d2: np.ndarray, s2: np.ndarray, cfg: PriorFusionConfig) -> np.ndarray:
    """Flat indices (row-major) of the pairs inside the pre-gate ``d^2 <= -2 ln(min(gate, explain)) s^2``
    (every factor of the similarity but the Gaussian is <= 1, so no pair outside reaches either threshold)."""
    floor = min(cfg.gate, cfg.explain) if cfg.candidates else cfg.gate
    if floor <= 0:
        return np.arange(d2.size)
    return (d2 <= _gate_factor(floor) * (s2 if cfg.det_sigma >= 1e-6 else np.maximum(s2, 1e-12))).ravel().nonzero()[0]


def _gated_similarity(gr: np.ndarray, gc: np.ndarray, gd2: np.ndarray, s2k: np.ndarray, dcls: np.ndarray,
                      pcls: np.ndarray, dlog: np.ndarray, plog: np.ndarray, cfg: PriorFusionConfig) -> np.ndarray:
    """:func:`_pair_sim` of the pairs ``(gr, gc)`` (detection, prior rows) with squared distance ``gd2`` and
    scale ``s2k``, field-major: ``dlog`` / ``plog`` the ``(3, N)`` / ``(3, M)`` log sizes (the prior's from
    its :func:`prior_table`). The same operations as ``_pair_sim``, so the same bits."""
    if cfg.det_sigma < 1e-6:  # else s2 >= det_sigma^2: max(s2, 1e-12) is s2
        s2k = np.maximum(s2k, 1e-12)
    gs = np.exp(-0.5 * gd2 / s2k)
    if cfg.class_mismatch != 1.0:  # times class_mismatch where the classes differ (x * 1.0 is x)
        np.multiply(gs, cfg.class_mismatch, out=gs, where=dcls.take(gr) != pcls.take(gc))
    x = dlog.take(gr, axis=1)
    x -= plog.take(gc, axis=1)
    np.abs(x, out=x)
    logr = x[0] + x[1]
    logr += x[2]  # (x0 + x1) + x2, as _pair_sim
    np.negative(logr, out=logr)
    if cfg.size_scale != 1.0:  # x / 1.0 is x
        logr /= cfg.size_scale
    gs *= np.exp(logr, out=logr)
    return gs


def _log_sizes(dt: np.ndarray) -> np.ndarray:
    """``(3, N)`` log sizes of field-major detections (as :func:`prior_table`'s rows for priors)."""
    return np.log(np.maximum(dt[3:6], 1e-6))


def _fusion_weight(s: np.ndarray, var_p: np.ndarray, agree: np.ndarray, sdet2: np.ndarray, cfg: PriorFusionConfig,
                   kappa: float = 1.0, stale: np.ndarray | bool = False) -> tuple[np.ndarray, np.ndarray]:
    """``(w, w_p)``: eq. 4's prior weight of the chosen pairs, ``w = w_p / (w_d + w_p)`` with ``w_d = alpha / sigma_det^2`` and
    ``w_p = beta sim h / (kappa max(sigma, floor)^2)`` (``h``: the agreement factor ``agree``); ``stale`` (a bool
    or a mask) zeroes ``w_p`` of pairs whose prior is older than the frame when ``fuse_stale`` is off."""
    bs = s if cfg.beta == 1.0 else cfg.beta * s  # 1.0 * s is s
    wp = bs / var_p if kappa == 1.0 else bs / (var_p * kappa)
    if not cfg.fuse_stale:
        if stale is True:
            wp *= 0.0
        elif stale is not False:
            np.multiply(wp, 0.0, out=wp, where=stale)
    wp *= agree
    return wp / (cfg.alpha / sdet2 + wp), wp


def _lateral_weight(wp: np.ndarray, cfg: PriorFusionConfig) -> np.ndarray | None:
    """The prior's weight across the viewing ray (``det_sigma_lateral`` set), else None."""
    if cfg.det_sigma_lateral is None:
        return None
    return wp / (cfg.alpha / cfg.det_sigma_lateral ** 2 + wp)


def _fuse_boxes(db: np.ndarray, step: np.ndarray, w: np.ndarray, w_lat: np.ndarray | None = None,
                frame: str = "camera") -> np.ndarray:
    """Eq. 4 on field-major boxes, in place of ``step`` (the priors' ``(7, K)`` boxes): ``db + w (prior - db)``,
    the yaw difference taken on the axis (boxes are pi-symmetric) and the result wrapped to ``[-pi, pi)``.
    ``w_lat`` (``det_sigma_lateral``): the ground-plane position's component across the viewing ray (the
    sensor at the origin) takes weight ``w_lat`` instead of ``w``."""
    step -= db
    yaw = step[6]  # yaw difference on the axis: (dy + pi/2) % pi - pi/2
    yaw += _HALF_PI
    yaw %= np.pi
    yaw -= _HALF_PI
    if w_lat is not None:  # the across-ray unit vector n and (w_lat - w) (prior - det) . n
        a, b = ground_axes(frame)
        rng = np.hypot(db[a], db[b])
        rng[rng == 0.0] = np.inf  # a detection at the sensor: no ray, no correction
        nx, nz = -db[b] / rng, db[a] / rng
        corr = (step[a] * nx + step[b] * nz) * (w_lat - w)
    step *= w
    if w_lat is not None:
        step[a] += corr * nx
        step[b] += corr * nz
    step += db  # db + w * step (addition commutes: the same bits)
    yaw += np.pi  # _wrap in place: (y + pi) % 2 pi - pi
    yaw %= 2.0 * np.pi
    yaw -= np.pi
    return step


def _fused_scores(scores: np.ndarray, r: np.ndarray, s: np.ndarray, rel: np.ndarray, cfg: PriorFusionConfig
                  ) -> np.ndarray:
    """The detection scores with the chosen rows ``r`` raised by ``score_boost * sim`` and the prior's
    evidence (:func:`_with_evidence`); ``scores`` itself when neither is on, else a copy."""
    if not cfg.score_boost and cfg.score_evidence == "none":
        return scores
    scores = scores.copy()
    if cfg.score_boost:
        scores[r] += cfg.score_boost * s
    if cfg.score_evidence != "none":
        scores[r] = _with_evidence(scores.take(r), s, rel, cfg.score_evidence)
    return scores


def _residuals(d2: np.ndarray, sdet2: np.ndarray, var_p: np.ndarray, cfg: PriorFusionConfig) -> np.ndarray:
    """The chosen pairs' normalised residuals ``d^2 / (2 (sigma_det^2 + var_p))``, clipped (calibration)."""
    return np.minimum(d2 / (2.0 * (sdet2 + var_p)), cfg.calib_clip)


def fuse_priors(dets: Detections, priors: ObjectList | None, cfg: PriorFusionConfig | None = None,
                classes: np.ndarray | None = None, history: AgreementHistory | None = None,
                table: np.ndarray | None = None) -> FusedDetections:
    """Fuse one frame's detections with one object list (seed 000 eq. 4; module docstring).

    ``classes`` (optional ids) restricts the candidates from unexplained priors to those classes
    (e.g. the class a per-class tracker follows); fusion with detections is not restricted.
    ``history``: the agreement history of the source (read, then updated with this frame's pairs).
    ``table``: :func:`prior_table` of ``priors`` for ``cfg`` if already computed (else computed here;
    its scratch rows are overwritten). Frames in which no prior pairs with a detection and none
    becomes a candidate return shared read-only provenance arrays (:func:`_unpaired`).

    The arithmetic runs field-major (the detections transposed once, the priors' fields as table rows):
    at KITTI sizes an operation on a strided column view costs several times one on a contiguous row,
    and the per-element operations are the same, so the bits are those of the row-major formulas
    (``_pair_sim``, ``tests/test_priors_fusion.py``).
    """
    cfg = cfg or PriorFusionConfig()
    if dets.boxes3d is None:
        raise InputError("fusion needs Detections.boxes3d", field="boxes3d")
    if priors is None or len(priors) == 0:
        return FusedDetections.passthrough(dets)
    if priors.frame != cfg.frame:
        raise InputError(f"priors are in frame {priors.frame!r}, fusion config in {cfg.frame!r}", field="frame")
    d, dc = dets.boxes3d, dets.classes
    n, m = d.shape[0], priors.sigma.shape[0]
    t = _table(priors.boxes3d, priors.sigma, priors.age, cfg, priors.velocities) if table is None else table
    p = priors.boxes3d
    r = c = explained = None  # chosen pairs; priors some detection explains (bool over priors)
    if n:
        a, b = ground_axes(cfg.frame)
        dt = d.T.copy()  # (7, N) field-major detections: contiguous rows
        # both ground axes in one (2, N, M) difference (a < b: the rows a and b as one strided slice; one
        # broadcast of two 3D operands costs a third of two 2D ones at these sizes)
        dd = dt[a:b + 1:b - a, :, None] - t[_T_BOX0 + a:_T_BOX0 + b + 1:b - a, None, :]
        dd *= dd
        d2 = dd[0] + dd[1]  # dx * dx + dz * dz
        sdet2 = _det_variance(dt, cfg)
        s2 = sdet2[:, None] + t[_T_SP]
        r, c, s, d2rc, explained = _gated_pairs(d, dt, dc, p, priors.classes, d2, s2, t, m, cfg)
    if r is None and not cfg.candidates:  # no pair and no candidates: reliability and history not needed
        if history is not None and cfg.calibrate:
            history.decay_residuals(cfg.calib_decay)
        return _fused(dets, *_unpaired(n))
    kappa = max(1.0, history.calibration(cfg.calib_prior)) if history is not None and cfg.calibrate else 1.0
    if history is not None and cfg.calibrate and r is None:  # after kappa: this frame's residuals come last
        history.decay_residuals(cfg.calib_decay)
    # the scratch rows: agreement factor (1 without a history: x * 1.0 is x) and reliability * factor
    agree = t[_T_AGREE]
    if history is None:
        agree.fill(1.0)
    else:
        history.factor(priors.ids, cfg.agree_tau, out=agree)
    rel = t[_T_RELA]
    np.multiply(t[_T_REL] if kappa == 1.0 else prior_reliability(priors, cfg, kappa), agree, out=rel)
    if r is not None:
        g = t[_T_VX:].take(c, axis=1)  # the chosen priors' pair rows and boxes in one gather
        pc = g[:5]  # (5, K): vx, vy, var_p, rel * agree, agree
        var_p, rel_c = pc[2], pc[3]
        sdet2r = sdet2.take(r)
        w, wp = _fusion_weight(s, var_p, pc[4], sdet2r, cfg, kappa, bool(priors.age))
        db = dt.take(r, axis=1)  # (7, K) field-major
        boxes = d.copy()
        boxes[r] = _fuse_boxes(db, g[5:], w, _lateral_weight(wp, cfg), cfg.frame).T  # g[5:]: the prior boxes
        scores = _fused_scores(dets.scores, r, s, rel_c, cfg)
        ids_c = priors.ids.take(c)
        if history is not None:
            history.add(ids_c)
            if cfg.calibrate:
                history.add_residuals(_residuals(d2rc, sdet2r, var_p, cfg), cfg.calib_decay)
    cand = None
    if cfg.candidates:
        keep = rel >= cfg.min_reliability
        if np.count_nonzero(keep):
            if explained is not None:
                keep[explained] = False  # explained: some detection has sim >= explain
            if r is not None and cfg.explain > cfg.gate:  # a chosen pair has sim >= gate >= explain otherwise
                keep[c] = False
            cand = keep.nonzero()[0]
            if classes is not None and len(cand):  # the class filter on the (few) candidates only
                cl = np.asarray(classes, dtype=np.int64).reshape(-1)
                cand = cand[np.logical_or.reduce(priors.classes.take(cand)[:, None] == cl, axis=1)]
            if not len(cand):
                cand = None
    if r is None and cand is None:  # nothing paired, no candidate: the detections, provenance "detection"
        return _fused(dets, *_unpaired(n))
    kk = 0 if cand is None else len(cand)
    source = np.zeros(n + kk, dtype=np.int8)  # SOURCE_DETECTION
    ints_t, floats_t = _blank(n + kk)
    ints, floats = ints_t.copy(), floats_t.copy()  # prior index, id; vx, vy, similarity, reliability, agreement
    p_idx, pids = ints[0], ints[1]
    vel, simil, reli, agr = floats[:2].T, floats[2], floats[3], floats[4]
    if r is not None:
        source[r] = SOURCE_BOTH
        p_idx[r] = c
        pids[r] = ids_c
        floats[:, r] = pc
        simil[r] = s
    else:
        boxes, scores = d, dets.scores
    if cand is None:
        out = _new_detections(dets.boxes, scores, dets.classes, dets.embeddings, boxes, dets.index, dets.has_2d)
        return _fused(out, source, _unpaired(n)[1], p_idx, pids, simil, reli, vel, agr)  # det_row: shared arange
    source[n:] = SOURCE_PRIOR
    p_idx[n:] = cand
    pids[n:] = priors.ids.take(cand)
    floats[:, n:] = t[_T_PAIR].take(cand, axis=1)
    simil[n:] = 1.0
    out = _new_detections(np.concatenate([dets.boxes, np.zeros((kk, 4))]),
                          np.concatenate([scores, _filled(kk, cfg.prior_score, np.float64)]),
                          np.concatenate([dets.classes, priors.classes[cand]]),
                          None if dets.embeddings is None else np.concatenate(
                              [dets.embeddings, np.zeros((kk, dets.embeddings.shape[1]))]),
                          np.concatenate([boxes, p[cand]]),
                          np.concatenate([dets.index, -2 - cand]), dets.has_2d)
    det_row = np.concatenate([np.arange(n, dtype=np.int64), _filled(kk, -1, np.int64)])
    return _fused(out, source, det_row, p_idx, pids, simil, reli, vel, agr)


def _gated_pairs(d, dt, dc, p, pcls, d2, s2, t, m, cfg):
    """The chosen pairs of :func:`fuse_priors`: the similarity only of the pairs inside the pre-gate
    ``d^2 <= -2 ln(min(gate, explain)) s^2`` (every factor of sim but the Gaussian is <= 1, so no pair
    outside reaches either threshold), then :func:`_assign`. Returns ``(rows, cols, sim, d2, explained)``
    (None when nothing pairs; ``explained``: bool over priors, None without candidates)."""
    k = _pregate(d2, s2, cfg)  # flat indices (row-major, as nonzero) and 1D takes: cheaper than 2D fancy indexing
    if not len(k):
        return None, None, None, None, None
    gr, gc = np.divmod(k, m)
    gd2 = d2.take(k)
    gs = _gated_similarity(gr, gc, gd2, s2.take(k), dc, pcls, _log_sizes(dt), t[_T_LOG], cfg)
    explained = gc[gs >= cfg.explain] if cfg.candidates else None  # the columns (the mask only if needed)

    def block(rows, cols):  # exact dense similarity of a block (JV on conflicting pairs)
        ix = np.ix_(rows, cols)
        return _pair_sim(d2[ix], s2[ix], dc[rows][:, None], pcls[cols][None, :], d[rows][:, None, 3:6],
                         p[cols][None, :, 3:6], cfg)

    r, c, sel = _assign(gr, gc, gs, cfg.gate, block)
    if not len(r):
        return None, None, None, None, explained
    if sel is None:  # JV ran: the exact similarity of the chosen pairs
        return r, c, _pair_sim(d2[r, c], s2[r, c], dc[r], pcls[c], d[r, 3:6], p[c, 3:6], cfg), d2[r, c], explained
    return r, c, gs[sel], gd2[sel], explained
