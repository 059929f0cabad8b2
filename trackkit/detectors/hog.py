"""OpenCV's HOG + linear SVM people detector (Dalal & Triggs 2005): a real detector with no weights to download.

The SVM ships inside OpenCV (``HOGDescriptor_getDefaultPeopleDetector``). OpenCV 4.x has
``cv2.HOGDescriptor`` in its main build; OpenCV 5 moved it to the contrib build
(``opencv-contrib-python-headless``), so :func:`hog_available` says whether the installed ``cv2``
has it.

Scores are the logistic of the SVM margin (``1 / (1 + exp(-margin))``: 0.5 on the decision
boundary), so trackers' score thresholds apply; overlapping windows are merged by greedy NMS.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import cv2
import numpy as np

from ..core import Detections
from ..errors import InputError
from .base import BaseDetector, DetectorOutput, InputSpec, as_frame_list, check_config

__all__ = ["HogConfig", "HogDetector", "hog_available"]


def _hog_class():
    cls = getattr(cv2, "HOGDescriptor", None)
    if cls is None:
        xobj = getattr(cv2, "xobjdetect", None)
        cls = getattr(xobj, "HOGDescriptor", None) if xobj is not None else None
    return cls


def hog_available() -> bool:
    """True when the installed OpenCV build has the HOG people detector."""
    return _hog_class() is not None


@dataclass(frozen=True)
class HogConfig:
    """``detectMultiScale`` parameters (OpenCV's people-detect sample values) and post-processing.

    Attributes:
        win_stride, padding, scale: as in ``cv2.HOGDescriptor.detectMultiScale``.
        hit_threshold: SVM margin threshold inside OpenCV.
        nms_iou: IoU above which a lower-scored window is suppressed (None: keep all windows).
        resize: scale frames by this before detection (boxes are mapped back). The SVM window is
            64x128 pixels, so people shorter than ~100 px need ``resize > 1`` (KITTI: 1.5).
        max_side: cap on the longer side after ``resize`` (speed).
        min_score: drop detections whose score is below this.
    """

    win_stride: tuple[int, int] = (8, 8)
    padding: tuple[int, int] = (8, 8)
    scale: float = 1.05
    hit_threshold: float = 0.0
    nms_iou: float | None = 0.45
    resize: float = 1.0
    max_side: int | None = None
    min_score: float = 0.0

    def __post_init__(self) -> None:
        check_config(self, {"win_stride": (1, 512, True), "padding": (0, 512, True), "scale": (1, 4, False, True),
                            "hit_threshold": (-1e3, 1e3, False), "nms_iou": (0, 1, False),
                            "resize": (0, 16, False, True), "max_side": (16, 16384, True),
                            "min_score": (0, 1, False)})


class HogDetector(BaseDetector):
    """People detector; ``__call__(frame) -> Detections`` (class 0 = person)."""

    def __init__(self, config: HogConfig = HogConfig()) -> None:
        cls = _hog_class()
        if cls is None:
            raise InputError("this OpenCV build has no HOGDescriptor (OpenCV 5 moved it to contrib): "
                             "pip install opencv-contrib-python-headless, or opencv-python-headless<5",
                             field="detector")
        self.config = config
        self.hog = cls()
        getter = getattr(cv2, "HOGDescriptor_getDefaultPeopleDetector", None) or cls.getDefaultPeopleDetector
        self.hog.setSVMDetector(getter())
        self.input_spec = InputSpec(size=None, letterbox=False, rgb=False, scale=1.0)

    def detect(self, frames: Any) -> list[DetectorOutput]:
        frame_list, _ = as_frame_list(frames)
        cfg = self.config
        results = []
        for f in frame_list:
            img = np.ascontiguousarray(f, dtype=np.uint8)
            k = float(cfg.resize)
            if cfg.max_side is not None and max(img.shape[:2]) * k > cfg.max_side:
                k = cfg.max_side / max(img.shape[:2])
            if k != 1.0:
                img = cv2.resize(img, (round(img.shape[1] * k), round(img.shape[0] * k)),
                                 interpolation=cv2.INTER_AREA if k < 1 else cv2.INTER_LINEAR)
            rects, weights = self.hog.detectMultiScale(img, hitThreshold=cfg.hit_threshold,
                                                       winStride=cfg.win_stride, padding=cfg.padding,
                                                       scale=cfg.scale)
            rects = np.asarray(rects, dtype=np.float64).reshape(-1, 4)
            margin = np.asarray(weights, dtype=np.float64).reshape(-1)
            boxes = np.column_stack([rects[:, :2], rects[:, :2] + rects[:, 2:]]) / k
            scores = 1.0 / (1.0 + np.exp(-margin))
            keep = np.flatnonzero(scores >= cfg.min_score)
            if cfg.nms_iou is not None and keep.size > 1:
                keep = keep[_nms(boxes[keep], scores[keep], cfg.nms_iou)]
            h, w = f.shape[:2]
            b = boxes[keep]
            np.clip(b[:, 0::2], 0, w, out=b[:, 0::2])
            np.clip(b[:, 1::2], 0, h, out=b[:, 1::2])
            results.append(DetectorOutput(Detections(b, scores[keep], np.zeros(keep.size, dtype=np.int64)),
                                          {"margin": margin[keep]}))
        return results


def _nms(boxes: np.ndarray, scores: np.ndarray, iou: float) -> np.ndarray:
    """Greedy NMS; returns kept indices in descending score order."""
    from ..geometry.boxes2d import iou_matrix

    order = np.argsort(-scores, kind="stable")
    ious = iou_matrix(boxes[order], boxes[order])
    n = order.size
    suppressed = np.zeros(n, dtype=bool)
    for i in range(n):  # n is a handful of windows per frame
        if suppressed[i]:
            continue
        suppressed[i + 1:] |= ious[i, i + 1:] > iou
    return order[~suppressed]
