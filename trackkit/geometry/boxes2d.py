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
    out = np.empty(b.shape)
    wh = b[..., 2:4] - b[..., 0:2]
    w, h = wh[..., 0], wh[..., 1]
    np.multiply(w, h, out=out[..., 2])
    np.divide(w, h, out=out[..., 3])
    wh /= 2.0
    np.add(b[..., 0:2], wh, out=out[..., 0:2])
    return out


def xysr_to_xyxy(z: np.ndarray) -> np.ndarray:
    """Inverse of :func:`xyxy_to_xysr`; a negative area product gives NaN as in SORT."""
    z = np.asarray(z, dtype=np.float64)
    sr = z[..., 2] * z[..., 3]
    wh = np.empty(sr.shape + (2,))
    wh.fill(np.nan)  # (np.full and np.where cost more calls)
    w = wh[..., 0]
    np.sqrt(sr, out=w, where=sr >= 0)
    np.divide(z[..., 2], w, out=wh[..., 1], where=w > 0)
    wh /= 2.0
    out = np.empty(z.shape[:-1] + (4,))
    np.subtract(z[..., 0:2], wh, out=out[..., 0:2])
    np.add(z[..., 0:2], wh, out=out[..., 2:4])
    return out


def xyxy_to_xyah(b: np.ndarray) -> np.ndarray:
    """Centre x, centre y, aspect ratio w/h, height."""
    b = np.asarray(b, dtype=np.float64)
    out = np.empty(b.shape)
    w = b[..., 2] - b[..., 0]
    h = b[..., 3] - b[..., 1]
    out[..., 0] = b[..., 0] + w / 2.0
    out[..., 1] = b[..., 1] + h / 2.0
    out[..., 2] = w / h
    out[..., 3] = h
    return out


def xyah_to_xyxy(z: np.ndarray) -> np.ndarray:
    z = np.asarray(z, dtype=np.float64)
    h = z[..., 3]
    w = z[..., 2] * h
    out = np.empty(z.shape[:-1] + (4,))
    out[..., 0] = z[..., 0] - w / 2.0
    out[..., 1] = z[..., 1] - h / 2.0
    out[..., 2] = z[..., 0] + w / 2.0
    out[..., 3] = z[..., 1] + h / 2.0
    return out


def _pairwise(a: np.ndarray, b: np.ndarray):
    a = np.asarray(a, dtype=np.float64).reshape(-1, 4)
    b = np.asarray(b, dtype=np.float64).reshape(-1, 4)
    at = a.T[:, :, None]  # (4, n, 1): few large ufunc calls instead of many small ones
    bt = b.T[:, None, :]  # (4, 1, m)
    lo = np.maximum(at[:2], bt[:2])
    hi = np.minimum(at[2:], bt[2:])
    wh = np.maximum(hi - lo, 0.0)
    inter = wh[0] * wh[1]
    area_a = (a[:, 2] - a[:, 0]) * (a[:, 3] - a[:, 1])
    area_b = (b[:, 2] - b[:, 0]) * (b[:, 3] - b[:, 1])
    union = (area_a[:, None] + area_b[None, :]) - inter
    return a, b, inter, union


def _safe_div(num: np.ndarray, den: np.ndarray) -> np.ndarray:
    shape = num.shape if num.shape == den.shape else np.broadcast_shapes(num.shape, den.shape)
    return np.divide(num, den, out=np.zeros(shape), where=den > 0)


def iou_matrix(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """``(len(a), len(b))`` intersection over union of ``xyxy`` boxes (0 where the union is 0)."""
    _, _, inter, union = _pairwise(a, b)
    return _safe_div(inter, union)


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
    return _safe_div(inter, union) - _safe_div(enclose - union, enclose)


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
    return _safe_div(inter, union) - _safe_div(d2, diag2)


def centers(b: np.ndarray) -> np.ndarray:
    b = np.asarray(b, dtype=np.float64)
    return (b[..., 0:2] + b[..., 2:4]) / 2.0
