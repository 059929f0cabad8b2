"""TP / FP labels of tracker output rows and per-sequence scores, from the evaluator's matching.

The FP-SVM (seed ``003_dfee718529244d9b.txt`` §3) is trained on output boxes labelled TP or FP "by
matching to ground truth": we take exactly the CLEAR MOT matching that produces MOTA
(:func:`trackkit.eval.engine.clear_matches`, IoU 0.5), so a box labelled FP is one the evaluator
counts as FP. Rows the dataset rules remove (MOT distractors, KITTI ignore regions) get label -1.

* MOTChallenge files: the adapter :func:`trackkit.eval.mot.mot_sequence` (official devkit rules).
* KITTI 2D boxes: :func:`trackkit.eval.kitti2d.kitti2d_sequence` (TrackEval's ``Kitti2DBox``
  rules), re-exported here.
"""
from __future__ import annotations

from collections.abc import Iterable
from typing import Any

import numpy as np

from ..eval import engine
from ..eval.kitti2d import KITTI_NEIGHBOUR, kitti2d_sequence
from ..eval.mot import MotSequence, iter_matches

__all__ = [
    "KITTI_NEIGHBOUR",
    "kitti2d_sequence",
    "label_kitti2d",
    "label_mot",
    "sequence_labels",
    "sequence_scores",
]

def sequence_labels(seq: MotSequence, n_rows: int, threshold: float = 0.5) -> np.ndarray:
    """Per prediction row: 1 TP (CLEAR-matched), 0 FP, -1 removed by the dataset rules."""
    labels = np.zeros(n_rows, np.int64)
    for (_, cols), prow in zip(engine.clear_matches(seq.data, threshold), seq.pred_rows):
        labels[prow[cols]] = 1
    labels[seq.removed_rows] = -1
    return labels


def sequence_scores(seq: MotSequence, threshold: float = 0.5,
                    metrics: Iterable[str] = ("clear", "identity")) -> dict:
    """Raw CLEAR / Identity results of one sequence (combine with :func:`trackkit.eval.engine.combine`)."""
    return engine.evaluate_data(seq.data, tuple(metrics), threshold)


def label_mot(gt: Any, pred: Any, threshold: float = 0.5, block_frames: int = 512) -> np.ndarray:
    """TP / FP / ignored labels of a MOT result table against MOT gt (official MOTChallenge rules).

    Labelled ``block_frames`` frames at a time (:func:`trackkit.eval.mot.iter_matches`): the labels equal
    :func:`sequence_labels` of the whole :func:`~trackkit.eval.mot.mot_sequence` exactly, but the
    per-frame lists of the whole sequence are never built, so memory beyond the tables and the
    ``(N,)`` labels is bounded by one block (issue 17).
    """
    labels = np.zeros(len(np.asarray(pred.ids)), np.int64)
    for rows, _, removed in iter_matches(gt, pred, threshold, block_frames=block_frames):
        labels[rows] = 1
        labels[removed] = -1
    return labels


def label_kitti2d(gt: Any, pred: Any, cls: str, threshold: float = 0.5) -> np.ndarray:
    """TP / FP / ignored labels of 2D tracker output of class ``cls`` against a KITTI label table."""
    return sequence_labels(kitti2d_sequence(gt, pred, cls), len(np.asarray(pred.ids)), threshold)
