"""trackkit.eval engine on hand-built sequences (exact expectations derived by hand), the generic
similarity entry, TP labels of predictions, and input errors."""
from __future__ import annotations

import numpy as np
import pytest

from trackkit.errors import InputError
from trackkit.eval import engine, evaluate_frames, match_predictions
from trackkit.io.mot import MotTable


def _frames(n, gt, pred, sim):
    return [np.array(gt)] * n, [np.array(pred)] * n, [np.array(sim, float)] * n


def test_perfect_tracking_scores_100():
    g, p, s = _frames(10, [1, 2, 3], [7, 8, 9], np.eye(3))
    out = evaluate_frames(g, p, s)
    for k in ("MOTA", "MOTP", "IDF1", "HOTA", "DetA", "AssA", "LocA", "Recall", "Precision"):
        assert out[k] == pytest.approx(100.0)
    assert (out["IDs"], out["FP"], out["FN"], out["Frag"], out["MT"], out["ML"]) == (0, 0, 0, 0, 3, 0)


def test_one_identity_switch_halfway():
    # gt 1 is tracked by id 5 for frames 0-4, by id 6 for frames 5-9 (IoU 1): one IDSW, IDF1 = 0.5
    gt = [np.array([1])] * 10
    pred = [np.array([5])] * 5 + [np.array([6])] * 5
    sim = [np.ones((1, 1))] * 10
    raw = engine.evaluate_data(engine.prepare_sequence(gt, pred, sim))
    c, i, h = raw["clear"], raw["identity"], raw["hota"]
    assert (c["IDSW"], c["CLR_TP"], c["CLR_FP"], c["CLR_FN"], c["Frag"]) == (1, 10, 0, 0, 0)
    assert c["MOTA"] == pytest.approx(0.9)
    assert (i["IDTP"], i["IDFP"], i["IDFN"]) == (5, 5, 5)
    # AssA: every TP's pair (1,5) or (1,6) has TPA 5, FNA 5, FPA 0 -> 1/2; DetA 1 -> HOTA sqrt(0.5)
    np.testing.assert_allclose(h["AssA"], 0.5)
    np.testing.assert_allclose(h["HOTA"], np.sqrt(0.5))


def test_fragmentation_miss_and_threshold():
    # gt tracked, lost for 2 frames (IoU 0.3 < 0.5), tracked again: 1 Frag, 2 FN, 2 FP
    sims = [0.9, 0.9, 0.3, 0.3, 0.9, 0.9]
    gt = [np.array([1])] * 6
    pred = [np.array([4])] * 6
    out = evaluate_frames(gt, pred, [np.array([[v]]) for v in sims], metrics="clear")
    assert (out["Frag"], out["FN"], out["FP"], out["IDs"], out["TP"]) == (1, 2, 2, 0, 4)
    assert out["MOTP"] == pytest.approx(90.0)
    assert "IDF1" not in out and "HOTA" not in out
    # HOTA integrates over alpha: the 0.3 matches are TP for alpha <= 0.3, the 0.9 ones up to 0.9
    h = engine.hota_metrics(engine.prepare_sequence(gt, pred, [np.array([[v]]) for v in sims]))
    # alphas 0.05..0.30 (6 values), 0.35..0.90 (12 values), 0.95
    np.testing.assert_array_equal(h["HOTA_TP"], [6] * 6 + [4] * 12 + [0])


def test_continuation_beats_higher_iou():
    # frame 0: gt1-p1; frame 1: p2 overlaps gt1 better, but p1 still admissible -> keep p1 (no IDSW)
    gt = [np.array([1]), np.array([1])]
    pred = [np.array([1]), np.array([1, 2])]
    sim = [np.array([[0.9]]), np.array([[0.6, 0.95]])]
    c = engine.clear_metrics(engine.prepare_sequence(gt, pred, sim))
    assert c["IDSW"] == 0 and c["CLR_FP"] == 1
    assert c["MOTP"] == pytest.approx((0.9 + 0.6) / 2)


def test_centre_distance_similarity_plugs_in():
    # 3D centre distance with d_max = 2 m: similarity 1 - d/2, threshold 0.5 <=> d <= 1 m
    rng = np.random.default_rng(0)
    gt_c = rng.uniform(0, 50, (4, 3))
    gt_ids, pr_ids, sims = [], [], []
    for t in range(8):
        pred_c = gt_c + np.array([0.5 if k != 3 else 1.5 for k in range(4)])[:, None] * np.array([1, 0, 0])
        d = np.linalg.norm(gt_c[:, None] - pred_c[None], axis=2)
        gt_ids.append(np.arange(4))
        pr_ids.append(np.arange(10, 14))
        sims.append(np.clip(1 - d / 2.0, 0, 1))
    out = evaluate_frames(gt_ids, pr_ids, sims, metrics="clear,identity")
    assert (out["TP"], out["FN"], out["FP"]) == (24, 8, 8)
    assert out["MOTP"] == pytest.approx(75.0)


