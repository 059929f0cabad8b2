"""2D box conversions and vectorized IoU / GIoU / DIoU matrices.

All functions take float arrays of shape ``(..., 4)`` and never loop in Python. ``xyxy`` is the
internal convention; the others appear only at edges (files: ``xywh``; SORT's Kalman state:
``xysr`` = centre, area, aspect ratio w/h; ByteTrack-style state: ``xyah`` = centre, aspect, height).
"""
from __future__ import annotations

import numpy as np

_EPS = 1e-12


def xywh_to_xyxy(b: np.ndarray) -> np.ndarray:
    b = np.asarray(b, dtype=np.float64)
    out = b.copy()
    out[..., 2:4] = b[..., 0:2] + b[..., 2:4]
    return out


def xyxy_to_xywh(b: np.ndarray) -> np.ndarray:
    b = np.asarray(b, dtype=np.float64)
    out = b.copy()
    out[..., 2:4] = b[..., 2:4] - b[..., 0:2]
    return out


def xyxy_to_cxcywh(b: np.ndarray) -> np.ndarray:
    b = np.asarray(b, dtype=np.float64)
    wh = b[..., 2:4] - b[..., 0:2]
    return np.concatenate([b[..., 0:2] + wh / 2.0, wh], axis=-1)


def cxcywh_to_xyxy(b: np.ndarray) -> np.ndarray:
    b = np.asarray(b, dtype=np.float64)
    half = b[..., 2:4] / 2.0
    return np.concatenate([b[..., 0:2] - half, b[..., 0:2] + half], axis=-1)


def xyxy_to_xysr(b: np.ndarray) -> np.ndarray:
    """Centre x, centre y, area, aspect ratio w/h (the SORT measurement, Bewley et al. 2016)."""
    b = np.asarray(b, dtype=np.float64)
    w = b[..., 2] - b[..., 0]
    h = b[..., 3] - b[..., 1]
    return np.stack([b[..., 0] + w / 2.0, b[..., 1] + h / 2.0, w * h, w / h], axis=-1)


def xysr_to_xyxy(z: np.ndarray) -> np.ndarray:
    """Inverse of :func:`xyxy_to_xysr`; a negative area product gives NaN as in SORT."""
    z = np.asarray(z, dtype=np.float64)
    with np.errstate(invalid="ignore"):
        w = np.sqrt(z[..., 2] * z[..., 3])
        h = z[..., 2] / w
    return np.stack([z[..., 0] - w / 2.0, z[..., 1] - h / 2.0, z[..., 0] + w / 2.0, z[..., 1] + h / 2.0],
                    axis=-1)


def xyxy_to_xyah(b: np.ndarray) -> np.ndarray:
    """Centre x, centre y, aspect ratio w/h, height."""
    b = np.asarray(b, dtype=np.float64)
    w = b[..., 2] - b[..., 0]
    h = b[..., 3] - b[..., 1]
    return np.stack([b[..., 0] + w / 2.0, b[..., 1] + h / 2.0, w / h, h], axis=-1)


def xyah_to_xyxy(z: np.ndarray) -> np.ndarray:
    z = np.asarray(z, dtype=np.float64)
    h = z[..., 3]
    w = z[..., 2] * h
    return np.stack([z[..., 0] - w / 2.0, z[..., 1] - h / 2.0, z[..., 0] + w / 2.0, z[..., 1] + h / 2.0],
                    axis=-1)


def _pairwise(a: np.ndarray, b: np.ndarray):
    a = np.asarray(a, dtype=np.float64).reshape(-1, 4)
    b = np.asarray(b, dtype=np.float64).reshape(-1, 4)
    ax1, ay1, ax2, ay2 = (a[:, i:i + 1] for i in range(4))
    bx1, by1, bx2, by2 = (b[None, :, i] for i in range(4))
    iw = np.minimum(ax2, bx2) - np.maximum(ax1, bx1)
    ih = np.minimum(ay2, by2) - np.maximum(ay1, by1)
    inter = np.clip(iw, 0.0, None) * np.clip(ih, 0.0, None)
    area_a = (ax2 - ax1) * (ay2 - ay1)
    area_b = (bx2 - bx1) * (by2 - by1)
    union = area_a + area_b - inter
    return a, b, inter, union


def iou_matrix(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """``(len(a), len(b))`` intersection over union of ``xyxy`` boxes (0 where the union is 0)."""
    _, _, inter, union = _pairwise(a, b)
    with np.errstate(divide="ignore", invalid="ignore"):
        out = inter / union
    out[~(union > 0)] = 0.0
    return out


def _enclosing(a: np.ndarray, b: np.ndarray):
    ex1 = np.minimum(a[:, 0:1], b[None, :, 0])
    ey1 = np.minimum(a[:, 1:2], b[None, :, 1])
    ex2 = np.maximum(a[:, 2:3], b[None, :, 2])
    ey2 = np.maximum(a[:, 3:4], b[None, :, 3])
    return ex1, ey1, ex2, ey2


def giou_matrix(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Generalized IoU (Rezatofighi et al. 2019), in ``[-1, 1]``."""
    a, b, inter, union = _pairwise(a, b)
    ex1, ey1, ex2, ey2 = _enclosing(a, b)
    enclose = (ex2 - ex1) * (ey2 - ey1)
    with np.errstate(divide="ignore", invalid="ignore"):
        iou = np.where(union > 0, inter / union, 0.0)
        out = iou - np.where(enclose > 0, (enclose - union) / enclose, 0.0)
    return out


def diou_matrix(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Distance IoU (Zheng et al. 2020): IoU minus squared centre distance over squared enclosing diagonal."""
    a, b, inter, union = _pairwise(a, b)
    ex1, ey1, ex2, ey2 = _enclosing(a, b)
    diag2 = (ex2 - ex1) ** 2 + (ey2 - ey1) ** 2
    acx = (a[:, 0:1] + a[:, 2:3]) / 2.0
    acy = (a[:, 1:2] + a[:, 3:4]) / 2.0
    bcx = (b[None, :, 0] + b[None, :, 2]) / 2.0
    bcy = (b[None, :, 1] + b[None, :, 3]) / 2.0
    d2 = (acx - bcx) ** 2 + (acy - bcy) ** 2
    with np.errstate(divide="ignore", invalid="ignore"):
        iou = np.where(union > 0, inter / union, 0.0)
        out = iou - np.where(diag2 > 0, d2 / diag2, 0.0)
    return out


def centers(b: np.ndarray) -> np.ndarray:
    b = np.asarray(b, dtype=np.float64)
    return (b[..., 0:2] + b[..., 2:4]) / 2.0
