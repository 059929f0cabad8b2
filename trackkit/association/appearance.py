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
from typing import Literal

import cv2
import numpy as np

from ..errors import InputError
from ..geometry.layout import (
    cosine_similarity,  # re-exported: its home is geometry (no association import in motion/)
)

__all__ = ["HistogramConfig", "color_histogram_embeddings", "cosine_similarity"]


@dataclass(frozen=True)
class HistogramConfig:
    """Colour-histogram embedding settings.

    ``hue_bins`` bins of hue for saturated, non-dark pixels plus ``value_bins`` bins of
    brightness for the rest (grey, white, black objects). ``inner`` is the fraction of the box
    (per side length) kept around its centre, to leave out background.

    ``method``: ``"boxes"`` (default) reads only the pixels inside the inner boxes, at full
    resolution, every ``stride``-th row and column when the boxes hold more than
    ``max_side ** 2`` pixels in all (cost grows with the boxes' area, not the frame's: the AMF's
    calm-frame budget, issue 15); ``"integral"`` downscales the frame so its longer side is at most
    ``max_side`` and builds an integral histogram (the earlier path; identical to ``"boxes"``
    when the frame needs no downscaling and the boxes no striding).
    """

    hue_bins: int = 12
    value_bins: int = 4
    saturation_min: float = 0.25
    value_min: float = 0.2
    inner: float = 0.7
    max_side: int = 640
    method: Literal["boxes", "integral"] = "boxes"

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
    if config.method == "boxes":
        return _box_pixel_histograms(frame, boxes, config)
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
    x1, y1, x2, y2 = _inner_edges(boxes, config.inner, f, w, h)
    hist = (integral[:, y2, x2] - integral[:, y1, x2] - integral[:, y2, x1]
            + integral[:, y1, x1]).T.astype(np.float64)  # (N, dim)
    total = hist.sum(axis=1, keepdims=True)
    p = np.divide(hist, total, out=np.zeros_like(hist), where=total > 0)
    return np.sqrt(p)  # unit L2 norm; cosine = Bhattacharyya coefficient


def _inner_edges(boxes: np.ndarray, inner: float, f: float, w: int, h: int):
    """Integer ``[x1, x2) x [y1, y2)`` of the inner boxes at scale ``f``, clipped to ``w x h``."""
    c = (boxes[:, :2] + boxes[:, 2:]) / 2.0
    half = (boxes[:, 2:] - boxes[:, :2]) * (inner / 2.0)
    lo = np.floor((c - half) * f).astype(np.int64)
    hi = np.ceil((c + half) * f).astype(np.int64)
    x1 = np.clip(lo[:, 0], 0, w)
    y1 = np.clip(lo[:, 1], 0, h)
    x2 = np.clip(np.maximum(hi[:, 0], lo[:, 0] + 1), 0, w)
    y2 = np.clip(np.maximum(hi[:, 1], lo[:, 1] + 1), 0, h)
    return x1, y1, x2, y2


def _bin_luts(cfg: HistogramConfig):
    """Per-value tables of :func:`_bin_map`'s arithmetic (same float ops, so identical bins)."""
    key = (cfg.hue_bins, cfg.value_bins, cfg.saturation_min, cfg.value_min)
    if key not in _LUTS:
        u = np.arange(256)
        s_ok = (u.astype(np.float64) / 255.0) >= cfg.saturation_min
        v = u.astype(np.float64) / 255.0
        v_ok = v >= cfg.value_min
        hue = np.minimum(np.arange(256, dtype=np.int32) * cfg.hue_bins // 180, cfg.hue_bins - 1)
        val = cfg.hue_bins + np.minimum((v * cfg.value_bins).astype(np.int32), cfg.value_bins - 1)
        _LUTS[key] = (s_ok, v_ok, hue.astype(np.int64), val.astype(np.int64))
    return _LUTS[key]


_LUTS: dict = {}


def _box_pixel_histograms(frame: np.ndarray, boxes: np.ndarray, config: HistogramConfig) -> np.ndarray:
    """``method="boxes"``: one gather of every inner-box pixel, one colour conversion, one bincount.

    Few NumPy calls whatever the number of boxes (the AMF calls this for one or two boxes in
    calm frames)."""
    n, dim = boxes.shape[0], config.dim
    h, w = frame.shape[:2]
    c = (boxes[:, :2] + boxes[:, 2:]) * 0.5
    half = (boxes[:, 2:] - boxes[:, :2]) * (config.inner / 2.0)
    lo = np.floor(c - half).astype(np.int64)  # [x1, y1] (as _inner_edges at f = 1)
    hi = np.maximum(np.ceil(c + half).astype(np.int64), lo + 1)
    lim = np.array([w, h])
    lo = np.minimum(np.maximum(lo, 0), lim)
    hi = np.minimum(np.maximum(hi, 0), lim)
    ext = hi - lo  # (n, 2) inner width, height
    area = ext[:, 0] * ext[:, 1]
    stride = max(1, int(np.ceil(np.sqrt(area.sum() / float(config.max_side) ** 2))))
    nx, ny = -(-ext[:, 0] // stride), -(-ext[:, 1] // stride)  # ceil division
    # rows first (a few hundred), then the pixels of each row: flat indices into the frame
    row_owner = np.repeat(np.arange(n), ny)
    row_local = np.arange(row_owner.size) - np.repeat(np.cumsum(ny) - ny, ny)
    row_start = (lo[row_owner, 1] + row_local * stride) * w + lo[row_owner, 0]
    row_len = nx[row_owner]
    k = int(row_len.sum())
    if k == 0:
        return np.zeros((n, dim))
    offset = np.arange(k) - np.repeat(np.cumsum(row_len) - row_len, row_len)
    flat = np.repeat(row_start, row_len) + offset * stride
    if frame.ndim == 2:
        pixels = cv2.cvtColor(frame.reshape(-1).take(flat)[None], cv2.COLOR_GRAY2BGR)
    else:
        pixels = np.ascontiguousarray(frame[..., :3]).reshape(-1, 3).take(flat, axis=0)[None]
    hsv = cv2.cvtColor(pixels, cv2.COLOR_BGR2HSV)[0]
    s_ok, v_ok, hue, val = _bin_luts(config)
    hh, ss, vv = hsv[:, 0], hsv[:, 1], hsv[:, 2]
    bins = np.where(s_ok[ss] & v_ok[vv], hue[hh], val[vv])
    owner = np.repeat(row_owner, row_len)
    hist = np.bincount(owner * dim + bins, minlength=n * dim).reshape(n, dim).astype(np.float64)
    total = hist.sum(axis=1, keepdims=True)
    p = np.divide(hist, total, out=np.zeros_like(hist), where=total > 0)
    return np.sqrt(p)  # unit L2 norm; cosine = Bhattacharyya coefficient
