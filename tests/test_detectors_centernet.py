"""CenterNet decoding: parity with CenterNet's torch decode, known objects, peaks, errors."""
from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from trackkit.detectors.centernet import CenterNetConfig, decode_centernet, maxpool_peaks
from trackkit.errors import InputError


def _torch_reference(hm, wh, reg, K, stride, ltrb=False):
    """CenterNet's ``ctdet_decode`` (sigmoid, 3x3 max-pool NMS, top-K over C*H*W) written with torch ops."""
    torch = pytest.importorskip("torch")
    F = torch.nn.functional
    heat = torch.sigmoid(torch.from_numpy(hm).double())
    hmax = F.max_pool2d(heat, 3, stride=1, padding=1)
    heat = heat * (hmax == heat).double()
    B, _C, H, W = heat.shape
    scores, inds = torch.topk(heat.view(B, -1), K)
    cls = inds // (H * W)
    pos = inds % (H * W)
    ys, xs = (pos // W).double(), (pos % W).double()
    whf = torch.from_numpy(wh).double().view(B, wh.shape[1], -1)
    regf = torch.from_numpy(reg).double().view(B, 2, -1)
    g = lambda f: torch.gather(f, 2, pos.unsqueeze(1).expand(-1, f.shape[1], -1))
    r, s = g(regf), g(whf)
    cx, cy = xs + r[:, 0], ys + r[:, 1]
    if ltrb:
        boxes = torch.stack([cx - s[:, 0], cy - s[:, 1], cx + s[:, 2], cy + s[:, 3]], dim=2)
    else:
        boxes = torch.stack([cx - s[:, 0] / 2, cy - s[:, 1] / 2, cx + s[:, 0] / 2, cy + s[:, 1] / 2], dim=2)
    return boxes.numpy() * stride, scores.numpy(), cls.numpy()


@pytest.mark.parametrize("ltrb", [False, True])
def test_matches_centernet_torch_decode(ltrb):
    rng = np.random.default_rng(3)
    B, C, H, W, K = 2, 3, 38, 68, 40
    # distinct values so top-K order is unique
    hm = rng.permutation(B * C * H * W).reshape(B, C, H, W).astype(np.float64) / (B * C * H * W) * 8 - 4
    wh = rng.uniform(1, 20, (B, 4 if ltrb else 2, H, W))
    reg = rng.uniform(0, 1, (B, 2, H, W))
    ref_boxes, ref_scores, ref_cls = _torch_reference(hm, wh, reg, K, 4, ltrb)
    cfg = CenterNetConfig(top_k=K, score_threshold=0.0)
    out = decode_centernet(hm, wh, reg, config=cfg)
    for b in range(B):
        # the reference keeps K entries even if some are suppressed (score 0): compare the peaks
        keep = ref_scores[b] > 0
        assert len(out[b].scores) == keep.sum()
        np.testing.assert_allclose(out[b].scores, ref_scores[b][keep], rtol=1e-12)
        np.testing.assert_allclose(out[b].boxes, ref_boxes[b][keep], rtol=1e-12, atol=1e-9)
        np.testing.assert_array_equal(out[b].classes, ref_cls[b][keep])


def _heads_with_objects(H=40, W=60, C=2, D=8, seed=0):
    """Gaussian peaks at known cells; size/offset/displacement/id heads set there."""
    rng = np.random.default_rng(seed)
    objs = [  # (class, x cell, y cell, w, h, off_x, off_y, disp_x, disp_y, score)
        (0, 10, 8, 6.0, 12.0, 0.25, 0.75, 1.5, -0.5, 0.9),
        (1, 40, 30, 9.0, 4.0, 0.5, 0.5, -2.0, 0.0, 0.7),
        (0, 50, 12, 3.0, 3.0, 0.0, 0.1, 0.0, 3.0, 0.5),
    ]
    yy, xx = np.mgrid[0:H, 0:W]
    prob = np.full((1, C, H, W), 1e-4)
    wh = np.zeros((1, 2, H, W))
    reg = np.zeros((1, 2, H, W))
    disp = np.zeros((1, 2, H, W))
    ids = rng.normal(size=(1, D, H, W))
    emb = []
    for c, x, y, w, h, ox, oy, dx, dy, s in objs:
        g = s * np.exp(-((xx - x) ** 2 + (yy - y) ** 2) / (2 * 1.5 ** 2))
        prob[0, c] = np.maximum(prob[0, c], g)
        wh[0, :, y, x] = (w, h)
        reg[0, :, y, x] = (ox, oy)
        disp[0, :, y, x] = (dx, dy)
        emb.append(ids[0, :, y, x])
    logits = np.log(prob / (1 - prob))
    return objs, logits, wh, reg, disp, ids, np.array(emb)


def test_known_objects_all_heads():
    objs, hm, wh, reg, disp, ids, emb = _heads_with_objects()
    cfg = CenterNetConfig(stride=4, score_threshold=0.3)
    (d,) = decode_centernet(hm, wh, reg, disp, ids, cfg)
    assert len(d.scores) == 3
    order = np.argsort([-o[-1] for o in objs])
    for row, k in enumerate(order):
        c, x, y, w, h, ox, oy, dx, dy, s = objs[k]
        cx, cy = (x + ox) * 4, (y + oy) * 4
        np.testing.assert_allclose(d.boxes[row], [cx - w * 2, cy - h * 2, cx + w * 2, cy + h * 2])
        assert d.classes[row] == c
        assert d.scores[row] == pytest.approx(s, rel=1e-9)
        np.testing.assert_allclose(d.displacement[row], [dx * 4, dy * 4])
        np.testing.assert_allclose(d.embeddings[row], emb[k] / np.linalg.norm(emb[k]))
        np.testing.assert_array_equal(d.cells[row], [x, y])


def test_threshold_and_top_k():
    _objs, hm, wh, reg, *_ = _heads_with_objects()
    (d,) = decode_centernet(hm, wh, reg, config=CenterNetConfig(score_threshold=0.6))
    assert sorted(d.scores.round(6).tolist()) == [0.7, 0.9]
    (d,) = decode_centernet(hm, wh, reg, config=CenterNetConfig(score_threshold=0.3, top_k=1))
    assert d.scores.round(6).tolist() == [0.9]
    # already-sigmoided heatmaps
    prob = 1 / (1 + np.exp(-hm))
    (d2,) = decode_centernet(prob, wh, reg, config=CenterNetConfig(score_threshold=0.3, hm_is_logit=False))
    assert d2.scores.round(6).tolist() == [0.9, 0.7, 0.5]


def test_no_offset_head_and_empty():
    objs, hm, wh, *_ = _heads_with_objects()
    (d,) = decode_centernet(hm, wh, None, config=CenterNetConfig(score_threshold=0.3))
    _c, x, y, w, h = objs[0][:5]
    np.testing.assert_allclose(d.boxes[0], np.array([x - w / 2, y - h / 2, x + w / 2, y + h / 2]) * 4)
    (e,) = decode_centernet(np.full((1, 1, 8, 8), -20.0), np.zeros((1, 2, 8, 8)))
    assert e.boxes.shape == (0, 4) and e.scores.shape == (0,)


@settings(max_examples=60, deadline=None)
@given(arrays(np.float64, st.tuples(st.integers(1, 3), st.integers(1, 9), st.integers(1, 9)),
              elements=st.integers(-3, 3).map(float)))
def test_maxpool_peaks_matches_scipy(hm):
    from scipy.ndimage import maximum_filter

    ref = maximum_filter(hm, size=(1, 3, 3), mode="constant", cval=-np.inf) == hm
    np.testing.assert_array_equal(maxpool_peaks(hm, 3), ref)
    ref5 = maximum_filter(hm, size=(1, 5, 5), mode="constant", cval=-np.inf) == hm
    np.testing.assert_array_equal(maxpool_peaks(hm, 5), ref5)


def test_bad_shapes_raise():
    with pytest.raises(InputError, match="wh"):
        decode_centernet(np.zeros((1, 1, 8, 8)), np.zeros((1, 3, 8, 8)))
    with pytest.raises(InputError, match="reg"):
        decode_centernet(np.zeros((1, 1, 8, 8)), np.zeros((1, 2, 8, 8)), np.zeros((1, 2, 4, 8)))
    with pytest.raises(InputError, match="hm"):
        decode_centernet(np.zeros((8, 8)), np.zeros((2, 8, 8)))
