"""Recurrent CenterNet inputs (issue 15): ``prev_image`` and ``prev_hm`` fed back, ``tracking`` exposed.

The test network (an ONNX graph built here) makes every output depend on the fed-back inputs:

* ``hm`` = the encoded image heatmap of ``tests/_synthetic_detector`` + ``20 * prev_hm`` shifted one
  cell to the right, so on a blank frame it re-detects the previous detections one cell further;
* ``id`` = the previous image average-pooled by the stride: the embedding of a peak is the previous
  frame's colour there;
* ``wh`` = 8 cells, ``reg`` = 0.5, ``tracking`` = (+1, 0) cell everywhere.
"""
from __future__ import annotations

import numpy as np
import pytest

from tests._synthetic_detector import FRAME_HW, STRIDE, gt_boxes, render_frame
from trackkit.detectors import make_detector
from trackkit.detectors.base import InputSpec, preprocess
from trackkit.detectors.centernet import (
    CenterNetConfig,
    CenterNetDetector,
    gaussian_radius,
    render_prev_heatmap,
)

pytest.importorskip("onnx")
pytest.importorskip("onnxruntime")

H, W = FRAME_HW
h, w = H // STRIDE, W // STRIDE


def _recurrent_onnx(path, prev_image: str = "prev_image", prev_hm: str = "prev_hm"):
    import onnx
    from onnx import TensorProto, helper

    c = helper.make_tensor
    inits = [
        c("k20", TensorProto.FLOAT, [], [20.0]), c("half", TensorProto.FLOAT, [], [0.5]),
        c("zero", TensorProto.FLOAT, [], [0.0]), c("eight", TensorProto.FLOAT, [], [8.0]),
        c("track", TensorProto.FLOAT, [1, 2, 1, 1], [1.0, 0.0]),
        c("pads", TensorProto.INT64, [8], [0, 0, 0, 1, 0, 0, 0, 0]),
        c("s0", TensorProto.INT64, [1], [0]), c("s2", TensorProto.INT64, [1], [2]),
        c("s3", TensorProto.INT64, [1], [3]), c("ax1", TensorProto.INT64, [1], [1]),
        c("ax3", TensorProto.INT64, [1], [3]), c("sw", TensorProto.INT64, [1], [w]),
    ]
    pool = {"kernel_shape": [STRIDE, STRIDE], "strides": [STRIDE, STRIDE]}
    nodes = [
        helper.make_node("AveragePool", ["image"], ["pooled"], **pool),
        helper.make_node("Slice", ["pooled", "s2", "s3", "ax1"], ["blue"]),
        helper.make_node("Sub", ["blue", "half"], ["blue_c"]),
        helper.make_node("Mul", ["blue_c", "k20"], ["hm_img"]),
        helper.make_node("Pad", [prev_hm, "pads"], ["padded"]),            # shift right by one cell
        helper.make_node("Slice", ["padded", "s0", "sw", "ax3"], ["shifted"]),
        helper.make_node("Mul", ["shifted", "k20"], ["hm_prev"]),
        helper.make_node("Add", ["hm_img", "hm_prev"], ["hm"]),
        helper.make_node("Slice", ["pooled", "s0", "s2", "ax1"], ["rg"]),
        helper.make_node("Mul", ["rg", "zero"], ["rg0"]),
        helper.make_node("Add", ["rg0", "eight"], ["wh"]),
        helper.make_node("Add", ["rg0", "half"], ["reg"]),
        helper.make_node("Add", ["rg0", "track"], ["tracking"]),
        helper.make_node("AveragePool", [prev_image], ["id"], **pool),
    ]
    f = TensorProto.FLOAT
    inputs = [helper.make_tensor_value_info("image", f, [1, 3, H, W]),
              helper.make_tensor_value_info(prev_image, f, [1, 3, H, W]),
              helper.make_tensor_value_info(prev_hm, f, [1, 1, h, w])]
    outputs = [helper.make_tensor_value_info(n, f, [1, ch, h, w])
               for n, ch in (("hm", 1), ("wh", 2), ("reg", 2), ("tracking", 2), ("id", 3))]
    model = helper.make_model(helper.make_graph(nodes, "recurrent", inputs, outputs, inits),
                              opset_imports=[helper.make_opsetid("", 13)])
    model.ir_version = 8
    onnx.checker.check_model(model)
    onnx.save(model, str(path))
    return str(path)


