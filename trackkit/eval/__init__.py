"""trackkit.eval: CLEAR / Identity / HOTA from per-frame similarities, MOTChallenge and KITTI rules,
AB3DMOT's sAMOTA, and single-object OPE.

* :func:`evaluate_frames` — generic entry: per-frame ``(gt_ids, pred_ids, similarity)`` lists, any
  similarity in [0, 1] (2D IoU, 3D / BEV IoU, ``1 - d / d_max``).
* :func:`evaluate_sequence`, :func:`evaluate_mot`, :func:`evaluate_mot_root` — MOTChallenge files.
* :func:`match_predictions` — per prediction row: CLEAR TP / FP / ignored (labels for learning).
* :func:`evaluate_kitti` — KITTI 2D / 3D / BEV with the devkit rules, sAMOTA / AMOTA / AMOTP.
* :func:`evaluate_ope` — SOT Success / Precision.
"""
from .engine import (
                     ALPHAS,
                     SequenceData,
                     clear_matches,
                     clear_metrics,
                     combine,
                     evaluate_data,
                     evaluate_frames,
                     hota_metrics,
                     identity_metrics,
                     prepare_sequence,
                     summary,
)
from .kitti import KittiConfig, evaluate_kitti
from .mot import (
                     PredictionLabels,
                     evaluate_mot,
                     evaluate_mot_root,
                     evaluate_sequence,
                     match_predictions,
                     mot_sequence,
                     read_seqmap,
)
from .sot import OPEResult, evaluate_ope, frame_scores

__all__ = [
                     "ALPHAS",
                     "KittiConfig",
                     "OPEResult",
                     "PredictionLabels",
                     "SequenceData",
                     "clear_matches",
                     "clear_metrics",
                     "combine",
                     "evaluate_data",
                     "evaluate_frames",
                     "evaluate_kitti",
                     "evaluate_mot",
                     "evaluate_mot_root",
                     "evaluate_ope",
                     "evaluate_sequence",
                     "frame_scores",
                     "hota_metrics",
                     "identity_metrics",
                     "match_predictions",
                     "mot_sequence",
                     "prepare_sequence",
                     "read_seqmap",
                     "summary",
]
