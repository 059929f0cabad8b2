"""KITTI evaluator: AB3DMOT's published numbers on its own result files (data README), 3D IoU 0.25
and 0.5, to 0.05 for every metric; plus the devkit rules on hand-built frames."""
from __future__ import annotations

import numpy as np
import pytest

from trackkit.errors import InputError
from trackkit.eval.kitti import KittiConfig, evaluate_kitti, recall_thresholds

# AB3DMOT's evaluator on reference/ab3dmot_train (../shared/data/README.md)
README_025 = {
    "Car": {"sAMOTA": 87.75, "AMOTA": 40.39, "AMOTP": 73.69, "MOTA": 78.33, "MOTP": 79.00, "IDs": 0, "Frag": 33, "FP": 747, "FN": 2654},
    "Pedestrian": {"sAMOTA": 57.30, "AMOTA": -18.43, "AMOTP": 43.59, "MOTA": 59.61, "MOTP": 56.46, "IDs": 1, "Frag": 6, "FP": 78,
                       "FN": 455},
    "Cyclist": {"sAMOTA": 53.10, "AMOTA": 19.77, "AMOTP": 50.97, "MOTA": 34.83, "MOTP": 68.83, "IDs": 0, "Frag": 0, "FP": 17, "FN": 316},
}
README_050 = {"Car": {"sAMOTA": 84.53, "MOTA": 76.27}, "Pedestrian": {"sAMOTA": 15.31, "MOTA": 17.40},
              "Cyclist": {"sAMOTA": 47.97, "MOTA": 33.86}}


@pytest.mark.parametrize("thr, table", [(0.25, README_025), (0.5, README_050)])
def test_reproduces_ab3dmot_evaluator(kitti_root, thr, table):
    ref = kitti_root / "reference" / "ab3dmot_train"
    if not ref.is_dir():
        pytest.skip(f"{ref} not found")
    out = evaluate_kitti(kitti_root / "train" / "label", ref, "Car,Pedestrian,Cyclist",
                         config=KittiConfig(threshold=thr), per_sequence=False)
    for cls, expected in table.items():
        got = out["combined"][cls]
        for key, val in expected.items():
            if isinstance(val, int):
                assert got[key] == val, (cls, key)
            else:
                assert got[key] == pytest.approx(val, abs=0.05), (cls, key)


class _Tab:
    """Minimal KittiTable-like object for hand-built frames."""

    def __init__(self, rows):
        self.frames = np.array([r[0] for r in rows], np.int64)
        self.ids = np.array([r[1] for r in rows], np.int64)
        self.types = np.array([r[2] for r in rows], dtype=object)
        self.truncated = np.array([r[3] for r in rows], float)
        self.occluded = np.array([r[4] for r in rows], np.int64)
        self.boxes2d = np.array([r[5] for r in rows], float).reshape(-1, 4)
        self.boxes3d = np.array([r[6] for r in rows], float).reshape(-1, 7)
        self.scores = np.array([r[7] if len(r) > 7 else np.nan for r in rows], float)


def _eval(gt_rows, pred_rows, tmp_path, **cfg):
    from trackkit.eval import kitti

    gt, pred = _Tab(gt_rows), _Tab(pred_rows)
    seq = kitti._prepare("s", gt, pred, "car", KittiConfig(**cfg), 0)
    return kitti.evaluate_kitti_class([seq], KittiConfig(**cfg))


CAR = [0, 1.5, 10, 4, 1.6, 1.5, 0]          # x y z l w h yaw (camera frame, bottom centre)
B2 = [100, 100, 200, 180]


def test_devkit_ignore_rules(tmp_path):
    far = [30, 1.5, 40, 4, 1.6, 1.5, 0]
    gt = [(f, 1, "Car", 0, 0, B2, CAR) for f in range(4)]
    gt += [(f, 2, "Car", 2, 0, [300, 100, 400, 180], far) for f in range(4)]   # truncated: ignored
    gt += [(f, -1, "DontCare", -1, -1, [600, 100, 700, 200], [0] * 7) for f in range(4)]
    pred = [(f, 10, "Car", 0, 0, B2, CAR, 5.0) for f in range(4)]
    pred += [(f, 11, "Car", 0, 0, [300, 100, 400, 180], far, 5.0) for f in range(4)]      # on ignored gt
    pred += [(f, 12, "Car", 0, 0, [610, 110, 690, 190], [50, 1.5, 60, 4, 1.6, 1.5, 0], 5.0) for f in range(4)]
    pred += [(f, 13, "Car", 0, 0, [800, 100, 900, 120], [80, 1.5, 60, 4, 1.6, 1.5, 0], 5.0) for f in range(4)]
    out = _eval(gt, pred, tmp_path)
    # FP: none (12 in DontCare, 13 only 20 px high); FN: none; ignored gt neither TP-for-MOTA nor FN
    assert (out["FP"], out["FN"], out["IDs"]) == (0, 0, 0)
    assert out["MOTA"] == pytest.approx(100.0)
    assert out["TP"] == 8       # AB3DMOT counts the matches on the ignored gt in TP (not in MOTA's GT)


