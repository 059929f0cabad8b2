"""PETR query decoding: parity with PETR's NMS-free coder (torch), known boxes, and both runtimes."""
from __future__ import annotations

import numpy as np
import pytest

from trackkit.detectors import PetrConfig, decode_petr, encode_petr_boxes, make_detector
from trackkit.errors import InputError

PC = PetrConfig()


def _known_queries(Q=900, C=10, D=16, seed=0):
    """Q queries with low scores except five carrying known boxes, classes and velocities."""
    rng = np.random.default_rng(seed)
    boxes = np.array([[10.0, -5.0, -1.0, 4.5, 1.9, 1.6, 0.3],
                      [-20.0, 14.0, 0.5, 0.8, 0.7, 1.8, -2.0],
                      [33.0, 30.0, -0.5, 10.0, 2.9, 3.4, 3.0],
                      [-40.0, -44.0, 1.0, 1.9, 0.6, 1.2, -0.1],
                      [0.5, 0.25, -2.0, 4.0, 1.8, 1.5, 1.2]])
    vel = rng.normal(size=(5, 2))
    qidx = np.array([3, 100, 512, 777, 899])
    cls = np.array([0, 8, 3, 6, 0])
    score = np.array([0.95, 0.9, 0.8, 0.7, 0.6])
    logits = rng.uniform(-9, -6, (1, Q, C))
    logits[0, qidx, cls] = np.log(score / (1 - score))
    preds = encode_petr_boxes(rng.uniform(-40, 40, (Q, 7)).clip(0.2, None), None, PC)[None]
    preds[0, qidx] = encode_petr_boxes(boxes, vel, PC)
    feats = rng.normal(size=(1, Q, D))
    return boxes, vel, qidx, cls, score, logits, preds, feats


def _torch_nms_free_decode(logits, preds, pc_range, max_num):
    """PETR's NMSFreeCoder.decode_single (sigmoid, top-k over Q*C, denormalize_bbox) in torch."""
    torch = pytest.importorskip("torch")
    cls_scores = torch.from_numpy(logits).double().sigmoid()
    scores, idx = cls_scores.view(-1).topk(max_num)
    labels = idx % logits.shape[-1]
    bbox_index = idx // logits.shape[-1]
    b = torch.from_numpy(preds).double()[bbox_index]
    rot = torch.atan2(b[:, 6:7], b[:, 7:8])
    cx = b[:, 0:1] * (pc_range[3] - pc_range[0]) + pc_range[0]
    cy = b[:, 1:2] * (pc_range[4] - pc_range[1]) + pc_range[1]
    cz = b[:, 4:5] * (pc_range[5] - pc_range[2]) + pc_range[2]
    w, l, h = b[:, 2:3].exp(), b[:, 3:4].exp(), b[:, 5:6].exp()
    out = torch.cat([cx, cy, cz, l, w, h, rot], dim=1)
    return out.numpy(), scores.numpy(), labels.numpy(), b[:, 8:10].numpy()


