"""Runtimes chosen by suffix, the registry, MATNet candidates, HOG (when the OpenCV build has it)."""
from __future__ import annotations

import numpy as np
import pytest

from tests._synthetic_detector import gt_boxes, onnx_centernet, render_frame, torch_centernet_module
from trackkit.detectors import (
    InputSpec,
    MatnetConfig,
    OnnxRuntime,
    available_detectors,
    decode_matnet,
    load_runtime,
    make_detector,
)
from trackkit.detectors.hog import hog_available
from trackkit.errors import InputError


def test_provider_selection():
    avail = ["CUDAExecutionProvider", "CPUExecutionProvider"]
    assert OnnxRuntime.select_providers("cpu", avail) == ["CPUExecutionProvider"]
    assert OnnxRuntime.select_providers("gpu", avail) == ["CUDAExecutionProvider", "CPUExecutionProvider"]
    assert OnnxRuntime.select_providers("auto", ["CPUExecutionProvider"]) == ["CPUExecutionProvider"]
    with pytest.raises(InputError, match="device"):
        OnnxRuntime.select_providers("tpu", avail)


def test_suffix_errors(tmp_path):
    with pytest.raises(InputError, match="suffix"):
        load_runtime(str(tmp_path / "model.caffemodel"))
    with pytest.raises(InputError, match="not found"):
        load_runtime(str(tmp_path / "missing.onnx"))
    bad = tmp_path / "bad.onnx"
    bad.write_bytes(b"not a model")
    with pytest.raises(InputError, match="bad.onnx"):
        load_runtime(str(bad))
    with pytest.raises(InputError, match="unknown detector"):
        make_detector("yolo", "x.onnx")
    with pytest.raises(InputError, match="needs a model"):
        make_detector("centernet")
    with pytest.raises(InputError, match="unknown option"):
        make_detector("centernet", str(onnx_centernet(tmp_path / "m.onnx")), strid=4)
    assert {"centernet", "petr", "matnet", "hog"} <= set(available_detectors())


def test_torch_runtime_forms(tmp_path):
    torch = pytest.importorskip("torch")
    module = torch_centernet_module()
    torch.save(module.state_dict(), tmp_path / "weights.pt")
    with pytest.raises(InputError, match="state_dict"):
        load_runtime(str(tmp_path / "weights.pt"))
    rt = load_runtime(module, output_names=None)
    with pytest.raises(InputError, match="output_names"):
        rt.run({"image": np.zeros((1, 3, 16, 16), np.float32)})
    # torch.export program (.pt2)
    ep = torch.export.export(module, (torch.zeros(1, 3, 160, 256),))
    torch.export.save(ep, str(tmp_path / "m.pt2"))
    det = make_detector("centernet", str(tmp_path / "m.pt2"), input_size=(160, 256))
    _ids, boxes = gt_boxes(1)
    got = det(render_frame(1))
    np.testing.assert_allclose(got.boxes[np.argsort(got.boxes[:, 0])], boxes[np.argsort(boxes[:, 0])])


class _Payload:
    """Unpickling this creates ``path``: a stand-in for code a crafted model file would run."""

    def __init__(self, path):
        self.path = str(path)

    def __reduce__(self):
        return (open, (self.path, "w"))


def test_pickled_files_run_no_code(tmp_path):
    """issue 17 case 1: a pickled payload in a .pt file must not execute on load."""
    torch = pytest.importorskip("torch")
    marker = tmp_path / "ran.txt"
    torch.save({"model": _Payload(marker)}, tmp_path / "evil.pt")
    with pytest.raises(InputError, match="runs arbitrary code"):
        load_runtime(str(tmp_path / "evil.pt"))
    assert not marker.exists()
    torch.save(torch_centernet_module(), tmp_path / "module.pt")       # a whole pickled nn.Module
    with pytest.raises(InputError, match="torch.jit.save"):
        load_runtime(str(tmp_path / "module.pt"))


@pytest.mark.parametrize("kind", ["onnx", "ts", "pt2", "module"])
def test_centernet_runtimes_agree_with_letterbox(tmp_path, kind):
    """A 2x frame letterboxed onto the 160x256 input: boxes come back in frame pixels."""
    if kind == "onnx":
        model = str(onnx_centernet(tmp_path / "m.onnx"))
    else:
        torch = pytest.importorskip("torch")
        module = torch_centernet_module()
        if kind == "ts":
            torch.jit.trace(module, torch.zeros(1, 3, 160, 256)).save(str(tmp_path / "m.ts"))
            model = str(tmp_path / "m.ts")
        elif kind == "pt2":
            batch = torch.export.Dim("batch", min=1, max=8)
            program = torch.export.export(module, (torch.zeros(2, 3, 160, 256),), dynamic_shapes=({0: batch},))
            torch.export.save(program, str(tmp_path / "m.pt2"))
            model = str(tmp_path / "m.pt2")
        else:
            model = module
    import cv2

    small = render_frame(1)
    big = cv2.resize(small, (512, 320), interpolation=cv2.INTER_NEAREST)  # 2x the network input
    det = make_detector("centernet", model, input_size=(160, 256), score_threshold=0.3)
    assert det.input_spec == InputSpec(size=(160, 256))
    ids, boxes = gt_boxes(1)
    for frame, scale in ((small, 1.0), (big, 2.0)):
        got = det(frame)
        assert len(got) == len(ids)
        order = np.argsort(got.boxes[:, 0])
        np.testing.assert_allclose(got.boxes[order], boxes[np.argsort(boxes[:, 0])] * scale, atol=1e-6)
    # batches: a list of frames gives one Detections per frame
    outs = det([small, small])
    assert len(outs) == 2 and all(len(o) == 3 for o in outs)


