"""LMOT's two-stage score cascade in 3D (seed ``002_4e0012e449358679.txt`` §III-E, §IV-C), per class.

The association of LMOT moved to oriented 3D boxes: stage 1 matches the confident detections
(score >= ``high_score``) against all tracks, active and lost, on the 3D affinity; stage 2
matches the remaining detections (low-confidence ones and confident leftovers) against the
tracks still unmatched, under its own limit. Only confident unmatched detections start tracks,
so low-score detections can extend a track but never create one. The cascade is the one of
:func:`trackkit.association.cascade.two_stage` on sparse admissible pairs (3D scenes with
thousands of boxes never build an N x M matrix); motion is the AB3DMOT model
(:class:`~trackkit.motion.kalman3d.Box3DModel`); life cycle :class:`~trackkit.lifecycle.TrackBank`.

Differences from AB3DMOT (:mod:`.ab3d`) beyond the cascade: the lost buffer (``max_age``) and the
frames a lost track is *reported* from prediction (``report_lost``) are separate settings, and the
score reported for a predicted box is the last detection score minus ``lost_score_penalty`` per
missed frame, so the evaluator's score threshold can drop coasting tracks first. With
``high_score=-inf`` (one assignment, every box may start a track) and ``report_lost = max_age - 1``
it behaves as AB3DMOT (up to AB3DMOT's full-matrix assignment rule, ``AB3DConfig.assignment``).
The per-class constants (:meth:`LMOT3DConfig.kitti`) are the only tuned values; nothing
depends on the sequence.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..core import Detections
from ..errors import InputError
from . import register_tracker
from .ab3d import Tracker3D, match_pairs, nuscenes_distance

__all__ = ["LMOT3D", "LMOT3DConfig"]


@dataclass
class LMOT3DConfig:
    """Two-stage 3D association settings (defaults: KITTI Car, see :meth:`kitti`).

    Attributes:
        metric: "giou3d" | "iou3d" | "dist3d" affinity between predicted tracks and detections.
        high_score: detections at or above go to stage 1 and may start tracks (LMOT: 0.3 on
            [0, 1] scores; PointRCNN scores are logits, so the KITTI presets set it per class).
        low_score: detections below are dropped (-inf: keep all).
        threshold_high / threshold_low: admissible affinity in stage 1 / stage 2 (GIoU/IoU ``>=``,
            distance ``<=``).
        matcher: "jv" | "hungarian" | "greedy".
        min_hits: detections (including the birth one) before a track is reported.
        max_age: frames an unmatched track stays in the lost buffer.
        report_lost: frames a lost track is still reported with its predicted box.
        lost_score_penalty: subtracted from the reported score per missed frame.
        frame: "camera" (KITTI) or "lidar".
        class_aware: only associate tracks and detections of the same class (always: the same
            setting as the 2D trackers', where it is optional).
    """

    metric: str = "giou3d"
    high_score: float = 0.0
    low_score: float = -np.inf
    threshold_high: float = -0.2
    threshold_low: float = -0.2
    matcher: str = "jv"
    min_hits: int = 1
    max_age: int = 4
    report_lost: int = 1
    lost_score_penalty: float = 0.0
    frame: str = "camera"
    class_aware: bool = True

    def __post_init__(self) -> None:
        if not self.class_aware:
            raise InputError("3D trackers never associate boxes of different classes; class_aware=False "
                             "is not available (run one tracker over all boxes with one class id instead)",
                             field="class_aware")

    @classmethod
    def kitti(cls, class_name: str) -> LMOT3DConfig:
        """Per-class settings for the KITTI PointRCNN detections.

        Affinities, thresholds and matchers are AB3DMOT's per-class choices. The cascade split
        (``high_score``: -inf makes every box a stage-1 box that may start a track, as AB3DMOT),
        ``min_hits``, the lost buffer, the coasting frames reported and their score penalty were
        chosen per class by leave-one-sequence-out cross-validation on the 10 KITTI training
        sequences of the data folder (``trackkit sweep --format kitti --metric sAMOTA --cv loso``,
        3D IoU 0.25; the grids held AB3DMOT's own setting); where the folds disagreed, the point
        chosen by most folds. Car was then re-selected with exact track means (``--exact-means``: AB3DMOT's
        evaluator's drifting means make its choices partly noise): every fold chose ``max_age`` 8, and
        that selection's CV estimate beat the first one under both evaluators (Pedestrian's did not, so
        it kept its preset; Cyclist's choice was the same). CV estimates, grids and per-fold choices:
        ``benchmarks/RESULTS.md`` (issue 14). Nothing depends on the sequence.
        """
        table = {
            "Car": {"metric": "giou3d", "high_score": 0.0, "threshold_high": -0.2, "threshold_low": -0.2,
                        "min_hits": 1, "max_age": 8, "report_lost": 1, "lost_score_penalty": 1.0},
            "Pedestrian": {"metric": "giou3d", "high_score": 0.0, "threshold_high": -0.4, "threshold_low": -0.4,
                               "matcher": "greedy", "min_hits": 3, "max_age": 4, "report_lost": 3,
                               "lost_score_penalty": 1.0},
            "Cyclist": {"metric": "dist3d", "high_score": 0.0, "threshold_high": 2.0, "threshold_low": 2.0,
                            "min_hits": 3, "max_age": 4, "report_lost": 1, "lost_score_penalty": 1.0},
        }
        if class_name not in table:
            raise InputError(f"no KITTI setting for class {class_name!r}", field="class")
        return cls(**table[class_name])

    @classmethod
    def nuscenes(cls, class_name: str, frame: str = "lidar") -> LMOT3DConfig:
        """nuScenes settings (2 Hz key frames, ``[0, 1]`` scores, all classes).

        LMOT's cascade on its own scale: stage 1 and births from scores >= 0.3 (the paper's
        split), stage 2 from the boxes in ``[0.1, 0.3)`` (CenterPoint's submissions are cut at
        0.1; lower boxes are dropped), centre distance with CenterPoint's per-class gates
        (:data:`~trackkit.trackers.ab3d.NUSCENES_DISTANCE`), greedy matching as CenterPoint,
        reported from the first detection, kept 3 frames. On three CenterPoint scenes of the data
        folder the default (KITTI Car) settings started 9,376 tracks (median length 2 frames);
        these start 726. There is no nuScenes ground truth here, so no accuracy was measured.
        """
        gate = nuscenes_distance(class_name)
        return cls(metric="dist3d", high_score=0.3, low_score=0.1, threshold_high=gate, threshold_low=gate,
                   matcher="greedy", min_hits=1, max_age=3, report_lost=0, frame=frame)


def cascade_pairs(i: np.ndarray, j: np.ndarray, cost: np.ndarray, high: np.ndarray, keep: np.ndarray,
                  n_t: int, n_d: int, limit_high: float, limit_low: float, matcher: str):
    """LMOT's two stages on admissible ``(track i, detection j, cost)`` pairs (seed 002 §III-E).

    Stage 1 matches the confident detections (``high``) against all tracks under ``limit_high``;
    stage 2 the other kept detections and the confident leftovers against the tracks left over,
    under ``limit_low``. Returns ``(pairs (K, 2), unmatched confident detection rows)``.
    """
    s1 = high[j]
    p1, _, _ = match_pairs(i[s1], j[s1], cost[s1], n_t, n_d, limit_high, matcher)
    t_free = np.ones(n_t, dtype=bool)
    d_free = keep.copy()
    t_free[p1[:, 0]] = False
    d_free[p1[:, 1]] = False
    s2 = t_free[i] & d_free[j]
    if not np.count_nonzero(s2):  # cheaper than .any() on the few pairs of a frame
        return p1, (d_free & high).nonzero()[0]
    p2, _, _ = match_pairs(i[s2], j[s2], cost[s2], n_t, n_d, limit_low, matcher)
    d_free[p2[:, 1]] = False
    return np.concatenate([p1, p2]), (d_free & high).nonzero()[0]


class LMOT3D(Tracker3D):
    """3D tracker with LMOT's two-stage score cascade, composed from the shared core."""

    def __init__(self, config: LMOT3DConfig | None = None) -> None:
        self.config = config or LMOT3DConfig()  # type: ignore[assignment]
        super().__init__()

    @property
    def _loose(self) -> float:
        cfg = self.config
        if cfg.metric == "dist3d":
            return max(cfg.threshold_high, cfg.threshold_low)
        return min(cfg.threshold_high, cfg.threshold_low)

    def _associate(self, dets: Detections, predicted: np.ndarray):
        cfg = self.config
        n_t, n_d = len(self.bank), len(dets)
        keep = dets.scores >= cfg.low_score
        high = keep & (dets.scores >= cfg.high_score)
        # the admissible pairs once, at the looser threshold; each stage applies its own limit
        i, j, c, _ = self._pairs(cfg.metric, self._loose, dets, keep.nonzero()[0], predicted)
        return cascade_pairs(i, j, c, high, keep, n_t, n_d, self._limit(cfg.threshold_high),
                             self._limit(cfg.threshold_low), cfg.matcher)

    def _limit(self, threshold: float) -> float:
        return float(threshold) if self.config.metric == "dist3d" else 1.0 - float(threshold)

    def _report(self, mask, max_lost=None, lost_penalty=0.0):
        return super()._report(mask, self.config.report_lost, self.config.lost_score_penalty)


register_tracker("lmot3d", LMOT3D, LMOT3DConfig)
