"""2D box conversions and vectorized IoU / GIoU / DIoU matrices.

All functions take float arrays of shape ``(..., 4)`` and never loop in Python. ``xyxy`` is the
internal convention; the others appear only at edges (files: ``xywh``; SORT's Kalman state:
``xysr`` = centre, area, aspect ratio w/h; ByteTrack-style state: ``xyah`` = centre, aspect, height).

Functions ending in ``_t`` are the same operations on field-major arrays ``(4, N)`` (one row per
coordinate, rows contiguous), the layout of :class:`~trackkit.lifecycle.TrackBank`: for the few
boxes of a frame NumPy's per-call cost dominates, and calls on contiguous rows are the cheapest
(strided or broadcast operands take a slower path). The row-major functions call them, so both
give bit-identical results.
"""
from __future__ import annotations

import numpy as np

_EPS = 1e-12


def _rowwise(fn_t, b: np.ndarray) -> np.ndarray:
    """Apply a field-major ``(4, N)`` function to ``(..., 4)`` boxes."""
    flat = np.ascontiguousarray(b.reshape(-1, 4).T)
    return fn_t(flat).T.reshape(b.shape)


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


#: smallest box side (pixels) the Kalman box models measure; see :func:`xyxy_to_xysr_t`
MIN_SIDE = 1e-3
#: largest box side and centre coordinate (pixels) they measure: a box at 1e300 would overflow the
#: area / covariance to inf and NaN; it is measured clipped to this (issue 17 case 3)
MAX_COORD = 1e7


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
    return _rowwise(xyxy_to_xysr_t, b)


def xyxy_to_xysr_t(b: np.ndarray) -> np.ndarray:
    """:func:`xyxy_to_xysr` on field-major boxes ``(4, N)``.

    Sides below :data:`MIN_SIDE` (zero-size boxes, which the readers accept) are measured as
    ``MIN_SIDE`` so area and aspect stay finite: such a box is tracked, and reported, as a box of
    that size about its centre instead of turning the track into NaN (issue 17). Likewise sides
    and centres beyond :data:`MAX_COORD` are measured clipped to it (reported finite).
    """
    out = np.empty(b.shape)
    wh = b[2:4] - b[0:2]
    np.multiply(wh, 0.5, out=out[0:2])
    out[0:2] += b[0:2]
    np.clip(out[0:2], -MAX_COORD, MAX_COORD, out=out[0:2])
    np.clip(wh, MIN_SIDE, MAX_COORD, out=wh)
    np.multiply(wh[0], wh[1], out=out[2])
    np.divide(wh[0], wh[1], out=out[3])
    return out


def xysr_to_xyxy(z: np.ndarray) -> np.ndarray:
    """Inverse of :func:`xyxy_to_xysr`; a negative area product gives NaN as in SORT."""
    z = np.asarray(z, dtype=np.float64)
    return _rowwise(xysr_to_xyxy_t, z)


def xysr_to_xyxy_t(z: np.ndarray) -> np.ndarray:
    """:func:`xysr_to_xyxy` on field-major states ``(4, N)`` (rows u, v, s, r)."""
    sr = z[2] * z[3]
    half = np.empty((2,) + sr.shape)
    if sr.size and sr.min() > 0:  # the usual case (also False for NaN)
        np.sqrt(sr, out=half[0])
        np.divide(z[2], half[0], out=half[1])
    else:  # without warnings: NaN width for a negative product, NaN height for a zero width
        half.fill(np.nan)
        np.sqrt(sr, out=half[0], where=sr >= 0)
        np.divide(z[2], half[0], out=half[1], where=half[0] > 0)
    half /= 2.0
    out = np.empty((4,) + sr.shape)
    np.subtract(z[0:2], half, out=out[0:2])
    np.add(z[0:2], half, out=out[2:4])
    return out


def xyxy_to_xyah(b: np.ndarray) -> np.ndarray:
    """Centre x, centre y, aspect ratio w/h, height."""
    b = np.asarray(b, dtype=np.float64)
    return _rowwise(xyxy_to_xyah_t, b)


def xyxy_to_xyah_t(b: np.ndarray) -> np.ndarray:
    """:func:`xyxy_to_xyah` on field-major boxes ``(4, N)`` (sides clipped to [:data:`MIN_SIDE`,
    :data:`MAX_COORD`], centres to +-:data:`MAX_COORD`)."""
    out = np.empty(b.shape)
    wh = b[2:4] - b[0:2]
    np.multiply(wh, 0.5, out=out[0:2])
    out[0:2] += b[0:2]
    np.clip(out[0:2], -MAX_COORD, MAX_COORD, out=out[0:2])
    np.clip(wh, MIN_SIDE, MAX_COORD, out=wh)
    np.divide(wh[0], wh[1], out=out[2])
    out[3] = wh[1]
    return out


def xyah_to_xyxy(z: np.ndarray) -> np.ndarray:
    z = np.asarray(z, dtype=np.float64)
    return _rowwise(xyah_to_xyxy_t, z)


def xyah_to_xyxy_t(z: np.ndarray) -> np.ndarray:
    """:func:`xyah_to_xyxy` on field-major states ``(4, N)`` (rows cx, cy, a, h)."""
    half = np.empty((2,) + z.shape[1:])
    np.multiply(z[2], z[3], out=half[0])
    half[1] = z[3]
    half /= 2.0
    out = np.empty((4,) + z.shape[1:])
    np.subtract(z[0:2], half, out=out[0:2])
    np.add(z[0:2], half, out=out[2:4])
    return out


def _pairwise(a: np.ndarray, b: np.ndarray):
    a = np.asarray(a, dtype=np.float64).reshape(-1, 4)
    b = np.asarray(b, dtype=np.float64).reshape(-1, 4)
    inter, union = _pairwise_t(np.ascontiguousarray(a.T), np.ascontiguousarray(b.T))
    return a, b, inter, union


def _pairwise_t(at: np.ndarray, bt: np.ndarray):
    """Intersection and union areas ``(n, m)`` of field-major boxes ``(4, n)`` and ``(4, m)``."""
    lo = np.maximum(at[:2, :, None], bt[:2, None, :])  # (2, n, m): few large calls, not many small
    hi = np.minimum(at[2:, :, None], bt[2:, None, :])
    hi -= lo
    np.maximum(hi, 0.0, out=hi)
    inter = hi[0] * hi[1]
    wa = at[2:] - at[:2]
    wb = bt[2:] - bt[:2]
    area_a = wa[0] * wa[1]
    area_b = wb[0] * wb[1]
    union = area_a[:, None] + area_b
    union -= inter
    return inter, union


def _safe_div(num: np.ndarray, den: np.ndarray) -> np.ndarray:
    shape = num.shape if num.shape == den.shape else np.broadcast_shapes(num.shape, den.shape)
    return np.divide(num, den, out=np.zeros(shape), where=den > 0)


def iou_matrix(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """``(len(a), len(b))`` intersection over union of ``xyxy`` boxes (0 where the union is 0)."""
    a = np.asarray(a, dtype=np.float64).reshape(-1, 4)
    b = np.asarray(b, dtype=np.float64).reshape(-1, 4)
    return iou_matrix_t(np.ascontiguousarray(a.T), np.ascontiguousarray(b.T))


def iou_matrix_t(at: np.ndarray, bt: np.ndarray) -> np.ndarray:
    """:func:`iou_matrix` of field-major boxes ``(4, n)`` and ``(4, m)``."""
    inter, union = _pairwise_t(at, bt)
    if union.size and union.min() > 0:  # the usual case (also False for NaN)
        return np.divide(inter, union, out=inter)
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
