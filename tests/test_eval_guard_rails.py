"""Evaluation guard rails (issue 16 point 7): no silent skips, no nonsense scores, plain arrays work."""
from __future__ import annotations

import logging

import numpy as np
import pytest

from trackkit.errors import InputError
from trackkit.eval.mot import evaluate_mot_root, evaluate_sequence
from trackkit.trackers import make_tracker
from trackkit.trackers.run import track_mot_file

GT = np.array([[1, 1, 10, 10, 20, 20, 1, 1, 1.0], [2, 1, 12, 10, 20, 20, 1, 1, 1.0],
               [2, 2, 100, 10, 20, 20, 1, 1, 0.2]])
PRED = np.array([[1, 5, 10, 10, 20, 20, 0.9], [2, 5, 12, 10, 20, 20, 0.9]])


def test_plain_arrays_equal_files(tmp_path):
    g, p = tmp_path / "gt.txt", tmp_path / "pred.txt"
    np.savetxt(g, GT, delimiter=",", fmt="%g")
    np.savetxt(p, PRED, delimiter=",", fmt="%g")
    from_arrays = evaluate_sequence(GT, PRED)
    from_files = evaluate_sequence(g, p)
    assert from_arrays == pytest.approx(from_files)
    assert from_arrays["MOTA"] == pytest.approx(100 * (1 - 1 / 3))     # one gt box missed of three


def test_bad_arrays_name_row_and_field():
    bad = PRED.copy()
    bad[1, 4] = -3
    with pytest.raises(InputError, match=r"<pred array>:2: w: negative width"):
        evaluate_sequence(GT, bad)
    with pytest.raises(InputError, match=r"\(N, 6..10\) array"):
        evaluate_sequence(GT, np.zeros((2, 3)))
    with pytest.raises(InputError, match="expected a path, a MOT table"):
        evaluate_sequence(GT, {"frames": []})


def test_rules_that_remove_all_ground_truth_are_an_error():
    dim = GT.copy()
    dim[:, 8] = 0.2                                  # every box mostly occluded
    with pytest.raises(InputError, match=r"all 3 ground-truth rows were removed by the MOT17 rules"):
        evaluate_sequence(dim, PRED, benchmark="MOT17", min_visibility=0.5)
    with pytest.raises(InputError, match="min_visibility must be in"):
        evaluate_sequence(GT, PRED, min_visibility=1.5)
    assert evaluate_sequence(GT, PRED, benchmark="MOT17", min_visibility=0.5)["MOTA"] == pytest.approx(100.0)


def _root(tmp_path):
    gt_root, pred_root = tmp_path / "gt", tmp_path / "pred"
    (gt_root / "A" / "gt").mkdir(parents=True)
    np.savetxt(gt_root / "A" / "gt" / "gt.txt", GT, delimiter=",", fmt="%g")
    pred_root.mkdir()
    np.savetxt(pred_root / "A.txt", PRED, delimiter=",", fmt="%g")
    np.savetxt(pred_root / "B.txt", PRED, delimiter=",", fmt="%g")   # no ground truth for B
    return gt_root, pred_root


def test_result_files_without_ground_truth_are_reported(tmp_path, caplog):
    gt_root, pred_root = _root(tmp_path)
    with caplog.at_level(logging.WARNING, logger="trackkit.eval.mot"):
        out = evaluate_mot_root(gt_root, pred_root)
    assert out["unscored"] == ["B"] and list(out["sequences"]) == ["A"]
    assert "not scored" in caplog.text and "B" in caplog.text


def test_detections_beyond_seqlength_are_an_error_not_dropped(tmp_path):
    det = tmp_path / "det.txt"
    det.write_text("1,-1,10,10,20,20,0.9\n2,-1,12,10,20,20,0.9\n5,-1,14,10,20,20,0.9\n")
    with pytest.raises(InputError, match=r"det.txt:3: frame: detection in frame 5 beyond the sequence length 4"):
        track_mot_file(make_tracker("lmot"), det, tmp_path / "out.txt", last_frame=4)
    assert not (tmp_path / "out.txt").exists()
    res = track_mot_file(make_tracker("lmot", min_hits=1), det, last_frame=6)
    assert res.frames.max() <= 6


@pytest.mark.parametrize("value", [-1.0, 0.0, 2.0, float("nan")])
def test_iou_thresholds_out_of_range_are_refused(value):
    from trackkit.eval.kitti import KittiConfig

    with pytest.raises(InputError, match="threshold must be in"):
        evaluate_sequence(GT, PRED, threshold=value)
    with pytest.raises(InputError, match="threshold must be in"):
        KittiConfig(threshold=value)
    assert KittiConfig(threshold=0.25).min_overlap() == 0.25