class _Spy:
    """Wraps a runtime and records every feed."""

    def __init__(self, runtime):
        self.inner, self.feeds = runtime, []
        self.input_names, self.output_names = runtime.input_names, runtime.output_names
        self.session = runtime.session

    def run(self, inputs):
        self.feeds.append({k: np.array(v) for k, v in inputs.items()})
        return self.inner.run(inputs)


def _detector(tmp_path, **cfg) -> tuple[CenterNetDetector, _Spy]:
    det = make_detector("centernet", _recurrent_onnx(tmp_path / "r.onnx"), score_threshold=0.3,
                        normalize_embeddings=False, **cfg)
    spy = _Spy(det.runtime)
    det.runtime = spy
    return det, spy


def _sorted(out):
    order = np.argsort(out.detections.boxes[:, 0])
    return out.detections.boxes[order], out.extras, order


def test_gaussian_radius_and_heatmap_match_centertrack():
    # CornerNet radius of an 8x8 box at min_overlap 0.7 is (-22.4 + sqrt(716.8)) / 2 = 2.1866 (r3) -> int 2, sigma 5/6
    assert gaussian_radius(8, 8) == pytest.approx(2.18656, abs=1e-4)
    hm = render_prev_heatmap(np.array([[3.0, 3.0, 11.0, 11.0], [30.0, 2.0, 38.0, 10.0]]), (20, 40))
    assert hm.shape == (1, 20, 40) and hm.dtype == np.float32
    assert hm[0, 7, 7] == 1.0 and hm[0, 6, 34] == 1.0            # truncated integer centres
    assert hm[0, 7, 8] == pytest.approx(np.exp(-1 / (2 * (5 / 6) ** 2)), rel=1e-6)
    assert hm[0, 7, 10] == 0.0 and hm[0, 7, 9] > 0               # radius 2: nothing at 3 cells
    assert np.count_nonzero(hm) == 2 * 25
    two = render_prev_heatmap(np.array([[0, 0, 8, 8], [10, 0, 18, 8]], float), (10, 20),
                              classes=np.array([0, 1]), channels=2)
    assert two[0, 4, 4] == 1.0 and two[1, 4, 14] == 1.0 and two[0, 4, 14] == 0.0
    assert not render_prev_heatmap(np.zeros((0, 4)), (5, 5)).any()


