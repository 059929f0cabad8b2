"""MATNet-style 3D single-object tracking by detection (seed ``001_f8dfbac51ce42990.txt`` §III-C/D).

Each frame the target is re-found among candidate 3D boxes (PointRCNN files, or the ``matnet``
head adapter's proposals). :class:`SingleObjectTracker3D` does, per frame:

1. **Human priors** (§III-C, the human-ware correlation head "immediately discarding the oversized
   ones"): candidates outside the class's size ranges (:mod:`trackkit.sot.priors`) are dropped.
2. **Response** ``r`` of every remaining candidate, in [0, 1] (the seed's network response has no
   closed form; this is the tracking-by-detection analogue, see :func:`responses`)::

       r = (w_s * sigmoid(score) + w_m * exp(-d^2 / 2 sigma^2) + w_z * exp(-e^2 / 2 sigma_z^2)) / (w_s + w_m + w_z)

   ``score``: the detector's confidence (PointRCNN scores are logits, squashed with a sigmoid);
   ``d``: centre distance (m) to the motion prediction of a constant-velocity Kalman filter
   (:class:`trackkit.motion.kalman3d.BlockBox3DModel`, batched API with one row), with
   ``sigma^2 = motion_sigma^2 + `` the filter's predicted position variance (wide after init, when
   the velocity is unknown: KITTI's camera frame moves with the car); ``e``: size
   difference ``||log((l, w, h) / template)||`` to the template (log ratios: symmetric, unitless).
3. ``max r >= Omega``: the best candidate is the output (**TRACKED**) and replaces the template
   (§III-D: "the final tracking output will replace the template input in the next iteration").
4. ``max r < Omega``: the five-step **anti-shake refinement** (§III-D, :mod:`trackkit.sot.refine`):
   motion trend ``S`` over the last 10 located centres, a search region ``n S + 2 bb`` around the
   last located centre ``X_{t-1}``, candidates inside re-scored with a motion term widened to
   ``sigma_n = sigma + search_sigma_gain * n * S`` (the target may be anywhere in the region),
   ``r^n`` the best. ``r^n < Omega``: state **SEARCHING**, output = the Kalman prediction (centre)
   with the template's size and yaw (a box is always reported, so one-pass evaluation scores the
   frame), next frame ``n + 1``. ``r^n >= Omega``: state **RECOVERED**; among the eligible
   proposals the 3-layer MLP (:class:`~trackkit.sot.selector.ProposalSelector`, step 5) picks one
   (highest response without a selector), it becomes the template, and ``SOTResult.filled`` holds
   boxes for the frames since the last located one, linear along the recovered trajectory;
   those replace the outputs reported while searching (:func:`trackkit.sot.run.track_tracklet`).

With ``refinement=False`` (the ablation baseline, seed Table II without ASR) the tracker takes the
best candidate every frame whatever its response, or the prediction when there is none.

The output box keeps the initial box's size (``keep_init_size``, as P2B / SC3D do on KITTI: the
size is given at init and PointRCNN's sizes are noisier than the labels' per-track constants);
centre and yaw are the chosen candidate's.

Units: metres, KITTI camera frame (``x, y, z`` bottom centre, y down); frames are integers
(10 Hz on KITTI). The motion trend ``S`` is a path length in metres in the *sensor* frame: on KITTI
the camera moves with the car, so a standing person's ``S`` is the car's 10-frame travel. The constants of :meth:`SOTConfig.kitti` were chosen leave-one-sequence-out on
the 10 KITTI training sequences (``benchmarks/RESULTS.md``, issue 13); :meth:`SOTConfig.paper`
keeps the seed's values (``S`` floor 5, ``Omega`` 0.5, window 10) where it gives them.
"""
from __future__ import annotations

import enum
from collections import deque
from dataclasses import dataclass, field, replace

import numpy as np

from ..core import Detections
from ..detectors.matnet import MatnetConfig
from ..errors import InputError
from ..geometry.boxes3d import wrap_angle
from ..motion.kalman3d import BlockBox3DModel, Box3DNoise
from . import refine
from .priors import prior_mask, size_prior
from .selector import FEATURE_NAMES, ProposalSelector

__all__ = ["SOTConfig", "SOTResult", "SOTState", "SingleObjectTracker3D", "responses"]


class SOTState(enum.Enum):
    """What the tracker did in a frame (the word written to result files is ``.value``)."""

    INIT = "init"
    TRACKED = "tracking"
    SEARCHING = "searching"
    RECOVERED = "recovered"


