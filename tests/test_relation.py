"""Local relation filter (seed 004 §3.3) and appearance similarity: reference loops, invariances."""
from __future__ import annotations

import cv2
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from sklearn.metrics.pairwise import cosine_similarity as sk_cosine

from trackkit.association.appearance import HistogramConfig, color_histogram_embeddings, cosine_similarity
from trackkit.association.relation import (
    RelationConfig,
    relation_association,
    relation_similarity,
    relation_vectors,
)


def _reference_vectors(points, radius):
    """Per-point loop straight from §3.3 / Fig. 4."""
    out, ok = np.zeros((len(points), 3)), np.zeros(len(points), bool)
    for i, p in enumerate(points):
        others = [(np.linalg.norm(q - p), j) for j, q in enumerate(points) if j != i]
        inside = [(d, j) for d, j in others if d <= radius]
        if not inside:
            continue
        d_min, j_min = min(inside)
        d_max, j_max = max(inside)
        a, b = points[j_min] - p, points[j_max] - p
        cos = np.clip(a @ b / (np.linalg.norm(a) * np.linalg.norm(b)), -1, 1)
        out[i] = [np.arccos(cos) / np.pi, d_max / radius, d_min / radius]
        ok[i] = True
    return out, ok


def test_hand_example():
    pts = np.array([[0.0, 0.0], [3.0, 0.0], [0.0, 5.0], [100.0, 100.0]])
    v, ok = relation_vectors(pts, radius=10.0)
    np.testing.assert_allclose(v[0], [0.5, 0.5, 0.3])
    assert ok.tolist() == [True, True, True, False]
    np.testing.assert_array_equal(v[3], 0.0)


@settings(max_examples=40, deadline=None)
@given(st.integers(2, 40), st.floats(5.0, 80.0), st.integers(0, 10_000))
def test_vectors_match_reference_loop(n, radius, seed):
    pts = np.random.default_rng(seed).uniform(0, 100, (n, 2))
    v, ok = relation_vectors(pts, radius)
    rv, rok = _reference_vectors(pts, radius)
    np.testing.assert_array_equal(ok, rok)
    np.testing.assert_allclose(v, rv, atol=1e-9)


def test_vectors_chunked_equal_unchunked(monkeypatch):
    import trackkit.geometry.layout as rel

    pts = np.random.default_rng(3).uniform(0, 1000, (300, 2))
    full, _ = relation_vectors(pts, 80.0)
    monkeypatch.setattr(rel, "_CHUNK", 7)
    chunked, _ = relation_vectors(pts, 80.0)
    np.testing.assert_allclose(full, chunked)


def _boxes(c, size):
    return np.concatenate([c - size / 2, c + size / 2], axis=1)


@pytest.mark.parametrize("scale", [1.0, 0.6, 1.7])
def test_similarity_invariant_to_camera_motion(scale):
    """Rotate, translate and zoom the whole scene: M_L is unchanged (auto radius scales too)."""
    rng = np.random.default_rng(0)
    c = rng.uniform(0, 600, (60, 2))
    size = rng.uniform(15, 30, (60, 1)) * np.array([[1.0, 1.0]])
    a = np.deg2rad(25)
    R = np.array([[np.cos(a), -np.sin(a)], [np.sin(a), np.cos(a)]])
    c2 = scale * c @ R.T + np.array([300.0, -120.0])
    b1, b2 = _boxes(c, size), _boxes(c2, size * scale)
    self_sim = relation_similarity(b1, b1)
    moved = relation_similarity(b2, b1)
    np.testing.assert_allclose(moved, self_sim, atol=1e-9)


def test_association_recovers_ids_through_a_jump():
    """A camera jump of several box sizes: IoU finds nothing, the relation filter re-identifies."""
    rng = np.random.default_rng(1)
    c = rng.uniform(0, 800, (50, 2))
    size = np.full((50, 2), 24.0)
    trk = _boxes(c, size)
    det = _boxes(c + np.array([150.0, 60.0]) + rng.normal(0, 1.0, c.shape), size)
    perm = rng.permutation(50)
    det = det[perm]
    emb = rng.normal(size=(50, 8))
    pairs, _, _, M = relation_association(det, trk, emb[perm] + rng.normal(0, 0.1, (50, 8)), emb)
    assert M.shape == (50, 50)
    correct = perm[pairs[:, 0]] == pairs[:, 1]
    assert len(pairs) >= 45 and correct.mean() >= 0.95