def test_feeds_previous_frame_and_heatmap(tmp_path):
    det, spy = _detector(tmp_path)
    assert det.recurrent_inputs == ("prev_image", "prev_hm")
    f1, blank = render_frame(1), np.zeros((H, W, 3), np.uint8)
    out1 = det.detect(f1)[0]
    _ids, gt = gt_boxes(1)
    centers1 = (gt[:, :2] + gt[:, 2:]) / 2
    centers1 = centers1[np.argsort(centers1[:, 0])]
    b1, _, _ = _sorted(out1)
    np.testing.assert_allclose((b1[:, :2] + b1[:, 2:]) / 2, centers1)
    # frame 1: the current image as its own previous frame, empty heatmap (CenterTrack)
    np.testing.assert_array_equal(spy.feeds[0]["prev_image"], spy.feeds[0]["image"])
    assert spy.feeds[0]["prev_hm"].shape == (1, 1, h, w) and not spy.feeds[0]["prev_hm"].any()

    out2 = det.detect(blank)[0]
    feed2 = spy.feeds[1]
    pre1, _ = preprocess([f1], InputSpec(size=(H, W)))
    np.testing.assert_array_equal(feed2["prev_image"], pre1)      # frame 1, not the blank frame 2
    cells = (centers1 / STRIDE).astype(int)                         # truncated centre cells
    assert (feed2["prev_hm"][0, 0, cells[:, 1], cells[:, 0]] == 1.0).all()
    assert feed2["prev_hm"].max() == 1.0
    expected = render_prev_heatmap(np.hstack([centers1 / STRIDE - 4, centers1 / STRIDE + 4]), (h, w))
    np.testing.assert_allclose(feed2["prev_hm"][0], expected)

    # outputs depend on the fed-back inputs: the blank frame re-detects frame 1's objects, one
    # cell to the right, with frame 1's colours as embeddings and the displacement exposed
    b2, ex2, order = _sorted(out2)
    assert len(b2) == 3
    c2 = (b2[:, :2] + b2[:, 2:]) / 2
    np.testing.assert_allclose(c2, centers1 + [STRIDE, 0])
    np.testing.assert_allclose(ex2["displacement"][order], np.tile([STRIDE, 0.0], (3, 1)))
    np.testing.assert_allclose(ex2["previous_centers"][order], centers1)
    np.testing.assert_allclose(ex2["previous_boxes"][order], b2 - [STRIDE, 0, STRIDE, 0])
    np.testing.assert_array_equal(out2.detections.previous_boxes, ex2["previous_boxes"])  # for LMOT
    pooled1 = pre1[0].reshape(3, h, STRIDE, w, STRIDE).mean(axis=(2, 4))
    cells2 = (c2 / STRIDE).astype(int)
    np.testing.assert_allclose(out2.detections.embeddings[order], pooled1[:, cells2[:, 1], cells2[:, 0]].T,
                               rtol=1e-5)
    assert np.abs(out2.detections.embeddings).sum() > 0

    # frame 3: fed frame 2 (blank) and frame 2's detections; the objects keep moving
    out3 = det.detect(blank)[0]
    b3, _, _ = _sorted(out3)
    np.testing.assert_allclose((b3[:, :2] + b3[:, 2:]) / 2, centers1 + [2 * STRIDE, 0])
    assert not out3.detections.embeddings.any()

    # reset: a new sequence starts with an empty heatmap and the frame as its own previous
    det.reset()
    assert len(det.detect(blank)[0].detections) == 0
    assert not spy.feeds[-1]["prev_hm"].any()
    np.testing.assert_array_equal(spy.feeds[-1]["prev_image"], spy.feeds[-1]["image"])


def test_batch_is_run_in_order_and_set_previous(tmp_path):
    det, _ = _detector(tmp_path)
    f1, blank = render_frame(1), np.zeros((H, W, 3), np.uint8)
    batched = det.detect([f1, blank, blank])
    det.reset()
    single = [det.detect(f)[0] for f in (f1, blank, blank)]
    for a, b in zip(batched, single):
        np.testing.assert_array_equal(a.detections.boxes, b.detections.boxes)
    # a tracker may feed its own boxes (CenterTrack renders the tracks): one box -> one detection
    det.reset()
    det.set_previous(np.array([[100.0, 40.0, 132.0, 72.0]]))
    (out,) = det.detect(blank)
    np.testing.assert_allclose(out.detections.boxes, [[106.0, 42.0, 138.0, 74.0]])  # cell (29, 14) + 1, centred by reg


def test_input_names_are_configurable_and_plain_models_unchanged(tmp_path):
    path = _recurrent_onnx(tmp_path / "n.onnx", prev_image="pre_img", prev_hm="pre_hm")
    det = CenterNetDetector(path, CenterNetConfig(prev_image="pre_img", prev_hm="pre_hm", score_threshold=0.3))
    assert det.recurrent_inputs == ("pre_img", "pre_hm")
    assert len(det.detect(render_frame(1))[0].detections) == 3
    from tests._synthetic_detector import onnx_centernet

    plain = make_detector("centernet", str(onnx_centernet(tmp_path / "p.onnx")), score_threshold=0.3)
    assert plain.recurrent_inputs == ()
    assert len(plain([render_frame(1), render_frame(2)])) == 2