@dataclass(frozen=True)
class SOTConfig:
    """Parameters of :class:`SingleObjectTracker3D` (metres, frames; see the module docstring).

    ``omega`` defaults to the ``matnet`` adapter's ``MatnetConfig().response_threshold``: one
    ``Omega`` for the adapter's ``lost`` flag and the refinement trigger (seed §III-D).
    """

    class_name: str = "Pedestrian"
    omega: float = MatnetConfig().response_threshold
    refinement: bool = True
    trend_floor: float = 1.0          # S floor (m); the seed's 5 in paper()
    trend_window: int = refine.TREND_WINDOW
    w_score: float = 1.0              # response weights
    w_motion: float = 1.0
    w_size: float = 0.5
    combine: str = "product"          # "product": weighted geometric mean of the terms; "mean": weighted mean
    score_is_logit: bool = True       # PointRCNN: squash with a sigmoid; False: clip to [0, 1]
    motion_sigma: float = 0.5         # m, width of the motion term while tracking
    size_sigma: float = 0.3           # scale of the log size ratio
    search_sigma_gain: float = 0.5    # sigma_n = sigma + gain * n * S while searching ...
    search_sigma_max: float = 3.0     # ... capped here (m): the region grows without bound (seed), the motion term does not
    size_smoothing: float = 0.0       # output l, w, h = a * template + (1 - a) * candidate (0: the candidate's)
    keep_init_size: bool = True       # output l, w, h = the initial box's (as P2B / SC3D: the size is given)
    filtered_output: bool = False     # output the Kalman posterior's centre / yaw instead of the candidate's
    use_priors: bool = True
    selector_in_tracking: bool = False  # also let the MLP choose among eligible candidates while tracking
    kalman: Box3DNoise = field(default_factory=lambda: Box3DNoise(
        initial_uncertainty=0.01, velocity_uncertainty=100.0, process_noise=0.05, process_velocity=0.2,
        measurement_noise=0.05))         # P0: position var 0.01 m^2 (init box given), velocity var 1 (m/frame)^2
    frame: str = "camera"

    def __post_init__(self) -> None:
        if not 0.0 < self.omega < 1.0:
            raise InputError(f"must be in (0, 1), got {self.omega}", field="omega")
        if min(self.w_score, self.w_motion, self.w_size) < 0 or self.w_score + self.w_motion + self.w_size <= 0:
            raise InputError("response weights must be >= 0 with a positive sum", field="w_*")
        if self.motion_sigma <= 0 or self.size_sigma <= 0 or self.trend_floor < 0 or self.trend_window < 2:
            raise InputError("motion_sigma, size_sigma > 0, trend_floor >= 0, trend_window >= 2",
                             field="config")
        if self.combine not in ("product", "mean"):
            raise InputError(f"combine must be 'product' or 'mean', got {self.combine!r}", field="combine")
        if self.frame not in ("camera", "lidar"):
            raise InputError(f"frame must be 'camera' or 'lidar', got {self.frame!r}", field="frame")

    @classmethod
    def paper(cls, class_name: str = "Pedestrian", **kw) -> SOTConfig:
        """The seed's values as written: ``S = max{5, ...}`` over 10 frames, ``Omega`` = 0.5."""
        return cls(class_name=class_name, trend_floor=refine.PAPER_TREND_FLOOR, trend_window=refine.TREND_WINDOW,
                   omega=MatnetConfig().response_threshold, **kw)

    @classmethod
    def kitti(cls, class_name: str = "Pedestrian", **kw) -> SOTConfig:
        """Constants chosen leave-one-sequence-out on the 10 KITTI training sequences (one set for
        both classes; only the size prior depends on the class)."""
        return replace(cls(class_name=class_name), **KITTI_CONSTANTS, **kw)

    def without_refinement(self) -> SOTConfig:
        return replace(self, refinement=False)


# Chosen leave-one-sequence-out on the 10 KITTI training sequences (benchmarks/sot_loso.py): a grid of
# 216 configurations, each fold picks the best mean Success (Pedestrian + Cyclist, shake none + strong)
# on the other 9 sequences; this is the configuration 7 of the 10 folds picked (the other three each
# picked a different one). Never chosen on all sequences at once, never per sequence.
KITTI_CONSTANTS: dict = {
    "w_score": 2.0, "w_motion": 2.0, "w_size": 0.25, "motion_sigma": 0.6, "size_sigma": 0.4,
    "search_sigma_gain": 0.25, "search_sigma_max": 4.0, "trend_floor": 2.0,
    "kalman": Box3DNoise(initial_uncertainty=0.01, velocity_uncertainty=400.0, process_noise=0.05,
                         process_velocity=0.2, measurement_noise=0.05),
}