def test_id_switch_and_fragment(tmp_path):
    gt = [(f, 1, "Car", 0, 0, B2, CAR) for f in range(6)]
    pred = [(f, 10 if f < 3 else 11, "Car", 0, 0, B2, CAR, 1.0) for f in range(6) if f != 4]
    out = _eval(gt, pred, tmp_path)
    # frames 0-2 id 10, 3 id 11, 4 missed, 5 id 11: one switch (frame 3). Devkit fragments: the
    # re-acquisition at frame 5 counts; the switch at 3 does not, as the devkit's fragment test
    # needs the *next* appearance tracked too (frame 4 is missed)
    assert (out["IDs"], out["FN"], out["FP"]) == (1, 1, 0)
    assert out["Frag"] == 1
    assert out["MOTA"] == pytest.approx(100 * (1 - 2 / 6))


def test_recall_thresholds_walk():
    # 10 gt, 8 matched scores, recall points in 1/5 steps: the score at which recall reaches each
    # point becomes its threshold (0.8 -> 0.2, 0.6 -> 0.4, 0.4 -> 0.6); the last score always
    # takes the next point (AB3DMOT), here 0.8; the recall-0 point is dropped
    thr, rec = recall_thresholds([0.9, 0.8, 0.7, 0.6, 0.5, 0.4, 0.3, 0.2], 10, points=5)
    assert rec == pytest.approx([0.2, 0.4, 0.6, 0.8])
    assert thr == pytest.approx([0.8, 0.6, 0.4, 0.2])


def test_valid_flag_is_sticky_across_passes():
    """AB3DMOT quirk 1: a prediction matched in an earlier pass is never ignored again."""
    from trackkit.eval import kitti

    gt = _Tab([(0, 1, "Car", 0, 0, B2, CAR)])
    near = [0.2, 1.5, 10, 4, 1.6, 1.5, 0]       # IoU ~0.9 with the gt, low track score
    off = [1.2, 1.5, 10, 4, 1.6, 1.5, 0]        # IoU ~0.5, high score, only 20 px high in 2D
    pred = _Tab([(0, 1, "Car", 0, 0, B2, near, 1.0), (0, 2, "Car", 0, 0, [100, 100, 200, 120], off, 5.0)])
    cfg = KittiConfig()
    seq = kitti._prepare("s", gt, pred, "car", cfg, 0)
    valid, state = np.zeros(2, bool), {}
    first = kitti._run_pass([seq], valid, cfg, -np.inf, state)
    assert (first.tp, first.fp) == (1, 0)         # track 2 unmatched and small: ignored
    only_high = kitti._run_pass([seq], valid, cfg, 3.0, state)
    assert (only_high.tp, only_high.fp) == (1, 0)  # track 2 alone is matched -> flagged valid
    again = kitti._run_pass([seq], valid, cfg, -np.inf, state)
    assert (again.tp, again.fp) == (1, 1)         # same input as the first pass, now an FP


def test_exact_track_means_remove_the_drift(tmp_path):
    """Quirk 7: the mean of 20 rows of 2.3 drifts below its first-pass value (the recall threshold)
    when recomputed, so AB3DMOT's evaluator drops the only track at its own threshold and every
    recall point scores 0; ``track_means="exact"`` keeps it (a perfect tracker, sAMOTA 100)."""
    m1 = sum([2.3] * 20) / 20
    assert sum([m1] * 20) / 20 < m1  # the drift this test is about
    gt = [(f, 1, "Car", 0, 0, B2, CAR) for f in range(20)]
    pred = [(f, 10, "Car", 0, 0, B2, CAR, 2.3) for f in range(20)]
    drift = _eval(gt, pred, tmp_path)
    exact = _eval(gt, pred, tmp_path, track_means="exact")
    m0 = sum([1.1] * 20) / 20
    assert sum([m0] * 20) / 20 == m0  # no drift
    steady = _eval(gt, [(f, 10, "Car", 0, 0, B2, CAR, 1.1) for f in range(20)], tmp_path)
    assert drift["sAMOTA"] == pytest.approx(0.0)
    assert steady["sAMOTA"] > 40.0
    assert exact["sAMOTA"] == pytest.approx(steady["sAMOTA"])
    assert exact["MOTA"] == pytest.approx(100.0)
    assert _eval(gt, [r[:7] + (1.1,) for r in pred], tmp_path, track_means="exact")["sAMOTA"] == steady["sAMOTA"]
    with pytest.raises(InputError, match="track_means"):
        KittiConfig(track_means="mean")


def test_cli_exact_means(tmp_path):
    from trackkit.cli import main

    rows_gt = [f"{f} 1 Car 0 0 0 {' '.join(map(str, B2))} 1.5 1.6 4 0 1.5 10 0\n" for f in range(20)]
    rows_pr = [f"{f} 10 Car 0 0 0 {' '.join(map(str, B2))} 1.5 1.6 4 0 1.5 10 0 2.3\n" for f in range(20)]
    (tmp_path / "gt").mkdir()
    (tmp_path / "pr").mkdir()
    (tmp_path / "gt" / "0000.txt").write_text("".join(rows_gt))
    (tmp_path / "pr" / "0000.txt").write_text("".join(rows_pr))
    out = {}
    for flag in ([], ["--exact-means"]):
        js = tmp_path / f"out{len(flag)}.json"
        assert main(["eval", "--format", "kitti", "--gt", str(tmp_path / "gt"), "--pred", str(tmp_path / "pr"),
                     "--classes", "Car", "--quiet", "--json", str(js), *flag]) == 0
        out[len(flag)] = js.read_text()
    import json

    def samota(text):
        d = json.loads(text)
        return d["combined"]["Car"]["sAMOTA"] if "combined" in d else d["Car"]["sAMOTA"]

    assert samota(out[0]) == pytest.approx(0.0)
    assert samota(out[1]) > 40.0