def test_parity_with_nms_free_coder():
    *_, logits, preds, _feats = _known_queries()
    cfg = PetrConfig(max_num=300, post_center_range=None)
    ref_boxes, ref_scores, ref_labels, ref_vel = _torch_nms_free_decode(logits[0], preds[0], cfg.pc_range, 300)
    (d,) = decode_petr(logits, preds, None, cfg)
    np.testing.assert_allclose(d.scores, ref_scores, rtol=1e-12)
    np.testing.assert_array_equal(d.classes, ref_labels)
    np.testing.assert_allclose(d.boxes3d, ref_boxes, rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(d.velocity, ref_vel)


def test_known_boxes_and_embeddings():
    boxes, vel, qidx, cls, score, logits, preds, feats = _known_queries()
    (d,) = decode_petr(logits, preds, feats, PetrConfig(score_threshold=0.5))
    assert len(d.scores) == 5
    np.testing.assert_allclose(d.scores, score, rtol=1e-9)
    np.testing.assert_allclose(d.boxes3d, boxes, atol=1e-9)
    np.testing.assert_allclose(d.velocity, vel, atol=1e-12)
    np.testing.assert_array_equal(d.classes, cls)
    np.testing.assert_array_equal(d.query_index, qidx)
    f = feats[0, qidx]
    np.testing.assert_allclose(d.embeddings, f / np.linalg.norm(f, axis=1, keepdims=True))


def test_layers_post_center_range_and_metric_layout():
    boxes, vel, qidx, _cls, _score, logits, preds, _feats = _known_queries()
    stacked_l, stacked_p = np.stack([logits * 0, logits]), np.stack([preds * 0, preds])  # (L, B, Q, .)
    (d,) = decode_petr(stacked_l, stacked_p, None, PetrConfig(score_threshold=0.5))
    np.testing.assert_allclose(d.boxes3d, boxes, atol=1e-9)
    (d,) = decode_petr(logits, preds, None, PetrConfig(score_threshold=0.5,
                                                       post_center_range=(-30, -30, -10, 30, 30, 10)))
    np.testing.assert_allclose(d.boxes3d, boxes[[0, 1, 4]], atol=1e-9)
    metric = PetrConfig(centers="metric", sizes="metric", score_threshold=0.5)
    m_preds = preds.copy()
    m_preds[0, qidx] = encode_petr_boxes(boxes, vel, metric)
    (d,) = decode_petr(logits, m_preds, None, metric)
    np.testing.assert_allclose(d.boxes3d, boxes, atol=1e-9)
    with pytest.raises(InputError, match="columns"):
        decode_petr(logits, preds[..., :7])


def _onnx_constant_model(path, outputs):
    """An ONNX graph whose named outputs are the given constants (plus 0 * mean(image))."""
    import onnx
    from onnx import TensorProto, helper, numpy_helper

    nodes = [helper.make_node("ReduceMean", ["image"], ["m"], keepdims=0),
             helper.make_node("Mul", ["m", "zero"], ["m0"])]
    inits = [numpy_helper.from_array(np.array(0.0, np.float32), "zero")]
    outs = []
    for name, arr in outputs.items():
        inits.append(numpy_helper.from_array(arr.astype(np.float32), f"{name}_c"))
        nodes.append(helper.make_node("Add", [f"{name}_c", "m0"], [name]))
        outs.append(helper.make_tensor_value_info(name, TensorProto.FLOAT, list(arr.shape)))
    graph = helper.make_graph(nodes, "const", [helper.make_tensor_value_info("image", TensorProto.FLOAT,
                                                                             [1, 3, 32, 32])], outs, inits)
    model = helper.make_model(graph, opset_imports=[helper.make_opsetid("", 13)])
    model.ir_version = 8
    onnx.checker.check_model(model)
    onnx.save(model, str(path))
    return path


def test_petr_detector_onnx_and_torch(tmp_path):
    boxes, _vel, _qidx, cls, score, logits, preds, feats = _known_queries()
    path = _onnx_constant_model(tmp_path / "petr.onnx", {"cls_logits": logits, "bbox_preds": preds,
                                                          "query_feats": feats})
    frame = np.zeros((32, 32, 3), np.uint8)
    results = {}
    det = make_detector("petr", str(path), score_threshold=0.5, input_size=(32, 32))
    results["onnx"] = det(frame)
    torch = pytest.importorskip("torch")

    class Head(torch.nn.Module):
        def __init__(self):
            super().__init__()
            self.register_buffer("l", torch.from_numpy(logits.astype(np.float32)))
            self.register_buffer("p", torch.from_numpy(preds.astype(np.float32)))

        def forward(self, image):
            return {"cls_logits": self.l + 0 * image.mean(), "bbox_preds": self.p + 0 * image.mean()}

    ts = torch.jit.script(Head())
    ts.save(str(tmp_path / "petr.ts"))
    results["torch"] = make_detector("petr", str(tmp_path / "petr.ts"), score_threshold=0.5)(
        {"image": np.zeros((1, 3, 32, 32), np.float32)})
    for name, d in results.items():
        assert not d.has_2d, name
        np.testing.assert_allclose(d.boxes3d, boxes, atol=1e-4, err_msg=name)  # float32 model outputs
        np.testing.assert_array_equal(d.classes, cls)
        np.testing.assert_allclose(d.scores, score, rtol=1e-5)
    assert results["onnx"].embeddings.shape == (5, feats.shape[2])
    assert results["torch"].embeddings is None