@dataclass
class SOTResult:
    """One frame's output: the box ``(7,)``, its response, the state, and on recovery the boxes
    ``filled`` for the frames since the last located one (they replace what was reported)."""

    box3d: np.ndarray
    response: float
    state: SOTState
    filled: list[tuple[int, np.ndarray]] = field(default_factory=list)
    frame: int = 0
    index: int = -1          # row of the chosen candidate (-1: prediction)


def _sigmoid(x: np.ndarray) -> np.ndarray:
    return 1.0 / (1.0 + np.exp(-np.clip(x, -50.0, 50.0)))


def responses(config: SOTConfig, scores: np.ndarray, motion_dist: np.ndarray, size_err: np.ndarray,
              sigma: float | None = None) -> np.ndarray:
    """The response ``r (N,)`` in [0, 1] of candidates (formula in the module docstring)."""
    p = _sigmoid(scores) if config.score_is_logit else np.clip(scores, 0.0, 1.0)
    s = config.motion_sigma if sigma is None else sigma
    tot = config.w_score + config.w_motion + config.w_size
    if config.combine == "product":
        # weighted geometric mean: log r = (w_s log p - w_m d^2 / 2 s^2 - w_z e^2 / 2 s_z^2) / sum w
        lp = np.log(np.maximum(p, 1e-12))
        return np.exp((config.w_score * lp - config.w_motion * 0.5 * (motion_dist / s) ** 2
                       - config.w_size * 0.5 * (size_err / config.size_sigma) ** 2) / tot)
    m = np.exp(-0.5 * (motion_dist / s) ** 2)
    z = np.exp(-0.5 * (size_err / config.size_sigma) ** 2)
    return (config.w_score * p + config.w_motion * m + config.w_size * z) / tot


def _check_box(box: np.ndarray, what: str) -> np.ndarray:
    b = np.asarray(box, dtype=np.float64)
    if b.size != 7:
        raise InputError(f"{what}: expected 7 numbers x, y, z, l, w, h, yaw, got shape {b.shape}", field="box3d")
    b = b.reshape(7).copy()
    if not np.isfinite(b).all():
        raise InputError(f"{what}: non-finite box {b.tolist()}", field="box3d")
    if (b[3:6] <= 0).any():
        raise InputError(f"{what}: sizes must be positive, got {b[3:6].tolist()}", field="box3d")
    return b