def test_class_gate_and_empty_inputs():
    trk = _boxes(np.array([[0.0, 0.0], [40.0, 0.0], [0.0, 40.0]]), np.full((3, 2), 10.0))
    pairs, *_ = relation_association(trk, trk, det_classes=np.array([0, 0, 0]), trk_classes=np.array([1, 1, 1]))
    assert len(pairs) == 0
    pairs, _, ut, M = relation_association(np.zeros((0, 4)), trk)
    assert M.shape == (0, 3) and len(ut) == 3
    assert relation_similarity(trk[:1], trk).shape == (1, 3)


def test_raw_cosine_option_matches_paper_definition():
    rng = np.random.default_rng(2)
    b = _boxes(rng.uniform(0, 300, (20, 2)), np.full((20, 2), 20.0))
    cfg = RelationConfig(radius=120.0, center=False)
    v, ok = relation_vectors((b[:, :2] + b[:, 2:]) / 2, 120.0)
    ref = sk_cosine(v, v)
    ref[~ok] = 0
    ref[:, ~ok] = 0
    np.testing.assert_allclose(relation_similarity(b, b, cfg), ref, atol=1e-12)


def test_cosine_matches_sklearn():
    rng = np.random.default_rng(4)
    a, b = rng.normal(size=(7, 5)), rng.normal(size=(9, 5))
    np.testing.assert_allclose(cosine_similarity(a, b), sk_cosine(a, b), atol=1e-12)
    a[0] = 0
    assert np.all(cosine_similarity(a, b)[0] == 0)


def test_histograms_match_per_box_loop():
    rng = np.random.default_rng(5)
    img = rng.integers(0, 256, (120, 160, 3), dtype=np.uint8)
    boxes = np.array([[10, 10, 50, 40], [0, 0, 160, 120], [100.5, 60.2, 150.7, 118.9], [-20, -20, 30, 30]])
    cfg = HistogramConfig(max_side=1000)
    emb = color_histogram_embeddings(img, boxes, cfg)
    hsv = cv2.cvtColor(img, cv2.COLOR_BGR2HSV).astype(float)
    chrom = (hsv[..., 1] / 255 >= cfg.saturation_min) & (hsv[..., 2] / 255 >= cfg.value_min)
    bins = np.where(chrom, np.minimum(hsv[..., 0].astype(int) * cfg.hue_bins // 180, cfg.hue_bins - 1),
                    cfg.hue_bins + np.minimum((hsv[..., 2] / 255 * cfg.value_bins).astype(int), cfg.value_bins - 1))
    for e, (x1, y1, x2, y2) in zip(emb, boxes):
        cx, cy, hw, hh = (x1 + x2) / 2, (y1 + y2) / 2, (x2 - x1) * cfg.inner / 2, (y2 - y1) * cfg.inner / 2
        xa, ya = max(0, int(np.floor(cx - hw))), max(0, int(np.floor(cy - hh)))
        xb, yb = min(160, int(np.ceil(cx + hw))), min(120, int(np.ceil(cy + hh)))
        h = np.bincount(bins[ya:yb, xa:xb].ravel(), minlength=cfg.dim).astype(float)
        np.testing.assert_allclose(e, np.sqrt(h / h.sum()), atol=1e-12)
    np.testing.assert_allclose(np.linalg.norm(emb, axis=1), 1.0)


def test_histograms_tell_colours_apart():
    img = np.zeros((100, 200, 3), np.uint8)
    img[:, :100] = (40, 40, 200)   # red (BGR)
    img[:, 100:] = (180, 90, 30)   # blue
    boxes = np.array([[10, 10, 40, 40], [50, 50, 90, 90], [110, 10, 150, 60]], float)
    s = cosine_similarity(*(2 * [color_histogram_embeddings(img, boxes)]))
    assert s[0, 1] > 0.99 and s[0, 2] < 0.1
    assert color_histogram_embeddings(img, np.zeros((0, 4))).shape == (0, 16)
