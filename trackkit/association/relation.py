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

Everything is dense NumPy over ``(N, N)`` distance blocks (chunked for memory): no Python loop
over objects.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..geometry.layout import auto_radius, box_scale, cosine_similarity, layout_similarity, relation_vectors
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
    if allowed is not None:
        cost[~np.asarray(allowed, dtype=bool)] = np.inf
    pairs, ud, ut = match(cost, limit=1.0 - config.min_similarity, method=config.method)
    return pairs, ud, ut, sim
