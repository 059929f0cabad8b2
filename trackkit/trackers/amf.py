"""AMF: UAVMOT's adaptive motion filter tracker (seed ``004_1cca9724dae8e470.txt`` §3.3, Algorithm 1).

LMOT's pipeline (Kalman prediction, two-stage IoU cascade, life cycle: :class:`~.lmot.LMOT`) with
UAVMOT's per-frame mode selection in front of stage 1: when fewer than ``p = 0.6`` of the tracks
seen in the previous frame find an IoU match, the frame is *abnormal* and the local relation
filter (relative relation vectors fused with appearance, JV) replaces the IoU stage 1
(:func:`trackkit.association.adaptive.relation_stage`). Stage 2 (low-score detections, IoU) and the
life cycle are LMOT's own.

Beyond the seed (all configurable):

* ``consistency``: relation matches are checked for one global motion; when found, all states
  are warped by it and IoU association is redone (camera-motion compensation from detections);
  tracks matched by the relation filter alone restart their motion state at the detection.
* ``refine_motion``: in normal frames a global motion fitted to the IoU matches is applied when
  it is not negligible (steady rotation / zoom; :func:`trackkit.association.adaptive.refine_global_motion`).
* ``cmc``: camera-motion compensation *every* frame before association (``"ecc"``/``"orb"`` from
  frames, falling back to ``"detections"`` when ``update`` gets no frame;
  :class:`trackkit.motion.cmc.CameraMotionCompensator`). ``cmc`` with ``mode_threshold=0``,
  no refinement and no appearance is plain LMOT + CMC (registered as ``lmot+cmc``).

Appearance: detector embeddings when the detections carry them, else (``appearance="auto"``) a
colour-histogram embedding of each box computed from the frame passed to ``update``.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..association.adaptive import (
    ModeConfig,
    MotionMode,
    appearance_stage,
    reacquire_stage,
    refine_global_motion,
    relation_stage,
    select_mode,
)
from ..association.appearance import HistogramConfig, color_histogram_embeddings
from ..association.cascade import Association, associate
from ..association.relation import RelationConfig
from ..core import Detections, TrackState
from ..errors import InputError
from ..lifecycle import TrackBank
from ..motion.cmc import IDENTITY, CameraMotionCompensator, CMCConfig, compose
from . import register_tracker
from .base import renamed_overrides, renamed_settings
from .lmot import LMOT, LMOTConfig

__all__ = ["AMF", "AMFConfig"]


@renamed_settings(output_lost="report_lost")
@dataclass
class AMFConfig(LMOTConfig):
    """LMOT's settings plus the adaptive motion filter's.

    Attributes:
        mode_threshold: the seed's ``p``: normal mode when IoU matches >= p x reference tracks.
        mode_min_tracks: fewer reference tracks than this: always normal.
        relation_radius: local-area radius ``R`` in px (None: ``relation_radius_scale`` x median
            box size of each frame).
        relation_radius_scale: see ``relation_radius``.
        relation_weight: weight of location similarity ``M_L`` against appearance ``M_F``.
        relation_min_similarity: fused similarity below this never matches.
        min_appearance: appearance similarity below this never matches (when embeddings exist).
        consistency: global-motion check of relation matches + IoU re-association (beyond seed).
        refine_motion: in normal mode, fit one global motion to the IoU matches and re-associate
            when it is not negligible (beyond seed; :func:`~trackkit.association.adaptive.refine_global_motion`).
        cmc: "none" | "ecc" | "orb" | "detections": compensate every frame (beyond seed).
        cmc_model: "translation" | "similarity" | "affine" | "homography" (frame-based CMC).
        cmc_scale: frame downscale for CMC.
        appearance: "auto" (detector embeddings, else histograms from frames) | "detector" | "none".
        embedding_momentum: EMA momentum of track embeddings.
        relation_center: cosine on mean-centred relation vectors (beyond seed); False: plain cosine.
        relation_normalize: ``theta / pi``, lengths ``/ R`` (beyond seed); False: raw ``[theta, l_max, l_min]``.
        appearance_first: Algorithm 1 line 4, embedding association of the high detections before
            the mode check (:func:`~trackkit.association.adaptive.appearance_stage`); its matches
            count as matched for the mode ratio, IoU / relation filter then decide the rest.
        appearance_thresh: largest embedding distance ``1 - cos`` of that stage.
        appearance_gate: that stage forbids centres farther apart than this x predicted box size
            (None: ungated).
        detection_thresh: None: LMOT's thresholds; a value (UAVMOT §4.2: 0.4) sets ``high_thresh``,
            ``low_thresh`` and ``new_track_thresh`` to it: detections below are dropped, the rest
            are all "high".
        lazy_appearance: with ``appearance="auto"`` and frames, compute colour histograms only when
            a stage reads them (issue 15: calm frames cost what LMOT's do): in abnormal frames for
            the detections and, from the previous frame, for the tracks seen there, and for the
            lost tracks at their last sighting. Track embeddings are then
            the last sighting's histogram, not an EMA (the lost tracks' last looks wait as frame
            references, computed only when an abnormal frame comes or the held frames pass
            ``appearance_cache_mb``; so a frame passed to ``update`` must not be overwritten in
            place later). False: every frame (eager; also always
            with ``appearance_first`` or ``cmc``, which read them every frame).
        appearance_cache_mb: memory bound of the frames held for lazy last looks (the oldest are
            computed beyond it).
        out_of_view_hold: while the camera moved abruptly lately (an abnormal frame within the last
            ``max_age`` frames, like ``reacquire_gate``; calm scenes pay nothing), lost tracks
            whose predicted box lies wholly outside the frame do not age
            (the camera warps keep moving them), so an object that leaves the view and comes back
            after more than ``max_age`` frames keeps its identity (issue 15, crowded rotating
            scenes); needs frames (their size). Tracks farther outside than
            ``out_of_view_margin`` x the frame diagonal age as usual.
        out_of_view_margin: see ``out_of_view_hold`` (no effect from 0.25 to 1 on seeds 7-8).
        reacquire_gate: after stage 2 (after an abnormal frame within ``max_age`` frames), tracks
            lost before this frame may take the confident
            detections left over when their centres are within this many box sizes
            (:func:`~trackkit.association.adaptive.reacquire_stage`; 1.5 chosen on seeds 7-8); None: off.
    """

    # LMOT's settings as AMF was built and measured on (issue 14 re-derived LMOT's own defaults on
    # MOT15 by cross-validation; AMF's stay those of its own measurements)
    high_thresh: float = 0.3
    new_track_thresh: float = 0.3
    max_age: int = 30
    min_hits: int = 3
    mode_threshold: float = 0.6
    mode_min_tracks: int = 3
    relation_radius: float | None = None
    relation_radius_scale: float = 8.0
    relation_weight: float = 0.5
    relation_min_similarity: float = 0.3
    min_appearance: float = 0.5
    consistency: bool = True
    refine_motion: bool = True
    cmc: str = "none"
    cmc_model: str = "affine"
    cmc_scale: float = 0.35
    appearance: str = "auto"
    embedding_momentum: float = 0.8
    relation_center: bool = True
    relation_normalize: bool = True
    appearance_first: bool = False
    appearance_thresh: float = 0.4
    appearance_gate: float | None = None
    detection_thresh: float | None = None
    lazy_appearance: bool = True
    appearance_cache_mb: float = 64.0
    out_of_view_hold: bool = True
    out_of_view_margin: float = 0.5
    reacquire_gate: float | None = 1.5

    def __post_init__(self) -> None:
        super().__post_init__()
        if self.detection_thresh is not None:
            self.high_thresh = self.low_thresh = self.new_track_thresh = float(self.detection_thresh)

    @classmethod
    def paper(cls, **overrides) -> AMFConfig:
        """UAVMOT's AMF as written (seed ``004_1cca9724dae8e470.txt`` §3.3, Alg. 1, §4.2).

        Literal: detection threshold 0.4 (§4.2), ``p = 0.6`` (§4.2), appearance association
        before the mode check (Alg. 1 l. 4), in abnormal frames the relation filter decides alone
        (no global-motion consistency, no normal-mode refinement, no CMC), plain cosine on raw
        ``[theta, l_max, l_min]``, JV matching (l. 11).

        Interpretations where the seed is silent: ``R`` = 8 x the median box size of each frame;
        fusion ``M = 0.5 M_L + 0.5 M_F``; the acceptance threshold of ``M`` (``Omega``, the
        "matching algorithm"'s limit) = 0.3 with appearance pairs below 0.5 forbidden; feature
        association limit ``1 - cos <= 0.4`` (FairMOT's), gated to centres within 2 predicted box
        sizes (FairMOT gates embeddings by the Kalman prediction; ungated, colour histograms match
        across the image: MOTA 19 on smooth_flight; 2 chosen on seeds 7-8); the mode's "matching number"
        counts the feature matches too; ID features = colour histograms of the frame (the seed's
        learned IDFU embeddings are out of scope); life cycle and stage 2 = LMOT's.
        """
        kw = {"detection_thresh": 0.4, "mode_threshold": 0.6, "appearance_first": True, "appearance_gate": 2.0,
              "consistency": False, "refine_motion": False, "cmc": "none", "relation_center": False,
              "relation_normalize": False}
        kw.update(renamed_overrides(cls, overrides))
        return cls(**kw)


class AMF(LMOT):
    """Adaptive motion filter tracker; ``update(dets, frame=None)`` as every 2D tracker.

    After each frame ``last_mode`` holds the :class:`~trackkit.association.adaptive.MotionMode` used and
    ``last_warp`` the camera-motion warp applied (identity when none).
    """

    # compact covariances (LMOT's fast path, bitwise equal to dense) until the first warp; a
    # camera-motion warp couples the position covariances, so the bank then turns dense for good
    compact_covariance = True

    def __init__(self, config: AMFConfig | None = None) -> None:
        cfg = config or AMFConfig()
        if cfg.cmc not in ("none", "ecc", "orb", "detections"):
            raise InputError(f"cmc must be none, ecc, orb or detections, not {cfg.cmc!r}", field="cmc")
        if cfg.appearance not in ("auto", "detector", "none"):
            raise InputError(f"appearance must be auto, detector or none, not {cfg.appearance!r}",
                             field="appearance")
        super().__init__(cfg)
        self.config: AMFConfig = cfg
        self.relation = RelationConfig(radius=cfg.relation_radius, radius_scale=cfg.relation_radius_scale,
                                       center=cfg.relation_center, normalize=cfg.relation_normalize,
                                       relation_weight=cfg.relation_weight,
                                       min_similarity=cfg.relation_min_similarity,
                                       min_appearance=cfg.min_appearance, class_aware=cfg.class_aware,
                                       method=cfg.matcher)  # type: ignore[arg-type]
        self.modes = ModeConfig(cfg.mode_threshold, cfg.mode_min_tracks)
        self.cmc = None if cfg.cmc == "none" else CameraMotionCompensator(
            CMCConfig(method=cfg.cmc, model=cfg.cmc_model, scale=cfg.cmc_scale))  # type: ignore[arg-type]
        self.histograms = HistogramConfig()
        self.last_mode = MotionMode.NORMAL
        self.last_warp = IDENTITY.copy()
        self.embedding_momentum = cfg.embedding_momentum
        # lazy histograms: only the abnormal frames' relation filter reads embeddings
        self._lazy = (cfg.lazy_appearance and cfg.appearance == "auto" and not cfg.appearance_first
                      and self.cmc is None)
        self._frames: tuple[np.ndarray | None, np.ndarray | None] = (None, None)  # (t-1, t)
        # last looks not computed yet: (frame, track ids, their boxes there), oldest first
        self._pending: list[tuple[np.ndarray, np.ndarray, np.ndarray, int]] = []  # + frame number
        self._shape: tuple[int, int] | None = None
        self._last_abnormal = -(10 ** 9)  # frame of the last abnormal frame

    def reset(self) -> None:
        super().reset()
        if self.bank.cov_width is None and self.compact_covariance:  # densified by a warp
            self.bank = TrackBank(self.model.kf.dim_x, cov_width=self.model.cov_width)
        if self.cmc is not None:
            self.cmc.reset()
        self.last_mode = MotionMode.NORMAL
        self.last_warp = IDENTITY.copy()
        self._frames = (None, None)
        self._pending = []
        self._last_abnormal = -(10 ** 9)

    def _dense_bank(self) -> TrackBank:
        """The bank, switched in place to dense covariances (before a warp); bitwise the same states."""
        self.bank.densify(self.model)
        return self.bank

    # -- pieces -------------------------------------------------------------------------------
    def _with_embeddings(self, dets: Detections, frame: np.ndarray | None) -> Detections:
        cfg = self.config
        if cfg.appearance == "none":
            return dets if dets.embeddings is None else Detections(
                dets.boxes, dets.scores, dets.classes, None, dets.boxes3d, dets.index, validate=False)
        if dets.embeddings is None and cfg.appearance == "auto" and frame is not None:
            emb = color_histogram_embeddings(frame, dets.boxes, self.histograms)
            dets = Detections(dets.boxes, dets.scores, dets.classes, emb, dets.boxes3d, dets.index,
                              has_2d=dets.has_2d, validate=False)
        bank = self.bank
        if dets.embeddings is not None and bank.embeddings is None:  # first embeddings seen
            bank.ensure_embeddings(dets.embeddings.shape[1])
        return dets

    def _compensate(self, predicted: np.ndarray, dets: Detections, high: np.ndarray,
                    reference: np.ndarray, frame: np.ndarray | None) -> np.ndarray:
        """Every-frame CMC: estimate prev -> current motion and warp all states."""
        bank = self.bank
        A = self.cmc.estimate(frame, cur_boxes=dets.boxes[high], prev_boxes=predicted[reference],
                              cur_embeddings=None if dets.embeddings is None else dets.embeddings[high],
                              prev_embeddings=None if bank.embeddings is None else bank.embeddings[reference])
        self.last_warp = A
        if len(bank) and not np.allclose(A, IDENTITY):
            bank = self._dense_bank()
            bank.x, bank.P = self.model.warp(bank.x, bank.P, A)
            predicted = self.model.boxes(bank.x)
        return predicted

    # -- LMOT's hooks ------------------------------------------------------------------------
    def _reference(self) -> np.ndarray:
        """Tracks seen in the previous frame: the mode's denominator and the relation neighbours."""
        bank = self.bank
        return (bank.time_since_update == 1) & (bank.state != TrackState.TENTATIVE)

    def _lazy_embeddings(self, dets: Detections, refresh: np.ndarray) -> Detections:
        """Abnormal frame, lazy appearance: histograms of this frame's detections, of the
        ``refresh`` tracks at their last detection box in the previous frame, and of the pending
        lost tracks' last looks."""
        cur = self._frames[1]
        if cur is None:
            return dets
        while self._pending:
            self._flush_oldest()
        emb = color_histogram_embeddings(cur, dets.boxes, self.histograms)
        self._store_track_embeddings(self._frames[0], refresh, self.bank.det_boxes[refresh])
        return Detections(dets.boxes, dets.scores, dets.classes, emb, dets.boxes3d, dets.index,
                          has_2d=dets.has_2d, validate=False)

    def _defer_last_looks(self, rows: np.ndarray) -> None:
        """Tracks ``rows`` go unmatched now: their look in the previous frame is computed later,
        if they are still lost when it leaves the bounded cache or an abnormal frame needs it."""
        prev = self._frames[0]
        if prev is None or not rows.size:
            return
        # entries older than max_age hold only deleted tracks: dropped unseen; beyond the memory
        # budget the oldest are computed now
        horizon = self.frame_count - self.config.max_age - 1
        self._pending = [e for e in self._pending if e[3] >= horizon]
        self._pending.append((prev, self.bank.ids[rows].copy(), self.bank.det_boxes[rows].copy(),
                              self.frame_count - 1))
        budget = self.config.appearance_cache_mb * 2 ** 20
        while len(self._pending) > 1 and sum(e[0].nbytes for e in self._pending) > budget:
            self._flush_oldest()

    def _flush_oldest(self) -> None:
        frame, ids, boxes, _ = self._pending.pop(0)
        bank = self.bank
        if not len(bank):
            return
        rows = np.minimum(np.searchsorted(bank.ids, ids), len(bank) - 1)  # ids grow with the rows
        keep = (bank.ids[rows] == ids) & (bank.time_since_update[rows] > 0)  # alive and still lost
        self._store_track_embeddings(frame, rows[keep], boxes[keep])

    def _store_track_embeddings(self, frame: np.ndarray | None, rows: np.ndarray, boxes: np.ndarray) -> None:
        """Embeddings of tracks ``rows``: histograms of ``boxes`` in ``frame``."""
        if frame is None or not rows.size:
            return
        bank = self.bank
        if bank.embeddings is None:
            bank.ensure_embeddings(self.histograms.dim)
        bank.embeddings[rows] = color_histogram_embeddings(frame, boxes, self.histograms)

    def finish_frame(self, dets: Detections, unmatched_dets: np.ndarray):
        if (self.config.out_of_view_hold and self._shape is not None and len(self.bank)
                and self.frame_count - self._last_abnormal <= self.config.max_age):
            self._hold_out_of_view()
        return super().finish_frame(dets, unmatched_dets)

    def _hold_out_of_view(self) -> None:
        """Lost (two frames or more) tracks predicted wholly outside the frame do not age."""
        bank = self.bank
        tsu = bank.time_since_update
        lost = (tsu >= 2) & (bank.state != TrackState.TENTATIVE)
        if not lost.any():
            return
        h, w = self._shape
        rows = np.flatnonzero(lost)
        b = self.model.boxes(bank.x[rows])
        lim = np.array([w, h], dtype=np.float64)
        outside = ((b[:, 2:] < 0.0) | (b[:, :2] > lim)).any(axis=1)  # wholly outside the frame
        c = (b[:, :2] + b[:, 2:]) * 0.5
        gap = np.maximum(np.maximum(-c, c - lim), 0.0)  # centre's distance outside, per axis
        near = (gap * gap).sum(axis=1) <= (self.config.out_of_view_margin * float(np.hypot(w, h))) ** 2
        tsu[rows[outside & near]] -= 1  # frozen: the next prediction adds the frame back

    def pre_association(self, dets: Detections, predicted: np.ndarray, frame: np.ndarray | None):
        self._shape = None if frame is None else frame.shape[:2]
        if self._lazy and dets.embeddings is None:
            self._frames = (self._frames[1], frame)
        else:
            dets = self._with_embeddings(dets, frame)
        self.last_warp = IDENTITY.copy()
        if self.cmc is not None:
            high = dets.scores >= self.config.high_thresh
            predicted = self._compensate(predicted, dets, high, self._reference(), frame)
        return dets, predicted

    def associate(self, predicted: np.ndarray, dets: Detections, high_rows: np.ndarray, low_rows: np.ndarray):
        """Stage 1 by IoU; abnormal frames: relation filter (Algorithm 1 l. 5-10); stage 2 as LMOT."""
        cfg, bank = self.config, self.bank
        reference = self._reference()
        all_rows = rows = np.arange(len(bank))
        all_high = high_rows
        feature = None
        if cfg.appearance_first:  # Algorithm 1 line 4: feature association before the mode check
            feature = appearance_stage(bank, predicted, dets, rows, high_rows, cfg.appearance_thresh,
                                       cfg.appearance_gate, cfg.class_aware, cfg.matcher)  # type: ignore[arg-type]
            rows, high_rows = feature.unmatched_tracks, feature.unmatched_dets
        first = associate(self.cost_function(predicted, dets, cfg.fuse_score), rows, high_rows,
                          cfg.match_thresh_high, cfg.matcher)  # type: ignore[arg-type]
        n_matched = int(reference[first.pairs[:, 0]].sum())
        if feature is not None:
            n_matched += int(reference[feature.pairs[:, 0]].sum())
        self.last_mode = select_mode(n_matched, int(reference.sum()), self.modes)
        make_cost = lambda pred: self.cost_function(pred, dets, cfg.fuse_score)
        res = None
        abnormal = self.last_mode == MotionMode.ABNORMAL and high_rows.size
        if abnormal:
            rel_dets = dets
            if self._lazy and dets.embeddings is None:
                rel_dets = self._lazy_embeddings(dets, np.flatnonzero(bank.time_since_update == 1))
            res = relation_stage(bank, self.model, predicted, rel_dets, rows, high_rows, self.relation,
                                 reference, iou_limit=cfg.match_thresh_high, consistency=cfg.consistency,
                                 make_cost=make_cost, iou_first=first,
                                 layout=None if feature is None else (all_rows, all_high),
                                 prepare_warp=self._dense_bank)
        elif cfg.refine_motion:
            res = refine_global_motion(bank, self.model, predicted, dets, first, rows, high_rows, make_cost,
                                       cfg.match_thresh_high, prepare_warp=self._dense_bank)
        if res is not None:
            first = res.association
            if res.warp is not None:
                predicted = self.model.boxes(bank.x)
                self.last_warp = compose(res.warp, self.last_warp)
        if feature is not None and len(feature.pairs):
            first = Association(np.concatenate([feature.pairs, first.pairs]), first.unmatched_tracks,
                                first.unmatched_dets)
        pool = np.concatenate([low_rows, first.unmatched_dets])
        second = associate(self.cost_function(predicted, dets, False), first.unmatched_tracks, pool,
                           cfg.match_thresh_low, cfg.matcher)  # type: ignore[arg-type]
        if self.last_mode == MotionMode.ABNORMAL:
            self._last_abnormal = self.frame_count
        recent = self.frame_count - self._last_abnormal <= cfg.max_age  # camera moved abruptly lately
        if (recent and cfg.reacquire_gate is not None and second.unmatched_tracks.size
                and second.unmatched_dets.size):
            ut = second.unmatched_tracks
            ut = ut[(bank.time_since_update[ut] >= 2) & (bank.state[ut] != TrackState.TENTATIVE)]
            ud = second.unmatched_dets[dets.scores[second.unmatched_dets] >= cfg.new_track_thresh]
            # geometry only: no embedding is read, so calm frames stay free of histograms
            third = reacquire_stage(predicted, dets, ut, ud, cfg.reacquire_gate,
                                    method=cfg.matcher)  # type: ignore[arg-type]
            if len(third.pairs):
                keep_t = ~np.isin(second.unmatched_tracks, third.pairs[:, 0])
                keep_d = ~np.isin(second.unmatched_dets, third.pairs[:, 1])
                second = Association(np.concatenate([second.pairs, third.pairs]),
                                     second.unmatched_tracks[keep_t], second.unmatched_dets[keep_d])
        if self._lazy and not abnormal and dets.embeddings is None and second.unmatched_tracks.size:
            # tracks lost in this frame keep the look of their last sighting (frame t-1)
            self._defer_last_looks(second.unmatched_tracks[reference[second.unmatched_tracks]])
        return first, second


@renamed_settings(output_lost="report_lost")
@dataclass
class LMOTCMCConfig(AMFConfig):
    """``lmot+cmc``: LMOT with every-frame camera-motion compensation (ECC), no relation filter."""

    mode_threshold: float = 0.0
    refine_motion: bool = False
    cmc: str = "ecc"
    appearance: str = "none"


register_tracker("amf", AMF, AMFConfig)
register_tracker("lmot+cmc", AMF, LMOTCMCConfig)
