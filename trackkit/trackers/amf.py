"""AMF: UAVMOT's adaptive motion filter tracker (seed ``004_1cca9724dae8e470.txt`` §3.3, Algorithm 1).

LMOT's pipeline (Kalman prediction, two-stage IoU cascade, life cycle: :class:`~.lmot.LMOT`) with
UAVMOT's per-frame mode selection in front of stage 1: when fewer than ``p = 0.6`` of the tracks
seen in the previous frame find an IoU match, the frame is *abnormal* and the local relation
filter (relative relation vectors fused with appearance, JV) replaces the IoU stage 1
(:func:`trackkit.motion.adaptive.relation_stage`). Stage 2 (low-score detections, IoU) and the
life cycle are LMOT's own.

Beyond the seed (all configurable):

* ``consistency``: relation matches are checked for one global motion; when found, all states
  are warped by it and IoU association is redone (camera-motion compensation from detections);
  tracks matched by the relation filter alone restart their motion state at the detection.
* ``refine_motion``: in normal frames a global motion fitted to the IoU matches is applied when
  it is not negligible (steady rotation / zoom; :func:`trackkit.motion.adaptive.refine_global_motion`).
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

from ..association.appearance import HistogramConfig, color_histogram_embeddings
from ..association.cascade import associate
from ..association.relation import RelationConfig
from ..core import Detections, TrackState
from ..errors import InputError
from ..motion.adaptive import ModeConfig, MotionMode, refine_global_motion, relation_stage, select_mode
from ..motion.cmc import IDENTITY, CameraMotionCompensator, CMCConfig, compose
from . import register_tracker
from .lmot import LMOT, LMOTConfig

__all__ = ["AMF", "AMFConfig"]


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
            when it is not negligible (beyond seed; :func:`~trackkit.motion.adaptive.refine_global_motion`).
        cmc: "none" | "ecc" | "orb" | "detections": compensate every frame (beyond seed).
        cmc_model: "translation" | "similarity" | "affine" | "homography" (frame-based CMC).
        cmc_scale: frame downscale for CMC.
        appearance: "auto" (detector embeddings, else histograms from frames) | "detector" | "none".
        embedding_momentum: EMA momentum of track embeddings.
    """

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


class AMF(LMOT):
    """Adaptive motion filter tracker; ``update(dets, frame=None)`` as every 2D tracker.

    After each frame ``last_mode`` holds the :class:`~trackkit.motion.adaptive.MotionMode` used and
    ``last_warp`` the camera-motion warp applied (identity when none).
    """

    compact_covariance = False  # camera-motion warps couple the position covariances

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

    def reset(self) -> None:
        super().reset()
        if self.cmc is not None:
            self.cmc.reset()
        self.last_mode = MotionMode.NORMAL
        self.last_warp = IDENTITY.copy()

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
            bank.embedding_dim = dets.embeddings.shape[1]
            bank.embeddings = np.zeros((len(bank), bank.embedding_dim))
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
            bank.x, bank.P = self.model.warp(bank.x, bank.P, A)
            predicted = self.model.boxes(bank.x)
        return predicted

    # -- LMOT's hooks ------------------------------------------------------------------------
    def _reference(self) -> np.ndarray:
        """Tracks seen in the previous frame: the mode's denominator and the relation neighbours."""
        bank = self.bank
        return (bank.time_since_update == 1) & (bank.state != TrackState.TENTATIVE)

    def pre_association(self, dets: Detections, predicted: np.ndarray, frame: np.ndarray | None):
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
        rows = np.arange(len(bank))
        first = associate(self.cost_function(predicted, dets, cfg.fuse_score), rows, high_rows,
                          cfg.match_thresh_high, cfg.matcher)  # type: ignore[arg-type]
        n_matched = int(reference[first.pairs[:, 0]].sum())
        self.last_mode = select_mode(n_matched, int(reference.sum()), self.modes)
        make_cost = lambda pred: self.cost_function(pred, dets, cfg.fuse_score)
        res = None
        if self.last_mode == MotionMode.ABNORMAL and high_rows.size:
            res = relation_stage(bank, self.model, predicted, dets, rows, high_rows, self.relation,
                                 reference, iou_limit=cfg.match_thresh_high, consistency=cfg.consistency,
                                 make_cost=make_cost, iou_first=first)
        elif cfg.refine_motion:
            res = refine_global_motion(bank, self.model, predicted, dets, first, rows, high_rows, make_cost,
                                       cfg.match_thresh_high)
        if res is not None:
            first = res.association
            if res.warp is not None:
                predicted = self.model.boxes(bank.x)
                self.last_warp = compose(res.warp, self.last_warp)
        pool = np.concatenate([low_rows, first.unmatched_dets])
        second = associate(self.cost_function(predicted, dets, False), first.unmatched_tracks, pool,
                           cfg.match_thresh_low, cfg.matcher)  # type: ignore[arg-type]
        return first, second


@dataclass
class LMOTCMCConfig(AMFConfig):
    """``lmot+cmc``: LMOT with every-frame camera-motion compensation (ECC), no relation filter."""

    mode_threshold: float = 0.0
    refine_motion: bool = False
    cmc: str = "ecc"
    appearance: str = "none"


register_tracker("amf", AMF, AMFConfig)
register_tracker("lmot+cmc", AMF, LMOTCMCConfig)
