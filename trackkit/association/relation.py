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

The vectors and ``M_L`` themselves are layout geometry (:mod:`trackkit.geometry.layout`, re-exported
here); this module adds the fusion with appearance and the matching.

Small frames are dense NumPy over ``(N, N)`` distance blocks (chunked for memory). In a crowd
(more than ``dense_max_pairs`` detection x track pairs) the same quantities are computed on
candidate pairs only (:func:`relation_pairs`): the neighbours inside ``R`` from a grid
(:func:`.sparse.radius_pairs`), and ``M_L`` only for detection / track pairs whose centres are
within ``pair_gate x R`` (a camera jump larger than that is not followed by the filter there),
matched by :func:`.sparse.match_sparse` (the same optimum over those pairs). No Python loop over
objects in either path.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.sparse import csr_matrix

from ..geometry.layout import auto_radius, box_scale, cosine_similarity, layout_similarity, relation_vectors
from .matching import Method, match
from .sparse import match_sparse, radius_pairs

__all__ = [
    "RelationConfig",
    "auto_radius",
    "box_scale",
    "fuse_similarity",
    "relation_association",
    "relation_pairs",
    "relation_similarity",
    "relation_vectors",
    "relation_vectors_sparse",
]

@dataclass(frozen=True)
class RelationConfig:
    """Local relation filter settings.

    Attributes:
        radius: local-area radius ``R`` in pixels for both frames; ``None`` = per-set
            ``radius_scale * median(sqrt(w h))``.
        radius_scale: multiple of the median box size used when ``radius`` is None.
        center: cosine on mean-centred vectors (see module docstring); False = paper's raw cosine.
        normalize: ``theta / pi`` and lengths ``/ R`` (see module docstring); False = the seed's
            raw ``[theta, l_max, l_min]`` (radians, pixels).
        relation_weight: weight of ``M_L`` in ``M = w M_L + (1 - w) M_F`` when embeddings exist.
        min_similarity: pairs with fused similarity below this are never matched.
        min_appearance: pairs with appearance similarity below this are never matched
            (only when embeddings exist).
        class_aware: forbid pairs of different class.
        method: matching method (JV by default, as in the seed's "matching algorithm").
        dense_max_pairs: above this many detection x track pairs (and with ``method`` "jv" or
            "hungarian") the candidate-pair path runs (see module docstring); below it the
            dense one, unchanged.
        pair_gate: candidate-pair path: detections and tracks compete only when their centres
            are within ``pair_gate x R`` (the larger of the two sets' radii).
        pair_top_k: candidate-pair path: each detection keeps its ``pair_top_k`` cheapest
            admissible tracks (None: all). In a crowd the centred 3-vector cosines of most
            nearby pairs are close to 1 (median cost 0.11 at 10,000 objects), which makes the
            exact assignment over all of them a degenerate problem whose time grows faster than
            N (4 s at 10,000 objects with all, 0.6 s with 5 candidates and 11x that at 50,000);
            with 3 it grows linearly (0.34 s / 1.75 s at 10,000 / 50,000 on a shifted crowd,
            where 76% / 75% of the matches are right against 71% / 70% with 5).
    """

    radius: float | None = None
    radius_scale: float = 8.0
    center: bool = True
    normalize: bool = True
    relation_weight: float = 0.5
    min_similarity: float = 0.3
    min_appearance: float = 0.5
    class_aware: bool = True
    method: Method = "jv"
    dense_max_pairs: int = 250_000
    pair_gate: float = 1.0
    pair_top_k: int | None = 3


def relation_similarity(det_boxes: np.ndarray, trk_boxes: np.ndarray, config: RelationConfig = RelationConfig(),
                        trk_neighbours: np.ndarray | None = None) -> np.ndarray:
    """``(m, n)`` location-similarity matrix ``M_L`` between detections and tracks (§3.3).

    ``trk_neighbours`` optionally restricts which tracks serve as neighbours (e.g. only tracks seen
    in the previous frame, whose layout the detections can reproduce); every track still gets a
    vector. Undefined vectors give similarity 0. (:func:`trackkit.geometry.layout.layout_similarity`
    with the config's radius, centring and normalisation.)
    """
    return layout_similarity(det_boxes, trk_boxes, config.radius, config.radius_scale, config.center,
                             trk_neighbours, config.normalize)


