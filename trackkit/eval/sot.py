"""Single-object tracking, one-pass evaluation (OPE): Success and Precision.

Per seed ``001_f8dfbac51ce42990.txt`` §IV ("Evaluation protocol"): *Success* is the overlap (IoU)
between the predicted box and the ground truth, summarised as the area under the success plot over
IoU thresholds 0..1; *Precision* is the area under the precision plot of the centre error with
thresholds 0..2 m (3D). As in the 3D SOT benchmarks that protocol comes from (SC3D / P2B / PTTR
on KITTI), each plot is sampled at 21 evenly spaced thresholds, a frame counts as a success at
threshold ``t`` when ``IoU >= t`` and as precise when ``error <= t``, and the AUC is the
trapezoidal area normalised by the threshold range, in percent. Frames where the tracker gave no
box count as IoU 0 and error infinity. OPE means one run from the first frame, never re-initialised;
whether the initialisation frame is scored is the caller's choice (``skip_first``).
"""
from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass

import numpy as np

from ..errors import InputError
from ..geometry.boxes2d import iou_matrix

N_THRESHOLDS = 21
_trapezoid = getattr(np, "trapezoid", None) or np.trapz   # numpy < 2 has only trapz


#: slack on the IoU thresholds of the success plot (floating-point IoU of identical boxes)
IOU_TOLERANCE = 1e-9


@dataclass
class OPEResult:
    """Per-frame overlaps and centre errors of one or more sequences, with the two OPE curves."""

    overlaps: np.ndarray
    errors: np.ndarray
    max_error: float = 2.0
    n_thresholds: int = N_THRESHOLDS

    @property
    def success_thresholds(self) -> np.ndarray:
        return np.linspace(0.0, 1.0, self.n_thresholds)

    @property
    def precision_thresholds(self) -> np.ndarray:
        return np.linspace(0.0, self.max_error, self.n_thresholds)

    def success_curve(self) -> np.ndarray:
        if self.overlaps.size == 0:
            return np.zeros(self.n_thresholds)
        # IOU_TOLERANCE: two identical rotated boxes give IoU 1 - 5e-15 in floating point, which
        # must still count at the last threshold (1.0)
        return (self.overlaps[None, :] >= self.success_thresholds[:, None] - IOU_TOLERANCE).mean(1)

    def precision_curve(self) -> np.ndarray:
        if self.errors.size == 0:
            return np.zeros(self.n_thresholds)
        return (self.errors[None, :] <= self.precision_thresholds[:, None]).mean(1)

    @property
    def success(self) -> float:
        """Area under the success plot, percent."""
        return float(100.0 * _trapezoid(self.success_curve(), self.success_thresholds))

    @property
    def precision(self) -> float:
        """Area under the precision plot (0..max_error), percent."""
        return float(100.0 * _trapezoid(self.precision_curve(), self.precision_thresholds) / self.max_error)

    def summary(self) -> dict[str, float]:
        return {"Success": self.success, "Precision": self.precision, "frames": int(self.overlaps.size)}


def _centres3d(boxes: np.ndarray, frame: str) -> np.ndarray:
    c = boxes[:, :3].copy()
    if frame == "camera":        # KITTI camera frame: (x, y, z) is the bottom centre, height along -y
        c[:, 1] -= boxes[:, 5] / 2.0
    return c


def frame_scores(gt: np.ndarray, pred: np.ndarray, frame: str = "camera") -> tuple[np.ndarray, np.ndarray]:
    """Per-frame IoU and centre error of ``(T, 7)`` 3D or ``(T, 4)`` xyxy 2D boxes.

    Rows of ``pred`` that are all NaN mean "no output" (IoU 0, error inf).
    """
    gt = np.asarray(gt, np.float64)
    pred = np.asarray(pred, np.float64)
    if gt.shape != pred.shape or gt.ndim != 2 or gt.shape[1] not in (4, 7):
        raise InputError(f"gt {gt.shape} and predictions {pred.shape} must both be (T, 4) or (T, 7)",
                         field="boxes")
    missing = np.isnan(pred).all(1)
    ok = ~missing
    ious = np.zeros(len(gt))
    errors = np.full(len(gt), np.inf)
    idx = np.nonzero(ok)[0]
    if gt.shape[1] == 7:
        from ..geometry.boxes3d import iou3d_pairs

        if len(idx):
            _, _, v = iou3d_pairs(gt[idx], pred[idx], frame, np.arange(len(idx)), np.arange(len(idx)))
            ious[idx] = v
            errors[idx] = np.linalg.norm(_centres3d(gt[idx], frame) - _centres3d(pred[idx], frame), axis=1)
    else:
        for k in idx:                                   # 2D: cheap, one pair per frame
            ious[k] = iou_matrix(gt[k:k + 1], pred[k:k + 1])[0, 0]
        cg = (gt[idx, :2] + gt[idx, 2:]) / 2.0
        cp = (pred[idx, :2] + pred[idx, 2:]) / 2.0
        errors[idx] = np.linalg.norm(cg - cp, axis=1)
    return ious, errors


def evaluate_ope(gt: np.ndarray | Iterable[np.ndarray], pred: np.ndarray | Iterable[np.ndarray],
                 max_error: float = 2.0, frame: str = "camera", skip_first: bool = False,
                 n_thresholds: int = N_THRESHOLDS) -> OPEResult:
    """OPE over one sequence (``(T, 7)`` / ``(T, 4)`` arrays) or a list of sequences (frames pooled).

    ``max_error`` is the precision plot's range: 2 m for 3D (the seed), e.g. 50 px for 2D.
    """
    if isinstance(gt, np.ndarray) and gt.ndim == 2:
        gt, pred = [gt], [pred]
    ov, er = [], []
    for g, p in zip(gt, pred):
        i, e = frame_scores(g, p, frame)
        if skip_first:
            i, e = i[1:], e[1:]
        ov.append(i)
        er.append(e)
    return OPEResult(np.concatenate(ov) if ov else np.zeros(0), np.concatenate(er) if er else np.zeros(0),
                     float(max_error), n_thresholds)