def test_matnet_candidates(tmp_path):
    rng = np.random.default_rng(1)
    boxes = np.column_stack([rng.normal(size=(6, 3)), rng.uniform(0.5, 2, (6, 3)), rng.normal(size=6)])
    logits = np.array([-1.0, 2.0, 0.5, -3.0, 1.0, 0.0])
    (d,) = decode_matnet(boxes, logits, MatnetConfig(top_k=4))
    np.testing.assert_array_equal(d.candidate_index, [1, 4, 2, 5])
    np.testing.assert_allclose(d.scores, 1 / (1 + np.exp(-logits[[1, 4, 2, 5]])))
    assert not d.lost and d.max_response == pytest.approx(1 / (1 + np.exp(-2.0)))
    (lost,) = decode_matnet(boxes, logits - 5, MatnetConfig(response_threshold=0.5))
    assert lost.lost
    # ONNX model through the registry: 3D candidates as 3D Detections, best first
    from tests.test_detectors_petr import _onnx_constant_model

    path = _onnx_constant_model(tmp_path / "matnet.onnx", {"boxes": boxes[None], "scores": logits[None]})
    out = make_detector("matnet", str(path), input_size=(32, 32)).detect(np.zeros((32, 32, 3), np.uint8))[0]
    assert not out.detections.has_2d and out.extras["lost"] is False
    np.testing.assert_allclose(out.detections.boxes3d[0], boxes[1], atol=1e-6)
    # 2D candidates in network pixels are mapped back through the letterbox (64x64 frame -> 32x32 input)
    b2 = np.array([[[2.0, 4.0, 10.0, 12.0], [0.0, 0.0, 4.0, 4.0]]])
    path2 = _onnx_constant_model(tmp_path / "m2.onnx", {"boxes": b2, "scores": np.array([[3.0, -3.0]])})
    out2 = make_detector("matnet", str(path2), input_size=(32, 32))(np.zeros((64, 64, 3), np.uint8))
    np.testing.assert_allclose(out2.boxes, b2[0] * 2)


@pytest.mark.skipif(not hog_available(), reason="this OpenCV build has no HOGDescriptor "
                    "(OpenCV 5 moved it to opencv-contrib-python-headless)")
def test_hog_people_on_kitti_frame(kitti_root):
    import cv2

    from trackkit.detectors.hog import HogConfig
    from trackkit.geometry.boxes2d import iou_matrix

    img = cv2.imread(str(kitti_root / "images" / "0016" / "000007.png"))  # pedestrians crossing
    d = make_detector("hog", resize=1.5)(img)
    # the same windows straight from OpenCV, mapped back from the 1.5x image
    hog = cv2.HOGDescriptor()
    hog.setSVMDetector(cv2.HOGDescriptor_getDefaultPeopleDetector())
    big = cv2.resize(img, (round(img.shape[1] * 1.5), round(img.shape[0] * 1.5)), interpolation=cv2.INTER_LINEAR)
    rects, weights = hog.detectMultiScale(big, winStride=(8, 8), padding=(8, 8), scale=1.05)
    rects = np.asarray(rects, float).reshape(-1, 4)
    raw = np.column_stack([rects[:, :2], rects[:, :2] + rects[:, 2:]]) / 1.5
    raw[:, 0::2] = raw[:, 0::2].clip(0, img.shape[1])
    raw[:, 1::2] = raw[:, 1::2].clip(0, img.shape[0])
    assert len(d) >= 2 and len(d) <= len(raw)
    for b, s in zip(d.boxes, d.scores):  # every kept box is an OpenCV window with its logistic margin
        k = np.flatnonzero(np.isclose(raw, b).all(axis=1))
        assert k.size and np.isclose(s, 1 / (1 + np.exp(-np.asarray(weights).ravel()[k[0]])))
    assert (d.boxes[:, 3] - d.boxes[:, 1] > d.boxes[:, 2] - d.boxes[:, 0]).all()  # upright people
    ious = iou_matrix(d.boxes, d.boxes)
    assert (ious[~np.eye(len(d), dtype=bool)] <= HogConfig().nms_iou + 1e-9).all()  # NMS applied


@pytest.mark.skipif(hog_available(), reason="this OpenCV build has the HOG detector")
def test_hog_missing_is_a_clear_error():
    with pytest.raises(InputError, match="opencv-contrib-python-headless"):
        make_detector("hog")
