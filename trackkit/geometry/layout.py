"""Layout descriptors of box sets: UAVMOT's relative relation vectors (seed ``004_1cca9724dae8e470.txt`` §3.3, Fig. 4).

Pure geometry shared by the local relation filter (:mod:`trackkit.association.relation`) and
camera-motion estimation from detections (:func:`trackkit.motion.cmc.estimate_from_detections`),
so that neither motion/ nor geometry/ depends on association/.

For every object the relative relation vector ``v = [theta, l_max, l_min]`` holds the distances
to the farthest and nearest neighbour inside radius ``R`` and the angle between those two
neighbours, seen from the object. Interpretations beyond the seed (which gives no values):
``theta`` is divided by ``pi`` and lengths by ``R``; ``R = radius_scale * median box size`` of
each set when no pixel radius is given; optional mean-centring before the cosine (see
:func:`layout_similarity`).
"""
from __future__ import annotations

import numpy as np

from ..errors import InputError

__all__ = ["auto_radius", "box_scale", "cosine_similarity", "layout_similarity", "relation_vectors"]

_CHUNK = 1024


def box_scale(boxes: np.ndarray) -> np.ndarray:
    """``sqrt(w h)`` of xyxy boxes (the size that scales linearly with camera distance)."""
    boxes = np.asarray(boxes, dtype=np.float64).reshape(-1, 4)
    wh = np.clip(boxes[:, 2:] - boxes[:, :2], 0.0, None)
    return np.sqrt(wh[:, 0] * wh[:, 1])


def auto_radius(boxes: np.ndarray, radius_scale: float) -> float:
    """``radius_scale`` times the median box size (1 px if there are no boxes)."""
    s = box_scale(boxes)
    return float(radius_scale * np.median(s)) if s.size and np.median(s) > 0 else 1.0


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


def relation_vectors(points: np.ndarray, radius: float, neighbour_mask: np.ndarray | None = None,
                     normalize: bool = True):
    """Relative relation vectors ``v = [theta / pi, l_max / R, l_min / R]`` (§3.3, Fig. 4).

    Args:
        points: ``(N, 2)`` object centres.
        radius: local-area radius ``R``.
        neighbour_mask: ``(N,)`` bool, which points may act as neighbours (default all); a point is
            never its own neighbour.
        normalize: divide ``theta`` by ``pi`` and the lengths by ``R`` (default); False gives the
            seed's raw ``[theta, l_max, l_min]`` (radians, pixels).

    Returns:
        ``(v (N, 3), valid (N,))``: ``valid`` is False for points with no neighbour inside ``R``
        (their ``v`` is zero). With a single neighbour ``l_max == l_min`` and ``theta = 0``.
    """
    p = np.asarray(points, dtype=np.float64).reshape(-1, 2)
    n = p.shape[0]
    nb = np.ones(n, dtype=bool) if neighbour_mask is None else np.asarray(neighbour_mask, dtype=bool)
    v = np.zeros((n, 3))
    valid = np.zeros(n, dtype=bool)
    if n < 2 or radius <= 0:
        return v, valid
    q = p[nb]
    q_idx = np.nonzero(nb)[0]
    if q.shape[0] == 0:
        return v, valid
    q2 = (q ** 2).sum(axis=1)
    r2 = float(radius) ** 2
    a_div, l_div = (np.pi, radius) if normalize else (1.0, 1.0)
    for s in range(0, n, _CHUNK):  # chunks of rows bound memory at _CHUNK x N
        rows = np.arange(s, min(n, s + _CHUNK))
        pr = p[rows]
        d2 = (pr ** 2).sum(axis=1)[:, None] + q2[None, :] - 2.0 * (pr @ q.T)  # squared distances (BLAS)
        inside = (d2 <= r2 * (1 + 1e-9) + 1e-9) & (q_idx[None, :] != rows[:, None])
        ok = inside.any(axis=1)
        near = np.where(inside, d2, np.inf).argmin(axis=1)
        far = np.where(inside, d2, -np.inf).argmax(axis=1)
        a = q[near] - pr  # vector to the nearest neighbour (exact, not from the expansion)
        b = q[far] - pr
        la = np.sqrt((a ** 2).sum(axis=1))
        lb = np.sqrt((b ** 2).sum(axis=1))
        with np.errstate(invalid="ignore", divide="ignore"):
            cos = (a * b).sum(axis=1) / (la * lb)
        theta = np.arccos(np.clip(np.nan_to_num(cos, nan=1.0), -1.0, 1.0))
        v[rows] = np.where(ok[:, None], np.column_stack([theta / a_div, lb / l_div, la / l_div]), 0.0)
        valid[rows] = ok
    return v, valid


def layout_similarity(det_boxes: np.ndarray, trk_boxes: np.ndarray, radius: float | None = None,
                      radius_scale: float = 8.0, center: bool = True,
                      trk_neighbours: np.ndarray | None = None, normalize: bool = True) -> np.ndarray:
    """``(m, n)`` cosine similarity of the relation vectors of two box sets (the seed's ``M_L``).

    ``radius=None``: each set uses ``R = radius_scale * median box size`` of that set (of the
    ``trk_neighbours`` for the second set). ``center``: cosine on vectors centred on the mean of
    both sets (raw non-negative vectors all have cosine near 1); ``center=False, normalize=False``
    is the seed's plain cosine on raw vectors. ``trk_neighbours`` restricts which second-set boxes
    act as neighbours; every box still gets a vector. Undefined vectors give similarity 0.
    """
    det_boxes = np.asarray(det_boxes, dtype=np.float64).reshape(-1, 4)
    trk_boxes = np.asarray(trk_boxes, dtype=np.float64).reshape(-1, 4)
    m, n = det_boxes.shape[0], trk_boxes.shape[0]
    if m == 0 or n == 0:
        return np.zeros((m, n))
    if radius is not None:
        r_det = r_trk = float(radius)
    else:
        r_det = auto_radius(det_boxes, radius_scale)
        anchors = trk_boxes if trk_neighbours is None else trk_boxes[np.asarray(trk_neighbours, bool)]
        r_trk = auto_radius(anchors if len(anchors) else trk_boxes, radius_scale)
    cd = (det_boxes[:, :2] + det_boxes[:, 2:]) / 2.0
    ct = (trk_boxes[:, :2] + trk_boxes[:, 2:]) / 2.0
    vd, okd = relation_vectors(cd, r_det, normalize=normalize)
    vt, okt = relation_vectors(ct, r_trk, trk_neighbours, normalize=normalize)
    if center:
        both = np.concatenate([vd[okd], vt[okt]])
        if both.shape[0]:
            mu = both.mean(axis=0)
            vd = vd - mu
            vt = vt - mu
    sim = cosine_similarity(vd, vt)
    sim[~okd, :] = 0.0
    sim[:, ~okt] = 0.0
    return sim
