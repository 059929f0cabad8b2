"""End to end: synthetic video -> detector (ONNX and torch) -> tracker -> MOT file -> evaluation."""
from __future__ import annotations

import argparse

import numpy as np
import pytest

from tests._synthetic_detector import (
    N_FRAMES,
    SCENE,
    gt_boxes,
    onnx_centernet,
    torch_centernet_module,
    write_frames_dir,
    write_gt,
    write_video,
)
from trackkit.detectors import make_detector
from trackkit.detectors.pipeline import add_detector_arguments, run_detector_tracking, track_video
from trackkit.io.video import iter_frames, open_frames


@pytest.fixture(scope="module")
def scene(tmp_path_factory):
    d = tmp_path_factory.mktemp("scene")
    return {"video": write_video(d / "scene.mkv"), "frames": write_frames_dir(d / "img1"),
            "gt": write_gt(d / "gt.txt"), "dir": d}


@pytest.fixture(scope="module")
def models(scene):
    out = {"onnx": onnx_centernet(scene["dir"] / "cn.onnx")}
    try:
        import torch
    except ImportError:
        return out
    module = torch_centernet_module()
    torch.jit.trace(module, torch.zeros(1, 3, 160, 256)).save(str(scene["dir"] / "cn.ts"))
    torch.export.save(torch.export.export(module, (torch.zeros(1, 3, 160, 256),)), str(scene["dir"] / "cn.pt2"))
    out["ts"] = scene["dir"] / "cn.ts"
    out["pt2"] = scene["dir"] / "cn.pt2"
    return out


def test_frame_sources_agree(scene):
    src = open_frames(scene["video"])
    assert src.is_video and len(src) == N_FRAMES
    video = list(iter_frames(scene["video"]))
    frames = list(iter_frames(scene["frames"]))
    assert [n for n, _ in video] == [n for n, _ in frames] == list(range(1, N_FRAMES + 1))
    for (_, a), (_, b) in zip(video, frames):  # FFV1 is lossless
        np.testing.assert_array_equal(a, b)


@pytest.mark.parametrize("runtime", ["onnx", "ts", "pt2"])
@pytest.mark.parametrize("source", ["video", "frames"])
def test_video_detector_tracker_eval(scene, models, runtime, source, tmp_path):
    if runtime not in models:
        pytest.skip("torch not installed")
    from trackkit.eval.mot import evaluate_mot
    from trackkit.io.mot import write_mot_results
    from trackkit.trackers import make_tracker

    det = make_detector("centernet", str(models[runtime]), score_threshold=0.3)
    results = track_video(scene[source], det, make_tracker("lmot"), progress=False)
    assert [f for f, _ in results] == list(range(1, N_FRAMES + 1))
    # boxes of every frame are the painted objects, and each object keeps one id throughout
    id_of: dict[int, int] = {}
    for frame, tracks in results:
        oid, boxes = gt_boxes(frame)
        if frame == 1 and len(tracks) == 0:
            continue
        assert len(tracks) == len(SCENE), frame
        for tid, b in zip(tracks.ids, tracks.boxes):
            k = int(np.argmin(np.abs(boxes - b).sum(axis=1)))
            np.testing.assert_allclose(b, boxes[k], atol=1.0)
            assert id_of.setdefault(int(oid[k]), int(tid)) == tid
    out = tmp_path / "result.txt"
    write_mot_results(out, results)
    summary = evaluate_mot(scene["gt"], out)
    assert summary["IDs"] == 0 and summary["FP"] == 0
    assert summary["MOTA"] >= 100.0 * (1 - 1.0 / N_FRAMES) - 1e-9  # at most the first frame unconfirmed
    assert summary["IDF1"] >= 95.0


def test_cli_function_writes_mot_file(scene, models, tmp_path):
    parser = argparse.ArgumentParser()
    add_detector_arguments(parser)
    parser.add_argument("-o", "--output")
    parser.add_argument("--tracker", default="lmot")
    parser.add_argument("--set", action="append", default=[])
    out = tmp_path / "cli.txt"
    args = parser.parse_args(["--video", str(scene["video"]), "--model", str(models["onnx"]),
                              "--det-set", "score_threshold=0.3", "--tracker", "sort", "--set", "min_hits=1",
                              "-o", str(out)])
    assert run_detector_tracking(args) == 0
    rows = np.loadtxt(out, delimiter=",")
    assert rows.shape[1] == 10 and set(np.unique(rows[:, 1]).astype(int)) == {1, 2, 3}


def test_trackkit_track_cli_on_frames_dir(scene, models, tmp_path):
    from trackkit.cli import main
    from trackkit.eval.mot import evaluate_mot

    out = tmp_path / "cli_main.txt"
    code = main(["track", "--frames", str(scene["frames"]), "--detector", "centernet",
                 "--model", str(models["onnx"]), "--det-set", "score_threshold=0.3", "--no-progress",
                 "-o", str(out)])
    assert code == 0
    s = evaluate_mot(scene["gt"], out)
    assert s["IDs"] == 0 and s["MOTA"] >= 95.0
    # a bad model path is reported as an error naming the file, and no output is written
    bad = tmp_path / "none.txt"
    assert main(["track", "--video", str(scene["video"]), "--model", str(tmp_path / "nope.onnx"),
                 "-o", str(bad)]) == 2
    assert not bad.exists()


def test_batched_detection_matches_frame_by_frame(scene, models):
    from trackkit.detectors.pipeline import detect_frames

    det = make_detector("centernet", str(models["onnx"]), score_threshold=0.3)  # batch-1 ONNX input
    one = list(detect_frames(scene["video"], det, batch_size=1))
    many = list(detect_frames(scene["video"], det, batch_size=6))  # 20 frames: 3 full batches + 2
    assert [f for f, _ in many] == [f for f, _ in one]
    for (_, a), (_, b) in zip(one, many):
        np.testing.assert_array_equal(a.boxes, b.boxes)
        np.testing.assert_array_equal(a.scores, b.scores)