def relation_vectors_sparse(points: np.ndarray, radius: float, neighbour_mask: np.ndarray | None = None,
                            normalize: bool = True):
    """:func:`~trackkit.geometry.layout.relation_vectors` from the neighbours inside ``R`` only.

    Same definition, tolerance and tie rule (the first neighbour in index order among equal
    distances, squared distances by the same ``|p|^2 + |q|^2 - 2 p.q`` expansion); the pairs come
    from a grid (:func:`.sparse.radius_pairs`), so the cost is linear at a fixed density instead
    of ``N^2``. Returns ``(v (N, 3), valid (N,))``.
    """
    p = np.asarray(points, dtype=np.float64).reshape(-1, 2)
    v, valid = np.zeros((len(p), 3)), np.zeros(len(p), dtype=bool)
    q_idx = np.arange(len(p)) if neighbour_mask is None else np.flatnonzero(np.asarray(neighbour_mask, dtype=bool))
    if len(p) < 2 or radius <= 0 or q_idx.size == 0:
        return v, valid
    q = p[q_idx]
    r2 = float(radius) ** 2
    # a superset of the dense test's pairs, grouped by ascending row
    rows, k = radius_pairs(p, q, float(radius) * (1.0 + 1e-6) + 1e-6, sort=False)
    pr, qk = p[rows], q[k]
    d2 = (pr ** 2).sum(axis=1) + (qk ** 2).sum(axis=1) - 2.0 * (pr * qk).sum(axis=1)
    inside = (d2 <= r2 * (1 + 1e-9) + 1e-9) & (q_idx[k] != rows)
    rows, k, d2 = rows[inside], k[inside], d2[inside]
    if rows.size == 0:
        return v, valid
    start = np.ones(rows.size, dtype=bool)
    start[1:] = rows[1:] != rows[:-1]
    first = np.flatnonzero(start)
    own = rows[first]
    count = np.diff(np.append(first, rows.size))
    big = np.iinfo(np.int64).max
    # per row: the extreme distance, then the smallest neighbour index attaining it
    lo = np.minimum.reduceat(d2, first)
    hi = np.maximum.reduceat(d2, first)
    near = np.minimum.reduceat(np.where(d2 == np.repeat(lo, count), k, big), first)
    far = np.minimum.reduceat(np.where(d2 == np.repeat(hi, count), k, big), first)
    a = q[near] - p[own]
    b = q[far] - p[own]
    la = np.sqrt((a ** 2).sum(axis=1))
    lb = np.sqrt((b ** 2).sum(axis=1))
    with np.errstate(invalid="ignore", divide="ignore"):
        cos = (a * b).sum(axis=1) / (la * lb)
    theta = np.arccos(np.clip(np.nan_to_num(cos, nan=1.0), -1.0, 1.0))
    a_div, l_div = (np.pi, radius) if normalize else (1.0, 1.0)
    v[own] = np.column_stack([theta / a_div, lb / l_div, la / l_div])
    valid[own] = True
    return v, valid


def relation_pairs(det_boxes: np.ndarray, trk_boxes: np.ndarray, config: RelationConfig = RelationConfig(),
                   trk_neighbours: np.ndarray | None = None):
    """``M_L`` on candidate pairs: ``(rows, cols, similarity)`` for detection ``rows`` x track ``cols``
    whose centres are within ``config.pair_gate x R`` (the crowd path of :func:`relation_similarity`:
    the same radii, centring and normalisation, vectors by :func:`relation_vectors_sparse`)."""
    det_boxes = np.asarray(det_boxes, dtype=np.float64).reshape(-1, 4)
    trk_boxes = np.asarray(trk_boxes, dtype=np.float64).reshape(-1, 4)
    if config.radius is not None:
        r_det = r_trk = float(config.radius)
    else:
        r_det = auto_radius(det_boxes, config.radius_scale)
        anchors = trk_boxes if trk_neighbours is None else trk_boxes[np.asarray(trk_neighbours, bool)]
        r_trk = auto_radius(anchors if len(anchors) else trk_boxes, config.radius_scale)
    cd = (det_boxes[:, :2] + det_boxes[:, 2:]) / 2.0
    ct = (trk_boxes[:, :2] + trk_boxes[:, 2:]) / 2.0
    vd, okd = relation_vectors_sparse(cd, r_det, normalize=config.normalize)
    vt, okt = relation_vectors_sparse(ct, r_trk, trk_neighbours, normalize=config.normalize)
    if config.center:
        both = np.concatenate([vd[okd], vt[okt]])
        if both.shape[0]:
            mu = both.mean(axis=0)
            vd = vd - mu
            vt = vt - mu
    rows, cols = radius_pairs(cd, ct, config.pair_gate * max(r_det, r_trk))
    sim = _pair_cosine(vd, vt, rows, cols)
    sim[~(okd[rows] & okt[cols])] = 0.0
    return rows, cols, sim


