"""UAVMOT's local relation filter (seed ``004_1cca9724dae8e470.txt`` §3.3, Algorithm 1 line 9).

Between two adjacent frames of a moving camera the *relative* layout of nearby objects barely
changes even when the whole image jumps. For every object the filter describes that layout by the
relative relation vector ``v = [theta, l_max, l_min]``: the distances to the farthest and nearest
neighbour inside radius ``R`` and the angle between those two neighbours, seen from the object
(§3.3, Fig. 4). Detections (``m``) and tracks (``n``) are compared by the cosine similarity of their
vectors, giving the ``m x n`` location-similarity matrix ``M_L``; it is fused with an appearance
similarity ``M_F`` when embeddings exist and the fused ``M`` is matched with JV.

Choices beyond the seed (the paper gives no values):

* ``theta`` is divided by ``pi`` and lengths by ``R`` so the three entries share a ``[0, 1]``
  range (otherwise pixel lengths swamp the angle in the cosine).
* With ``radius=None`` each set uses ``R = radius_scale * median box size`` of that set, so under
  a sudden climb/descent (everything rescaled by ``s``) the neighbourhoods and the normalised
  vectors of the two frames still correspond; a fixed pixel ``radius`` is used for both sets
  when given.
* The cosine is taken on vectors centred on the mean of both sets (``center=True``); raw
  non-negative vectors all have cosine close to 1, centring spreads the similarities over
  ``[-1, 1]``. ``center=False`` gives the paper's plain cosine.
* Objects without a neighbour inside ``R`` have no defined vector: their ``M_L`` row/column is
  the neutral ``0`` so that appearance alone decides for them.

Everything is dense NumPy over ``(N, N)`` distance blocks (chunked for memory): no Python loop
over objects.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .appearance import cosine_similarity
from .matching import Method, match

__all__ = [
    "RelationConfig",
    "auto_radius",
    "box_scale",
    "fuse_similarity",
    "relation_association",
    "relation_similarity",
    "relation_vectors",
]

_CHUNK = 1024


@dataclass(frozen=True)
class RelationConfig:
    """Local relation filter settings.

    Attributes:
        radius: local-area radius ``R`` in pixels for both frames; ``None`` = per-set
            ``radius_scale * median(sqrt(w h))``.
        radius_scale: multiple of the median box size used when ``radius`` is None.
        center: cosine on mean-centred vectors (see module docstring); False = paper's raw cosine.
        relation_weight: weight of ``M_L`` in ``M = w M_L + (1 - w) M_F`` when embeddings exist.
        min_similarity: pairs with fused similarity below this are never matched.
        min_appearance: pairs with appearance similarity below this are never matched
            (only when embeddings exist).
        class_aware: forbid pairs of different class.
        method: matching method (JV by default, as in the seed's "matching algorithm").
    """

    radius: float | None = None
    radius_scale: float = 8.0
    center: bool = True
    relation_weight: float = 0.5
    min_similarity: float = 0.3
    min_appearance: float = 0.5
    class_aware: bool = True
    method: Method = "jv"


def box_scale(boxes: np.ndarray) -> np.ndarray:
    """``sqrt(w h)`` of xyxy boxes (the size that scales linearly with camera distance)."""
    boxes = np.asarray(boxes, dtype=np.float64).reshape(-1, 4)
    wh = np.clip(boxes[:, 2:] - boxes[:, :2], 0.0, None)
    return np.sqrt(wh[:, 0] * wh[:, 1])


def auto_radius(boxes: np.ndarray, radius_scale: float) -> float:
    """``radius_scale`` times the median box size (1 px if there are no boxes)."""
    s = box_scale(boxes)
    return float(radius_scale * np.median(s)) if s.size and np.median(s) > 0 else 1.0


def relation_vectors(points: np.ndarray, radius: float, neighbour_mask: np.ndarray | None = None):
    """Relative relation vectors ``v = [theta / pi, l_max / R, l_min / R]`` (§3.3, Fig. 4).

    Args:
        points: ``(N, 2)`` object centres.
        radius: local-area radius ``R``.
        neighbour_mask: ``(N,)`` bool, which points may act as neighbours (default all); a point is
            never its own neighbour.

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
        v[rows] = np.where(ok[:, None], np.column_stack([theta / np.pi, lb / radius, la / radius]), 0.0)
        valid[rows] = ok
    return v, valid


def relation_similarity(det_boxes: np.ndarray, trk_boxes: np.ndarray, config: RelationConfig = RelationConfig(),
                        trk_neighbours: np.ndarray | None = None) -> np.ndarray:
    """``(m, n)`` location-similarity matrix ``M_L`` between detections and tracks (§3.3).

    ``trk_neighbours`` optionally restricts which tracks serve as neighbours (e.g. only tracks seen
    in the previous frame, whose layout the detections can reproduce); every track still gets a
    vector. Undefined vectors give similarity 0.
    """
    det_boxes = np.asarray(det_boxes, dtype=np.float64).reshape(-1, 4)
    trk_boxes = np.asarray(trk_boxes, dtype=np.float64).reshape(-1, 4)
    m, n = det_boxes.shape[0], trk_boxes.shape[0]
    if m == 0 or n == 0:
        return np.zeros((m, n))
    if config.radius is not None:
        r_det = r_trk = float(config.radius)
    else:
        r_det = auto_radius(det_boxes, config.radius_scale)
        anchors = trk_boxes if trk_neighbours is None else trk_boxes[np.asarray(trk_neighbours, bool)]
        r_trk = auto_radius(anchors if len(anchors) else trk_boxes, config.radius_scale)
    cd = (det_boxes[:, :2] + det_boxes[:, 2:]) / 2.0
    ct = (trk_boxes[:, :2] + trk_boxes[:, 2:]) / 2.0
    vd, okd = relation_vectors(cd, r_det)
    vt, okt = relation_vectors(ct, r_trk, trk_neighbours)
    if config.center:
        both = np.concatenate([vd[okd], vt[okt]])
        if both.shape[0]:
            mu = both.mean(axis=0)
            vd = vd - mu
            vt = vt - mu
    sim = cosine_similarity(vd, vt)
    sim[~okd, :] = 0.0
    sim[:, ~okt] = 0.0
    return sim


def fuse_similarity(m_loc: np.ndarray, m_app: np.ndarray | None, weight: float) -> np.ndarray:
    """``M = w M_L + (1 - w) M_F`` (§3.3 "we fuse the M_L with the M_F"); ``M_L`` alone without ``M_F``."""
    if m_app is None:
        return m_loc
    return weight * m_loc + (1.0 - weight) * m_app


def relation_association(det_boxes: np.ndarray, trk_boxes: np.ndarray,
                         det_embeddings: np.ndarray | None = None,
                         trk_embeddings: np.ndarray | None = None,
                         det_classes: np.ndarray | None = None, trk_classes: np.ndarray | None = None,
                         config: RelationConfig = RelationConfig(),
                         trk_neighbours: np.ndarray | None = None):
    """Abnormal-mode association: fused similarity ``M`` and JV matching (Algorithm 1, lines 9, 11).

    Returns:
        ``(pairs (K, 2) det/track, unmatched_dets, unmatched_tracks, M (m, n))``.
    """
    m_loc = relation_similarity(det_boxes, trk_boxes, config, trk_neighbours)
    m_app = None
    if det_embeddings is not None and trk_embeddings is not None and len(m_loc):
        m_app = cosine_similarity(det_embeddings, trk_embeddings)
    sim = fuse_similarity(m_loc, m_app, config.relation_weight)
    cost = 1.0 - sim
    if m_app is not None:
        cost[m_app < config.min_appearance] = np.inf
    if config.class_aware and det_classes is not None and trk_classes is not None:
        cost[np.asarray(det_classes)[:, None] != np.asarray(trk_classes)[None, :]] = np.inf
    pairs, ud, ut = match(cost, limit=1.0 - config.min_similarity, method=config.method)
    return pairs, ud, ut, sim
