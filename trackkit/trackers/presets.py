"""``bytetrack`` and ``botsort``: the trackers people ask for by name, composed from trackkit's pieces.

Both are :class:`~.lmot.LMOT` (Kalman prediction, the score cascade of
:mod:`trackkit.association.cascade`, the batched :class:`~trackkit.lifecycle.TrackBank`) with the
originals' published defaults and association order:

1. high detections against the confirmed tracks (tracked and lost), IoU distance fused with the
   score (and, for BoT-SORT, with appearance), limit 0.8;
2. low detections against the confirmed tracks still unmatched that were *tracked* in the
   previous frame (lost tracks are not offered to low detections), plain IoU, limit 0.5;
3. the high detections left against the unconfirmed (one-frame-old) tracks, limit 0.7;
   unconfirmed tracks left unmatched are deleted;
4. births from the remaining high detections with score >= ``new_track_thresh``; a track is
   confirmed (and reported) on its second matched frame, every track of the first frame at once;
5. duplicate removal: a tracked and a lost track with IoU > ``duplicate_iou`` lose the younger.

``make_tracker("bytetrack")``, ``make_tracker("botsort")``; every setting can be overridden as
for any tracker (``--set``). BoT-SORT uses appearance when the detections carry embeddings (a ReID
model: :mod:`trackkit.detectors.reid`, ``--reid MODEL``) and camera-motion compensation when
``update`` gets the frame; without either it is ByteTrack with BoT-SORT's thresholds.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..association.cascade import Association, associate
from ..core import Detections
from ..errors import InputError
from ..geometry.boxes2d import iou_matrix
from ..lifecycle import _CONFIRMED, _LOST, _TENTATIVE
from ..motion.cmc import IDENTITY, CameraMotionCompensator, CMCConfig
from . import register_tracker
from .base import renamed_settings
from .lmot import LMOT, LMOTConfig

__all__ = ["BoTSORT", "BoTSORTConfig", "ByteTrack", "ByteTrackConfig"]


@renamed_settings(output_lost="report_lost")
@dataclass
class ByteTrackConfig(LMOTConfig):
    """ByteTrack (Zhang et al., ECCV 2022) defaults: the reference ``BYTETracker`` on MOT17.

    How ``make_tracker("bytetrack")`` differs from the original implementation
    (``ifzhang/ByteTrack``, ``yolox/tracker/byte_tracker.py``):

    ============================  ===================================  ==================================
    part                          original                             trackkit ``bytetrack``
    ============================  ===================================  ==================================
    high / low split              ``score > 0.5`` / ``0.1 < s < 0.5``  ``s >= 0.5`` / ``0.1 <= s < 0.5``
    birth                         high leftovers, ``s >= 0.6``         same (``new_track_thresh``)
    stage 1 (high x tracked+lost) ``1 - IoU`` x score, JV, 0.8         same (``fuse_score``, ``lap`` JV)
    stage 2 (low x tracked)       ``1 - IoU``, 0.5                     same (lost tracks excluded)
    unconfirmed x high leftovers  ``1 - IoU`` x score, 0.7             same (``match_thresh_unconfirmed``)
    Kalman                        DeepSORT xyah, 1/20, 1/160           same model (``motion="xyah"``)
    lost tracks                   height velocity zeroed, 30 frames    same (``freeze_lost_scale``,
                                                                       ``max_age``; frame-rate scaling
                                                                       of the buffer not applied)
    confirmation / report         2nd matched frame; frame 1 at once   same (``min_hits=1``)
    duplicate removal             tracked vs lost, IoU > 0.85          same (``duplicate_iou``)
    output boxes                  Kalman state after update            same
    classes                       one class                            ``class_aware`` available
    demo post-filter              area > 10, w/h <= 1.6 (eval script)  not applied (not the tracker's)
    ============================  ===================================  ==================================

    Attributes:
        match_thresh_unconfirmed: cost limit of the unconfirmed tracks against the high
            detections left by stage 1 (ByteTrack: 0.7).
        duplicate_iou: a tracked and a lost track overlapping with IoU above this are
            duplicates; the younger is deleted (ByteTrack: 0.85; 1: no removal).
    """

    high_thresh: float = 0.5
    low_thresh: float = 0.1
    new_track_thresh: float = 0.6
    match_thresh_high: float = 0.8
    match_thresh_low: float = 0.5
    max_age: int = 30
    min_hits: int = 1
    fuse_score: bool = True
    motion: str = "xyah"
    freeze_lost_scale: bool = True
    match_thresh_unconfirmed: float = 0.7
    duplicate_iou: float = 0.85


class ByteTrack(LMOT):
    """ByteTrack's association order on LMOT's pipeline (see :class:`ByteTrackConfig`)."""

    def __init__(self, config: ByteTrackConfig | None = None) -> None:
        super().__init__(config or ByteTrackConfig())

    def associate(self, predicted: np.ndarray, dets: Detections, high_rows: np.ndarray, low_rows: np.ndarray):
        cfg, bank = self.config, self.bank
        state = bank.state  # the previous frame's states: CONFIRMED = tracked, LOST, TENTATIVE
        confirmed = np.flatnonzero(state != _TENTATIVE)
        unconfirmed = np.flatnonzero(state == _TENTATIVE)
        stage1 = self.cost_function(predicted, dets, cfg.fuse_score, appearance=True)
        first = associate(stage1, confirmed, high_rows, cfg.match_thresh_high, cfg.matcher)
        tracked_left = first.unmatched_tracks[state[first.unmatched_tracks] == _CONFIRMED]
        second = associate(self.cost_function(predicted, dets, False), tracked_left, low_rows,
                           cfg.match_thresh_low, cfg.matcher)
        third = associate(stage1, unconfirmed, first.unmatched_dets, cfg.match_thresh_unconfirmed,
                          cfg.matcher)
        matched = np.concatenate([first.pairs, third.pairs])
        # LMOT's _step updates first.pairs + second.pairs and births from second.unmatched_dets
        return (Association(matched, third.unmatched_tracks, third.unmatched_dets),
                Association(second.pairs, second.unmatched_tracks, third.unmatched_dets))

    def prune_tracks(self) -> None:
        cfg, bank = self.config, self.bank
        if cfg.duplicate_iou >= 1.0 or len(bank) < 2:
            return
        tsu = bank.time_since_update
        tracked = np.flatnonzero(tsu == 0)
        lost = np.flatnonzero(bank.state == _LOST)
        if not tracked.size or not lost.size:
            return
        boxes = bank.boxes(self.model)
        t, k = np.nonzero(iou_matrix(boxes[tracked], boxes[lost]) > cfg.duplicate_iou)
        if not t.size:
            return
        duration = bank.age - tsu  # frames from birth to the last match
        tracked_older = duration[tracked[t]] > duration[lost[k]]
        dead = np.zeros(len(bank), dtype=bool)
        dead[lost[k[tracked_older]]] = True
        dead[tracked[t[~tracked_older]]] = True
        bank.remove(dead)


@renamed_settings(output_lost="report_lost")
@dataclass
class BoTSORTConfig(ByteTrackConfig):
    """BoT-SORT (Aharon et al., 2022) defaults: the reference ``BoTSORT`` on MOT17 (``tools/track.py``).

    How ``make_tracker("botsort")`` differs from the original implementation
    (``NirAharon/BoT-SORT``, ``tracker/bot_sort.py``, ``tracker/gmc.py``):

    ============================  =========================================  ===============================
    part                          original                                   trackkit ``botsort``
    ============================  =========================================  ===============================
    thresholds                    high 0.6, low 0.1, new 0.7, match 0.8      same
    stage 1 cost                  ``min(IoU dist x score, emb / 2)``; emb    same (``appearance_fusion=
                                  only if <= 0.25 and IoU dist <= 0.5        "min"``, 0.25, 0.5)
    stage 2 / unconfirmed         IoU 0.5 / fused 0.7                        same
    embeddings                    FastReID (SBS-S50) on crops, EMA 0.9       any ONNX/torch model on crops
                                                                             (``--reid``), EMA 0.9; low-score
                                                                             matches update it too
    Kalman                        xywh (width and height noise)              xyah (DeepSORT model)
    camera motion                 sparse optical flow, similarity, /2        ECC (ORB retry), similarity,
                                                                             x0.5; only when frames are given
    duplicate removal, life cycle as ByteTrack                               as ``bytetrack``
    ============================  =========================================  ===============================

    Without embeddings and frames (MOTChallenge detection files) it is ``bytetrack`` with
    BoT-SORT's thresholds, as the original with ``--with-reid`` off and no images.

    Attributes:
        cmc: "ecc" | "orb": camera-motion compensation from the frames passed to ``update``
            (frames absent: none); "detections": from the detection boxes every frame; "none".
        cmc_model: "translation" | "similarity" | "affine" | "homography".
        cmc_scale: frame downscale for the compensation (BoT-SORT: 1/2).
    """

    high_thresh: float = 0.6
    new_track_thresh: float = 0.7
    appearance_fusion: str = "min"
    appearance_max_distance: float = 0.25
    appearance_iou_gate: float = 0.5
    embedding_momentum: float = 0.9
    cmc: str = "ecc"
    cmc_model: str = "similarity"
    cmc_scale: float = 0.5

    def __post_init__(self) -> None:
        super().__post_init__()
        if self.cmc not in ("none", "ecc", "orb", "detections"):
            raise InputError(f"cmc must be none, ecc, orb or detections, not {self.cmc!r}", field="cmc")


class BoTSORT(ByteTrack):
    """BoT-SORT: ByteTrack's order + appearance (min fusion) + camera-motion compensation."""

    compact_covariance = False  # the camera-motion warp couples the position covariances
    uses_frames = True  # track_video passes the images to update() (camera-motion compensation)

    def __init__(self, config: BoTSORTConfig | None = None) -> None:
        cfg = config or BoTSORTConfig()
        super().__init__(cfg)
        self.cmc = None if cfg.cmc == "none" else CameraMotionCompensator(
            CMCConfig(method=cfg.cmc, model=cfg.cmc_model, scale=cfg.cmc_scale))  # type: ignore[arg-type]
        self.last_warp = IDENTITY.copy()

    def reset(self) -> None:
        super().reset()
        if self.cmc is not None:
            self.cmc.reset()
        self.last_warp = IDENTITY.copy()

    def pre_association(self, dets: Detections, predicted: np.ndarray, frame: np.ndarray | None):
        self.last_warp = IDENTITY
        if self.cmc is None or (frame is None and self.config.cmc != "detections"):
            return dets, predicted
        bank = self.bank
        high = dets.scores >= self.config.high_thresh
        A = self.cmc.estimate(frame, cur_boxes=dets.boxes[high], prev_boxes=predicted)
        self.last_warp = A
        if len(bank) and not np.allclose(A, IDENTITY):
            bank.x, bank.P = self.model.warp(bank.x, bank.P, A)
            predicted = bank.boxes(self.model)
        return dets, predicted


register_tracker("bytetrack", ByteTrack, ByteTrackConfig)
register_tracker("botsort", BoTSORT, BoTSORTConfig)
