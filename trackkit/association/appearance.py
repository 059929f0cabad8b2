"""Appearance similarity: cosine similarity of embeddings and a cheap colour-histogram embedding.

UAVMOT (seed ``004_1cca9724dae8e470.txt`` §3.3) fuses the location-similarity matrix ``M_L`` of
the local relation filter with an ID-feature similarity ``M_F``. When the detector has no
embedding head, :func:`color_histogram_embeddings` computes one from the frame with OpenCV: an
HSV histogram of the inner part of each box, square-rooted so that the cosine similarity of two
embeddings is their Bhattacharyya coefficient.

The histograms of all boxes come from one *integral histogram* (one cumulative-sum plane per
bin), so the cost is one pass over the (downscaled) frame plus four lookups per box and bin:
no Python loop over boxes.
"""
from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from ..errors import InputError

__all__ = ["HistogramConfig", "color_histogram_embeddings", "cosine_similarity"]


def cosine_similarity(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """``(len(a), len(b))`` cosine similarity of row vectors; rows of zero norm give 0."""
    a = np.asarray(a, dtype=np.float64)
    b = np.asarray(b, dtype=np.float64)
    if a.ndim != 2 or b.ndim != 2 or a.shape[1] != b.shape[1]:
        raise InputError(f"expected (M, C) and (N, C) arrays, got {a.shape} and {b.shape}",
                         field="embeddings")
    na = np.linalg.norm(a, axis=1, keepdims=True)
    nb = np.linalg.norm(b, axis=1, keepdims=True)
    an = np.divide(a, na, out=np.zeros_like(a), where=na > 0)
    bn = np.divide(b, nb, out=np.zeros_like(b), where=nb > 0)
    return an @ bn.T


@dataclass(frozen=True)
class HistogramConfig:
    """Colour-histogram embedding settings.

    ``hue_bins`` bins of hue for saturated, non-dark pixels plus ``value_bins`` bins of
    brightness for the rest (grey, white, black objects). ``inner`` is the fraction of the box
    (per side length) kept around its centre, to leave out background. Frames are downscaled so
    their longer side is at most ``max_side`` before the integral histogram is built.
    """

    hue_bins: int = 12
    value_bins: int = 4
    saturation_min: float = 0.25
    value_min: float = 0.2
    inner: float = 0.7
    max_side: int = 640

    @property
    def dim(self) -> int:
        return self.hue_bins + self.value_bins


def _bin_map(frame: np.ndarray, cfg: HistogramConfig) -> np.ndarray:
    """Per-pixel bin index ``(H, W)`` int of a BGR (or grey) uint8 frame."""
    if frame.ndim == 2:
        frame = cv2.cvtColor(frame, cv2.COLOR_GRAY2BGR)
    hsv = cv2.cvtColor(np.ascontiguousarray(frame[..., :3]), cv2.COLOR_BGR2HSV)
    h = hsv[..., 0].astype(np.int32)  # 0..179
    s = hsv[..., 1].astype(np.float64) / 255.0
    v = hsv[..., 2].astype(np.float64) / 255.0
    chromatic = (s >= cfg.saturation_min) & (v >= cfg.value_min)
    hue_bin = np.minimum(h * cfg.hue_bins // 180, cfg.hue_bins - 1)
    val_bin = cfg.hue_bins + np.minimum((v * cfg.value_bins).astype(np.int32), cfg.value_bins - 1)
    return np.where(chromatic, hue_bin, val_bin)


def color_histogram_embeddings(frame: np.ndarray, boxes: np.ndarray,
                               config: HistogramConfig = HistogramConfig()) -> np.ndarray:
    """``(N, config.dim)`` unit-norm colour embeddings of ``boxes`` (xyxy pixels) in ``frame``.

    Args:
        frame: ``(H, W, 3)`` BGR uint8 image (OpenCV order) or ``(H, W)`` grey.
        boxes: ``(N, 4)`` xyxy; parts outside the frame are ignored. A box with no pixel
            inside the frame gets the all-zero embedding (cosine similarity 0 to everything).
    """
    frame = np.asarray(frame)
    boxes = np.asarray(boxes, dtype=np.float64).reshape(-1, 4)
    if frame.ndim not in (2, 3) or frame.size == 0:
        raise InputError(f"expected an (H, W, 3) or (H, W) image, got shape {frame.shape}", field="frame")
    if frame.dtype != np.uint8:
        raise InputError(f"expected a uint8 image, got {frame.dtype}", field="frame")
    n = boxes.shape[0]
    if n == 0:
        return np.zeros((0, config.dim))
    H, W = frame.shape[:2]
    f = min(1.0, config.max_side / max(H, W))
    if f < 1.0:
        frame = cv2.resize(frame, (max(1, round(W * f)), max(1, round(H * f))),
                           interpolation=cv2.INTER_AREA)
    h, w = frame.shape[:2]
    bins = _bin_map(frame, config).astype(np.uint8)
    # integral histogram: one (h+1, w+1) cumulative plane per bin (cv2.integral, C speed)
    integral = np.stack([cv2.integral((bins == k).view(np.uint8)) for k in range(config.dim)])
    # inner box in downscaled pixel coordinates, clipped; integer edges [x1, x2)
    c = (boxes[:, :2] + boxes[:, 2:]) / 2.0
    half = (boxes[:, 2:] - boxes[:, :2]) * (config.inner / 2.0)
    lo = np.floor((c - half) * f).astype(np.int64)
    hi = np.ceil((c + half) * f).astype(np.int64)
    x1 = np.clip(lo[:, 0], 0, w)
    y1 = np.clip(lo[:, 1], 0, h)
    x2 = np.clip(np.maximum(hi[:, 0], lo[:, 0] + 1), 0, w)
    y2 = np.clip(np.maximum(hi[:, 1], lo[:, 1] + 1), 0, h)
    hist = (integral[:, y2, x2] - integral[:, y1, x2] - integral[:, y2, x1]
            + integral[:, y1, x1]).T.astype(np.float64)  # (N, dim)
    total = hist.sum(axis=1, keepdims=True)
    p = np.divide(hist, total, out=np.zeros_like(hist), where=total > 0)
    return np.sqrt(p)  # unit L2 norm; cosine = Bhattacharyya coefficient
