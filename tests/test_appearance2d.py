"""Appearance in the 2D trackers (issue 16, point 3): embedding cost fused with IoU, EMA bank,
ReID model on detection crops through the detector runtimes."""
from __future__ import annotations

import numpy as np
import pytest

from trackkit.association.costs import embedding_distance, fuse_appearance, pair_embedding_distance
from trackkit.core import Detections
from trackkit.detectors.reid import HistogramReID, ReIDConfig, ReIDModel, crop_batch, load_reid, with_reid
from trackkit.errors import InputError
from trackkit.trackers import make_tracker

CROP = (32, 16)  # (h, w) of the test ReID model's input


# -- the small ReID model the tests build: mean colour of a 4 x 2 grid of the crop (24-dim) ------
def _onnx_reid(path):
    onnx = pytest.importorskip("onnx")
    pytest.importorskip("onnxruntime")
    from onnx import TensorProto, helper

    h, w = CROP
    nodes = [helper.make_node("AveragePool", ["image"], ["pooled"], kernel_shape=[h // 4, w // 2],
                              strides=[h // 4, w // 2]),
             helper.make_node("Flatten", ["pooled"], ["embedding"], axis=1)]
    graph = helper.make_graph(nodes, "tiny_reid",
                              [helper.make_tensor_value_info("image", TensorProto.FLOAT, [None, 3, h, w])],
                              [helper.make_tensor_value_info("embedding", TensorProto.FLOAT, [None, 24])])
    model = helper.make_model(graph, opset_imports=[helper.make_opsetid("", 13)])
    model.ir_version = 8
    onnx.checker.check_model(model)
    onnx.save(model, str(path))
    return path


def _torch_reid(path):
    torch = pytest.importorskip("torch")

    class TinyReID(torch.nn.Module):
        def forward(self, image):
            return torch.nn.functional.avg_pool2d(image, (CROP[0] // 4, CROP[1] // 2)).flatten(1)

    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DeprecationWarning)  # torch 2.13 deprecates jit
        torch.jit.trace(TinyReID(), torch.zeros(2, 3, *CROP)).save(str(path))
    return path


def _frame():
    """Two boxes: a red one at (20..40, 20..80), a blue one at (60..80, 20..80), grey background."""
    img = np.full((120, 160, 3), 100, np.uint8)
    img[20:80, 20:40] = (30, 30, 220)   # BGR red
    img[20:80, 60:80] = (220, 60, 30)   # BGR blue
    return img


BOXES = np.array([[20, 20, 40, 80], [60, 20, 80, 80], [21, 22, 39, 79]], float)


# -- costs ---------------------------------------------------------------------------------------
def test_embedding_distance_range_and_zero_rows():
    a = np.array([[1.0, 0.0], [0.0, 0.0]])
    b = np.array([[1.0, 0.0], [-1.0, 0.0], [0.0, 2.0]])
    d, valid = embedding_distance(a, b)
    np.testing.assert_allclose(d[0], [0.0, 1.0, 0.5])
    assert valid[0].all() and not valid[1].any()
    pd, pv = pair_embedding_distance(a[[0, 0, 1]], b)
    np.testing.assert_allclose(pd[:2], [0.0, 1.0])
    assert pv.tolist() == [True, True, False]


def test_fuse_appearance_min_and_weighted():
    iou = np.array([[0.3, 0.4, 0.9]])
    emb = np.array([[0.5, 0.1, 0.0]])
    valid = np.ones_like(iou, bool)
    # min: only where emb <= 0.25 and the IoU gate (0.5) passes
    np.testing.assert_allclose(fuse_appearance(iou, iou, emb, valid, "min"), [[0.3, 0.1, 0.9]])
    w = fuse_appearance(iou, iou, emb, valid, "weighted", weight=0.5)
    np.testing.assert_allclose(w, [[np.inf, 0.25, 0.9]])
    np.testing.assert_array_equal(fuse_appearance(iou, iou, emb, valid, "none"), iou)
    np.testing.assert_array_equal(fuse_appearance(iou, iou, emb, ~valid, "min"), iou)


# -- trackers ------------------------------------------------------------------------------------
def _crossing(n_frames=30, with_emb=True):
    """Two objects crossing on one line; their boxes overlap at mid-sequence; distinct looks."""
    frames = []
    for t in range(n_frames):
        xa, xb = 10 + 4 * t, 130 - 4 * t
        boxes = np.array([[xa, 50, xa + 30, 110], [xb, 50, xb + 30, 110]], float)
        emb = np.array([[1.0, 0.0, 0.1], [0.0, 1.0, 0.1]]) if with_emb else None
        frames.append(Detections(boxes, np.full(2, 0.9), embeddings=emb))
    return frames


def _ids(tracker, frames):
    out = []
    for d in frames:
        tr = tracker.update(d)
        out.append(dict(zip(tr.det_index.tolist(), tr.ids.tolist())))
    return out


@pytest.mark.parametrize("name", ["lmot", "sort"])
def test_off_by_default_embeddings_change_nothing(name):
    plain = _ids(make_tracker(name), _crossing(with_emb=False))
    with_emb = _ids(make_tracker(name), _crossing(with_emb=True))
    assert plain == with_emb


def _switches(ids):
    """Frames where the id of detection 0 (object A) differs from its first id."""
    first = next(d[0] for d in ids if 0 in d)
    return sum(1 for d in ids if 0 in d and d[0] != first)


def _bounce(n_frames=30):
    """Two objects meet and bounce back: the Kalman prediction carries each track on towards the
    other object's detection, so IoU alone swaps the identities; their looks differ."""
    frames = []
    for t in range(n_frames):
        off = 6 * min(t, 14) - 6 * max(0, t - 14)
        xa, xb = 10 + off, 186 - off  # 8 px apart at the bounce (t = 14)
        boxes = np.array([[xa, 50, xa + 30, 110], [xb, 50, xb + 30, 110]], float)
        frames.append(Detections(boxes, np.full(2, 0.9), embeddings=[[1.0, 0.0, 0.1], [0.0, 1.0, 0.1]]))
    return frames


@pytest.mark.parametrize("fusion", ["min", "weighted"])
def test_appearance_keeps_identity_through_a_bounce(fusion):
    frames = _bounce()
    iou_only = _ids(make_tracker("lmot", min_hits=1), frames)
    app = _ids(make_tracker("lmot", min_hits=1, appearance_fusion=fusion, appearance_iou_gate=0.9,
                            appearance_max_distance=0.3), frames)
    assert _switches(app) == 0 and all(0 in d for d in app)
    assert _switches(iou_only) > 0  # IoU alone does switch: the test means something


def test_sort_appearance_runs_and_keeps_ids():
    frames = _crossing()
    ids = _ids(make_tracker("sort", appearance_fusion="min", appearance_iou_gate=0.9), frames)
    assert len(ids) == len(frames)


def test_bank_embeddings_are_a_moving_average():
    tr = make_tracker("lmot", min_hits=1, appearance_fusion="min", embedding_momentum=0.5)
    box = np.array([[10, 10, 40, 70]], float)
    tr.update(Detections(box, [0.9], embeddings=[[1.0, 0.0]]))
    tr.update(Detections(box, [0.9], embeddings=[[0.0, 1.0]]))
    e = tr.bank.embeddings[0]
    np.testing.assert_allclose(e, np.array([0.5, 0.5]) / np.linalg.norm([0.5, 0.5]))


def test_frames_without_embeddings_then_with():
    tr = make_tracker("lmot", min_hits=1, appearance_fusion="min")
    box = np.array([[10, 10, 40, 70]], float)
    tr.update(Detections(box, [0.9]))
    assert tr.bank.embeddings is None
    out = tr.update(Detections(box + 1, [0.9], embeddings=[[1.0, 0.0]]))
    assert out.ids.tolist() == [1] and tr.bank.embeddings.shape == (1, 2)
    with pytest.raises(InputError):
        tr.update(Detections(box, [0.9], embeddings=[[1.0, 0.0, 0.0]]))


def test_bad_fusion_name():
    with pytest.raises(InputError):
        make_tracker("lmot", appearance_fusion="sum")
    with pytest.raises(InputError):
        make_tracker("sort", appearance_fusion="sum")


def test_sparse_path_matches_dense_with_appearance():
    rng = np.random.default_rng(0)
    n = 80  # 80 x 80 = 6400 pairs: the sparse path
    c = rng.uniform(0, 2000, (n, 2))
    boxes = np.concatenate([c, c + 30], 1)
    emb = rng.normal(size=(n, 8))
    seq = [Detections(boxes + rng.normal(0, 2, boxes.shape), np.full(n, 0.9), embeddings=emb + rng.normal(0, 0.1, emb.shape))
           for _ in range(6)]
    from trackkit.association import cascade

    a = _ids(make_tracker("lmot", appearance_fusion="min"), seq)
    old = cascade.SPARSE_MIN_PAIRS
    try:
        cascade.SPARSE_MIN_PAIRS = 10 ** 9
        import trackkit.trackers.lmot as lm

        lm_old, lm.SPARSE_MIN_PAIRS = lm.SPARSE_MIN_PAIRS, 10 ** 9
        b = _ids(make_tracker("lmot", appearance_fusion="min"), seq)
    finally:
        cascade.SPARSE_MIN_PAIRS = old
        lm.SPARSE_MIN_PAIRS = lm_old
    assert a == b


# -- ReID on crops -------------------------------------------------------------------------------
def test_crop_batch_integer_box_is_exact():
    img = np.random.default_rng(1).integers(0, 255, (50, 60, 3), dtype=np.uint8)
    crops = crop_batch(img, np.array([[10, 5, 26, 37], [0, 0, 16, 32]], float), CROP)
    np.testing.assert_array_equal(crops[0], img[5:37, 10:26])
    np.testing.assert_array_equal(crops[1], img[0:32, 0:16])
    assert crop_batch(img, np.zeros((0, 4)), CROP).shape == (0, *CROP, 3)


@pytest.mark.parametrize("kind", ["onnx", "torch"])
def test_reid_model_separates_looks(tmp_path, kind):
    path = _onnx_reid(tmp_path / "reid.onnx") if kind == "onnx" else _torch_reid(tmp_path / "reid.ts")
    reid = ReIDModel(path, ReIDConfig(input_size=CROP, batch_size=2), device="cpu")
    emb = reid(_frame(), BOXES)
    assert emb.shape == (3, 24)
    np.testing.assert_allclose(np.linalg.norm(emb, axis=1), 1.0)
    cos = emb @ emb.T
    assert cos[0, 2] > 0.99 and cos[0, 1] < cos[0, 2] - 0.2  # same object close, other far
    out = reid(_frame(), np.array([[500, 500, 520, 540]], float))  # outside the frame: no look
    assert not out.any()


def test_onnx_and_torch_reid_agree(tmp_path):
    a = ReIDModel(_onnx_reid(tmp_path / "r.onnx"), ReIDConfig(input_size=CROP), device="cpu")(_frame(), BOXES)
    b = ReIDModel(_torch_reid(tmp_path / "r.ts"), ReIDConfig(input_size=CROP), device="cpu")(_frame(), BOXES)
    np.testing.assert_allclose(a, b, atol=1e-5)


def test_onnx_static_input_size_is_read(tmp_path):
    onnx = pytest.importorskip("onnx")
    path = _onnx_reid(tmp_path / "r.onnx")
    m = onnx.load(str(path))
    m.graph.input[0].type.tensor_type.shape.dim[0].dim_value = 3
    onnx.save(m, str(path))
    assert ReIDModel(path, device="cpu").input_size == CROP


def test_load_reid_kinds(tmp_path):
    assert load_reid(None) is None
    assert isinstance(load_reid("histogram"), HistogramReID)
    fn = lambda frame, boxes: np.ones((len(boxes), 2))
    assert load_reid(fn) is fn
    with pytest.raises(InputError):
        load_reid(str(tmp_path / "missing.onnx"))


def test_with_reid_and_track_video(tmp_path):
    """Detector -> ReID on crops -> lmot with appearance, through track_video(reid=...)."""
    from trackkit.detectors.pipeline import track_video

    frames = []
    for t in range(8):
        img = np.full((120, 200, 3), 100, np.uint8)
        img[20:80, 20 + 5 * t:40 + 5 * t] = (30, 30, 220)
        img[20:80, 140 - 5 * t:160 - 5 * t] = (220, 60, 30)
        frames.append((t + 1, img))

    def detector(img):  # boxes of the coloured blobs: a stand-in detector (batches too)
        if isinstance(img, list):
            return [detector(i) for i in img]
        mask = (np.abs(img.astype(int) - 100).sum(2) > 60)
        cols = np.flatnonzero(mask.any(0))
        runs = np.split(cols, np.flatnonzero(np.diff(cols) > 1) + 1)
        boxes = [[r[0], 20, r[-1] + 1, 80] for r in runs if len(r)]
        return Detections(np.array(boxes, float).reshape(-1, 4), np.full(len(boxes), 0.9))

    reid = ReIDModel(_onnx_reid(tmp_path / "r.onnx"), ReIDConfig(input_size=CROP), device="cpu")
    wrapped = with_reid(detector, reid)
    d = wrapped(frames[0][1])
    assert d.embeddings.shape == (2, 24)
    assert [x.embeddings.shape for x in wrapped([frames[0][1], frames[1][1]])] == [(2, 24), (2, 24)]
    tracker = make_tracker("lmot", appearance_fusion="min", min_hits=1)
    res = track_video(frames, detector, tracker, progress=False, reid=reid)
    assert len(res) == 8 and tracker.bank.embeddings.shape[1] == 24
    assert sorted(set(np.concatenate([t.ids for _, t in res]).tolist())) == [1, 2]


def test_cli_reid_flag_parses():
    import argparse

    from trackkit.detectors.pipeline import _has_setting, add_detector_arguments

    p = argparse.ArgumentParser()
    add_detector_arguments(p)
    assert p.parse_args(["--reid", "m.onnx"]).reid == "m.onnx"
    assert _has_setting("lmot", "appearance_fusion") and _has_setting("sort:default", "appearance_fusion")
    assert not _has_setting("nope", "appearance_fusion")


@pytest.mark.parametrize("tracker", ["lmot", "botsort"])
def test_trackkit_track_cli_with_reid(tmp_path, tracker):
    """``trackkit track --frames DIR --model DET.onnx --reid REID.onnx``: embeddings on crops."""
    from tests._synthetic_detector import onnx_centernet, write_frames_dir, write_gt
    from trackkit.cli import main
    from trackkit.eval.mot import evaluate_mot

    pytest.importorskip("onnxruntime")
    frames, gt = write_frames_dir(tmp_path / "img1"), write_gt(tmp_path / "gt.txt")
    det = onnx_centernet(tmp_path / "cn.onnx")
    reid = _onnx_reid(tmp_path / "reid.onnx")
    out = tmp_path / "out.txt"
    assert main(["track", "--frames", str(frames), "--detector", "centernet", "--model", str(det),
                 "--det-set", "score_threshold=0.3", "--reid", str(reid), "--tracker", tracker,
                 "--device", "cpu", "--no-progress", "-o", str(out)]) == 0
    s = evaluate_mot(gt, out)
    assert s["IDs"] == 0 and s["MOTA"] >= 95.0


def test_track_mot_frames_and_frames_to_tracker(tmp_path):
    """A MOT det file with its images: ReID on the crops, the frames reach botsort (CMC)."""
    from tests._synthetic_detector import gt_boxes, write_frames_dir
    from trackkit.detectors.pipeline import track_mot_frames, track_video
    from trackkit.io.video import iter_frames

    frames = write_frames_dir(tmp_path / "img1")
    n = len(list(iter_frames(frames)))
    rows = []
    for f in range(1, n + 1):
        for b in gt_boxes(f)[1]:
            rows.append(f"{f},-1,{b[0]:.2f},{b[1]:.2f},{b[2] - b[0]:.2f},{b[3] - b[1]:.2f},0.9,-1,-1,-1")
    det = tmp_path / "det.txt"
    det.write_text("\n".join(rows) + "\n")
    reid = ReIDModel(_onnx_reid(tmp_path / "r.onnx"), ReIDConfig(input_size=CROP), device="cpu")
    seen = []

    class Spy:
        uses_frames = True

        def __init__(self):
            self.inner = make_tracker("botsort")

        def reset(self):
            self.inner.reset()

        def update(self, dets, frame=None):
            seen.append((dets.embeddings is not None, frame is not None))
            return self.inner.update(dets, frame)

    res = track_mot_frames(det, frames, Spy(), reid=reid, progress=False)
    assert len(res) == n and all(seen) and all(e and f for e, f in seen)
    with pytest.raises(InputError):
        track_mot_frames(det, frames, Spy(), last_frame=n + 5)
    seen.clear()
    res2 = track_video(frames, lambda img: Detections(np.zeros((0, 4))), Spy(), progress=False)
    assert len(res2) == n and all(f for _, f in seen)  # uses_frames: images passed to update
    seen.clear()
    track_video(frames, lambda img: Detections(np.zeros((0, 4))), Spy(), progress=False, frames_to_tracker=False)
    assert not any(f for _, f in seen)
