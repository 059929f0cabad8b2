"""KITTI 2D evaluation input by the rules of TrackEval's ``Kitti2DBox`` (the KITTI devkit's 2D part).

:func:`kitti2d_sequence` applies the rules of TrackEval's ``Kitti2DBox`` (the KITTI
devkit's 2D evaluation): per class, gt of the class and its neighbour class (Car+Van,
Pedestrian+Person_sitting) are matched to the predictions by Hungarian on IoU >= 0.5 in every
frame; predictions on neighbour-class, occluded (> 2) or truncated (> 0) gt are removed, as are
unmatched predictions at most 25 px high or with more than half their area inside a ``DontCare``
region; the remaining gt are the class's non-occluded, non-truncated boxes.

The result is the same per-frame :class:`trackkit.eval.mot.MotSequence` the MOT adapter produces,
so CLEAR / Identity / HOTA and the TP/FP labels of :mod:`trackkit.fusion.labels` use it unchanged.
"""
from __future__ import annotations

from typing import Any

import numpy as np
from scipy.optimize import linear_sum_assignment

from .mot import MotSequence, assemble_sequence, box_iou

__all__ = ["KITTI_NEIGHBOUR", "kitti2d_sequence"]

_EPS = np.finfo("float").eps
KITTI_NEIGHBOUR = {"car": "van", "pedestrian": "person_sitting"}


def _ioa(a: np.ndarray, regions: np.ndarray) -> np.ndarray:
    """Intersection over the area of each box ``a`` with each region (TrackEval ``do_ioa``)."""
    iw = np.minimum(a[:, None, 2], regions[None, :, 2]) - np.maximum(a[:, None, 0], regions[None, :, 0])
    ih = np.minimum(a[:, None, 3], regions[None, :, 3]) - np.maximum(a[:, None, 1], regions[None, :, 1])
    inter = np.clip(iw, 0, None) * np.clip(ih, 0, None)
    area = ((a[:, 2] - a[:, 0]) * (a[:, 3] - a[:, 1]))[:, None]
    return np.where(area > _EPS, inter / np.maximum(area, _EPS), 0.0)


def _split(frames: np.ndarray, sel: np.ndarray, n: int) -> list[np.ndarray]:
    idx = np.nonzero(sel)[0]
    idx = idx[np.argsort(frames[idx], kind="stable")]
    edges = np.searchsorted(frames[idx], np.arange(n + 1))
    return [idx[edges[k]:edges[k + 1]] for k in range(n)]


def kitti2d_sequence(gt: Any, pred: Any, cls: str, num_frames: int | None = None, max_occlusion: int = 2,
                     max_truncation: int = 0, min_height: float = 25.0, name: str = "") -> MotSequence:
    """KITTI 2D-box evaluation input for class ``cls`` (rules in the module docstring).

    Args:
        gt: a :class:`trackkit.io.kitti.KittiTable` of a ``label_02`` file.
        pred: any table with ``frames`` (0-based), ``ids``, ``boxes`` (xyxy) -- all rows are taken to
            be of class ``cls`` (run the trackers per class).
        num_frames: sequence length (default: last frame of gt or predictions + 1).

    Returns:
        :class:`trackkit.eval.mot.MotSequence` (frame ``f`` is list index ``f``).
    """
    cls_l = cls.lower()
    neighbour = KITTI_NEIGHBOUR.get(cls_l)
    g_types = np.array([str(t).lower() for t in gt.types])
    g_frames = np.asarray(gt.frames, np.int64)
    p_frames = np.asarray(pred.frames, np.int64)
    if num_frames is None:
        num_frames = int(max(g_frames.max(initial=-1), p_frames.max(initial=-1))) + 1
    g_sel = (g_types == cls_l) | (g_types == neighbour)
    dc_sel = g_types == "dontcare"
    g_boxes = np.asarray(gt.boxes2d, np.float64)
    p_boxes = np.asarray(pred.boxes, np.float64).reshape(-1, 4)
    g_ids = np.asarray(gt.ids, np.int64)
    p_ids = np.asarray(pred.ids, np.int64)
    bad_gt = ((g_types == neighbour) | (np.asarray(gt.occluded) > max_occlusion + 1e-8)
              | (np.asarray(gt.truncated, np.float64) > max_truncation + 1e-8))
    g_by = _split(g_frames, g_sel, num_frames)
    d_by = _split(g_frames, dc_sel, num_frames)
    p_by = _split(p_frames, np.ones(len(p_frames), bool), num_frames)
    out, removed = [], []
    for gi, pi, di in zip(g_by, p_by, d_by):
        sim = box_iou(g_boxes[gi], p_boxes[pi])
        remove = np.zeros(len(pi), bool)
        matched = np.zeros(len(pi), bool)
        if len(gi) and len(pi):
            m = sim.copy()
            m[m < 0.5 - _EPS] = 0
            rows, cols = linear_sum_assignment(-m)
            ok = m[rows, cols] > _EPS
            rows, cols = rows[ok], cols[ok]
            matched[cols] = True
            remove[cols[bad_gt[gi[rows]]]] = True
        un = ~matched
        if un.any():
            b = p_boxes[pi[un]]
            small = (b[:, 3] - b[:, 1]) <= min_height + _EPS
            in_dc = (_ioa(b, g_boxes[di]) > 0.5 + _EPS).any(axis=1) if len(di) else np.zeros(len(b), bool)
            remove[np.nonzero(un)[0][small | in_dc]] = True
        if remove.any():
            removed.append(pi[remove])
            pi, sim = pi[~remove], sim[:, ~remove]
        keep_g = ~bad_gt[gi]
        out.append((g_ids[gi[keep_g]], p_ids[pi], sim[keep_g], pi))
    return assemble_sequence(out, removed, np.arange(num_frames), name)
