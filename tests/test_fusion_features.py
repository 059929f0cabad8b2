"""Context features (seed 003 §3): vectorized code against a per-frame dense reference and hand cases."""
from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from trackkit.errors import InputError
from trackkit.fusion.features import FeatureConfig, context_features, feature_names, frame_pairs


def _reference(frames, boxes, det_frames=None, det_boxes=None, sigma_scale=2.0):
    """Straightforward per-box loops over each frame: the definitions written out."""
    out = np.zeros((len(boxes), 3 if det_boxes is None else 4))
    for i in range(len(boxes)):
        x1, y1, x2, y2 = boxes[i]
        area = (x2 - x1) * (y2 - y1)
        cx, cy = (x1 + x2) / 2, (y1 + y2) / 2
        out[i, 0] = y2 - y1
        best, crowd = 0.0, 0.0
        for j in range(len(boxes)):
            if j == i or frames[j] != frames[i]:
                continue
            a1, b1, a2, b2 = boxes[j]
            inter = max(0.0, min(x2, a2) - max(x1, a1)) * max(0.0, min(y2, b2) - max(y1, b1))
            best = max(best, inter / area if area > 0 else 0.0)
            s = sigma_scale * (a2 - a1)
            d2 = (cx - (a1 + a2) / 2) ** 2 + (cy - (b1 + b2) / 2) ** 2
            crowd += np.exp(-d2 / (2 * s * s))
        out[i, 1], out[i, 2] = best, crowd
        if det_boxes is not None:
            for d in range(len(det_boxes)):
                if det_frames[d] != frames[i]:
                    continue
                a1, b1, a2, b2 = det_boxes[d]
                inter = max(0.0, min(x2, a2) - max(x1, a1)) * max(0.0, min(y2, b2) - max(y1, b1))
                union = area + (a2 - a1) * (b2 - b1) - inter
                if inter / union > 0.5:
                    out[i, 3] = 1.0
    return out


def _random_boxes(rng, n, frames=4):
    xy = rng.uniform(0, 200, size=(n, 2))
    wh = rng.uniform(5, 60, size=(n, 2))
    return rng.integers(1, frames + 1, size=n), np.column_stack([xy, xy + wh])


def test_hand_built_frame():
    # two boxes of width 10 side by side (centres 5 px apart), one far away, one alone in frame 2
    boxes = np.array([[0, 0, 10, 20], [5, 0, 15, 20], [100, 100, 110, 140], [0, 0, 10, 10.0]])
    frames = np.array([1, 1, 1, 2])
    dets = np.array([[0, 0, 10, 19], [101, 100, 111, 140], [0, 0, 10, 10.0]])
    det_frames = np.array([1, 1, 1])  # the frame-2 box is not supported (its twin detection is frame 1)
    f = context_features(frames, boxes, det_frames, dets)
    np.testing.assert_allclose(f[:, 0], [20, 20, 40, 10])
    np.testing.assert_allclose(f[:, 1], [0.5, 0.5, 0.0, 0.0])
    # Gaussian of box 1 (sigma = 2 * 10) at box 0's centre, 5 px away; the far box adds ~0
    g = np.exp(-25 / (2 * 20 ** 2))
    assert f[0, 2] == pytest.approx(g + np.exp(-((100) ** 2 + 115 ** 2) / 800), rel=1e-12)
    assert f[3, 2] == 0.0
    np.testing.assert_array_equal(f[:, 3], [1, 0, 1, 0])


def test_matches_reference_random():
    rng = np.random.default_rng(3)
    frames, boxes = _random_boxes(rng, 120)
    dframes, dboxes = _random_boxes(rng, 90)
    dboxes[:40] = boxes[:40] + rng.normal(0, 1.5, size=(40, 4))  # some supporting detections
    dframes[:40] = frames[:40]
    got = context_features(frames, boxes, dframes, dboxes)
    np.testing.assert_allclose(got, _reference(frames, boxes, dframes, dboxes), rtol=1e-12, atol=1e-12)
    assert 0 < got[:, 3].sum() < len(boxes)
    # without detections the support column is omitted
    np.testing.assert_allclose(context_features(frames, boxes), got[:, :3])


def test_sigma_scale_config():
    boxes = np.array([[0, 0, 10, 10], [20, 0, 30, 10.0]])
    f1 = context_features([1, 1], boxes, config=FeatureConfig(sigma_scale=1.0))
    assert f1[0, 2] == pytest.approx(np.exp(-400 / 200))


@settings(max_examples=40, deadline=None)
@given(st.integers(0, 25), st.integers(0, 2**31 - 1))
def test_property_reference_and_ranges(n, seed):
    rng = np.random.default_rng(seed)
    frames, boxes = _random_boxes(rng, n, frames=3)
    got = context_features(frames, boxes, frames[: n // 2], boxes[: n // 2])
    assert got.shape == (n, 4)
    np.testing.assert_allclose(got, _reference(frames, boxes, frames[: n // 2], boxes[: n // 2]), atol=1e-12)
    assert ((got[:, 1] >= 0) & (got[:, 1] <= 1 + 1e-12)).all()
    assert (got[: n // 2, 3] == 1).all()  # a box is supported by its own copy
    # features do not depend on row order
    perm = rng.permutation(n)
    np.testing.assert_allclose(context_features(frames[perm], boxes[perm], frames[: n // 2],
                                                boxes[: n // 2]), got[perm], atol=1e-12)


def test_frame_pairs_enumerates_same_frame_pairs():
    a = np.array([3, 1, 3, 2])
    b = np.array([1, 3, 3, 5, 1])
    r, c = frame_pairs(a, b)
    got = sorted(zip(r.tolist(), c.tolist()))
    want = sorted((i, j) for i in range(4) for j in range(5) if a[i] == b[j])
    assert got == want


def test_bad_input_is_reported():
    with pytest.raises(InputError, match="boxes"):
        context_features([1], np.array([[0, 0, np.nan, 1.0]]))
    with pytest.raises(InputError, match="frames"):
        context_features([1, 2], np.zeros((1, 4)))
    with pytest.raises(InputError, match="dets"):
        context_features([1], np.zeros((1, 4)), det_frames=[1])


def test_track_features_by_hand():
    # track 7 has three rows (scores 0.9, 0.6, 0.3), track 2 one row: log length and mean score per row
    boxes = np.array([[0, 0, 10, 20], [1, 0, 11, 20], [2, 0, 12, 20], [50, 0, 60, 30.0]])
    frames = np.array([1, 2, 3, 2])
    ids = np.array([7, 7, 7, 2])
    scores = np.array([0.9, 0.6, 0.3, 0.8])
    cfg = FeatureConfig(track=True)
    f = context_features(frames, boxes, config=cfg, ids=ids, scores=scores)
    assert feature_names(cfg, with_dets=False) == ("height", "overlap", "crowdedness", "track_length",
                                                   "track_score")
    np.testing.assert_allclose(f[:, 3], np.log([3, 3, 3, 1]))
    np.testing.assert_allclose(f[:, 4], [0.6, 0.6, 0.6, 0.8])
    # the first three columns are those of the configuration without track features
    np.testing.assert_array_equal(f[:, :3], context_features(frames, boxes))
    with pytest.raises(InputError, match="track ids"):
        context_features(frames, boxes, config=cfg)
    with pytest.raises(InputError, match="track ids for"):
        context_features(frames, boxes, config=cfg, ids=ids[:3], scores=scores[:3])
