"""LMOT's two-stage online association (seed ``002_4e0012e449358679.txt`` §III-E, §IV-C).

Kalman prediction, IoU distance, Jonker-Volgenant matching in two stages: high-confidence
detections (score >= 0.3) against all active and lost tracks (cost limit 0.8), then the
low-confidence and still unmatched detections against the remaining tracks (limit 0.7).
Unmatched high-confidence detections start tracks; unmatched tracks stay in a lost buffer for
30 frames. The detector network itself (DLA-34 + linear transformer) is out of scope here: the
tracker consumes detection files or a detector adapter.

The defaults keep trackkit's measured choices where the paper is silent or they measured better
(the 0.1 score floor, no output of lost tracks, frozen scale of lost tracks); the cascade split,
the birth threshold, the confirmation delay and the lost buffer (``high_thresh`` 0.9,
``new_track_thresh`` 0.7, ``min_hits`` 2, ``max_age`` 10) were chosen by leave-one-sequence-out
cross-validation on the five MOT15 sequences with ground truth (``trackkit sweep``; selection score
the mean of MOTA, IDF1 and HOTA; issue 14, ``benchmarks/RESULTS.md``), never on all of them at once
and never per sequence. :meth:`LMOTConfig.paper`
(``make_tracker("lmot", preset="paper")``) is the paper as written, each interpretation named there.
Both are measured on MOT15 in ``benchmarks/RESULTS.md``.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from ..association.cascade import SPARSE_MIN_PAIRS, two_stage
from ..association.costs import (
    COST_FUNCTIONS,
    check_appearance_settings,
    embedding_distance,
    fuse_appearance,
    fuse_score,
    gate_classes,
    pair_embedding_distance,
)
from ..association.sparse import sparse_iou_distance
from ..core import Detections, Tracks
from ..errors import InputError
from ..lifecycle import _CONFIRMED, _LOST, LifecycleConfig
from .base import BoxTracker, make_motion_model, renamed_overrides, renamed_settings


@renamed_settings(output_lost="report_lost")
@dataclass
class LMOTConfig:
    """LMOT association settings; defaults from seed ``002_…`` §IV-C unless noted.

    Attributes:
        high_thresh: detections at or above start stage 1 (paper: 0.3; default 0.9, chosen by
            leave-one-sequence-out on MOT15, where every detection scores >= 0.5).
        low_thresh: detections below are not associated at all (ByteTrack's floor, not in the paper).
        new_track_thresh: unmatched detections at or above start tracks (paper: the high ones;
            default 0.7, chosen with ``high_thresh``).
        match_thresh_high / match_thresh_low: JV cost limits of stage 1 / 2 (paper: 0.8 / 0.7).
        max_age: frames an unmatched track stays in the lost buffer (paper: 30; default 10,
            chosen by leave-one-sequence-out on MOT15).
        min_hits: consecutive matches after birth before a track is confirmed (SORT: 3; default 2,
            chosen by leave-one-sequence-out on MOT15).
        report_streak: a confirmed track is reported once matched in this many consecutive
            frames (after birth and again after a miss; SORT's reporting rule). ``None``
            (default) means ``min_hits``: one setting, so lowering ``min_hits`` also lowers the
            reporting delay instead of being silently undone by it (issue 16). With ``min_hits``
            3 (SORT's) and the SORT Kalman model everything but the paper's association equals
            SORT, which isolates LMOT's contribution; measured on MOT15 in RESULTS.md. See
            :meth:`LMOTConfig.reporting_streak`.
        cost: "iou" | "giou" | "diou" distance.
        fuse_score: weight IoU by detection score in stage 1 (ByteTrack's MOT17 setting; off).
        motion: Kalman model, "sort" (SORT's xysr) or "xyah" (height-proportional noise).
        matcher: "jv" | "hungarian" | "greedy".
        class_aware: only associate tracks and detections of the same class.
        report_lost: also report lost tracks with their predicted boxes (det_index -1), as the 3D
            trackers' ``report_lost`` (the old name ``output_lost`` is a deprecated alias).
        freeze_lost_scale: zero the scale velocity of lost tracks before predicting, so a box
            coasting through an occlusion does not grow or shrink without evidence (ByteTrack's
            practice; measured on MOT15: +0.2 MOTA, +0.5 IDF1).
        output_detection_boxes: report matched tracks with their detection's box instead of
            the Kalman-filtered box.
        motion_cue: "kalman" (the paper, §III-E: IoU of Kalman-predicted track boxes with the
            detections) or "displacement": when the detections carry ``previous_boxes`` (a
            detector's tracking head, LMOT §III-D / CenterTrack), IoU of each track's
            previous-frame box with each detection moved back by its displacement (frames
            without ``previous_boxes`` fall back to "kalman"). Not in the paper's association.
        appearance_fusion: how detection embeddings (``Detections.embeddings``, e.g. from a ReID
            model, :mod:`trackkit.detectors.reid`) enter stage 1: "none" (default: IoU only,
            embeddings ignored), "min" (BoT-SORT: the smaller of the IoU and the embedding
            distance) or "weighted" (``(1 - appearance_weight)`` IoU + ``appearance_weight``
            embedding distance; pairs beyond ``appearance_max_distance`` forbidden). The
            embedding distance is ``(1 - cos) / 2`` of the detection's and the track's
            (moving-average) embedding; appearance is consulted only for pairs passing
            ``appearance_iou_gate``; frames without embeddings associate by IoU alone. Stage 2
            (low scores) stays IoU only. See :func:`trackkit.association.costs.fuse_appearance`.
        appearance_weight: the embedding distance's weight with ``appearance_fusion="weighted"``.
        appearance_max_distance: embedding distances above this are not used ("min") or forbid
            the pair ("weighted") (BoT-SORT's appearance threshold 0.25).
        appearance_iou_gate: appearance is consulted only for pairs whose IoU distance is at most
            this (BoT-SORT's proximity threshold 0.5: IoU >= 0.5).
        embedding_momentum: exponential moving average of the track embeddings,
            ``e <- m e + (1 - m) e_det`` (renormalised; BoT-SORT's 0.9; used when appearance is on).
    """

    high_thresh: float = 0.9
    low_thresh: float = 0.1
    new_track_thresh: float = 0.7
    match_thresh_high: float = 0.8
    match_thresh_low: float = 0.7
    max_age: int = 10
    min_hits: int = 2
    cost: str = "iou"
    fuse_score: bool = False
    motion: str = "sort"
    matcher: str = "jv"
    class_aware: bool = False
    report_lost: bool = False
    output_detection_boxes: bool = False
    report_streak: int | None = None
    freeze_lost_scale: bool = True
    motion_cue: str = "kalman"
    appearance_fusion: str = "none"
    appearance_weight: float = 0.5
    appearance_max_distance: float = 0.25
    appearance_iou_gate: float = 0.5
    embedding_momentum: float = 0.9

    def __post_init__(self) -> None:
        check_appearance_settings(self)
        if self.motion_cue not in ("kalman", "displacement"):
            raise InputError(f"motion_cue must be 'kalman' or 'displacement', got {self.motion_cue!r}",
                             field="motion_cue")
        if self.min_hits < 0:
            raise InputError(f"min_hits must be >= 0, got {self.min_hits}", field="min_hits")
        if self.report_streak is not None and self.report_streak < 0:
            raise InputError(f"report_streak must be >= 0 or None, got {self.report_streak}",
                             field="report_streak")

    @property
    def reporting_streak(self) -> int:
        """The one reporting rule: matched in the last ``report_streak`` frames (``min_hits`` if unset).

        A track is reported in frame ``t`` when it is confirmed, matched in ``t`` and its hit
        streak is at least this value; during the first ``reporting_streak`` frames of a sequence
        every matched track is reported (SORT's start-up rule, no warm-up delay).
        ``report_lost`` adds the lost tracks on top and never removes a reported one.
        """
        return self.min_hits if self.report_streak is None else self.report_streak

    @classmethod
    def paper(cls, **overrides: Any) -> LMOTConfig:
        """LMOT's association as written (seed ``002_4e0012e449358679.txt`` §III-E, §IV-C, Fig. 1).

        Where the seed speaks (literal):

        - two stages, stage 1 the detections with score >= 0.3 against all active and lost
          tracklets, stage 2 "the low-confidence and unmatched detections" against the rest:
          ``high_thresh=0.3``, ``low_thresh=-inf`` (every lower score, no ByteTrack 0.1 floor);
        - Kalman-predicted boxes (``motion_cue="kalman"``), IoU distance, Jonker-Volgenant,
          matching thresholds 0.8 / 0.7 (§III-E, §IV-C);
        - unmatched tracklets kept 30 frames (``max_age=30``, §IV-C);
        - Fig. 1 / §I: LMOT "infer[s] their location even when they are fully occluded", i.e.
          the Kalman-predicted boxes of lost tracklets are output (``report_lost=True``; for
          every frame they are kept, the seed giving no shorter horizon).

        Where it is silent (interpretations, each named):

        - confirmation: §III-E initialises unmatched detections "as new tracklets" and describes
          no probation, so a tracklet is reported from its first frame: ``min_hits=0`` (and
          ``report_streak`` None, i.e. 0; an overridden ``min_hits`` carries the reporting
          delay with it). SORT's 3-frame delay is not in the paper;
        - birth: "we initialize unmatched detections" has no score qualifier; read as the
          high-confidence ones (``new_track_thresh=0.3``), the stage-1 "prioritize
          high-confidence" framing; ``new_track_thresh=-inf`` gives the all-detections reading;
        - Kalman model: "Kalman filter [8]" without a state; SORT's ``xysr`` box model
          (``motion="sort"``) and no scale freeze of lost tracks (``freeze_lost_scale=False``:
          plain prediction, no ByteTrack extra);
        - output boxes: the tracklets' (filtered) boxes, ``output_detection_boxes=False``;
          one class (pedestrians): ``class_aware=False``; no score fusion (``fuse_score=False``).

        Measured on MOT15 (``benchmarks/RESULTS.md``): combined MOTA -89.7 against the defaults'
        48.2, nearly all of it from reporting every lost tracklet's prediction for 30 frames
        (41.1 with ``report_lost=False``); the 0.1 floor never binds there (all scores >= 0.5).

        ``overrides`` replace fields afterwards (validated by ``__post_init__``).
        """
        base = {"high_thresh": 0.3, "low_thresh": float("-inf"), "new_track_thresh": 0.3,
                "match_thresh_high": 0.8, "match_thresh_low": 0.7, "max_age": 30,
                "min_hits": 0, "report_streak": None, "cost": "iou", "fuse_score": False,
                "motion": "sort", "matcher": "jv", "class_aware": False, "report_lost": True,
                "output_detection_boxes": False, "freeze_lost_scale": False, "motion_cue": "kalman"}
        return cls(**{**base, **renamed_overrides(cls, overrides)})


class LMOT(BoxTracker):
    """Two-stage (score cascade) tracker of LMOT, composed from the shared core."""

    side_by_side = True  # all state is per track (subclasses with frame-global steps do not inherit it)

    def __init__(self, config: LMOTConfig | None = None) -> None:
        self.config = config or LMOTConfig()
        super().__init__(make_motion_model(self.config.motion))
        self.lifecycle = LifecycleConfig(min_hits=self.config.min_hits, max_age=self.config.max_age,
                                         tentative_max_age=0)
        self._cost = COST_FUNCTIONS[self.config.cost]
        if self.config.appearance_fusion != "none":
            self.embedding_momentum = self.config.embedding_momentum

    def cost_function(self, predicted: np.ndarray, dets: Detections, fuse: bool, appearance: bool = False):
        """The cost used by both stages: IoU-family distance, optional score fusion, optional
        appearance fusion (``appearance``: when ``appearance_fusion`` is set and both the
        detections and the bank carry embeddings) and class gate."""
        cfg, bank = self.config, self.bank
        appearance = (appearance and cfg.appearance_fusion != "none" and dets.embeddings is not None
                      and bank.embeddings is not None)

        def cost(track_rows: np.ndarray, det_rows: np.ndarray) -> np.ndarray:
            c = self._frame_cost(predicted, dets)
            if c is None:
                c = self._cost(predicted[track_rows], dets.boxes[det_rows])
            else:  # entries depend only on their own pair: slicing equals recomputing
                c = c[track_rows[:, None], det_rows]
            motion = fuse_score(c, dets.scores[det_rows]) if fuse else c
            if appearance:
                emb, valid = embedding_distance(bank.embeddings[track_rows], dets.embeddings[det_rows])
                motion = fuse_appearance(motion, c, emb, valid, cfg.appearance_fusion, cfg.appearance_weight,
                                         cfg.appearance_max_distance, cfg.appearance_iou_gate)
            c = motion
            if cfg.class_aware:
                c = gate_classes(c, bank.classes[track_rows], dets.classes[det_rows])
            return c

        # with appearance_iou_gate >= 1 pairs without overlap can match by looks: no sparse form
        if cfg.cost == "iou" and not (appearance and cfg.appearance_iou_gate >= 1.0):
            def sparse(track_rows: np.ndarray, det_rows: np.ndarray):
                i, j, c = sparse_iou_distance(predicted[track_rows], dets.boxes[det_rows])
                iou_c = c
                if fuse:
                    c = 1.0 - (1.0 - c) * dets.scores[det_rows[j]]
                if appearance:  # unlisted pairs have IoU 0, outside the gate (< 1): they stay at cost 1
                    emb, valid = pair_embedding_distance(bank.embeddings[track_rows[i]],
                                                         dets.embeddings[det_rows[j]])
                    c = fuse_appearance(c, iou_c, emb, valid, cfg.appearance_fusion, cfg.appearance_weight,
                                        cfg.appearance_max_distance, cfg.appearance_iou_gate)
                    keep = np.isfinite(c)
                    i, j, c = i[keep], j[keep], c[keep]
                if cfg.class_aware:
                    same = bank.classes[track_rows[i]] == dets.classes[det_rows[j]]
                    i, j, c = i[same], j[same], c[same]
                return i, j, c

            cost.sparse = sparse  # type: ignore[attr-defined]
        return cost

    _frame_cache: tuple | None = None

    def _frame_cost(self, predicted: np.ndarray, dets: Detections) -> np.ndarray | None:
        """The full tracks x detections cost of this frame, computed once and shared by both
        stages (None for large frames, where the stages' sparse or subset costs are cheaper)."""
        cache = self._frame_cache
        if cache is not None and cache[0] is predicted and cache[1] is dets:
            return cache[2]
        if len(predicted) * len(dets) >= SPARSE_MIN_PAIRS:
            return None
        full = self._cost(predicted, dets.boxes)
        self._frame_cache = (predicted, dets, full)
        return full

    def _step(self, dets: Detections, frame: np.ndarray | None) -> Tracks:
        cfg, bank = self.config, self.bank
        if cfg.freeze_lost_scale:
            lost = bank.state == _LOST
            if np.count_nonzero(lost):
                bank.x[lost, self.model.scale_velocity_index] = 0.0
        use_disp = cfg.motion_cue == "displacement" and dets.previous_boxes is not None
        if use_disp:  # the tracks' boxes of the previous frame, before this frame's prediction
            ids_before = bank.ids.copy()
            prev_boxes = bank.boxes(self.model) if len(bank) else np.zeros((0, 4))
        predicted = self.predict_tracks()
        dets, predicted = self.pre_association(dets, predicted, frame)
        if cfg.appearance_fusion != "none" and dets.embeddings is not None:
            bank.ensure_embeddings(dets.embeddings.shape[1])
        high = dets.scores >= cfg.high_thresh
        low = ~high & (dets.scores >= cfg.low_thresh)
        if use_disp and dets.previous_boxes is not None:
            if len(ids_before) != len(bank):  # predict_tracks dropped non-finite tracks
                prev_boxes = prev_boxes[np.isin(ids_before, bank.ids)]
            moved = Detections(dets.previous_boxes, dets.scores, dets.classes, dets.embeddings, validate=False)
            first, second = self.associate(prev_boxes, moved, high.nonzero()[0], low.nonzero()[0])
        else:
            first, second = self.associate(predicted, dets, high.nonzero()[0], low.nonzero()[0])
        pairs = np.concatenate([first.pairs, second.pairs])
        bank.update(pairs[:, 0], dets, pairs[:, 1], self.model, embedding_momentum=self.embedding_momentum)
        return self.finish_frame(dets, second.unmatched_dets)

    # hooks for trackers built on LMOT's pipeline (AMF: trackkit/trackers/amf.py)
    embedding_momentum: float | None = None

    def pre_association(self, dets: Detections, predicted: np.ndarray, frame: np.ndarray | None):
        """After prediction, before association: may add embeddings or warp the states (CMC)."""
        return dets, predicted

    def prune_tracks(self) -> None:
        """After this frame's births and life-cycle step, before reporting: may delete tracks
        (ByteTrack's duplicate removal: :mod:`.presets`)."""

    def associate(self, predicted: np.ndarray, dets: Detections, high_rows: np.ndarray, low_rows: np.ndarray):
        """LMOT's two-stage cascade; returns ``(first, second)`` :class:`~..association.cascade.Association`."""
        cfg = self.config
        cost = self.cost_function(predicted, dets, cfg.fuse_score, appearance=True)
        cost_low = self.cost_function(predicted, dets, False)
        if self.group_stride is None:
            return two_stage(cost, np.arange(len(self.bank)), high_rows, low_rows, cfg.match_thresh_high,
                             cfg.match_thresh_low, cfg.matcher, cost_fn_low=cost_low)
        from .batched import two_stage_groups  # side by side: the cascade of each group on its own rows

        s = self.group_stride
        return two_stage_groups(cost, cost_low, self.bank.classes // s, dets.classes // s, high_rows, low_rows,
                                cfg.match_thresh_high, cfg.match_thresh_low, cfg.matcher)

    def finish_frame(self, dets: Detections, unmatched_dets: np.ndarray) -> Tracks:
        """Birth from unmatched confident detections, life-cycle step, report (shared by AMF etc.)."""
        cfg, bank = self.config, self.bank
        born = unmatched_dets[dets.scores[unmatched_dets] >= cfg.new_track_thresh]
        first_new = len(bank)
        bank.spawn(dets, np.sort(born), self.model)
        streak = cfg.reporting_streak
        if self.frame_count <= cfg.min_hits:  # as SORT: no warm-up delay at the sequence start
            bank.state[first_new:] = _CONFIRMED
        bank.step_states(self.lifecycle)
        self.prune_tracks()
        report = (bank.state == _CONFIRMED) & (bank.time_since_update == 0)
        if self.frame_count > streak:
            report &= bank.hit_streak >= streak
        if cfg.report_lost:
            report |= bank.state == _LOST
        return bank.report(self.model, report, cfg.output_detection_boxes)
