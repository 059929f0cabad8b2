"""Letterbox and preprocessing: the transform used for the pixels is the one inverted for boxes."""
from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from trackkit.detectors.base import InputSpec, as_frame_list, preprocess
from trackkit.errors import InputError


@settings(max_examples=100, deadline=None)
@given(st.integers(8, 2000), st.integers(8, 2000), st.integers(8, 1200), st.integers(8, 1200),
       st.booleans(), st.lists(st.floats(0, 1), min_size=4, max_size=4))
def test_letterbox_inverse_roundtrip(fh, fw, H, W, letterbox, u):
    spec = InputSpec(size=(H, W), letterbox=letterbox)
    lb = spec.letterbox_for((fh, fw))
    x1, x2 = sorted([u[0] * fw, u[1] * fw])
    y1, y2 = sorted([u[2] * fh, u[3] * fh])
    box = np.array([[x1, y1, x2, y2]])
    back = lb.invert_boxes(lb.apply_boxes(box))
    np.testing.assert_allclose(back, box, atol=1e-6 * max(fh, fw))
    inp = lb.apply_boxes(np.array([[0.0, 0.0, fw, fh]]))[0]
    # the frame lands inside the input, centred, touching at least one pair of borders
    assert inp[0] >= -1e-9 and inp[1] >= -1e-9 and inp[2] <= W + 1e-9 and inp[3] <= H + 1e-9
    if letterbox:
        assert np.isclose(inp[0], W - inp[2], atol=0.5 + 1e-9) and np.isclose(inp[1], H - inp[3], atol=0.5 + 1e-9)
        assert np.isclose(inp[2] - inp[0], W, atol=0.5) or np.isclose(inp[3] - inp[1], H, atol=0.5)


def test_preprocess_pixels_follow_the_transform():
    frame = np.zeros((100, 200, 3), np.uint8)
    frame[20:60, 40:120] = (255, 0, 0)  # a blue block (BGR)
    spec = InputSpec(size=(96, 96), letterbox=True, pad_value=0)
    batch, (lb,) = preprocess([frame], spec)
    assert batch.shape == (1, 3, 96, 96) and batch.dtype == np.float32
    x1, y1, x2, y2 = lb.apply_boxes(np.array([[40.0, 20.0, 120.0, 60.0]]))[0]
    # RGB order: blue is channel 2, scaled to [0, 1]
    assert batch[0, 2, int(y1) + 2:int(y2) - 2, int(x1) + 2:int(x2) - 2].min() == pytest.approx(1.0)
    assert batch[0, 0].max() == 0.0
    assert batch[0, 2, : int(lb.pad_y) - 1].max() == 0.0  # padding rows are pad_value


def test_preprocess_normalisation_and_bgr():
    frame = np.full((8, 8, 3), (10, 20, 30), np.uint8)
    spec = InputSpec(size=None, rgb=False, scale=1.0, mean=(1, 2, 3), std=(2, 2, 2))
    batch, _ = preprocess([frame], spec)
    np.testing.assert_allclose(batch[0, :, 0, 0], [(10 - 1) / 2, (20 - 2) / 2, (30 - 3) / 2])


def test_frame_list_forms():
    one = np.zeros((4, 5, 3), np.uint8)
    assert as_frame_list(one)[1] is False
    frames, batched = as_frame_list(np.zeros((2, 4, 5, 3), np.uint8))
    assert batched and len(frames) == 2
    grey, _ = as_frame_list(np.zeros((4, 5), np.uint8))
    assert grey[0].shape == (4, 5, 3)
    with pytest.raises(InputError, match="frame"):
        as_frame_list(np.zeros((4, 5, 2), np.uint8))
    with pytest.raises(InputError, match="different sizes"):
        preprocess([np.zeros((4, 5, 3), np.uint8), np.zeros((5, 5, 3), np.uint8)], InputSpec(size=None))