class SingleObjectTracker3D:
    """One target, re-found each frame among candidate 3D boxes (see the module docstring).

    ``selector``: the step-5 MLP; ``None`` picks the highest response.
    """

    def __init__(self, config: SOTConfig | None = None, selector: ProposalSelector | None = None) -> None:
        self.config = config or SOTConfig()
        self.selector = selector
        self.prior = size_prior(self.config.class_name) if self.config.use_priors else None
        self.model = BlockBox3DModel(self.config.kalman)
        self._x: np.ndarray | None = None
        self._P: np.ndarray | None = None
        self.record_features = False     # training: keep (frame, features, candidate rows) per update
        self.feature_log: list[tuple[int, np.ndarray, np.ndarray]] = []

    # -- state ---------------------------------------------------------------------------------
    def init(self, box3d: np.ndarray, frame: int = 0) -> SOTResult:
        """Start from the first (ground-truth) box; resets everything."""
        b = _check_box(box3d, f"initial box (frame {frame})")
        self._x, self._P = self.model.initiate(b[None, :])
        self.template = b
        self.init_box = b.copy()
        self.frame = int(frame)
        self.last_box, self.last_frame = b, int(frame)
        self._centres: deque = deque([refine.box_centres(b, self.config.frame)[0]], maxlen=self.config.trend_window)
        self.state = SOTState.INIT
        self.n = 0
        self.trend = float(self.config.trend_floor)
        return SOTResult(b.copy(), 1.0, SOTState.INIT, frame=self.frame)

    @property
    def initialised(self) -> bool:
        return self._x is not None

    def prediction(self) -> np.ndarray:
        """The current Kalman box (after this frame's predict)."""
        return self.model.boxes(self._x)[0]

    # -- one frame -----------------------------------------------------------------------------
    def _features(self, boxes: np.ndarray, probs: np.ndarray, mdist: np.ndarray, ldist: np.ndarray,
                  rel: np.ndarray, r: np.ndarray, n: int) -> np.ndarray:
        """Per-candidate features in :data:`~trackkit.sot.selector.FEATURE_NAMES` order."""
        k = len(r)
        dy = np.abs(wrap_angle(boxes[:, 6] - self.template[6]))
        dy = np.minimum(dy, np.pi - dy)
        if k > 1:
            srt = np.sort(r)
            other = np.where(r >= srt[-1], srt[-2], srt[-1])
        else:
            other = np.zeros(k)
        f = np.empty((k, len(FEATURE_NAMES)))
        f[:, 0] = probs
        f[:, 1] = mdist
        f[:, 2] = ldist
        f[:, 3:6] = np.abs(rel)
        f[:, 6] = dy
        f[:, 7] = r
        f[:, 8] = r - other
        f[:, 9] = n
        return f

    def update(self, candidates: Detections, frame: int | None = None) -> SOTResult:
        """Re-find the target among ``candidates`` (Detections with ``boxes3d``) in the next frame."""
        if self._x is None:
            raise InputError("update() before init(): a tracklet needs its first box", field="box3d")
        cfg = self.config
        frame = self.frame + 1 if frame is None else int(frame)
        if frame <= self.frame:
            raise InputError(f"frames must increase: {frame} after {self.frame}", field="frame")
        self.frame = frame
        self._x, self._P = self.model.predict(self._x, self._P)
        pred = self.model.boxes(self._x)[0]

        n_c = len(candidates)
        if n_c and candidates.boxes3d is None:
            raise InputError(f"frame {frame}: candidates have no 3D boxes", field="boxes3d")
        boxes = candidates.boxes3d if n_c else np.zeros((0, 7))
        scores = candidates.scores if n_c else np.zeros(0)
        rows = np.arange(n_c)
        if n_c and self.prior is not None:
            keep = prior_mask(boxes, self.prior)
            if not keep.all():
                boxes, scores, rows = boxes[keep], scores[keep], rows[keep]

        searching = cfg.refinement and self.state == SOTState.SEARCHING
        if searching:
            self.n += 1                      # step 4: still lost -> next frame with n + 1
        if len(rows) == 0:
            return self._miss(pred, frame)

        centres = refine.box_centres(boxes, cfg.frame)
        pc = refine.box_centres(pred, cfg.frame)[0]
        mdist = np.sqrt(((centres - pc) ** 2).sum(1))
        # the motion term's width: the configured sigma plus the filter's predicted position spread
        # (large right after init, when the velocity is unknown: in KITTI's camera frame a standing
        # person moves at the ego car's speed)
        self._sigma = float(np.sqrt(cfg.motion_sigma ** 2 + self._P[0, :3].mean()))
        rel = np.log(boxes[:, 3:6] / self.template[3:6])
        serr = np.sqrt((rel ** 2).sum(1))

        if not searching:
            r = responses(cfg, scores, mdist, serr, self._sigma)
            best = int(np.argmax(r))
            if not cfg.refinement or r[best] >= cfg.omega:
                eligible = r >= cfg.omega if cfg.refinement else np.ones(len(r), bool)
                k = self._choose(r, eligible, boxes, scores, centres, mdist, rel, 0, frame, rows,
                                 use_selector=cfg.selector_in_tracking)
                return self._accept(boxes[k], float(r[k]), frame, SOTState.TRACKED, int(rows[k]))
            # step 2: r^t < Omega -> the refinement starts in this frame with n = 1
            self.n = 1
            self.trend = refine.motion_trend(np.asarray(self._centres), cfg.trend_floor, cfg.trend_window)
        return self._search(boxes, scores, centres, mdist, rel, serr, pred, frame, rows)

    def _search(self, boxes, scores, centres, mdist, rel, serr, pred, frame, rows) -> SOTResult:
        """Steps 3-5 in one frame with the current expansion index ``self.n``."""
        cfg = self.config
        extent = refine.search_region(self.trend, self.template[3:6], self.n)
        last_c = refine.box_centres(self.last_box, cfg.frame)[0]
        inside = refine.region_mask(centres, last_c, extent, float(self.last_box[6]), cfg.frame)
        sigma = min(self._sigma + cfg.search_sigma_gain * self.n * self.trend, max(cfg.search_sigma_max, self._sigma))
        r = responses(cfg, scores, mdist, serr, sigma)
        _, r_n = refine.rescore(r, inside)
        recovered, next_n = refine.refinement_outcome(r_n, cfg.omega, self.n)
        if not recovered:
            if self.record_features and inside.any():
                self._log(frame, boxes, scores, centres, mdist, rel, r, self.n, rows, inside)
            return self._miss(pred, frame, response=r_n)
        eligible = inside & (r >= cfg.omega)
        k = self._choose(r, eligible, boxes, scores, centres, mdist, rel, self.n, frame, rows, use_selector=True)
        start_box, start_frame = self.last_box, self.last_frame
        self.n = next_n
        res = self._accept(boxes[k], float(r[k]), frame, SOTState.RECOVERED, int(rows[k]))
        # step 4: boxes for the absent frames, linear from the last located output to the recovered one
        res.filled = refine.fill_in(start_box, start_frame, res.box3d, frame)
        if res.filled:
            last = self._centres.pop()
            self._centres.extend(refine.box_centres(np.array([b for _, b in res.filled]), cfg.frame))
            self._centres.append(last)
        return res

    def _log(self, frame, boxes, scores, centres, mdist, rel, r, n, rows, mask) -> None:
        idx = np.flatnonzero(mask)
        f = self._all_features(boxes, scores, centres, mdist, rel, r, n)
        self.feature_log.append((frame, f[idx], boxes[idx].copy()))

    def _all_features(self, boxes, scores, centres, mdist, rel, r, n) -> np.ndarray:
        probs = _sigmoid(scores) if self.config.score_is_logit else np.clip(scores, 0.0, 1.0)
        last_c = refine.box_centres(self.last_box, self.config.frame)[0]
        ldist = np.sqrt(((centres - last_c) ** 2).sum(1))
        return self._features(boxes, probs, mdist, ldist, rel, r, n)

    def _choose(self, r, eligible, boxes, scores, centres, mdist, rel, n, frame, rows, use_selector: bool) -> int:
        """Step 5: the MLP's (or the best response's) choice among the eligible candidates."""
        if self.record_features:
            self._log(frame, boxes, scores, centres, mdist, rel, r, n, rows, eligible)
        if self.selector is None or not use_selector or np.count_nonzero(eligible) < 2:
            return refine.choose_proposal(r, eligible)
        feats = self._all_features(boxes, scores, centres, mdist, rel, r, n)
        return refine.choose_proposal(r, eligible, self.selector.score, feats)

    def _accept(self, box: np.ndarray, r: float, frame: int, state: SOTState, index: int) -> SOTResult:
        """The output replaces the template; Kalman update; located history for the trend."""
        box = np.array(box, dtype=np.float64)
        a = self.config.size_smoothing
        if self.config.keep_init_size:
            box[3:6] = self.init_box[3:6]
        elif a > 0.0:
            box[3:6] = a * self.template[3:6] + (1.0 - a) * box[3:6]
        self._x, self._P = self.model.update(self._x, self._P, box[None, :])
        if self.config.filtered_output:
            post = self.model.boxes(self._x)[0]
            box[[0, 1, 2, 6]] = post[[0, 1, 2, 6]]
        self.template = box
        self.last_box, self.last_frame = box, frame
        self._centres.append(refine.box_centres(box, self.config.frame)[0])
        self.state = state
        return SOTResult(box.copy(), r, state, frame=frame, index=index)

    def _miss(self, pred: np.ndarray, frame: int, response: float = 0.0) -> SOTResult:
        """No acceptable candidate: report the prediction's centre with the template's size and yaw."""
        box = self.template.copy()
        box[:3] = pred[:3]
        if self.config.frame == "camera":      # keep the predicted geometric centre with the template height
            box[1] = pred[1] - pred[5] / 2.0 + box[5] / 2.0
        if self.config.refinement:
            if self.state != SOTState.SEARCHING:
                self.n = max(self.n, 1)
                self.trend = refine.motion_trend(np.asarray(self._centres), self.config.trend_floor,
                                                 self.config.trend_window)
            self.state = SOTState.SEARCHING
        else:
            self.state = SOTState.SEARCHING
        return SOTResult(box, float(response), SOTState.SEARCHING, frame=frame)
