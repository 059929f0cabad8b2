"""Overlay labels in a crowd: never over one another, always inside the image, next to their box
(or joined to it by a leader line), and drawn where the layout says."""
from __future__ import annotations

import itertools

import numpy as np
import pytest

from trackkit.viz import draw_tracks, id_colors, place_labels
from trackkit.viz.labels import rects_overlap
from trackkit.viz.overlay import label_layout


def _crowd(seed=0, n=150, W=640, H=360):
    rng = np.random.default_rng(seed)
    xy = rng.uniform([-10, -10], [W, H], size=(n, 2))  # some boxes stick out of the image
    wh = rng.uniform(6, 30, size=(n, 2))
    return np.column_stack([xy, xy + wh]), np.arange(1, n + 1) * 7, (H, W, 3)


def _check_layout(boxes, placed, shape):
    H, W = shape[:2]
    rects = [p.rect for p in placed if p.rect is not None]
    for r in rects:
        assert 0 <= r[0] < r[2] <= W and 0 <= r[1] < r[3] <= H, r
    for a, b in itertools.combinations(rects, 2):
        assert not rects_overlap(a, b), (a, b)
    for b, p in zip(np.round(boxes), placed):
        if p.rect is None:
            continue
        r = p.rect
        # distance between the label rectangle and its box (clipped to the image)
        cb = np.clip(b, 0, [W, H, W, H])
        gap_x = max(cb[0] - r[2], r[0] - cb[2], 0)
        gap_y = max(cb[1] - r[3], r[1] - cb[3], 0)
        if p.leader is None:
            assert gap_x <= 1 and gap_y <= 1, (b, r)  # touches its box
        else:
            lx, ly, bx, by = p.leader
            assert r[0] <= lx < r[2] and r[1] <= ly < r[3]
            assert b[0] - 1 <= bx <= b[2] + 1 and b[1] - 1 <= by <= b[3] + 1


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_crowd_labels_disjoint_inside_and_attached(seed):
    boxes, ids, shape = _crowd(seed)
    placed = label_layout(boxes, [str(i) for i in ids], shape)
    _check_layout(boxes, placed, shape)
    n_placed = sum(p.rect is not None for p in placed)
    assert n_placed >= 0.8 * len(boxes)  # a crowd, yet most ids are shown
    assert any(p.leader is not None for p in placed)  # some had to move away from their box


def test_synthetic_crowd_frame_drawn_as_laid_out():
    from trackkit.datasets.synthetic import moving_camera_scene, scenario

    scene = moving_camera_scene(scenario("mixed_small", n_objects=140, n_frames=21), seed=0)
    img = scene.render(20)
    g = scene.gt[scene.gt[:, 0] == 20]
    boxes, ids = g[:, 2:6], g[:, 1].astype(int)
    assert len(ids) > 100
    texts = [str(i) for i in ids]
    placed = label_layout(boxes, texts, img.shape)
    _check_layout(boxes, placed, img.shape)
    out = draw_tracks(img, boxes, ids)
    cols = id_colors(ids)
    for p, c in zip(placed, cols):
        if p.rect is None:
            continue
        x1, y1, x2, y2 = p.rect
        patch = out[y1:y2, x1:x2]
        # the label's filled background is its id colour (the rest is the black text)
        assert np.all(patch == c, axis=2).mean() > 0.4
    # the old placement: labels of neighbouring boxes overlapped
    old = []
    import cv2
    for b, t in zip(np.round(boxes).astype(int), texts):
        (tw, th), base = cv2.getTextSize(t, cv2.FONT_HERSHEY_SIMPLEX, 0.5, 1)
        y0 = b[1] - th - base - 2 if b[1] - th - base - 2 >= 0 else b[1]
        old.append((b[0], y0, b[0] + tw + 4, y0 + th + base + 2))
    assert any(rects_overlap(a, b) for a, b in itertools.combinations(old, 2))
    assert any(r[0] < 0 or r[2] > img.shape[1] for r in old)  # and some were cut at the edges


def test_edge_boxes_keep_labels_inside():
    shape = (100, 200, 3)
    boxes = np.array([[-20.0, -20, 10, 10], [190, 90, 230, 130], [195, -5, 205, 5], [-5, 95, 5, 105]])
    placed = place_labels(boxes, [(40, 18)] * 4, shape)
    _check_layout(boxes, placed, shape)
    assert all(p.rect is not None for p in placed)


def test_no_room_skips_instead_of_overlapping():
    shape = (20, 40, 3)
    boxes = np.array([[10.0, 5, 20, 15]] * 6)
    placed = place_labels(boxes, [(30, 10)] * 6, shape)
    _check_layout(boxes, placed, shape)
    assert placed[0].rect is not None and any(p.rect is None for p in placed)


def test_layout_false_keeps_old_placement():
    img = np.zeros((100, 200, 3), np.uint8)
    boxes = np.array([[50.0, 50, 80, 90]])
    a = draw_tracks(img, boxes, np.array([4]))
    b = draw_tracks(img, boxes, np.array([4]), layout=False)
    np.testing.assert_array_equal(a, b)  # alone, the label goes where it always went