def test_combine_equals_concatenated_counts():
    rng = np.random.default_rng(1)
    seqs = []
    for k in range(3):
        n = 20
        gt = [np.arange(3)] * n
        pred = [np.arange(3) + (t // 7) * 10 for t in range(n)]
        sim = [np.where(np.eye(3) > 0, rng.uniform(0.4, 1.0, (3, 3)), 0.0) for _ in range(n)]
        seqs.append(engine.evaluate_data(engine.prepare_sequence(gt, pred, sim)))
    comb = engine.combine(seqs)
    assert comb["clear"]["CLR_TP"] == sum(s["clear"]["CLR_TP"] for s in seqs)
    assert comb["identity"]["IDTP"] == sum(s["identity"]["IDTP"] for s in seqs)
    tp = sum(s["hota"]["HOTA_TP"] for s in seqs)
    np.testing.assert_allclose(comb["hota"]["AssA"], sum(s["hota"]["AssA"] * s["hota"]["HOTA_TP"] for s in seqs)
                               / np.maximum(1, tp))


def test_empty_prediction_sequence():
    gt = [np.array([1, 2])] * 3
    pred = [np.zeros(0, int)] * 3
    sim = [np.zeros((2, 0))] * 3
    out = evaluate_frames(gt, pred, sim)
    assert (out["FN"], out["TP"], out["ML"], out["MOTA"], out["HOTA"], out["IDF1"]) == (6, 0, 2, 0.0, 0.0, 0.0)


def test_bad_input_is_reported():
    with pytest.raises(InputError, match="occurs twice"):
        engine.prepare_sequence([np.array([1, 1])], [np.array([2])], [np.zeros((2, 1))])
    with pytest.raises(InputError, match="metric family"):
        evaluate_frames([np.array([1])], [np.array([2])], [np.ones((1, 1))], metrics="clear,mota")


def test_match_predictions_labels_rows():
    # two gt, three predictions per frame: one exact, one off (IoU < 0.5), one on a distractor (MOT17)
    gt = MotTable.from_rows([1, 1, 2, 2], [1, 2, 1, 2], np.array([[0, 0, 10, 10], [50, 50, 60, 60]] * 2, float),
                            [1, 1, 1, 1], [1, 7, 1, 7])
    gt = MotTable(gt.frames, gt.ids, gt.boxes, gt.scores, gt.classes, np.ones(4), gt.lines, gt.rows)
    boxes = np.array([[0, 0, 10, 10], [100, 100, 110, 110], [50, 50, 60, 60]] * 2, float)
    pred = MotTable.from_rows([1, 1, 1, 2, 2, 2], [1, 2, 3, 1, 2, 3], boxes, np.ones(6))
    lab = match_predictions(gt, pred, benchmark="MOT17")
    np.testing.assert_array_equal(lab.is_tp, [True, False, False] * 2)
    np.testing.assert_array_equal(lab.ignored, [False, False, True] * 2)
    np.testing.assert_array_equal(lab.gt_id, [1, -1, -1] * 2)
    # MOT15 rules: no distractors, class column meaningless -> gt 2 is a pedestrian, pred 3 a TP
    lab15 = match_predictions(gt, pred, benchmark="MOT15")
    np.testing.assert_array_equal(lab15.is_tp, [True, False, True] * 2)
    assert not lab15.ignored.any()


@pytest.mark.parametrize("text", [
    "1,1,10,20,30,40,1,1,0.5\n2,1,11,21,30,40,0,7,1\n",                       # regular gt
    "1, 2, 10.5, 20, 30, 40, 0.9, -1, -1, -1\n1,3,0,0,0,0,0.1,-1,-1,-1\n",     # spaces, zero-size box
    "# comment\n1,1,10,20,30,40,1\n",                                          # comment -> strict path
    "1,1,10,20,30,40,1,\n2,1,10,20,30,40,1,\n",                                # trailing commas
    "2,1,10,20,30,40\n1,4,1,2,3,4\n",                                          # no score column, unsorted
])
def test_fast_reader_path_equals_strict_parser(tmp_path, text):
    """The vectorized MOT reader path (added for evaluation speed) returns what the strict parser does."""
    from trackkit.io import mot as mio

    f = tmp_path / "x.txt"
    f.write_text(text)
    fast = mio.read_mot(f, "result")
    orig = mio._parse_fast
    try:
        mio._parse_fast = lambda *a: None
        strict = mio.read_mot(f, "result")
    finally:
        mio._parse_fast = orig
    for k in ("frames", "ids", "boxes", "scores", "classes", "visibility", "lines", "rows"):
        np.testing.assert_array_equal(getattr(fast, k), getattr(strict, k), err_msg=k)


def test_fast_reader_path_rejects_what_strict_rejects(tmp_path):
    from trackkit.io import mot as mio

    f = tmp_path / "bad.txt"
    f.write_text("1,1,10,20,30,40,1\n2,1,10,20,-30,40,1\n")
    with pytest.raises(InputError) as err:
        mio.read_mot(f, "result")
    assert err.value.line == 2 and err.value.field == "w"