def _pair_cosine(a: np.ndarray, b: np.ndarray, rows: np.ndarray, cols: np.ndarray) -> np.ndarray:
    """:func:`cosine_similarity` entries ``(rows[k], cols[k])`` only (zero-norm rows give 0)."""
    na = np.linalg.norm(a, axis=1, keepdims=True)
    nb = np.linalg.norm(b, axis=1, keepdims=True)
    an = np.divide(a, na, out=np.zeros_like(a), where=na > 0)
    bn = np.divide(b, nb, out=np.zeros_like(b), where=nb > 0)
    return (an[rows] * bn[cols]).sum(axis=1)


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
                         trk_neighbours: np.ndarray | None = None, allowed: np.ndarray | None = None):
    """Abnormal-mode association: fused similarity ``M`` and JV matching (Algorithm 1, lines 9, 11).

    ``allowed`` (``(m, n)`` bool) forbids the other pairs while the vectors still see every box
    (e.g. only the pairs an earlier stage left unmatched compete, in the full layout).

    Returns:
        ``(pairs (K, 2) det/track, unmatched_dets, unmatched_tracks, M (m, n))``; in a crowd
        (``m n > config.dense_max_pairs``) ``M`` is a ``scipy.sparse`` matrix holding the
        candidate pairs (:func:`relation_pairs`).
    """
    m, n = len(det_boxes), len(trk_boxes)
    if m * n > config.dense_max_pairs and config.method in ("jv", "hungarian"):
        return _relation_association_pairs(det_boxes, trk_boxes, det_embeddings, trk_embeddings, det_classes,
                                           trk_classes, config, trk_neighbours, allowed)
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
    if allowed is not None:
        cost[~np.asarray(allowed, dtype=bool)] = np.inf
    pairs, ud, ut = match(cost, limit=1.0 - config.min_similarity, method=config.method)
    return pairs, ud, ut, sim


def _relation_association_pairs(det_boxes, trk_boxes, det_embeddings, trk_embeddings, det_classes, trk_classes,
                                config: RelationConfig, trk_neighbours, allowed):
    """:func:`relation_association` on candidate pairs (the crowd path)."""
    m, n = len(det_boxes), len(trk_boxes)
    rows, cols, sim = relation_pairs(det_boxes, trk_boxes, config, trk_neighbours)
    cost_ok = np.ones(rows.size, dtype=bool)
    if det_embeddings is not None and trk_embeddings is not None and rows.size:
        de, te = np.asarray(det_embeddings, dtype=np.float64), np.asarray(trk_embeddings, dtype=np.float64)
        cosine_similarity(de[:1], te[:1])  # the dense path's shape check and error
        app = _pair_cosine(de, te, rows, cols)
        sim = fuse_similarity(sim, app, config.relation_weight)
        cost_ok &= app >= config.min_appearance
    if config.class_aware and det_classes is not None and trk_classes is not None:
        cost_ok &= np.asarray(det_classes)[rows] == np.asarray(trk_classes)[cols]
    if allowed is not None:
        cost_ok &= np.asarray(allowed, dtype=bool)[rows, cols]
    cost = np.where(cost_ok, 1.0 - sim, np.inf)
    limit = 1.0 - config.min_similarity
    r, c, w = rows, cols, cost
    if config.pair_top_k is not None:
        keep = cost <= limit
        r, c, w = rows[keep], cols[keep], cost[keep]
        o = np.lexsort((c, w, r))  # per detection: cheapest first (ties: lower track index)
        r, c, w = r[o], c[o], w[o]
        start = np.ones(r.size, dtype=bool)
        start[1:] = r[1:] != r[:-1]
        first = np.flatnonzero(start)
        rank = np.arange(r.size) - np.repeat(first, np.diff(np.append(first, r.size)))
        keep = rank < config.pair_top_k
        r, c, w = r[keep], c[keep], w[keep]
    # sparse solver even for small blocks: dense JV on these near-tied costs is slow (0.5 s at 1,000)
    pairs, ud, ut = match_sparse(r, c, w, m, n, limit, dense_block_cells=0)
    return pairs, ud, ut, csr_matrix((sim, (rows, cols)), shape=(m, n))
