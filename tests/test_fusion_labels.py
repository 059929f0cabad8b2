"""TP/FP labels and the KITTI 2D adapter: parity with TrackEval's Kitti2DBox and with trackkit.eval."""
from __future__ import annotations

import numpy as np
import pytest

from trackkit.core import Detections
from trackkit.eval import engine
from trackkit.fusion import ResultTable
from trackkit.fusion.labels import kitti2d_sequence, label_mot, sequence_labels, sequence_scores


def _track_kitti_2d(root, seq, cls, n_frames):
    from trackkit.io.kitti import iter_kitti_detections, read_pointrcnn
    from trackkit.trackers import make_tracker

    tracker = make_tracker("sort")
    det = read_pointrcnn(root / f"pointrcnn_{cls}" / f"{seq}.txt")
    F, I, B = [], [], []
    for f, d in iter_kitti_detections(det, n_frames=n_frames):
        sel = d.scores > 0
        t = tracker.update(Detections(d.boxes[sel], d.scores[sel]) if len(d) else Detections.empty())
        F.append(np.full(len(t), f))
        I.append(t.ids)
        B.append(t.boxes)
    return ResultTable(np.concatenate(F), np.concatenate(I), np.concatenate(B).reshape(-1, 4))


def _write_kitti_2d(path, res, cls):
    with open(path, "w") as fh:
        fh.writelines(f"{f} {i} {cls} 0 0 -10 {b[0]:.6f} {b[1]:.6f} {b[2]:.6f} {b[3]:.6f} "
                     f"-1 -1 -1 -1000 -1000 -1000 -10 1\n" for f, i, b in zip(res.frames, res.ids, res.boxes))


@pytest.mark.parametrize("cls", ["Car", "Pedestrian"])
def test_kitti2d_matches_trackeval(kitti_root, tmp_path, cls):
    trackeval = pytest.importorskip("trackeval")
    from trackkit.io.kitti import read_kitti_labels

    root = kitti_root / "train"
    seq = "0000"
    gt = read_kitti_labels(root / "label" / f"{seq}.txt")
    n = gt.n_frames
    res = _track_kitti_2d(root, seq, cls, n)
    # what TrackEval reads back from our file (6 decimals)
    _write_kitti_2d(tmp_path / "res.txt", res, cls)
    (tmp_path / "gt" / "label_02").mkdir(parents=True)
    (tmp_path / "gt" / "label_02" / f"{seq}.txt").write_text((root / "label" / f"{seq}.txt").read_text())
    (tmp_path / "gt" / "evaluate_tracking.seqmap.training").write_text(f"{seq} empty 000000 {n:06d}\n")
    (tmp_path / "tr" / "sort" / "data").mkdir(parents=True)
    (tmp_path / "tr" / "sort" / "data" / f"{seq}.txt").write_text((tmp_path / "res.txt").read_text())
    cfg = trackeval.Evaluator.get_default_eval_config()
    cfg.update(PRINT_RESULTS=False, PRINT_CONFIG=False, OUTPUT_SUMMARY=False, OUTPUT_DETAILED=False,
               PLOT_CURVES=False, OUTPUT_EMPTY_CLASSES=False, USE_PARALLEL=False, TIME_PROGRESS=False)
    ds = trackeval.datasets.Kitti2DBox({"GT_FOLDER": str(tmp_path / "gt"), "TRACKERS_FOLDER": str(tmp_path / "tr"),
                                        "CLASSES_TO_EVAL": [cls.lower()], "PRINT_CONFIG": False})
    out, _ = trackeval.Evaluator(cfg).evaluate([ds], [trackeval.metrics.CLEAR({"PRINT_CONFIG": False}),
                                                       trackeval.metrics.Identity({"PRINT_CONFIG": False})])
    ref = out["Kitti2DBox"]["sort"][seq][cls.lower()]
    back = np.loadtxt(tmp_path / "res.txt", usecols=(0, 1, 6, 7, 8, 9), ndmin=2)
    ours = sequence_scores(kitti2d_sequence(gt, ResultTable(back[:, 0].astype(int), back[:, 1].astype(int),
                                                            back[:, 2:6]), cls, num_frames=n))
    for key in ("CLR_TP", "CLR_FN", "CLR_FP", "IDSW"):
        assert ours["clear"][key] == ref["CLEAR"][key], key
    assert ours["clear"]["MOTA"] == pytest.approx(ref["CLEAR"]["MOTA"], abs=1e-12)
    assert ours["identity"]["IDF1"] == pytest.approx(ref["Identity"]["IDF1"], abs=1e-12)
    assert ours["clear"]["CLR_FP"] > 0


def test_kitti2d_rules_hand_built():
    class G:  # a two-frame label table: a car, a van, an occluded car, a DontCare region
        frames = np.array([0, 0, 0, 0, 1])
        ids = np.array([1, 2, 3, -1, 1])
        types = np.array(["Car", "Van", "Car", "DontCare", "Car"])
        occluded = np.array([0, 0, 3, -1, 0])
        truncated = np.array([0, 0, 0, -1, 0.0])
        boxes2d = np.array([[0, 0, 50, 50], [100, 0, 150, 50], [200, 0, 250, 50], [300, 0, 400, 100],
                            [0, 0, 50, 50.0]])

    pred = ResultTable(np.array([0, 0, 0, 0, 0, 0, 1]), np.array([1, 2, 3, 4, 5, 6, 1]),
                       np.array([[0, 0, 50, 50], [100, 0, 150, 50], [200, 0, 250, 50],  # car, van, occluded
                                 [310, 10, 350, 60],  # inside DontCare -> removed
                                 [500, 0, 520, 20],   # 20 px high -> removed
                                 [600, 0, 650, 50],   # a real FP
                                 [0, 0, 50, 50.0]]))
    seq = kitti2d_sequence(G, pred, "Car")
    assert seq.removed_rows.tolist() == [1, 2, 3, 4]
    assert sequence_labels(seq, 7).tolist() == [1, -1, -1, -1, -1, 0, 1]
    clear = sequence_scores(seq)["clear"]
    assert (clear["CLR_TP"], clear["CLR_FP"], clear["CLR_FN"]) == (2, 1, 0)


def test_label_mot_equals_eval_match_predictions(mot15_root):
    from trackkit.eval.mot import match_predictions, mot_sequence
    from trackkit.io.mot import read_mot
    from trackkit.trackers import make_tracker, track_mot_file

    seq = mot15_root / "TUD-Stadtmitte"
    res = track_mot_file(make_tracker("sort"), seq / "det.txt")
    gt = read_mot(seq / "gt.txt", "gt")
    lab = label_mot(gt, res)
    ref = match_predictions(gt, res)
    assert np.array_equal(lab == 1, ref.is_tp) and np.array_equal(lab == -1, ref.ignored)
    assert (lab == 0).sum() == engine.summary(sequence_scores(mot_sequence(gt, res)))["FP"] > 0
